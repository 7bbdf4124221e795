"""Metropolis-adjusted Brownian step without flow (numba, pure: arrays in, arrays out).

Bou-Rabee, Donev & Vanden-Eijnden, Multiscale Model. Simul. 12, 781 (2014): a Gaussian proposal
for a self-adjoint diffusion with configuration-dependent mobility, accepted with the
Metropolis-Hastings ratio of the Gibbs density, samples that density exactly at any ``dt``.
The state space of :mod:`fiber.kernels` is flat (``q = (X0, Y0, theta)``, the constraint is exact)
and the target is ``exp(-E(q)/kT)`` in the flat measure ``dq`` (the measure of the cosine-mode
variances of ``references.md`` section 3 and of :func:`fiber.statistics.equilibrium_states`).

Proposal: the step of :func:`fiber.kernels.step` without flow and without the Ito drift,
``P(q) (q' - q) = -dt A theta_alpha + dt xi``, ``theta_alpha = theta + alpha (theta' - theta)``,
``dt xi ~ N(0, 2 kT dt R(q))``; so with ``v(q, q') = R(q) (q' - q) + dt A theta_alpha``::

    log p(q -> q') = log det P(q) - log det R(q) / 2 - v^T R(q)^{-1} v / (4 kT dt) + const,

and ``q'`` is accepted with probability ``min(1, exp(-(E' - E)/kT) p(q' -> q) / p(q -> q'))``,
else ``q`` is kept. ``R = J^T K J`` is built densely in ``O(N^2)`` from suffix sums of the nodal
resistances ``K_i`` (``J`` has the columns ``(e_x, e_y)`` and ``ds n_j`` below segment ``j``) and
factored by Cholesky (``O(N^3/3)``). The uniform variate is ``Phi(z_{2N})``, the first of the
step's last normal (:func:`fiber.kernels.normals_per_step`), which the plain step does not use.
The state's terms (``R(q)``, its factor, the log determinants) are kept from the step before, so a
step builds and factors at the proposal only. With flow the dynamics is not reversible and this
step does not apply.

Measured (``N = 32``, ``c = 8.2103``, 64 members): acceptance 0.65 at ``l_p/L = 20`` and 0.10 at
``l_p/L = 1`` for ``dt = 1e-4`` (0.02 at ``1e-5``, 0.25 at ``1e-3``), 25 us per filament-step
against 14 for the plain step of that time (RFD drift). The rejections come from the grid-scale modes that the
Crank-Nicolson step re-draws (flips) every step when ``dt`` exceeds their relaxation time: ``R``
changes with them, so the forward and backward noise metrics differ; the log-ratio variance grows
like ``L/l_p``. Adding the exact drift ``kT div P^{-1}`` (then by finite differences, ``O(N^3)``)
to the proposal raised the acceptance at ``l_p/L = 1``, ``dt = 1e-4`` to 0.44 but cost 0.4 ms per
step (not kept). Since the plain step computes that drift exactly in ``O(N)``
(:func:`fiber.kernels.selected_inverse`) and samples the Gibbs measure within the statistical
errors of ``validation/equilibrium.py``, this sampler is a cross-check, not the validated path.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import kernels as fk
from .rng import fill_normals, stream_key


@njit(cache=True)
def resistance_dense(theta, par, tx, ty, t_sum, R):
    """``R = J^T K J`` (``(N+1)^2``, physical units) at angles ``theta``, node tangents ``tx, ty``.

    ``t_sum (N+1, 3)``: work, suffix sums ``T_k = sum_{i >= k} K_i`` as ``(xx, xy, yy)``.
    """
    ell, ds, c = par[0], par[1], par[2]
    ns = theta.shape[0]
    n = ns + 1
    ax = ay = az = 0.0
    for i in range(n - 1, -1, -1):
        kxx, kxy, kyy = fk.mhat_pow(c, tx[i], ty[i], -1.0)
        wi = fk.weight(i, n, ds) / ell ** 4
        ax += wi * kxx
        ay += wi * kxy
        az += wi * kyy
        t_sum[i, 0], t_sum[i, 1], t_sum[i, 2] = ax, ay, az
    R[0, 0], R[0, 1], R[1, 0], R[1, 1] = t_sum[0, 0], t_sum[0, 1], t_sum[0, 1], t_sum[0, 2]
    for k in range(ns):
        nx, ny = -np.sin(theta[k]), np.cos(theta[k])
        for j in range(k + 1):
            sxx, sxy, syy = t_sum[k + 1, 0], t_sum[k + 1, 1], t_sum[k + 1, 2]
            mx, my = -np.sin(theta[j]), np.cos(theta[j])
            r = ds * ds * (mx * (sxx * nx + sxy * ny) + my * (sxy * nx + syy * ny))
            R[2 + j, 2 + k] = R[2 + k, 2 + j] = r
        sxx, sxy, syy = t_sum[k + 1, 0], t_sum[k + 1, 1], t_sum[k + 1, 2]
        R[0, 2 + k] = R[2 + k, 0] = ds * (sxx * nx + sxy * ny)
        R[1, 2 + k] = R[2 + k, 1] = ds * (sxy * nx + syy * ny)


@njit(cache=True)
def cholesky(a):
    """Lower Cholesky factor of SPD ``a`` in place; returns ``log det a`` (nan if not SPD)."""
    n = a.shape[0]
    ld = 0.0
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if not s > 0.0:
            return np.nan
        d = np.sqrt(s)
        a[j, j] = d
        ld += 2.0 * np.log(d)
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    return ld


@njit(cache=True)
def inverse_quadratic(low, v, y):
    """``v^T (L L^T)^{-1} v`` with the factor ``L`` of :func:`cholesky` (``y``: work)."""
    n = v.shape[0]
    s2 = 0.0
    for i in range(n):
        s = v[i]
        for k in range(i):
            s -= low[i, k] * y[k]
        y[i] = s / low[i, i]
        s2 += y[i] * y[i]
    return s2


@njit(cache=True)
def bending_energy(q, ds):
    """``E = sum_j (theta_{j+1} - theta_j)^2 / (2 ds)`` (units ``B/a``)."""
    e = 0.0
    for j in range(2, q.shape[0] - 1):
        e += (q[j + 1] - q[j]) ** 2
    return e / (2.0 * ds)


@njit(cache=True)
def prepare(qa, par, w, t_sum, R, low, P):
    """At state ``qa``: ``R = R(qa)``, ``low`` its Cholesky factor (``P``: work); returns
    ``log det P(qa) - log det R(qa) / 2``, the state's part of ``log p(qa -> .)``."""
    ds, dt, alpha = par[1], par[4], par[5]
    ns = qa.shape[0] - 2
    fk.node_frames(qa[2:], w[fk._CS], w[fk._SN], w[fk._TX], w[fk._TY])
    resistance_dense(qa[2:], par, w[fk._TX], w[fk._TY], t_sum, R)
    P[:, :] = R
    low[:, :] = R
    d = alpha * dt / ds
    for j in range(ns):
        P[2 + j, 2 + j] += d * (2.0 if 0 < j < ns - 1 else 1.0)
        if j > 0:
            P[2 + j, 1 + j] -= d
            P[1 + j, 2 + j] -= d
    return cholesky(P) - 0.5 * cholesky(low)


