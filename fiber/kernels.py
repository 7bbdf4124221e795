"""Numba kernels of one time step of the discrete filament (pure: arrays in, arrays out).

State of one filament: ``q = (X0, Y0, theta_0 .. theta_{N-2})``, the first node and the tangent
angles of the ``N - 1`` segments of length ``ds`` (inextensible by construction). In the units of
``physics.md`` section 3 the bending energy is ``E = sum_j (theta_{j+1} - theta_j)^2 / (2 ds)``
(units ``B/a``), ``kT = (L/l_p)/ell``, and node ``i`` of weight ``w_i`` (``ds`` inside, ``ds/2`` at
the ends) has resistance ``K_i = (w_i/ell^4) Mhat_i^{-1}``, ``Mhat = (1 + 2/c)(I - t t) + 2 t t``
at the node tangent ``t`` (bisector of the adjacent segments).

With ``J = dx/dq``, ``R = J^T K J`` the generalised resistance and ``P = R + alpha dt A``, one
step is the theta-method in the (linear) bending force with everything else explicit::

    P dq/dt = -A theta + J^T K u + sqrt(2 kT/dt) J^T K^{1/2} W + sqrt((2 alpha - 1) kT) G^T W',
    q += dt (dq/dt + d),

``A = G^T G`` the free-end Laplacian over ``ds`` acting on the angles (``G`` the differences of
adjacent angles over ``sqrt(ds)``), ``u = mu_bar u(x)`` and ``d`` the Ito drift
``kT div_q P^{-1}`` (-> ``kT div R^{-1}`` as ``dt -> 0``), computed exactly at ``q``
in ``O(N)`` from the in-band entries of the inverse of the banded saddle-point matrix
(:func:`selected_inverse`, :func:`_drift_force`). For a frozen ``R`` the step keeps the Gibbs
measure of the linear part exactly at any ``dt`` and any ``alpha`` in ``[1/2, 1]``: the extra
bending noise ``W'`` (``N - 2`` normals; none at Crank-Nicolson ``alpha = 1/2``) has the
covariance ``(2 alpha - 1) kT A`` that the theta-method needs for that. The drift of ``P^{-1}``
(not of ``R^{-1}``) keeps the Gibbs density to first order in the gradient of ``R`` at every
``dt``. Brownian runs use ``alpha = 1`` (:func:`fiber.integrate.resolve_implicitness`): grid
modes that ``dt`` does not resolve are then re-drawn each step rather than flipped, and the
flipping under a configuration-dependent ``R`` left a bias of up to 0.7 % in the mode variances
of flexible filaments.

Why the exact drift rather than a random finite difference (RFD; Delong, Usabiaga & Donev,
J. Chem. Phys. 140, 234115, 2014): an RFD estimate is unbiased but noisy, and when ``dt`` exceeds
the relaxation time of the grid-scale modes its noise, ``dt kT P^{-1} (dR . W) P^{-1} W``, is
not small beside the thermal displacement (the ratio grows like ``dt^{-1/2}``): it heats the
chain. Measured at ``N = 32``, ``l_p/L = 1``, ``c = 4``, ``dt = 1e-4`` (512 members,
``0.5 tau``): ``<a_1^2>`` +5.4 % with the RFD (Crank-Nicolson), the largest mode bias +0.7 %
(``<a_3^2>``, z = 5) with the exact drift (Crank-Nicolson) and +0.24 % (z = 1.5) with the exact
drift at ``alpha = 1``; at ``dt = 1e-6`` the RFD gave +54 % (``validation/equilibrium.py``,
``benchmarks/filament_work_precision.py``).

The linear system is solved in node variables as the saddle-point problem ``(K + alpha dt D^T A D) v + C^T lam = F``, ``C v = 0`` (``C`` the rod
constraints, ``lam`` the line tension, ``D v = n_j . (v_{j+1} - v_j)/ds``), banded with
half-bandwidth 7 when the unknowns are ordered ``(vx_i, vy_i, lam_i)``; then ``dX0/dt = v_0``
and ``dtheta/dt = D v``.

``par = (ell, ds, c, kT, dt, alpha, mu_bar, reserved)``; ``flags = (has_flow, noise, drift[,
flow_term])``: the flow term is explicit Euler (``FLOW_EULER``, the default) or trapezoidal in
the flow velocity (``FLOW_TRAPEZOID``, :func:`flow_correction`) or Heun in the flow term with
its mobility (``FLOW_HEUN``, :func:`flow_heun`).
Each step draws ``3N - 1`` standard normals (:mod:`fiber.rng`): ``W`` (2N), ``W'`` (N - 2), then
one that only the Metropolis-adjusted step uses (:func:`normals_per_step`).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from flow.field import velocity_at

from .rng import fill_normals, stream_key

#: sqrt(1/2): Mhat^{-1/2} along the tangent, and the noise weight of an end node.
SQRT_HALF = 0.7071067811865476
#: Half-bandwidth of the interleaved saddle-point matrix.
BAND = 7
#: Offsets of the unknowns (vx, vy) of nodes j, j + 1, j + 2 from 3 j (lambda rows skipped).
NODE_OFFSETS = (0, 1, 3, 4, 6, 7)
#: Rows of the per-filament work array (``_UX``, ``_UY``: the flow at the nodes, kept by
#: :func:`_load` for the trapezoidal flow term).
_TX, _TY, _CS, _SN, _FX, _FY, _UX, _UY = range(8)
#: The row indices above, for the member-batched step (:mod:`fiber.batched`).
WORK_ROWS = (_TX, _TY, _CS, _SN, _FX, _FY, _UX, _UY)
N_WORK_ROWS = 8
#: ``flags[3]``: the flow term (:func:`step`); absent means Euler.
FLOW_EULER, FLOW_TRAPEZOID, FLOW_HEUN = 0, 1, 2


@njit(cache=True)
def normals_per_step(n_nodes):
    """Standard normals one filament-step draws: nodal noise ``2N``, bending noise ``N - 2``
    (used at ``alpha > 1/2``), then one more (the uniform of the Metropolis acceptance,
    :mod:`fiber.metropolis`)."""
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
def mhat_coef(c, p):
    """``(a, d)`` with ``Mhat^p = a I + d t t``: ``p = 1`` mobility, ``-1`` resistance, ``-1/2`` its
    square root (closed forms for these, ``pow`` otherwise)."""
    if p == -1.0:
        a, b = c / (c + 2.0), 0.5
    elif p == 1.0:
        a, b = 1.0 + 2.0 / c, 2.0
    elif p == -0.5:
        a, b = np.sqrt(c / (c + 2.0)), SQRT_HALF
    else:
        a, b = (1.0 + 2.0 / c) ** p, 2.0 ** p
    return a, b - a


@njit(cache=True)
def mhat_pow(c, tx, ty, p):
    """Entries ``(xx, xy, yy)`` of ``Mhat^p`` at the tangent ``(tx, ty)`` (:func:`mhat_coef`)."""
    a, d = mhat_coef(c, p)
    return a + d * tx * tx, d * tx * ty, a + d * ty * ty


@njit(cache=True)
def weight(i, n, ds):
    """Quadrature weight of node ``i`` of ``n`` (trapezoidal)."""
    return 0.5 * ds if i == 0 or i == n - 1 else ds


@njit(cache=True)
def band_factor(ab, b):
    """``LDL^T``-factor in place (no pivoting) the symmetric matrix ``ab[i, b + j - i] = A[i, j]``.

    Only the lower band is read; on return ``ab[i, b + k - i]`` (``k < i``) holds ``L[i, k]`` and
    ``ab[i, b]`` holds ``D[i]``. The upper band is left alone (free for :func:`selected_inverse`).
    Columns with a full band below take a branch with fixed trip counts (unrolled by LLVM).
    """
    n = ab.shape[0]
    for k in range(n):
        d = ab[k, b]
        if b == BAND and k + BAND < n:
            for i in range(k + 1, k + BAND + 1):
                f = ab[i, BAND + k - i] / d
                for j in range(k + 1, i + 1):
                    ab[i, BAND + j - i] -= f * ab[j, BAND + k - j]
            for i in range(k + 1, k + BAND + 1):
                ab[i, BAND + k - i] /= d
        else:
            top = min(n, k + b + 1)
            for i in range(k + 1, top):
                aik = ab[i, b + k - i]
                if aik != 0.0:
                    f = aik / d
                    for j in range(k + 1, i + 1):
                        ab[i, b + j - i] -= f * ab[j, b + k - j]
            for i in range(k + 1, top):
                ab[i, b + k - i] /= d


@njit(cache=True)
def band_back(ab, rhs, b):
    """Solve ``L D L^T x = rhs`` in place with the factors of :func:`band_factor`."""
    n = rhs.shape[0]
    for k in range(n):
        rk = rhs[k]
        if b == BAND and k + BAND < n:
            for i in range(k + 1, k + BAND + 1):
                rhs[i] -= ab[i, BAND + k - i] * rk
        else:
            for i in range(k + 1, min(n, k + b + 1)):
                rhs[i] -= ab[i, b + k - i] * rk
    for k in range(n):
        rhs[k] /= ab[k, b]
    for k in range(n - 1, -1, -1):
        s = rhs[k]
        if b == BAND and k + BAND < n:
            for j in range(k + 1, k + BAND + 1):
                s -= ab[j, BAND + k - j] * rhs[j]
        else:
            for j in range(k + 1, min(n, k + b + 1)):
                s -= ab[j, b + k - j] * rhs[j]
        rhs[k] = s


@njit(cache=True)
def selected_inverse(ab, zd, b):
    """Entries of ``Z = A^{-1}`` within the band, from the factors of :func:`band_factor`.

    Takahashi's recurrence ``L^T Z = D^{-1} L^{-1}`` run from the last row up: ``O(n b^2)``.
    ``Z[i, j]`` (``0 < j - i <= b``) goes to the upper band ``ab[i, b + j - i]`` and the diagonal
    to ``zd``; the factors (lower band, diagonal) are untouched, so :func:`band_back` still works.
    Rows with a full band take a branch with fixed trip counts (unrolled; about 2x faster).
    """
    n = ab.shape[0]
    zl = np.zeros((b, b))
    lv = np.zeros(b)
    acc = np.zeros(b)
    for i in range(n - 1, -1, -1):
        m = min(n - 1 - i, b)
        if m == BAND and b == BAND:
            for p in range(BAND):
                lv[p] = ab[i + 1 + p, BAND - 1 - p]
                zl[p, p] = zd[i + 1 + p]
            for p in range(BAND):
                for r in range(p + 1, BAND):
                    v = ab[i + 1 + p, BAND + r - p]
                    zl[p, r] = v
                    zl[r, p] = v
            for r in range(BAND):
                acc[r] = 0.0
            for p in range(BAND):
                lp = lv[p]
                for r in range(BAND):
                    acc[r] += lp * zl[p, r]
        else:
            for p in range(m):
                lv[p] = ab[i + 1 + p, b - 1 - p]
                zl[p, p] = zd[i + 1 + p]
                for r in range(p + 1, m):
                    zl[p, r] = zl[r, p] = ab[i + 1 + p, b + r - p]
            for r in range(m):
                acc[r] = 0.0
            for p in range(m):
                lp = lv[p]
                for r in range(m):
                    acc[r] += lp * zl[p, r]
        diag = 1.0 / ab[i, b]
        for r in range(m):
            ab[i, b + 1 + r] = -acc[r]
            diag += lv[r] * acc[r]
        zd[i] = diag


@njit(cache=True)
def _drift_force(par, w, ab, zd, ns, s, tmp):
    """``s = sum_k (d R / d theta_k) P^{-1} e_k`` (scaled, ``O(N)``) from the selected inverse.

    The Ito drift is ``kT div_theta P^{-1} = -kT (ell^4/ds) P^{-1} s`` (``P`` the scaled
    ``R + alpha dt A``; ``A`` is constant, so only ``R = J^T K J`` varies). With ``V^k = J P^{-1}
    e_k`` (nodal velocities) and ``lam^k`` (tensions) of the unit generalised force on angle
    ``k = theta_j`` (nodal load ``-n_j/ds`` on node ``j``, ``+n_j/ds`` on node ``j + 1``)::

        s = ds lam^k_j e_k  [d J/d theta_j = -ds t_j below segment j; the tangential drag
                             beyond segment j balances the tension]
          + J^T phi,  phi_i = sum_k (dK_i/d theta_k) V^k_i   [node tangents: bisectors]
          + J^T K psi,  psi_i = -ds sum_{j < i} t_j (P^{-1})_{jj}

    Only ``V^k`` at nodes ``j, j + 1`` and ``lam^k_j`` are needed: entries of ``Z`` within
    distance 4 of the diagonal (:func:`selected_inverse`). ``tmp``: work, length ``N + 1``.
    """
    ds, c = par[1], par[2]
    n = ns + 1
    b = BAND
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    _, kd = mhat_coef(c, -1.0)  # Mhat^{-1} = a I + kd t t
    x = np.empty(5)
    psx = psy = 0.0
    for i in range(n):
        fx[i] = fy[i] = 0.0
    for j in range(ns):
        nx, ny = -sn[j] / ds, cs[j] / ds
        r0 = 3 * j
        # Z[r0 + r, r0 + cc] for r in 0..4, cc in (0, 1, 3, 4): diagonal in zd, else upper band
        for r in range(5):
            acc = 0.0
            for cc in (0, 1, 3, 4):
                if r == cc:
                    zrc = zd[r0 + r]
                elif r < cc:
                    zrc = ab[r0 + r, b + cc - r]
                else:
                    zrc = ab[r0 + cc, b + r - cc]
                if cc == 0:
                    acc -= zrc * nx
                elif cc == 1:
                    acc -= zrc * ny
                elif cc == 3:
                    acc += zrc * nx
                else:
                    acc += zrc * ny
            x[r] = acc
        s[2 + j] = ds * x[2]
        for side in range(2):
            i = j + side
            vx, vy = x[3 * side], x[3 * side + 1]
            cf = 1.0 if (i == 0 or i == ns) else 0.5
            ttx, tty = tx[i], ty[i]
            nux, nuy = -tty, ttx
            tv, nv = ttx * vx + tty * vy, nux * vx + nuy * vy
            g = weight(i, n, ds) / ds * kd * cf
            fx[i] += g * (nux * tv + ttx * nv)
            fy[i] += g * (nuy * tv + tty * nv)
        # psi at nodes beyond segment j: accumulate -ds t_j (P^{-1})_jj
        pjj = (-sn[j] * (x[3] - x[0]) + cs[j] * (x[4] - x[1])) / ds
        psx -= ds * cs[j] * pjj
        psy -= ds * sn[j] * pjj
        kxx, kxy, kyy = mhat_pow(c, tx[j + 1], ty[j + 1], -1.0)
        wr = weight(j + 1, n, ds) / ds
        fx[j + 1] += wr * (kxx * psx + kxy * psy)
        fy[j + 1] += wr * (kxy * psx + kyy * psy)
    to_generalized(fx, fy, cs[:ns], sn[:ns], ds, tmp)
    s[0], s[1] = tmp[0], tmp[1]
    for j in range(ns):
        s[2 + j] += tmp[2 + j]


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
    """Lower band and diagonal of ``[[K + alpha dt H, C^T], [C, 0]]`` (scaled by ``ell^4/ds``),
    the part :func:`band_factor` reads (the matrix is symmetric)."""
    ell, ds, c, dt, alpha = par[0], par[1], par[2], par[4], par[5]
    n = ns + 1
    b = BAND
    cs, sn, tx, ty = w[_CS], w[_SN], w[_TX], w[_TY]
    ab[:, :b + 1] = 0.0
    for i in range(n):
        kxx, kxy, kyy = mhat_pow(c, tx[i], ty[i], -1.0)
        wr = weight(i, n, ds) / ds
        r = 3 * i
        ab[r, b], ab[r + 1, b - 1], ab[r + 1, b] = wr * kxx, wr * kxy, wr * kyy
        if i < ns:
            for a in range(2):
                t = cs[i] if a == 0 else sn[i]
                ab[r + 2, b - 2 + a] = -t
                ab[r + 3 + a, b - 1 - a] = t
    # H = D^T A D = sum over angle-Laplacian edges (j, j+1) of u u^T / ds^3, with u = n_j at
    # node j, -(n_j + n_{j+1}) at node j+1, n_{j+1} at node j+2 (scaled by ell^4/ds).
    h = alpha * dt * ell ** 4 / ds ** 4
    u = np.empty(6)
    for j in range(ns - 1):
        u[0], u[1] = -sn[j], cs[j]
        u[4], u[5] = -sn[j + 1], cs[j + 1]
        u[2], u[3] = -(u[0] + u[4]), -(u[1] + u[5])
        base = 3 * j
        for p in range(6):
            row = base + NODE_OFFSETS[p]
            hp = h * u[p]
            for r in range(p + 1):  # col <= row: the lower band
                ab[row, b + base + NODE_OFFSETS[r] - row] += hp * u[r]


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
def _load(q, z, par, flags, fkind, data, w, g, flow_on, noise_on):
    """``g = J^T F`` of the scaled nodal flow drag ``K u`` and/or noise ``sqrt(2kT/dt) K^{1/2} W``.

    Frames in ``w`` must be those of ``q``.
    """
    ell, ds, c, kT, dt, mu_bar = par[0], par[1], par[2], par[3], par[4], par[6]
    ns = q.shape[0] - 2
    n = ns + 1
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    sc = ell ** 4 / ds
    amp_in = np.sqrt(2.0 * kT / dt * sc) if noise_on else 0.0
    ka, kd = mhat_coef(c, -1.0)  # hoisted out of the node loop
    ha, hd = mhat_coef(c, -0.5)
    px, py = q[0], q[1]
    for i in range(n):
        if i > 0:
            px += ds * cs[i - 1]
            py += ds * sn[i - 1]
        wr = weight(i, n, ds) / ds
        fx[i] = fy[i] = 0.0
        ttx, tty = tx[i], ty[i]
        if flow_on:
            ux, uy = velocity_at(fkind, data, px, py)
            w[_UX, i], w[_UY, i] = ux, uy
            kxx, kxy, kyy = ka + kd * ttx * ttx, kd * ttx * tty, ka + kd * tty * tty
            fx[i] = wr * mu_bar * (kxx * ux + kxy * uy)
            fy[i] = wr * mu_bar * (kxy * ux + kyy * uy)
        if noise_on:
            hxx, hxy, hyy = ha + hd * ttx * ttx, hd * ttx * tty, ha + hd * tty * tty
            amp = amp_in if wr == 1.0 else amp_in * SQRT_HALF
            fx[i] += amp * (hxx * z[2 * i] + hxy * z[2 * i + 1])
            fy[i] += amp * (hxy * z[2 * i] + hyy * z[2 * i + 1])
    to_generalized(fx, fy, cs[:ns], sn[:ns], ds, g)


@njit(cache=True)
def add_bending_noise(z, par, ns, g):
    """Add to the generalised force ``g`` the bending noise of the theta-method (nothing at
    ``alpha = 1/2``): covariance ``(2 alpha - 1) kT A`` (scaled), from the normals
    ``z[2N : 3N - 2]`` as ``G^T W'`` (``G`` the angle differences over ``sqrt(ds)``). With it the
    step keeps the Gibbs measure of a frozen mobility exact at any ``dt``.
    """
    alpha = par[5]
    if alpha <= 0.5:
        return
    ell, ds, kT = par[0], par[1], par[3]
    amp = ell ** 4 / ds * np.sqrt((2.0 * alpha - 1.0) * kT / ds)
    o = 2 * (ns + 1)
    for j in range(ns):
        v = 0.0
        if j > 0:
            v += z[o + j - 1]
        if j < ns - 1:
            v -= z[o + j]
        g[2 + j] += amp * v


@njit(cache=True)
def _drag(w, ux, uy, n, ds, c, mu_bar):
    """``w[_FX], w[_FY]`` = the scaled nodal drag ``K_i mu_bar (ux_i, uy_i)`` at the tangents
    in ``w`` (``ux``, ``uy`` may be those rows: each node is read before it is written)."""
    ka, kd = mhat_coef(c, -1.0)
    for i in range(n):
        wr = weight(i, n, ds) / ds
        ttx, tty = w[_TX, i], w[_TY, i]
        kxx, kxy, kyy = ka + kd * ttx * ttx, kd * ttx * tty, ka + kd * tty * tty
        vx, vy = ux[i], uy[i]
        w[_FX, i] = wr * mu_bar * (kxx * vx + kxy * vy)
        w[_FY, i] = wr * mu_bar * (kxy * vx + kyy * vy)


@njit(cache=True)
def _nodal_rate(w, ab, rhs, ns, ds, out):
    """``out`` = the generalised rate of the nodal forces ``w[_FX], w[_FY]`` (factors of ``P``
    in ``ab``, frames in ``w``); the nodal velocities are left in ``rhs[3 i], rhs[3 i + 1]``."""
    for i in range(ns + 1):
        rhs[3 * i], rhs[3 * i + 1] = w[_FX, i], w[_FY, i]
        if i < ns:
            rhs[3 * i + 2] = 0.0
    band_back(ab, rhs, BAND)
    cs, sn = w[_CS], w[_SN]
    out[0], out[1] = rhs[0], rhs[1]
    for j in range(ns):
        dvx, dvy = rhs[3 * j + 3] - rhs[3 * j], rhs[3 * j + 4] - rhs[3 * j + 1]
        out[2 + j] = (-sn[j] * dvx + cs[j] * dvy) / ds


@njit(cache=True)
def flow_correction(q, rate, par, fkind, data, w, ab, rhs, out):
    """Trapezoidal flow term: ``out = P^{-1} J^T K mu_bar (u(x*) - u(x)) / 2`` and the largest
    nodal displacement ``dt |J out|`` it makes (units of ``a``; the returned error estimate).

    ``x`` are the nodes of ``q`` (their flow kept in ``w[_UX]``, ``w[_UY]`` by :func:`_load`),
    ``x*`` those of the Euler predictor ``q + dt rate`` (same noise); ``K``, ``J`` and the
    factors of ``P`` in ``ab`` are those of ``q`` (frozen mobility). Adding ``out`` to the rate
    averages the flow over the two ends of the step: second order in ``dt`` for a filament
    carried through the flow's spatial gradient at a fixed mobility, where the Euler term errs
    by ``dt^2 |grad u| |u| / 2`` per step; the mobility's own change over the step stays first
    order. The returned displacement is the Euler step's local error estimate.
    """
    ds, c, dt, mu_bar = par[1], par[2], par[4], par[6]
    ns = q.shape[0] - 2
    n = ns + 1
    px, py = q[0] + dt * rate[0], q[1] + dt * rate[1]
    for i in range(n):  # half the flow's change over the step, into the force rows
        if i > 0:
            th = q[1 + i] + dt * rate[1 + i]
            px += ds * np.cos(th)
            py += ds * np.sin(th)
        ux, uy = velocity_at(fkind, data, px, py)
        w[_FX, i], w[_FY, i] = 0.5 * (ux - w[_UX, i]), 0.5 * (uy - w[_UY, i])
    _drag(w, w[_FX], w[_FY], n, ds, c, mu_bar)
    _nodal_rate(w, ab, rhs, ns, ds, out)
    err = 0.0
    for i in range(n):
        err = max(err, rhs[3 * i] * rhs[3 * i] + rhs[3 * i + 1] * rhs[3 * i + 1])
    return dt * np.sqrt(err)


@njit(cache=True)
def flow_heun(q, rate, par, flags, fkind, data, w, ab, rhs, gw):
    """Heun in the flow term: ``rate += (r(q*) - r(q)) / 2`` with ``r(s) = P(s)^{-1} J(s)^T
    K(s) mu_bar u(x(s))`` (frames, drag and the factors of ``P`` at ``s``) and ``q* = q + dt
    rate`` the Euler predictor (same noise). Unlike :func:`flow_correction` the mobility is
    that of each end, so the turning of the drag and of the frames over the step is averaged
    too; bending, tension, noise and the Ito drift stay as in :func:`step` (the theta-method
    at ``q``, noise at the step's start: Ito). The frames and factors of ``q`` are restored
    for the caller (contact). Returns the largest nodal displacement of the correction (units
    of ``a``)."""
    ds, c, dt, mu_bar = par[1], par[2], par[4], par[6]
    ns = q.shape[0] - 2
    n = ns + 1
    qs, r0, r1 = gw[0], gw[1], gw[2]
    u0 = np.empty((n, 2))
    for i in range(n):
        u0[i, 0], u0[i, 1] = w[_UX, i], w[_UY, i]  # u(x) at the start (kept by _load)
    _drag(w, w[_UX], w[_UY], n, ds, c, mu_bar)   # the start's flow force, nodal
    _nodal_rate(w, ab, rhs, ns, ds, r0)
    v0 = np.empty((n, 2))
    for i in range(n):
        v0[i, 0], v0[i, 1] = rhs[3 * i], rhs[3 * i + 1]
    for k in range(ns + 2):
        qs[k] = q[k] + dt * rate[k]
    frames, factors = w[:4].copy(), ab[:, :BAND + 1].copy()  # q's, restored below
    node_frames(qs[2:], w[_CS], w[_SN], w[_TX], w[_TY])
    _assemble(par, w, ab, ns)
    band_factor(ab, BAND)
    _load(qs, rhs[:1], par, flags, fkind, data, w, r1, True, False)  # flow only
    _nodal_rate(w, ab, rhs, ns, ds, r1)
    err = 0.0
    for i in range(n):
        dx, dy = rhs[3 * i] - v0[i, 0], rhs[3 * i + 1] - v0[i, 1]
        err = max(err, dx * dx + dy * dy)
    w[:4] = frames
    ab[:, :BAND + 1] = factors
    for i in range(n):
        w[_UX, i], w[_UY, i] = u0[i, 0], u0[i, 1]
    for k in range(ns + 2):
        rate[k] += 0.5 * (r1[k] - r0[k])
    return 0.5 * dt * np.sqrt(err)


@njit(cache=True)
def step(q, z, par, flags, fkind, data, w, ab, rhs, gw, rate):
    """Advance one filament's ``q`` by one step in place (``z``: this step's normals).

    ``q += dt P^{-1} (g - kT (ell^4/ds) s)``, ``P = R + alpha dt A`` factored once (``g`` includes
    the bending noise when ``alpha > 1/2``); with noise and
    drift on, ``s`` (:func:`_drift_force`) makes ``-kT (ell^4/ds) P^{-1} s`` the exact Ito drift
    ``kT div P^{-1}`` at ``q``, from the in-band entries of ``P``'s saddle-point inverse
    (:func:`selected_inverse`): one factorisation and one back-substitution per step.
    ``gw``: work, shape (4, N + 1). With ``flags[3] = FLOW_TRAPEZOID`` or ``FLOW_HEUN`` (and
    flow) the rate takes the flow correction (:func:`flow_correction`, :func:`flow_heun`);
    returns its error estimate (largest nodal displacement of the correction, units of ``a``;
    0 for the Euler term).
    """
    ns = q.shape[0] - 2
    ell, ds, kT = par[0], par[1], par[3]
    dt = par[4]
    has_flow, noise = flags[0] != 0, flags[1] != 0
    drift = noise and flags[2] != 0
    gb, gn = gw[0], gw[1]
    sc = ell ** 4 / ds
    node_frames(q[2:], w[_CS], w[_SN], w[_TX], w[_TY])
    gb[0] = gb[1] = 0.0
    for j in range(ns):
        gb[2 + j] = -sc * _lap(q, j, ns) / ds
    if noise or has_flow:
        _load(q, z, par, flags, fkind, data, w, gn, has_flow, noise)
        for k in range(ns + 2):
            gb[k] += gn[k]
    if noise:
        add_bending_noise(z, par, ns, gb)
    if drift:
        _assemble(par, w, ab, ns)
        band_factor(ab, BAND)
        selected_inverse(ab, rhs, BAND)
        _drift_force(par, w, ab, rhs, ns, gw[2], gw[3])
        for k in range(ns + 2):
            gb[k] -= kT * sc * gw[2, k]
        _solve_rate(q, gb, par, w, ab, rhs, rate, False)
    else:
        _solve_rate(q, gb, par, w, ab, rhs, rate, True)
    err = 0.0
    term = flags[3] if has_flow and flags.shape[0] > 3 else FLOW_EULER
    if term == FLOW_HEUN:
        err = flow_heun(q, rate, par, flags, fkind, data, w, ab, rhs, gw)
    elif term == FLOW_TRAPEZOID:
        corr = gw[1]
        err = flow_correction(q, rate, par, fkind, data, w, ab, rhs, corr)
        for k in range(ns + 2):
            rate[k] += corr[k]
    for k in range(ns + 2):
        q[k] += dt * rate[k]
    return err


@njit(cache=True, parallel=True)
def advance(q, members, seed, step0, n_steps, par, flags, fkind, data, status):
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
        gw = np.zeros((4, nq))
        rate = np.zeros(nq)
        keep = np.empty(nq)
        z = np.zeros(normals_per_step(ns + 1))
        key = stream_key(seed, members[m])
        status[m] = -1
        for k in range(n_steps):
            keep[:] = q[m]
            if flags[1] != 0:
                fill_normals(key, step0 + k, z)
            step(q[m], z, par, flags, fkind, data, w, ab, rhs, gw, rate)
            if not np.all(np.isfinite(q[m])):
                q[m] = keep
                status[m] = k
                break
