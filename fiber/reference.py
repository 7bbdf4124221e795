"""Plain NumPy reference of :func:`fiber.kernels.advance` (same signature, dense algebra).

Built directly in the generalised coordinates ``q``: ``J = dx/dq``, ``K`` block-diagonal nodal
resistance, ``R = J^T K J``, ``A`` the angle Laplacian, and each step solves densely::

    P dq/dt = J^T F,  F = -D^T A theta + K u + sqrt(2 kT/dt) K^{1/2} W,  q += dt (dq/dt + d),

``P = R + alpha dt A``, with the Ito drift ``d = kT div_theta P^{-1}`` by central finite
differences of the dense inverse (step ``1e-5`` in each angle: ``O(N^4)``). It shares no linear
algebra with the kernels (no saddle point, no banded solver, no selected inversion), so agreement
checks the node-variable formulation and the ``O(N)`` drift too. Slow: for tests only.
"""
from __future__ import annotations

import numpy as np

from flow.field import velocity_at

from .kernels import normals_per_step
from .rng import normals_reference


def _mhat_pow(c, t, p):
    a, b = (1.0 + 2.0 / c) ** p, 2.0 ** p
    return a * (np.eye(2) - np.outer(t, t)) + b * np.outer(t, t)


def _frames(theta):
    seg = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    node = np.vstack([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    return seg, node / np.linalg.norm(node, axis=1, keepdims=True)


def _matrices(theta, ell, ds, c):
    """``J (2N, N+1)``, ``K``, ``K^{1/2}`` (2N, 2N), ``D (N-1, 2N)``, ``A`` (angles)."""
    ns = len(theta)
    n = ns + 1
    seg, node = _frames(theta)
    nrm = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    J = np.zeros((2 * n, n + 1))
    J[0::2, 0] = 1.0
    J[1::2, 1] = 1.0
    for j in range(ns):
        J[2 * (j + 1):, 2 + j] = np.tile(ds * nrm[j], n - j - 1)
    w = np.full(n, ds)
    w[[0, -1]] = ds / 2
    K = np.zeros((2 * n, 2 * n))
    Kh = np.zeros_like(K)
    for i in range(n):
        K[2 * i:2 * i + 2, 2 * i:2 * i + 2] = w[i] / ell**4 * _mhat_pow(c, node[i], -1.0)
        Kh[2 * i:2 * i + 2, 2 * i:2 * i + 2] = np.sqrt(w[i] / ell**4) * _mhat_pow(c, node[i], -0.5)
    D = np.zeros((ns, 2 * n))
    for j in range(ns):
        D[j, 2 * j:2 * j + 2] = -nrm[j] / ds
        D[j, 2 * j + 2:2 * j + 4] = nrm[j] / ds
    A = (np.diag(np.r_[1.0, 2.0 * np.ones(ns - 2), 1.0])
         - np.eye(ns, k=1) - np.eye(ns, k=-1)) / ds
    return J, K, Kh, D, A


def bending_noise_reference(z, par, ns):
    """Generalised angle force of the theta-method's bending noise, covariance
    ``(2 alpha - 1) kT A`` (zero at ``alpha = 1/2``), from ``z[2N : 3N - 2]``."""
    ds, kT, alpha = par[1], par[3], par[5]
    if alpha <= 0.5:
        return np.zeros(ns)
    n = ns + 1
    diff = np.zeros((ns - 1, ns))  # A = diff^T diff / ds
    diff[np.arange(ns - 1), np.arange(ns - 1)] = -1.0
    diff[np.arange(ns - 1), np.arange(1, ns)] = 1.0
    return np.sqrt((2 * alpha - 1) * kT / ds) * diff.T @ z[2 * n:2 * n + ns - 1]


def divergence_reference(theta, ell, ds, c, adt, h=1e-5):
    """``div_theta (R + adt A)^{-1}`` (columns of the angles), central differences of the inverse."""
    def pinv(th):
        J, K, _, _, A = _matrices(th, ell, ds, c)
        P = J.T @ K @ J
        P[2:, 2:] += adt * A
        return np.linalg.inv(P)

    eye = np.eye(len(theta))
    return sum((pinv(theta + h * e)[:, 2 + j] - pinv(theta - h * e)[:, 2 + j]) / (2 * h)
               for j, e in enumerate(eye))


def _nodal_flow(q, ds, mu_bar, fkind, data):
    """``mu_bar u`` at the nodes of ``q``, flattened ``(ux_0, uy_0, ux_1, ...)``."""
    seg = np.stack([np.cos(q[2:]), np.sin(q[2:])], axis=1)
    x = q[:2] + np.vstack([np.zeros(2), np.cumsum(ds * seg, axis=0)])
    return mu_bar * np.array([velocity_at(fkind, data, xi, yi) for xi, yi in x]).ravel()


def _step(q, z, par, flags, fkind, data):
    ell, ds, c, kT, dt, alpha, mu_bar, _ = par
    ns = len(q) - 2
    n = ns + 1
    theta = q[2:]
    J, K, Kh, D, A = _matrices(theta, ell, ds, c)
    u = _nodal_flow(q, ds, mu_bar, fkind, data) if flags[0] else np.zeros(2 * n)
    F = -D.T @ (A @ theta) + K @ u
    if flags[1]:
        F += np.sqrt(2 * kT / dt) * Kh @ z[:2 * n]
    extra = np.zeros(n + 1)
    if flags[1]:
        extra[2:] = bending_noise_reference(z, par, ns)
    Afull = np.zeros((n + 1, n + 1))
    Afull[2:, 2:] = alpha * dt * A
    drift = np.zeros(n + 1)
    if flags[1] and flags[2]:
        drift = kT * divergence_reference(theta, ell, ds, c, alpha * dt)
    P = J.T @ K @ J + Afull
    qdot = np.linalg.solve(P, J.T @ F + extra)
    q_new = q + dt * (qdot + drift)
    term = flags[3] if flags[0] and len(flags) > 3 else 0
    if term:  # the flow at the Euler predictor's nodes
        us = _nodal_flow(q_new, ds, mu_bar, fkind, data)
    if term == 1:  # trapezoidal flow term
        q_new = q_new + dt * np.linalg.solve(P, J.T @ K @ (us - u) / 2)
    elif term == 2:  # Heun in the flow term
        Js, Ks, _, _, _ = _matrices(q_new[2:], ell, ds, c)
        Ps = Js.T @ Ks @ Js + Afull
        q_new = q_new + dt * (np.linalg.solve(Ps, Js.T @ Ks @ us)
                              - np.linalg.solve(P, J.T @ K @ u)) / 2
    return q_new


def advance_reference(q, members, seed, step0, n_steps, par, flags, fkind, data, status):
    """Reference of :func:`fiber.kernels.advance` (same arguments, same in-place contract)."""
    nn = normals_per_step(q.shape[1] - 1)
    for m in range(len(q)):
        status[m] = -1
        for k in range(n_steps):
            z = normals_reference(seed, int(members[m]), step0 + k, nn) if flags[1] else None
            new = _step(q[m], z, par, flags, fkind, data)
            if not np.all(np.isfinite(new)):
                status[m] = k
                break
            q[m] = new


def _log_proposal(qa, qb, par):
    """Dense ``log p(qa -> qb)`` of the Metropolis proposal (:mod:`fiber.metropolis`)."""
    ell, ds, c, kT, dt, alpha = par[:6]
    J, K, _, _, A = _matrices(qa[2:], ell, ds, c)
    R = J.T @ K @ J
    P = R.copy()
    P[2:, 2:] += alpha * dt * A
    v = R @ (qb - qa)
    v[2:] += dt * A @ (qa[2:] + alpha * (qb[2:] - qa[2:]))
    return (np.linalg.slogdet(P)[1] - 0.5 * np.linalg.slogdet(R)[1]
            - v @ np.linalg.solve(R, v) / (4 * kT * dt))


def log_acceptance_reference(q, qn, par):
    """Reference of :func:`fiber.metropolis.log_acceptance`."""
    ds, kT = par[1], par[3]
    de = (np.sum(np.diff(qn[2:]) ** 2) - np.sum(np.diff(q[2:]) ** 2)) / (2 * ds)
    return _log_proposal(qn, q, par) - _log_proposal(q, qn, par) - de / kT


def advance_metropolis_reference(q, members, seed, step0, n_steps, par, flags, fkind, data, status,
                                 accepted):
    """Reference of :func:`fiber.metropolis.advance_mh` (same arguments and contract)."""
    from scipy.special import ndtr

    nn = normals_per_step(q.shape[1] - 1)
    n2 = nn - 1  # the uniform of the acceptance: the step's last normal
    for m in range(len(q)):
        status[m], accepted[m] = -1, 0
        for k in range(n_steps):
            z = normals_reference(seed, int(members[m]), step0 + k, nn)
            new = _step(q[m], z, par, flags, fkind, data)
            if not np.all(np.isfinite(new)):
                status[m] = k
                break
            log_a = log_acceptance_reference(q[m], new, par)
            if np.log(ndtr(z[n2])) < log_a:
                q[m] = new
                accepted[m] += 1


def com_mobility_reference(q: np.ndarray, ell: float, c: float) -> np.ndarray:
    """Mobility ``(2, 2)`` of the centre of mass (mean of the nodes) of the free filament in
    state ``q`` (units of ``tau`` and ``a``): ``C J R^{-1} J^T C^T`` with ``R = J^T K J`` the
    generalised resistance and ``C`` the node average. The short-time COM diffusivity is
    ``kT`` times it (the step's noise has covariance ``2 kT dt R^{-1}`` to leading order)."""
    q = np.asarray(q, dtype=float)
    n = len(q) - 1
    J, K, _, _, _ = _matrices(q[2:], ell, ell / (n - 1), c)
    C = np.tile(np.eye(2), n) / n
    CJ = C @ J
    return CJ @ np.linalg.solve(J.T @ K @ J, CJ.T)