@njit(cache=True)
def log_density(qa, qb, par, R, low, base, v, y):
    """``log p(qa -> qb)`` from :func:`prepare`'s ``R, low, base`` at ``qa``:
    ``base - v^T R^{-1} v / (4 kT dt)``, ``v = R (qb - qa) + dt A theta_alpha``."""
    ds, kT, dt, alpha = par[1], par[3], par[4], par[5]
    nq = qa.shape[0]
    ns = nq - 2
    for i in range(nq):
        s = 0.0
        for k in range(nq):
            s += R[i, k] * (qb[k] - qa[k])
        v[i] = s
    for j in range(ns):
        y[j] = qa[2 + j] + alpha * (qb[2 + j] - qa[2 + j])
    for j in range(ns):
        lap = 0.0
        if j > 0:
            lap += y[j] - y[j - 1]
        if j < ns - 1:
            lap += y[j] - y[j + 1]
        v[2 + j] += dt * lap / ds
    return base - inverse_quadratic(low, v, y) / (4.0 * kT * dt)


@njit(cache=True)
def log_acceptance(q, qn, par, w, t_sum, R, low, P, v, y):
    """``log`` of the Metropolis-Hastings ratio of the move ``q -> qn`` (from scratch)."""
    ds, kT = par[1], par[3]
    de = (bending_energy(qn, ds) - bending_energy(q, ds)) / kT
    back = log_density(qn, q, par, R, low, prepare(qn, par, w, t_sum, R, low, P), v, y)
    fwd = log_density(q, qn, par, R, low, prepare(q, par, w, t_sum, R, low, P), v, y)
    return back - fwd - de


