"""Plain NumPy reference of :func:`fiber.contact_step.contact_step` (dense algebra, for tests).

Built on :mod:`fiber.reference` (``J``, ``K``, ``D``, ``A`` as dense matrices): the explicit
nodal velocity ``u_e = mu_bar u(x) + sqrt(2 kT/dt) K^{-1} K^{1/2} W`` gets the rule where a node
is within ``eps_c`` (:func:`fiber.contact_kernels.apply_contact_reference`, gaps from
:func:`flow.obstacle_kernels.lattice_gap_reference`), and the step solves
``P dq/dt = J^T (-D^T A theta + K rule(u_e))`` plus the Ito drift. With ``constrained`` the
nodal velocity ``V = J (q_new - q) / dt`` gets the rule too and ``q_new`` gains
``dt P^{-1} J^T K (rule(V) - V)``. No banded or saddle-point solver, no numba.
"""
from __future__ import annotations

import numpy as np

from flow.obstacle_kernels import lattice_gap_reference

from .contact_kernels import apply_contact_reference
from .reference import _matrices


def _gaps(ofn_ref, oparams, spacing, reach, x):
    g, nx, ny = lattice_gap_reference(ofn_ref, oparams, spacing, reach, x[:, 0], x[:, 1])
    return np.asarray(g, dtype=float), np.stack([nx, ny], axis=1)


def _nodes(q, ds):
    th = q[2:]
    seg = np.stack([np.cos(th), np.sin(th)], axis=1)
    return q[:2] + np.vstack([np.zeros(2), np.cumsum(ds * seg, axis=0)])


def contact_step_reference(q, z, par, flags, fn, data, ofn_ref, oparams, spacing, reach, eps_c,
                           m, constrained=False):
    """One attempted step from ``q``: ``(q_new, min gap of q_new, largest dt |correction|)``."""
    ell, ds, c, kT, dt, alpha, mu_bar, delta = par
    ns = len(q) - 2
    n = ns + 1
    theta = q[2:]
    J, K, Kh, D, A = _matrices(theta, ell, ds, c)
    x = _nodes(q, ds)
    g, p = _gaps(ofn_ref, oparams, spacing, reach, x)
    ue = np.zeros(2 * n)
    if flags[0]:
        ue += mu_bar * np.array([fn(data, xi, yi) for xi, yi in x]).ravel()
    if flags[1]:
        ue += np.linalg.solve(K, np.sqrt(2 * kT / dt) * Kh @ z[:2 * n])
    near = bool(np.any(g < eps_c))
    uc = ue.copy()
    if near:
        out = np.empty((n, 2))
        apply_contact_reference(ue.reshape(n, 2), g, p, eps_c, m, out)
        uc = out.ravel()
    push = dt * np.max(np.hypot(*(uc - ue).reshape(n, 2).T)) if near else 0.0
    Afull = np.zeros((n + 1, n + 1))
    Afull[2:, 2:] = alpha * dt * A
    P = J.T @ K @ J + Afull
    drift = np.zeros(n + 1)
    if flags[1] and flags[2]:
        gz = np.r_[0.0, 0.0, z[2 * n:]]
        Jp, Kp = _matrices(theta + delta * z[2 * n:], ell, ds, c)[:2]
        drift = -kT * np.linalg.solve(P, (Jp.T @ Kp @ Jp - J.T @ K @ J)
                                      @ np.linalg.solve(P, gz)) / delta
    qdot = np.linalg.solve(P, J.T @ (-D.T @ (A @ theta) + K @ uc))
    q_new = q + dt * (qdot + drift)
    if near and constrained:
        V = (J @ (q_new - q) / dt).reshape(n, 2)
        Vc = np.empty_like(V)
        apply_contact_reference(V, g, p, eps_c, m, Vc)
        dV = (Vc - V).ravel()
        push = max(push, dt * np.max(np.hypot(*(Vc - V).T)))
        q_new = q_new + dt * np.linalg.solve(P, J.T @ K @ dV)
    if not np.all(np.isfinite(q_new)):
        return q_new, np.nan, push
    gn, _ = _gaps(ofn_ref, oparams, spacing, reach, _nodes(q_new, ds))
    return q_new, float(gn.min()), float(push)
