"""Numba kernels of one time step of the discrete filament (pure: arrays in, arrays out).

State of one filament: ``q = (X0, Y0, theta_0 .. theta_{N-2})``, the first node and the tangent
angles of the ``N - 1`` segments of length ``ds`` (inextensible by construction). In the units of
``physics.md`` section 3 the bending energy is ``E = sum_j (theta_{j+1} - theta_j)^2 / (2 ds)``
(units ``B/a``), ``kT = (L/l_p)/ell``, and node ``i`` of weight ``w_i`` (``ds`` inside, ``ds/2`` at
the ends) has resistance ``K_i = (w_i/ell^4) Mhat_i^{-1}``, ``Mhat = (1 + 2/c)(I - t t) + 2 t t``
at the node tangent ``t`` (bisector of the adjacent segments).

With ``J = dx/dq``, ``R = J^T K J`` the generalised resistance and ``P = R + alpha dt A``, one
step is the theta-method in the (linear) bending force with everything else explicit::

    P dq/dt = -A theta + J^T K u + sqrt(2 kT/dt) J^T K^{1/2} W,   q += dt (dq/dt + d),

``A`` the free-end Laplacian over ``ds`` acting on the angles, ``u = mu_bar u(x)`` and ``d`` a
one-sided random-finite-difference estimate of the Ito drift ``kT div_q P^{-1}`` (-> ``kT div R^{-1}`` as
``dt -> 0``; Delong, Usabiaga & Donev, J. Chem. Phys. 140, 234115, 2014). ``alpha = 1/2``
(Crank-Nicolson) samples the Gibbs measure of the linear part exactly at any ``dt``. Why the
drift of ``P^{-1}`` and not of ``R^{-1}``: to first order in the gradient of ``R``, a mode whose
own resistance depends on its own amplitude keeps the Gibbs density exactly, at every ``dt``,
with the per-step drift ``dt kT d/dy P^{-1}`` (and ``R^{-1}`` instead is far off when ``dt``
exceeds the relaxation time of the grid-scale modes). For resistance couplings between modes of
different ``dt lambda`` the same first-order balance leaves terms that ``div P^{-1}`` does not
cancel (a mobility frozen at ``q^n``); that is the measured residual at ``l_p/L = 1``
(``validation/equilibrium.py``). Without flow, :mod:`fiber.metropolis` makes this step (without
the random drift) the proposal of a Metropolis-Hastings chain that samples the Gibbs measure
exactly at any ``dt`` (opt-in, ``Stepper(metropolis=True)``); its acceptance rate, measured at
``N = 32``, falls with ``L/l_p`` and is lowest where ``dt`` is between the relaxation times of
the slowest and the fastest modes (about 0.65 at ``l_p/L = 20`` and 0.1 at ``l_p/L = 1`` for
``dt = 1e-4``), the same mechanism: the grid-scale modes, re-drawn each step, change ``R``.

The linear system is solved in node variables as the saddle-point problem ``(K + alpha dt D^T A D) v + C^T lam = F``, ``C v = 0`` (``C`` the rod
constraints, ``lam`` the line tension, ``D v = n_j . (v_{j+1} - v_j)/ds``), banded with
half-bandwidth 7 when the unknowns are ordered ``(vx_i, vy_i, lam_i)``; then ``dX0/dt = v_0``
and ``dtheta/dt = D v``.

``par = (ell, ds, c, kT, dt, alpha, mu_bar, rfd_delta)``; ``flags = (has_flow, noise, drift)``.
Each step consumes ``3N - 1`` standard normals (:mod:`fiber.rng`): ``W`` (2N), then the RFD
direction ``Wt`` (N - 1).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .rng import fill_normals, stream_key

#: Half-bandwidth of the interleaved saddle-point matrix.
BAND = 7
#: Rows of the per-filament work array.
_TX, _TY, _CS, _SN, _FX, _FY = range(6)
N_WORK_ROWS = 6


def normals_per_step(n_nodes: int) -> int:
    """Standard normals one filament-step consumes: nodal noise ``2N``, RFD direction ``N - 1``."""
    return 3 * n_nodes - 1


@njit(cache=True)
def node_frames(theta, cs, sn, tx, ty):
    """Segment ``cos, sin`` and node tangents (normalised bisectors; end nodes: end segments)."""
    ns = theta.shape[0]
    for j in range(ns):
        cs[j], sn[j] = np.cos(theta[j]), np.sin(theta[j])
    tx[0], ty[0] = cs[0], sn[0]
    tx[ns], ty[ns] = cs[ns - 1], sn[ns - 1]
    for i in range(1, ns):
        ax, ay = cs[i - 1] + cs[i], sn[i - 1] + sn[i]
        r = np.sqrt(ax * ax + ay * ay)
        if r < 1e-12:
            ax, ay, r = cs[i], sn[i], 1.0
        tx[i], ty[i] = ax / r, ay / r


@njit(cache=True)
def mhat_pow(c, tx, ty, p):
    """Entries ``(xx, xy, yy)`` of ``Mhat^p``: ``p = 1`` mobility, ``-1`` resistance."""
    a, b = (1.0 + 2.0 / c) ** p, 2.0 ** p
    return a + (b - a) * tx * tx, (b - a) * tx * ty, a + (b - a) * ty * ty


@njit(cache=True)
def weight(i, n, ds):
    """Quadrature weight of node ``i`` of ``n`` (trapezoidal)."""
    return 0.5 * ds if i == 0 or i == n - 1 else ds


@njit(cache=True)
def band_factor(ab, b):
    """LU-factor in place (no pivoting) the matrix stored as ``ab[i, b + j - i] = A[i, j]``."""
    n = ab.shape[0]
    for k in range(n):
        piv = ab[k, b]
        for i in range(k + 1, min(n, k + b + 1)):
            f = ab[i, b + k - i] / piv
            ab[i, b + k - i] = f
            if f != 0.0:
                for j in range(k + 1, min(n, k + b + 1)):
                    ab[i, b + j - i] -= f * ab[k, b + j - k]


@njit(cache=True)
def band_back(ab, rhs, b):
    """Solve in place with the factors of :func:`band_factor`."""
    n = rhs.shape[0]
    for k in range(n):
        for i in range(k + 1, min(n, k + b + 1)):
            rhs[i] -= ab[i, b + k - i] * rhs[k]
    for k in range(n - 1, -1, -1):
        s = rhs[k]
        for j in range(k + 1, min(n, k + b + 1)):
            s -= ab[k, b + j - k] * rhs[j]
        rhs[k] = s / ab[k, b]


@njit(cache=True)
def _lap(q, j, ns):
    """``(A theta)_j ds``: free-end discrete Laplacian of the angles."""
    s = 0.0
    if j > 0:
        s += q[2 + j] - q[1 + j]
    if j < ns - 1:
        s += q[2 + j] - q[3 + j]
    return s


@njit(cache=True)
def _assemble(par, w, ab, ns):
    """Band matrix of ``[[K + alpha dt H, C^T], [C, 0]]`` (scaled by ``ell^4/ds``)."""
    ell, ds, c, dt, alpha = par[0], par[1], par[2], par[4], par[5]
    n = ns + 1
    b = BAND
    cs, sn, tx, ty = w[_CS], w[_SN], w[_TX], w[_TY]
    ab[:, :] = 0.0
    for i in range(n):
        kxx, kxy, kyy = mhat_pow(c, tx[i], ty[i], -1.0)
        wr = weight(i, n, ds) / ds
        r = 3 * i
        ab[r, b], ab[r, b + 1], ab[r + 1, b - 1], ab[r + 1, b] = wr * kxx, wr * kxy, wr * kxy, wr * kyy
        if i < ns:
            for a in range(2):
                t = cs[i] if a == 0 else sn[i]
                ab[r + 2, b - 2 + a] = -t
                ab[r + a, b + 2 - a] = -t
                ab[r + 2, b + 1 + a] = t
                ab[r + 3 + a, b - 1 - a] = t
    # H = D^T A D = sum over angle-Laplacian edges (j, j+1) of u u^T / ds^3, with u = n_j at
    # node j, -(n_j + n_{j+1}) at node j+1, n_{j+1} at node j+2 (scaled by ell^4/ds).
    h = alpha * dt * ell ** 4 / ds ** 4
    u = np.empty(6)
    for j in range(ns - 1):
        u[0], u[1] = -sn[j], cs[j]
        u[4], u[5] = -sn[j + 1], cs[j + 1]
        u[2], u[3] = -(u[0] + u[4]), -(u[1] + u[5])
        for p in range(6):
            row = 3 * j + 3 * (p // 2) + (p % 2)
            hp = h * u[p]
            for r in range(6):
                col = 3 * j + 3 * (r // 2) + (r % 2)
                ab[row, b + col - row] += hp * u[r]


@njit(cache=True)
def to_generalized(fx, fy, cs, sn, ds, g):
    """``g = J^T F``: generalised force of nodal forces ``(fx, fy)`` (``g`` has length N+1)."""
    ns = cs.shape[0]
    ax, ay = fx[ns], fy[ns]
    for j in range(ns - 1, -1, -1):
        g[2 + j] = ds * (-sn[j] * ax + cs[j] * ay)
        ax += fx[j]
        ay += fy[j]
    g[0], g[1] = ax, ay


@njit(cache=True)
def to_nodal(g, cs, sn, ds, fx, fy):
    """Nodal forces ``F`` with ``J^T F = g`` (normal partial sums ``S_j = g_j n_j / ds``)."""
    ns = cs.shape[0]
    px = py = 0.0
    for i in range(ns + 1):
        sx = sy = 0.0
        if i < ns:
            sx, sy = -sn[i] * g[2 + i] / ds, cs[i] * g[2 + i] / ds
        fx[i], fy[i] = px - sx, py - sy
        px, py = sx, sy
    fx[0] += g[0]
    fy[0] += g[1]


@njit(cache=True)
def _solve_rate(q, g, par, w, ab, rhs, out, factor):
    """``out = (R + alpha dt A)^{-1} g`` at state ``q`` (frames in ``w`` must be those of ``q``).

    ``factor``: assemble and factor ``ab`` first; otherwise reuse the factors already in it.
    """
    ds = par[1]
    ns = q.shape[0] - 2
    cs, sn = w[_CS], w[_SN]
    if factor:
        _assemble(par, w, ab, ns)
        band_factor(ab, BAND)
    to_nodal(g, cs[:ns], sn[:ns], ds, w[_FX], w[_FY])
    for i in range(ns + 1):
        rhs[3 * i], rhs[3 * i + 1] = w[_FX, i], w[_FY, i]
        if i < ns:
            rhs[3 * i + 2] = 0.0
    band_back(ab, rhs, BAND)
    out[0], out[1] = rhs[0], rhs[1]
    for j in range(ns):
        dvx, dvy = rhs[3 * j + 3] - rhs[3 * j], rhs[3 * j + 4] - rhs[3 * j + 1]
        out[2 + j] = (-sn[j] * dvx + cs[j] * dvy) / ds


@njit(cache=True)
def _load(q, z, par, flags, fn, data, w, g, flow_on, noise_on):
    """``g = J^T F`` of the scaled nodal flow drag ``K u`` and/or noise ``sqrt(2kT/dt) K^{1/2} W``.

    Frames in ``w`` must be those of ``q``.
    """
    ell, ds, c, kT, dt, mu_bar = par[0], par[1], par[2], par[3], par[4], par[6]
    ns = q.shape[0] - 2
    n = ns + 1
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    sc = ell ** 4 / ds
    px, py = q[0], q[1]
    for i in range(n):
        if i > 0:
            px += ds * cs[i - 1]
            py += ds * sn[i - 1]
        wr = weight(i, n, ds) / ds
        fx[i] = fy[i] = 0.0
        if flow_on:
            ux, uy = fn(data, px, py)
            kxx, kxy, kyy = mhat_pow(c, tx[i], ty[i], -1.0)
            fx[i] = wr * mu_bar * (kxx * ux + kxy * uy)
            fy[i] = wr * mu_bar * (kxy * ux + kyy * uy)
        if noise_on:
            hxx, hxy, hyy = mhat_pow(c, tx[i], ty[i], -0.5)
            amp = np.sqrt(2.0 * kT / dt * sc * wr)
            fx[i] += amp * (hxx * z[2 * i] + hxy * z[2 * i + 1])
            fy[i] += amp * (hxy * z[2 * i] + hyy * z[2 * i + 1])
    to_generalized(fx, fy, cs[:ns], sn[:ns], ds, g)


@njit(cache=True)
def apply_resistance(v, par, w, g):
    """``g = (ell^4/ds) R v = J^T K J v`` (scaled, O(N)); frames of the state in ``w``."""
    ds, c = par[1], par[2]
    ns = v.shape[0] - 2
    n = ns + 1
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    vx, vy = v[0], v[1]
    for i in range(n):
        if i > 0:
            vx -= ds * sn[i - 1] * v[1 + i]
            vy += ds * cs[i - 1] * v[1 + i]
        kxx, kxy, kyy = mhat_pow(c, tx[i], ty[i], -1.0)
        wr = weight(i, n, ds) / ds
        fx[i] = wr * (kxx * vx + kxy * vy)
        fy[i] = wr * (kxy * vx + kyy * vy)
    to_generalized(fx, fy, cs[:ns], sn[:ns], ds, g)


@njit(cache=True)
def step(q, z, par, flags, fn, data, w, ab, rhs, gw, qs, rate):
    """Advance one filament's ``q`` by one step in place (``z``: this step's normals).

    ``q += dt (P^{-1} g + d)``, ``P = R + alpha dt A``; with noise and drift on, ``d`` is the
    one-sided RFD ``kT (P(q + delta Wt)^{-1} - P(q)^{-1}) (0, 0, Wt) / delta``, evaluated to
    ``O(delta)`` as ``-kT P^{-1} (R(q + delta Wt) - R(q)) y / delta``, ``y = P^{-1} (0, 0, Wt)``:
    one factorisation per step, the resistance products are O(N).
    ``gw``: work, shape (5, N + 1).
    """
    ns = q.shape[0] - 2
    ell, ds, kT, dt, delta = par[0], par[1], par[3], par[4], par[7]
    has_flow, noise = flags[0] != 0, flags[1] != 0
    drift = noise and flags[2] != 0
    gb, gn, g, y, ry = gw[0], gw[1], gw[2], gw[3], gw[4]
    sc = ell ** 4 / ds
    n2 = 2 * (ns + 1)
    node_frames(q[2:], w[_CS], w[_SN], w[_TX], w[_TY])
    gb[0] = gb[1] = 0.0
    for j in range(ns):
        gb[2 + j] = -sc * _lap(q, j, ns) / ds
    if noise or has_flow:
        _load(q, z, par, flags, fn, data, w, gn, has_flow, noise)
        for k in range(ns + 2):
            gb[k] += gn[k]
    _solve_rate(q, gb, par, w, ab, rhs, rate, True)
    if drift:
        g[0] = g[1] = 0.0
        for j in range(ns):
            g[2 + j] = sc * z[n2 + j]
        _solve_rate(q, g, par, w, ab, rhs, y, False)
        apply_resistance(y, par, w, ry)
        qs[0], qs[1] = q[0], q[1]
        for j in range(ns):
            qs[2 + j] = q[2 + j] + delta * z[n2 + j]
        node_frames(qs[2:], w[_CS], w[_SN], w[_TX], w[_TY])
        apply_resistance(y, par, w, g)
        for k in range(ns + 2):
            g[k] = -kT * (g[k] - ry[k]) / delta
        node_frames(q[2:], w[_CS], w[_SN], w[_TX], w[_TY])
        _solve_rate(q, g, par, w, ab, rhs, y, False)
        for k in range(ns + 2):
            rate[k] += y[k]
    for k in range(ns + 2):
        q[k] += dt * rate[k]


@njit(cache=True, parallel=True)
def advance(q, members, seed, step0, n_steps, par, flags, fn, data, status):
    """Advance every filament ``q[m]`` by ``n_steps`` steps in place, in parallel over ``m``.

    Filament ``m`` draws the normals of global step ``step0 + k`` from the stream of ensemble
    member ``members[m]`` (:mod:`fiber.rng`). ``status[m]`` is ``-1`` on success, else the index
    ``k`` of the first step whose result was not finite (the filament keeps its last finite state).
    """
    m_count, nq = q.shape
    ns = nq - 2
    nr = 3 * (ns + 1) - 1
    for m in prange(m_count):
        w = np.zeros((N_WORK_ROWS, ns + 2))
        ab = np.zeros((nr, 2 * BAND + 1))
        rhs = np.zeros(nr)
        gw = np.zeros((5, nq))
        qs = np.zeros(nq)
        rate = np.zeros(nq)
        keep = np.empty(nq)
        z = np.zeros(3 * (ns + 1) - 1)
        key = stream_key(seed, members[m])
        status[m] = -1
        for k in range(n_steps):
            keep[:] = q[m]
            if flags[1] != 0:
                fill_normals(key, step0 + k, z)
            step(q[m], z, par, flags, fn, data, w, ab, rhs, gw, qs, rate)
            if not np.all(np.isfinite(q[m])):
                q[m] = keep
                status[m] = k
                break
