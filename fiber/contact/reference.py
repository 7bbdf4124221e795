"""Dense NumPy references of the contact steps (for tests): the paper's rule and the hard contact.

The paper's rule (:func:`evans_step_reference`, of :func:`fiber.contact.evans_step.evans_step`).

Built on :mod:`fiber.reference` (``J``, ``K``, ``D``, ``A`` as dense matrices and its plain step).
The explicit nodal velocity is flow, noise and the line tension of the explicit state::

    u_e = mu_bar u(x) + sqrt(2 kT/dt) K^{-1} K^{1/2} W + K^{-1} D^T g_b + K^{-1} f_t,

``g_b`` the theta-method's bending noise (:func:`fiber.reference.bending_noise_reference`, zero
at ``alpha = 1/2``), ``f_t = -C^T lam`` (node ``i``: ``t_i lam_i - t_{i-1} lam_{i-1}``) from the dense saddle point
``[[K, C^T], [C, 0]] (v, lam) = (K u + K^{1/2} W' - D^T A theta, 0)`` (``alpha = 0``; ``C`` the
rod constraints ``t_j . (v_{j+1} - v_j)``). Where a node is within ``eps_c`` it gets the rule
(:func:`fiber.contact.evans.apply_contact_reference`, gaps from
:func:`flow.obstacle_kernels.lattice_gap_reference`) and the plain step of
:mod:`fiber.reference` gains ``dt P^{-1} J^T K (rule(u_e) - u_e)``. No banded solver, no nodal split of the load, no
numba.
"""
from __future__ import annotations

import numpy as np

from flow.field import velocity_at
from flow.obstacle_kernels import lattice_gap_reference

from ..reference import _matrices, _step, bending_noise_reference
from .evans import apply_contact_reference


def _gaps(ofn_ref, oparams, periods, reach, x):
    g, nx, ny = lattice_gap_reference(ofn_ref, oparams, periods, reach, x[:, 0], x[:, 1])
    return np.asarray(g, dtype=float), np.stack([nx, ny], axis=1)


def _nodes(q, ds):
    th = q[2:]
    seg = np.stack([np.cos(th), np.sin(th)], axis=1)
    return q[:2] + np.vstack([np.zeros(2), np.cumsum(ds * seg, axis=0)])


def _constraints(theta, n):
    """``C (N-1, 2N)``: row ``j`` is ``t_j . (v_{j+1} - v_j)``."""
    C = np.zeros((len(theta), 2 * n))
    for j, th in enumerate(theta):
        t = np.array([np.cos(th), np.sin(th)])
        C[j, 2 * j:2 * j + 2], C[j, 2 * j + 2:2 * j + 4] = -t, t
    return C


def explicit_velocity_reference(q, z, par, flags, fkind, data):
    """Explicit nodal velocity ``u_e`` ``(N, 2)`` at ``q``: flow, noise, explicit line tension."""
    ell, ds, c, kT, dt = par[:5]
    mu_bar = par[6]
    n = len(q) - 1
    theta = q[2:]
    _, K, Kh, D, A = _matrices(theta, ell, ds, c)
    ue = np.zeros(2 * n)
    if flags[0]:
        ue += mu_bar * np.array([velocity_at(fkind, data, xi, yi) for xi, yi in _nodes(q, ds)]).ravel()
    if flags[1]:
        ue += np.linalg.solve(K, np.sqrt(2 * kT / dt) * Kh @ z[:2 * n])
        # the theta-method's bending noise (alpha > 1/2) as the nodal force D^T g (J^T D^T = I)
        ue += np.linalg.solve(K, D.T @ bending_noise_reference(z, par, len(theta)))
    C = _constraints(theta, n)
    m = len(theta)
    kkt = np.block([[K, C.T], [C, np.zeros((m, m))]])
    lam = np.linalg.solve(kkt, np.r_[K @ ue - D.T @ (A @ theta), np.zeros(m)])[2 * n:]
    ue += np.linalg.solve(K, -C.T @ lam)
    return ue.reshape(n, 2)


def _rule_pass(q_new, V, g, p, eps_c, m, J, K, P, dt):
    """``q_new + dt P^{-1} J^T K (rule(V) - V)`` and the largest ``dt |rule(V) - V|``."""
    Vc = np.empty_like(V)
    apply_contact_reference(V, g, p, eps_c, m, Vc)
    push = dt * np.max(np.hypot(*(Vc - V).T))
    return q_new + dt * np.linalg.solve(P, J.T @ K @ (Vc - V).ravel()), push


