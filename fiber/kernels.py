"""Numba kernels of one time step of the discrete filament (pure: arrays in, arrays out).

State of one filament: ``q = (X0, Y0, theta_0 .. theta_{N-2})``, the first node and the tangent
angles of the ``N - 1`` segments of length ``ds`` (inextensible by construction). In the units of
``physics.md`` section 3 the bending energy is ``E = sum_j (theta_{j+1} - theta_j)^2 / (2 ds)``
(units ``B/a``), ``kT = (L/l_p)/ell``, and node ``i`` of weight ``w_i`` (``ds`` inside, ``ds/2`` at
the ends) has resistance ``K_i = (w_i/ell^4) Mhat_i^{-1}``, ``Mhat = (1 + 2/c)(I - t t) + 2 t t``
at the node tangent ``t`` (bisector of the adjacent segments).

With ``J = dx/dq`` and ``R = J^T K J`` the generalised resistance, one step is the theta-method
in the (linear) bending force with everything else explicit::

    (R + alpha dt A) dq/dt = -A theta + J^T K u + sqrt(2 kT/dt) J^T K^{1/2} W + R d,

``A`` the free-end Laplacian over ``ds`` acting on the angles, ``u = mu_bar u(x)`` and ``d`` a
random-finite-difference estimate of the Ito drift ``kT div_q R^{-1}`` (Delong, Usabiaga & Donev,
J. Chem. Phys. 140, 234115, 2014). ``alpha = 1/2`` (Crank-Nicolson) samples the Gibbs measure of
the linear part exactly at any ``dt``. The system is solved in node variables as the
saddle-point problem ``(K + alpha dt D^T A D) v + C^T lam = F``, ``C v = 0`` (``C`` the rod
constraints, ``lam`` the line tension, ``D v = n_j . (v_{j+1} - v_j)/ds``), banded with
half-bandwidth 7 when the unknowns are ordered ``(vx_i, vy_i, lam_i)``; then ``dX0/dt = v_0``
and ``dtheta/dt = D v``.

``par = (ell, ds, c, kT, dt, alpha, mu_bar, rfd_delta)``; ``flags = (has_flow, noise, drift)``;
Each step consumes ``3N - 1`` standard normals (:mod:`fiber.rng`): ``W`` then the RFD direction.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .rng import fill_normals, stream_key

#: Half-bandwidth of the interleaved saddle-point matrix.
BAND = 7
#: Rows of the per-filament work array.
_TX, _TY, _CS, _SN, _FX, _FY, _VX, _VY, _PX, _PY, _DP, _DM, _TP, _GX, _GY = range(15)
_LO, _DI, _UP, _LAM, _CP, _ATX, _ATY, _ACS, _ASN = range(15, 24)
N_WORK_ROWS = 24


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
def band_solve(ab, rhs, b):
    """Solve in place the system stored as ``ab[i, b + j - i] = A[i, j]`` (LU, no pivoting)."""
    n = rhs.shape[0]
    for k in range(n):
        piv = ab[k, b]
        for i in range(k + 1, min(n, k + b + 1)):
            f = ab[i, b + k - i] / piv
            if f != 0.0:
                for j in range(k + 1, min(n, k + b + 1)):
                    ab[i, b + j - i] -= f * ab[k, b + j - k]
                rhs[i] -= f * rhs[k]
    for k in range(n - 1, -1, -1):
        s = rhs[k]
        for j in range(k + 1, min(n, k + b + 1)):
            s -= ab[k, b + j - k] * rhs[j]
        rhs[k] = s / ab[k, b]


@njit(cache=True)
def thomas(lo, di, up, rhs, cp):
    """Solve the tridiagonal system in place (``lo[0]``, ``up[-1]`` unused; ``cp`` work)."""
    n = rhs.shape[0]
    cp[0] = up[0] / di[0]
    rhs[0] = rhs[0] / di[0]
    for i in range(1, n):
        m = di[i] - lo[i] * cp[i - 1]
        cp[i] = up[i] / m
        rhs[i] = (rhs[i] - lo[i] * rhs[i - 1]) / m
    for i in range(n - 2, -1, -1):
        rhs[i] -= cp[i] * rhs[i + 1]


@njit(cache=True)
def _tgt(c, ell, ds, w, i, n, ax, ay, bx, by):
    """``a . G_i b``, ``G_i = (ell^4 / w_i) Mhat_i`` at the node tangent in ``w[_ATX, _ATY]``."""
    mxx, mxy, myy = mhat_pow(c, w[_ATX, i], w[_ATY, i], 1.0)
    s = ell ** 4 / weight(i, n, ds)
    return s * (ax * (mxx * bx + mxy * by) + ay * (mxy * bx + myy * by))


@njit(cache=True)
def mobility_apply(theta, g, ell, ds, c, out, w):
    """``out = R(theta)^{-1} (0, 0, g)``: the generalised mobility applied to an angular force.

    Nodal force ``F = D^T g``; tension from ``C G (F - C^T lam) = 0`` (tridiagonal), then
    ``v = G (F - C^T lam)`` and ``out = (v_0, D v)``. Uses rows ``_GX .. _ASN`` of ``w``.
    """
    ns = theta.shape[0]
    n = ns + 1
    cs, sn, tx, ty = w[_ACS], w[_ASN], w[_ATX], w[_ATY]
    node_frames(theta, cs, sn, tx, ty)
    gx, gy = w[_GX], w[_GY]
    for i in range(n):
        ax = ay = 0.0
        if i > 0:
            ax, ay = -sn[i - 1] * g[i - 1] / ds, cs[i - 1] * g[i - 1] / ds
        if i < ns:
            ax += sn[i] * g[i] / ds
            ay -= cs[i] * g[i] / ds
        gx[i], gy[i] = ax, ay
    lo, di, up, lam = w[_LO, :ns], w[_DI, :ns], w[_UP, :ns], w[_LAM, :ns]
    for j in range(ns):
        sx, sy = cs[j], sn[j]
        di[j] = -(_tgt(c, ell, ds, w, j + 1, n, sx, sy, sx, sy)
                  + _tgt(c, ell, ds, w, j, n, sx, sy, sx, sy))
        lo[j] = _tgt(c, ell, ds, w, j, n, sx, sy, cs[j - 1], sn[j - 1]) if j > 0 else 0.0
        up[j] = _tgt(c, ell, ds, w, j + 1, n, sx, sy, cs[j + 1], sn[j + 1]) if j < ns - 1 else 0.0
        lam[j] = (_tgt(c, ell, ds, w, j, n, sx, sy, gx[j], gy[j])
                  - _tgt(c, ell, ds, w, j + 1, n, sx, sy, gx[j + 1], gy[j + 1]))
    thomas(lo, di, up, lam, w[_CP, :ns])
    vxp = vyp = 0.0
    for i in range(n):
        ax, ay = gx[i], gy[i]
        if i < ns:
            ax += lam[i] * cs[i]
            ay += lam[i] * sn[i]
        if i > 0:
            ax -= lam[i - 1] * cs[i - 1]
            ay -= lam[i - 1] * sn[i - 1]
        mxx, mxy, myy = mhat_pow(c, tx[i], ty[i], 1.0)
        s = ell ** 4 / weight(i, n, ds)
        vx, vy = s * (mxx * ax + mxy * ay), s * (mxy * ax + myy * ay)
        if i == 0:
            out[0], out[1] = vx, vy
        else:
            out[1 + i] = (-sn[i - 1] * (vx - vxp) + cs[i - 1] * (vy - vyp)) / ds
        vxp, vyp = vx, vy


@njit(cache=True)
def _drift(q, z, par, w, dq):
    """RFD estimate of the Ito drift ``kT div R^{-1}`` into ``dq`` (length ``N + 1``)."""
    ds, c, ell, kT, delta = par[1], par[2], par[0], par[3], par[7]
    ns = q.shape[0] - 2
    n2 = 2 * (ns + 1)
    tp, dp, dm = w[_TP, :ns], w[_DP], w[_DM]
    for s in range(2):
        sign = 0.5 * delta if s == 0 else -0.5 * delta
        for j in range(ns):
            tp[j] = q[2 + j] + sign * z[n2 + j]
        mobility_apply(tp, z[n2:], ell, ds, c, dp if s == 0 else dm, w)
    for k in range(ns + 2):
        dq[k] = kT * (dp[k] - dm[k]) / delta


@njit(cache=True)
def _forces(q, z, par, flags, fn, data, w, dq):
    """Scaled nodal right-hand side ``(ell^4/ds) F`` into ``w[_FX], w[_FY]`` (frames set)."""
    ell, ds, c, kT, dt, mu_bar = par[0], par[1], par[2], par[3], par[4], par[6]
    ns = q.shape[0] - 2
    n = ns + 1
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    sc = ell ** 4 / ds
    for i in range(n):  # bending: -sc D^T A theta
        ax = ay = 0.0
        if i > 0:
            b = _lap(q, i - 1, ns) / ds
            ax, ay = sn[i - 1] * b, -cs[i - 1] * b
        if i < ns:
            b = _lap(q, i, ns) / ds
            ax -= sn[i] * b
            ay += cs[i] * b
        fx[i], fy[i] = sc * ax / ds, sc * ay / ds
    has_u, noise, drift = flags[0] != 0, flags[1] != 0, flags[2] != 0
    vx, vy = q[0], q[1]  # J u: velocity field at the nodes, plus the drift velocity J d
    for i in range(n):
        ux = uy = 0.0
        if i > 0:
            vx += ds * cs[i - 1]
            vy += ds * sn[i - 1]
        if has_u:
            ux, uy = fn(data, vx, vy)
            ux, uy = mu_bar * ux, mu_bar * uy
        if drift:
            ux += dq[0]
            uy += dq[1]
            for j in range(i):
                ux -= ds * sn[j] * dq[2 + j]
                uy += ds * cs[j] * dq[2 + j]
        kxx, kxy, kyy = mhat_pow(c, tx[i], ty[i], -1.0)
        wr = weight(i, n, ds) / ds
        fx[i] += wr * (kxx * ux + kxy * uy)
        fy[i] += wr * (kxy * ux + kyy * uy)
        if noise:
            hxx, hxy, hyy = mhat_pow(c, tx[i], ty[i], -0.5)
            amp = np.sqrt(2.0 * kT / dt * sc * wr)
            fx[i] += amp * (hxx * z[2 * i] + hxy * z[2 * i + 1])
            fy[i] += amp * (hxy * z[2 * i] + hyy * z[2 * i + 1])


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
def _assemble(par, w, ab, rhs, ns):
    """Band matrix of ``[[K + alpha dt H, C^T], [C, 0]]`` (scaled by ``ell^4/ds``) and rhs."""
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
        rhs[r], rhs[r + 1] = w[_FX, i], w[_FY, i]
        if i < ns:
            rhs[r + 2] = 0.0
            for a in range(2):
                t = cs[i] if a == 0 else sn[i]
                ab[r + 2, b - 2 + a] = -t
                ab[r + a, b + 2 - a] = -t
                ab[r + 2, b + 1 + a] = t
                ab[r + 3 + a, b - 1 - a] = t
    h = alpha * dt * ell ** 4 / ds ** 4
    for j in range(ns):
        for l in range(max(0, j - 1), min(ns, j + 2)):
            if l == j:
                ajl = float((j > 0) + (j < ns - 1))
            else:
                ajl = -1.0
            for p in range(j, j + 2):
                for rr in range(l, l + 2):
                    f = h * ajl * (1.0 if p == j + 1 else -1.0) * (1.0 if rr == l + 1 else -1.0)
                    nj = (-sn[j], cs[j])
                    nl = (-sn[l], cs[l])
                    for a in range(2):
                        for bb in range(2):
                            ab[3 * p + a, b + 3 * rr + bb - 3 * p - a] += f * nj[a] * nl[bb]


@njit(cache=True)
def step(q, z, par, flags, fn, data, w, ab, rhs, dq):
    """Advance one filament's ``q`` by one step in place (``z``: this step's normals)."""
    ns = q.shape[0] - 2
    ds, dt = par[1], par[4]
    if flags[1] != 0 and flags[2] != 0:
        _drift(q, z, par, w, dq)
    node_frames(q[2:], w[_CS], w[_SN], w[_TX], w[_TY])
    _forces(q, z, par, flags, fn, data, w, dq)
    _assemble(par, w, ab, rhs, ns)
    band_solve(ab, rhs, BAND)
    cs, sn = w[_CS], w[_SN]
    q[0] += dt * rhs[0]
    q[1] += dt * rhs[1]
    for j in range(ns):
        dvx, dvy = rhs[3 * j + 3] - rhs[3 * j], rhs[3 * j + 4] - rhs[3 * j + 1]
        q[2 + j] += dt * (-sn[j] * dvx + cs[j] * dvy) / ds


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
        dq = np.zeros(nq)
        keep = np.empty(nq)
        z = np.zeros(nr)
        key = stream_key(seed, members[m])
        status[m] = -1
        for k in range(n_steps):
            keep[:] = q[m]
            if flags[1] != 0:
                fill_normals(key, step0 + k, z)
            step(q[m], z, par, flags, fn, data, w, ab, rhs, dq)
            if not np.all(np.isfinite(q[m])):
                q[m] = keep
                status[m] = k
                break