@njit(cache=True)
def mh_step(q, qn, z, par, flags, fkind, data, w, ab, rhs, gw, rate, t_sum, mats, base, v, y):
    """Propose ``qn`` by :func:`fiber.kernels.step` (``flags``: drift off) and accept it into
    ``q`` or not; returns 1 if accepted, 0 if rejected, -1 if the proposal is not finite.

    ``mats (5, N+1, N+1)``: ``R, low`` of ``q`` (cached, valid if ``base[0]`` is finite), then
    those of ``qn``, then work; ``base[0]``, ``base[1]``: :func:`prepare` of ``q`` and ``qn``.
    """
    qn[:] = q
    fk.step(qn, z, par, flags, fkind, data, w, ab, rhs, gw, rate)
    if not np.all(np.isfinite(qn)):
        return -1
    if not np.isfinite(base[0]):
        base[0] = prepare(q, par, w, t_sum, mats[0], mats[1], mats[4])
    base[1] = prepare(qn, par, w, t_sum, mats[2], mats[3], mats[4])
    de = (bending_energy(qn, par[1]) - bending_energy(q, par[1])) / par[3]
    log_a = (log_density(qn, q, par, mats[2], mats[3], base[1], v, y)
             - log_density(q, qn, par, mats[0], mats[1], base[0], v, y) - de)
    u = 0.5 * math.erfc(-z[z.shape[0] - 1] / math.sqrt(2.0))  # the step's last normal
    if log_a >= 0.0 or (u > 0.0 and np.log(u) < log_a):
        q[:] = qn
        mats[0, :, :] = mats[2]
        mats[1, :, :] = mats[3]
        base[0] = base[1]
        return 1
    return 0


@njit(cache=True, parallel=True)
def advance_mh(q, members, seed, step0, n_steps, par, flags, fkind, data, status, accepted):
    """Metropolis-adjusted :func:`fiber.kernels.advance` (no flow; ``flags`` with drift off).

    ``accepted[m]`` counts the accepted proposals of filament ``m``; ``status`` as in
    :func:`fiber.kernels.advance` (a non-finite proposal stops the filament at its last state).
    """
    m_count, nq = q.shape
    ns = nq - 2
    nr = 3 * (ns + 1) - 1
    for m in prange(m_count):
        w = np.zeros((fk.N_WORK_ROWS, ns + 2))
        ab = np.zeros((nr, 2 * fk.BAND + 1))
        rhs = np.zeros(nr)
        gw = np.zeros((5, nq))
        rate, qn, v, y = np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros(nq)
        t_sum = np.zeros((ns + 1, 3))
        mats = np.zeros((5, nq, nq))
        base = np.full(2, np.nan)
        z = np.zeros(fk.normals_per_step(ns + 1))
        key = stream_key(seed, members[m])
        status[m] = -1
        accepted[m] = 0
        for k in range(n_steps):
            fill_normals(key, step0 + k, z)
            r = mh_step(q[m], qn, z, par, flags, fkind, data, w, ab, rhs, gw, rate, t_sum, mats,
                        base, v, y)
            if r < 0:
                status[m] = k
                break
            accepted[m] += r