def evans_step_reference(q, z, par, flags, fkind, data, ofn_ref, oparams, periods, reach, eps_c,
                         m):
    """One attempted step from ``q``: ``(q_new, min gap of q_new, largest dt |correction|)``."""
    ell, ds, c, _, dt, alpha = par[:6]
    J, K, _, _, A = _matrices(q[2:], ell, ds, c)
    g, p = _gaps(ofn_ref, oparams, periods, reach, _nodes(q, ds))
    P = J.T @ K @ J
    P[2:, 2:] += alpha * dt * A
    q_new = _step(q, z, par, flags, fkind, data)
    push = 0.0
    if np.any(g < eps_c):
        ue = explicit_velocity_reference(q, z, par, flags, fkind, data)
        q_new, push = _rule_pass(q_new, ue, g, p, eps_c, m, J, K, P, dt)
    if not np.all(np.isfinite(q_new)):
        return q_new, np.nan, push
    gn, _ = _gaps(ofn_ref, oparams, periods, reach, _nodes(q_new, ds))
    return q_new, float(gn.min()), float(push)


def _lcp_nnls(Mm, b):
    """``w = b + Mm lam >= 0, lam >= 0, lam . w = 0`` for symmetric positive definite ``Mm`` as
    the non-negative least-squares problem ``min |L^T lam + L^{-1} b|`` (``Mm = L L^T``;
    Lawson-Hanson, :func:`scipy.optimize.nnls`) -- not the kernel's principal pivoting."""
    from scipy.optimize import nnls

    L = np.linalg.cholesky(Mm)
    lam, _ = nnls(L.T, -np.linalg.solve(L, b))
    return lam


def hard_step_reference(q, z, par, flags, fkind, data, ofn_ref, oparams, periods, reach, delta,
                        radius, max_repairs=None, zr=None):
    """Dense reference of :func:`fiber.contact.hard.hard_step`: ``(q_new, min gap, lam, rows)``.

    The unconstrained step is :func:`fiber.reference._step`; the chain mobility
    ``J P^{-1} J^T`` is dense, the Delassus matrix ``G^T J P^{-1} J^T G`` (``G`` the row normals
    on their nodes) and the LCP is solved as an NNLS problem (:func:`_lcp_nnls`). The repair
    passes follow the same definition as the kernel. ``lam`` in the kernel's scaled force units
    (``ell^4 / ds`` times physical). With the drift's normals ``zr`` it is the reference of
    :func:`fiber.contact.hard.hard_step_nonlocal`: the step
    :func:`fiber.nonlocal_step.step_reference` and ``K`` the inverse of
    :func:`fiber.nonlocal_sbt.chain_mobility`.
    """
    from .hard import MAX_REPAIRS, SAME_PILLAR_COS

    max_repairs = MAX_REPAIRS if max_repairs is None else max_repairs
    ell, ds, c, _, dt, alpha = par[:6]
    n = len(q) - 1
    J, K, _, _, A = _matrices(q[2:], ell, ds, c)
    if zr is None:
        rate0 = (_step(q, z, par, flags, fkind, data) - q) / dt
    else:
        from ..nonlocal_sbt import chain_mobility
        from ..nonlocal_step import step_reference

        K = np.linalg.inv(chain_mobility(_nodes(q, ds), ell, c))
        rate0 = (step_reference(q, z, zr, par, flags, fkind, data) - q) / dt
    P = J.T @ K @ J
    P[2:, 2:] += alpha * dt * A
    v0 = (J @ rate0).reshape(n, 2)
    x = _nodes(q, ds)
    g, p = _gaps(ofn_ref, oparams, periods, reach, x)
    rows = [(i, p[i], g[i], delta) for i in range(n) if g[i] < radius]
    mob = J @ np.linalg.solve(P, J.T) * ds / ell**4  # scaled force -> nodal velocity
    q_new, lam = q + dt * rate0, np.zeros(0)
    for repair in range(max_repairs + 1):
        if rows:
            G = np.zeros((2 * n, len(rows)))
            for r, (i, pr, _, _) in enumerate(rows):
                G[2 * i:2 * i + 2, r] = pr
            b = np.array([h + dt * pr @ v0[i] - t for i, pr, h, t in rows])
            lam = _lcp_nnls(dt * G.T @ mob @ G, b)
            dv = mob @ G @ lam
            q_new = q + dt * (rate0 + np.linalg.lstsq(J, dv, rcond=None)[0])
        xn = _nodes(q_new, ds)
        gn, pn = _gaps(ofn_ref, oparams, periods, reach, xn)
        if gn.min() >= 0.5 * delta or repair == max_repairs:
            break
        for i in np.flatnonzero(gn < 0.5 * delta):
            hit = [r for r, (j, pr, _, _) in enumerate(rows)
                   if j == i and pr @ pn[i] > SAME_PILLAR_COS]
            if hit:
                j, pr, h, t = rows[hit[-1]]
                rows[hit[-1]] = (j, pr, h, t + delta - gn[i])
            else:
                rows.append((i, pn[i], gn[i] + pn[i] @ (x[i] - xn[i]), delta))
    return q_new, float(gn.min()), lam, rows
