"""The filament step for a batch of members at once (numba; structure of arrays, member innermost).

:func:`fiber.kernels.step` advances one member; every array here carries the member as its
last, contiguous axis (``q (N + 1, B)``, ``ab (rows, 2 BAND + 1, B)``, ...), so each inner loop
runs over the members of the batch: the band factorisation, the selected inverse, the
back-substitutions, the frames and the loads run the members' independent chains side by side
(the member kernel waits on each division and square root of one chain) and pay each loop's
overhead once per batch. Measured at ``N = 32`` on one thread, 32 members per batch
(``benchmarks/filament_speed.py``, the two timed alternately in one run): the free Brownian
step 1.67x faster than the member kernel (14.3 -> 8.6 us per member-step), the lattice flow
1.42x (Euler) and 1.51x (Heun); at 8 members per batch no faster (:data:`BATCH_MIN`). That
is short of what eight-wide vector instructions would give: LLVM vectorises few of these loops
(a batch's rows are views of one array, so it cannot rule out that they overlap, and the trip
counts are short); the flow lookups (a bicubic patch per node) stay one member at a time.

**The same arithmetic, member by member.** Every member's numbers go through the operations
of :func:`fiber.kernels.step` in the same order (numba does not contract ``a * b + c`` into a
fused multiply-add, and ``sin``, ``cos``, ``sqrt`` are the same library calls in both), so a
member's step here is that kernel's step **bit for bit**, whatever the batch size or the
members beside it (``tests/test_batched.py``, ``tests/test_contact_batched.py``). Runs through
the batched loops reproduce the member-by-member runs exactly, and the validations stand
unchanged. The kernels use numba's ``error_model="numpy"`` (a division by zero gives ``inf``
instead of raising; every result is checked for finiteness): the check that raises would stop
the loops over members from being vectorised.

Members of one batch may take different steps: ``dt`` is an array over the batch (the
adaptive contact loop, :func:`fiber.contact.loop.advance_contact_b`); ``par[4]`` is not read.
The flow term is Euler or Heun (:data:`fiber.kernels.FLOW_EULER`,
:data:`~fiber.kernels.FLOW_HEUN`); the trapezoidal term stays with the member kernel
(:func:`supports`).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from flow.field import velocity_at

from . import kernels as fk
from .rng import fill_normals, stream_key

BAND = fk.BAND
_TX, _TY, _CS, _SN, _FX, _FY, _UX, _UY = fk.WORK_ROWS
#: Rows of the batch's generalised work array ``gw (N_GW, N + 1, B)``.
N_GW = 4
#: Members per batch of :func:`advance_b` (the loops run over a batch's members; longer
#: batches amortise the loops' overhead, shorter ones stay in cache: measured in
#: ``benchmarks/filament_speed.py``).
LANES = 32


#: The smallest batch for which the batched loops are used: at 8 members a batch ran no
#: faster than the member kernel (the loops over members are too short to pay for
#: themselves), at 16 and 32 it did (``benchmarks/filament_speed.py``).
BATCH_MIN = 16


def lanes_for(members: int, threads: int) -> int:
    """Batch size for ``members`` on ``threads`` threads: at most :data:`LANES`, and a batch
    per thread at least (the numbers do not depend on it)."""
    return max(1, min(LANES, -(-members // max(threads, 1))))


def worth_batching(members: int, threads: int) -> bool:
    """Whether the batches of :func:`lanes_for` are long enough to run faster
    (:data:`BATCH_MIN`)."""
    return lanes_for(members, threads) >= BATCH_MIN


def supports(flags: np.ndarray) -> bool:
    """Whether the batched step runs this scene's step (Euler or Heun flow term)."""
    term = int(flags[3]) if len(flags) > 3 and flags[0] else fk.FLOW_EULER
    return term in (fk.FLOW_EULER, fk.FLOW_HEUN)


@njit(cache=True, error_model="numpy")
def node_frames_b(q, cs, sn, tx, ty):
    """:func:`fiber.kernels.node_frames` of the angles ``q[2:]`` of every member."""
    ns, nb = q.shape[0] - 2, q.shape[1]
    for j in range(ns):
        for m in range(nb):
            cs[j, m] = np.cos(q[2 + j, m])
            sn[j, m] = np.sin(q[2 + j, m])
    for m in range(nb):
        tx[0, m], ty[0, m] = cs[0, m], sn[0, m]
        tx[ns, m], ty[ns, m] = cs[ns - 1, m], sn[ns - 1, m]
    for i in range(1, ns):
        for m in range(nb):
            ax, ay = cs[i - 1, m] + cs[i, m], sn[i - 1, m] + sn[i, m]
            r = np.sqrt(ax * ax + ay * ay)
            if r < 1e-12:
                ax, ay, r = cs[i, m], sn[i, m], 1.0
            tx[i, m], ty[i, m] = ax / r, ay / r


@njit(cache=True, error_model="numpy")
def band_factor_b(ab):
    """:func:`fiber.kernels.band_factor` (half-bandwidth ``BAND``) of every member's matrix."""
    n, nb = ab.shape[0], ab.shape[2]
    b = BAND
    f = np.empty(nb)
    for k in range(n):
        d = ab[k, b]
        top = min(n, k + b + 1)
        full = k + BAND < n
        for i in range(k + 1, top):
            aik = ab[i, b + k - i]
            for m in range(nb):
                f[m] = aik[m] / d[m]
            for j in range(k + 1, i + 1):
                aij, ajk = ab[i, b + j - i], ab[j, b + k - j]
                if full:
                    for m in range(nb):
                        aij[m] -= f[m] * ajk[m]
                else:
                    for m in range(nb):  # the scalar kernel skips a zero entry here
                        if aik[m] != 0.0:
                            aij[m] -= f[m] * ajk[m]
        for i in range(k + 1, top):
            aik = ab[i, b + k - i]
            for m in range(nb):
                aik[m] /= d[m]


@njit(cache=True, error_model="numpy")
def band_back_b(ab, rhs):
    """:func:`fiber.kernels.band_back` of every member (``rhs (rows, B)`` in place)."""
    n, nb = rhs.shape[0], rhs.shape[1]
    b = BAND
    for k in range(n):
        rk = rhs[k]
        for i in range(k + 1, min(n, k + b + 1)):
            lik, ri = ab[i, b + k - i], rhs[i]
            for m in range(nb):
                ri[m] -= lik[m] * rk[m]
    for k in range(n):
        d, rk = ab[k, b], rhs[k]
        for m in range(nb):
            rk[m] /= d[m]
    s = np.empty(nb)
    for k in range(n - 1, -1, -1):
        rk = rhs[k]
        for m in range(nb):
            s[m] = rk[m]
        for j in range(k + 1, min(n, k + b + 1)):
            ljk, rj = ab[j, b + k - j], rhs[j]
            for m in range(nb):
                s[m] -= ljk[m] * rj[m]
        for m in range(nb):
            rk[m] = s[m]


@njit(cache=True, error_model="numpy")
def selected_inverse_b(ab, zd):
    """:func:`fiber.kernels.selected_inverse` of every member (``zd (rows, B)``)."""
    n, nb = ab.shape[0], ab.shape[2]
    b = BAND
    zl = np.zeros((b, b, nb))
    lv = np.zeros((b, nb))
    acc = np.zeros((b, nb))
    for i in range(n - 1, -1, -1):
        mm = min(n - 1 - i, b)
        for p in range(mm):
            for m in range(nb):
                lv[p, m] = ab[i + 1 + p, b - 1 - p, m]
                zl[p, p, m] = zd[i + 1 + p, m]
            for r in range(p + 1, mm):
                for m in range(nb):
                    v = ab[i + 1 + p, b + r - p, m]
                    zl[p, r, m] = v
                    zl[r, p, m] = v
        for r in range(mm):
            for m in range(nb):
                acc[r, m] = 0.0
        for p in range(mm):
            for r in range(mm):
                for m in range(nb):
                    acc[r, m] += lv[p, m] * zl[p, r, m]
        for m in range(nb):
            diag = 1.0 / ab[i, b, m]
            for r in range(mm):
                ab[i, b + 1 + r, m] = -acc[r, m]
                diag += lv[r, m] * acc[r, m]
            zd[i, m] = diag


@njit(cache=True, error_model="numpy")
def to_generalized_b(fx, fy, cs, sn, ds, g):
    """:func:`fiber.kernels.to_generalized` of every member (``cs``, ``sn`` with ``N - 1``
    rows read)."""
    ns, nb = g.shape[0] - 2, g.shape[1]
    ax, ay = fx[ns].copy(), fy[ns].copy()
    for j in range(ns - 1, -1, -1):
        for m in range(nb):
            g[2 + j, m] = ds * (-sn[j, m] * ax[m] + cs[j, m] * ay[m])
            ax[m] += fx[j, m]
            ay[m] += fy[j, m]
    for m in range(nb):
        g[0, m], g[1, m] = ax[m], ay[m]


@njit(cache=True, error_model="numpy")
def to_nodal_b(g, cs, sn, ds, fx, fy):
    """:func:`fiber.kernels.to_nodal` of every member."""
    ns, nb = g.shape[0] - 2, g.shape[1]
    px, py = np.zeros(nb), np.zeros(nb)
    for i in range(ns + 1):
        for m in range(nb):
            sx = sy = 0.0
            if i < ns:
                sx, sy = -sn[i, m] * g[2 + i, m] / ds, cs[i, m] * g[2 + i, m] / ds
            fx[i, m], fy[i, m] = px[m] - sx, py[m] - sy
            px[m], py[m] = sx, sy
    for m in range(nb):
        fx[0, m] += g[0, m]
        fy[0, m] += g[1, m]


@njit(cache=True, error_model="numpy")
def assemble_b(par, dt, w, ab, ns):
    """:func:`fiber.kernels._assemble` of every member (its own ``dt[m]``)."""
    ell, ds, c, alpha = par[0], par[1], par[2], par[5]
    n, nb = ns + 1, ab.shape[2]
    b = BAND
    ab[:, :b + 1] = 0.0
    cs, sn, tx, ty = w[_CS], w[_SN], w[_TX], w[_TY]
    for i in range(n):
        wr = fk.weight(i, n, ds) / ds
        r = 3 * i
        for m in range(nb):
            kxx, kxy, kyy = fk.mhat_pow(c, tx[i, m], ty[i, m], -1.0)
            ab[r, b, m] = wr * kxx
            ab[r + 1, b - 1, m] = wr * kxy
            ab[r + 1, b, m] = wr * kyy
        if i < ns:
            for m in range(nb):
                ab[r + 2, b - 2, m] = -cs[i, m]
                ab[r + 3, b - 1, m] = cs[i, m]
                ab[r + 2, b - 1, m] = -sn[i, m]
                ab[r + 4, b - 2, m] = sn[i, m]
    e4, d4 = ell ** 4, ds ** 4
    h = np.empty(nb)
    for m in range(nb):
        h[m] = alpha * dt[m] * e4 / d4
    u = np.empty((6, nb))
    for j in range(ns - 1):
        for m in range(nb):
            u[0, m], u[1, m] = -sn[j, m], cs[j, m]
            u[4, m], u[5, m] = -sn[j + 1, m], cs[j + 1, m]
            u[2, m], u[3, m] = -(u[0, m] + u[4, m]), -(u[1, m] + u[5, m])
        base = 3 * j
        for p in range(6):
            row = base + fk.NODE_OFFSETS[p]
            for r in range(p + 1):
                col = b + base + fk.NODE_OFFSETS[r] - row
                for m in range(nb):
                    ab[row, col, m] += h[m] * u[p, m] * u[r, m]


@njit(cache=True, error_model="numpy")
def load_b(q, z, par, dt, fkind, data, w, g, flow_on, noise_on):
    """:func:`fiber.kernels._load` of every member (``z (normals, B)``)."""
    ell, ds, c, kT, mu_bar = par[0], par[1], par[2], par[3], par[6]
    ns, nb = q.shape[0] - 2, q.shape[1]
    n = ns + 1
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    sc = ell ** 4 / ds
    amp_in = np.zeros(nb)
    if noise_on:
        for m in range(nb):
            amp_in[m] = np.sqrt(2.0 * kT / dt[m] * sc)
    ka, kd = fk.mhat_coef(c, -1.0)
    ha, hd = fk.mhat_coef(c, -0.5)
    px, py = q[0].copy(), q[1].copy()
    for i in range(n):
        wr = fk.weight(i, n, ds) / ds
        if i > 0:
            for m in range(nb):
                px[m] += ds * cs[i - 1, m]
                py[m] += ds * sn[i - 1, m]
        for m in range(nb):
            fx[i, m] = fy[i, m] = 0.0
        if flow_on:
            for m in range(nb):
                ux, uy = velocity_at(fkind, data, px[m], py[m])
                w[_UX, i, m], w[_UY, i, m] = ux, uy
            for m in range(nb):
                ttx, tty = tx[i, m], ty[i, m]
                ux, uy = w[_UX, i, m], w[_UY, i, m]
                kxx, kxy, kyy = ka + kd * ttx * ttx, kd * ttx * tty, ka + kd * tty * tty
                fx[i, m] = wr * mu_bar * (kxx * ux + kxy * uy)
                fy[i, m] = wr * mu_bar * (kxy * ux + kyy * uy)
        if noise_on:
            for m in range(nb):
                ttx, tty = tx[i, m], ty[i, m]
                hxx, hxy, hyy = ha + hd * ttx * ttx, hd * ttx * tty, ha + hd * tty * tty
                amp = amp_in[m] if wr == 1.0 else amp_in[m] * fk.SQRT_HALF
                fx[i, m] += amp * (hxx * z[2 * i, m] + hxy * z[2 * i + 1, m])
                fy[i, m] += amp * (hxy * z[2 * i, m] + hyy * z[2 * i + 1, m])
    to_generalized_b(fx, fy, cs, sn, ds, g)


@njit(cache=True, error_model="numpy")
def add_bending_noise_b(z, par, ns, g):
    """:func:`fiber.kernels.add_bending_noise` of every member."""
    alpha = par[5]
    if alpha <= 0.5:
        return
    ell, ds, kT = par[0], par[1], par[3]
    amp = ell ** 4 / ds * np.sqrt((2.0 * alpha - 1.0) * kT / ds)
    o = 2 * (ns + 1)
    nb = g.shape[1]
    for j in range(ns):
        for m in range(nb):
            v = 0.0
            if j > 0:
                v += z[o + j - 1, m]
            if j < ns - 1:
                v -= z[o + j, m]
            g[2 + j, m] += amp * v


@njit(cache=True, error_model="numpy")
def drift_force_b(par, w, ab, zd, ns, s, tmp):
    """:func:`fiber.kernels._drift_force` of every member (``s``, ``tmp (N + 1, B)``)."""
    ds, c = par[1], par[2]
    n, nb = ns + 1, ab.shape[2]
    b = BAND
    cs, sn, tx, ty, fx, fy = w[_CS], w[_SN], w[_TX], w[_TY], w[_FX], w[_FY]
    _, kd = fk.mhat_coef(c, -1.0)
    x = np.empty((5, nb))
    psx, psy = np.zeros(nb), np.zeros(nb)
    for i in range(n):
        for m in range(nb):
            fx[i, m] = fy[i, m] = 0.0
    for j in range(ns):
        r0 = 3 * j
        for r in range(5):
            for m in range(nb):
                nx, ny = -sn[j, m] / ds, cs[j, m] / ds
                acc = 0.0
                for cc in (0, 1, 3, 4):
                    if r == cc:
                        zrc = zd[r0 + r, m]
                    elif r < cc:
                        zrc = ab[r0 + r, b + cc - r, m]
                    else:
                        zrc = ab[r0 + cc, b + r - cc, m]
                    if cc == 0:
                        acc -= zrc * nx
                    elif cc == 1:
                        acc -= zrc * ny
                    elif cc == 3:
                        acc += zrc * nx
                    else:
                        acc += zrc * ny
                x[r, m] = acc
        for m in range(nb):
            s[2 + j, m] = ds * x[2, m]
        for side in range(2):
            i = j + side
            cf = 1.0 if (i == 0 or i == ns) else 0.5
            gi = fk.weight(i, n, ds) / ds * kd * cf
            for m in range(nb):
                vx, vy = x[3 * side, m], x[3 * side + 1, m]
                ttx, tty = tx[i, m], ty[i, m]
                nux, nuy = -tty, ttx
                tv, nv = ttx * vx + tty * vy, nux * vx + nuy * vy
                fx[i, m] += gi * (nux * tv + ttx * nv)
                fy[i, m] += gi * (nuy * tv + tty * nv)
        wr = fk.weight(j + 1, n, ds) / ds
        for m in range(nb):
            pjj = (-sn[j, m] * (x[3, m] - x[0, m]) + cs[j, m] * (x[4, m] - x[1, m])) / ds
            psx[m] -= ds * cs[j, m] * pjj
            psy[m] -= ds * sn[j, m] * pjj
            kxx, kxy, kyy = fk.mhat_pow(c, tx[j + 1, m], ty[j + 1, m], -1.0)
            fx[j + 1, m] += wr * (kxx * psx[m] + kxy * psy[m])
            fy[j + 1, m] += wr * (kxy * psx[m] + kyy * psy[m])
    to_generalized_b(fx, fy, cs, sn, ds, tmp)
    for m in range(nb):
        s[0, m], s[1, m] = tmp[0, m], tmp[1, m]
    for j in range(ns):
        for m in range(nb):
            s[2 + j, m] += tmp[2 + j, m]


@njit(cache=True, error_model="numpy")
def nodal_rate_b(w, ab, rhs, ns, ds, out):
    """:func:`fiber.kernels._nodal_rate` of every member: ``out`` the generalised rate of the
    nodal forces ``w[_FX], w[_FY]``; the nodal velocities are left in ``rhs``."""
    nb = rhs.shape[1]
    for i in range(ns + 1):
        for m in range(nb):
            rhs[3 * i, m], rhs[3 * i + 1, m] = w[_FX, i, m], w[_FY, i, m]
            if i < ns:
                rhs[3 * i + 2, m] = 0.0
    band_back_b(ab, rhs)
    cs, sn = w[_CS], w[_SN]
    for m in range(nb):
        out[0, m], out[1, m] = rhs[0, m], rhs[1, m]
    for j in range(ns):
        for m in range(nb):
            dvx, dvy = rhs[3 * j + 3, m] - rhs[3 * j, m], rhs[3 * j + 4, m] - rhs[3 * j + 1, m]
            out[2 + j, m] = (-sn[j, m] * dvx + cs[j, m] * dvy) / ds


@njit(cache=True, error_model="numpy")
def drag_b(w, ux, uy, n, ds, c, mu_bar):
    """:func:`fiber.kernels._drag` of every member (``ux``, ``uy`` may be ``w``'s rows)."""
    ka, kd = fk.mhat_coef(c, -1.0)
    nb = w.shape[2]
    for i in range(n):
        wr = fk.weight(i, n, ds) / ds
        for m in range(nb):
            ttx, tty = w[_TX, i, m], w[_TY, i, m]
            kxx, kxy, kyy = ka + kd * ttx * ttx, kd * ttx * tty, ka + kd * tty * tty
            vx, vy = ux[i, m], uy[i, m]
            w[_FX, i, m] = wr * mu_bar * (kxx * vx + kxy * vy)
            w[_FY, i, m] = wr * mu_bar * (kxy * vx + kyy * vy)


@njit(cache=True, error_model="numpy")
def flow_heun_b(q, rate, par, dt, fkind, data, w, ab, rhs, gw, err):
    """:func:`fiber.kernels.flow_heun` of every member (``err (B,)`` its error estimates). The
    frames, the factors (lower band) and the start's flow are restored for the contact."""
    ds, c, mu_bar = par[1], par[2], par[6]
    ns, nb = q.shape[0] - 2, q.shape[1]
    n = ns + 1
    qs, r0, r1 = gw[0], gw[1], gw[2]
    u0 = w[_UX:_UY + 1, :n].copy()
    drag_b(w, w[_UX], w[_UY], n, ds, c, mu_bar)
    nodal_rate_b(w, ab, rhs, ns, ds, r0)
    v0 = np.empty((n, 2, nb))
    for i in range(n):
        for m in range(nb):
            v0[i, 0, m], v0[i, 1, m] = rhs[3 * i, m], rhs[3 * i + 1, m]
    for k in range(ns + 2):
        for m in range(nb):
            qs[k, m] = q[k, m] + dt[m] * rate[k, m]
    frames, factors = w[:4].copy(), ab[:, :BAND + 1].copy()
    node_frames_b(qs, w[_CS], w[_SN], w[_TX], w[_TY])
    assemble_b(par, dt, w, ab, ns)
    band_factor_b(ab)
    load_b(qs, gw[3], par, dt, fkind, data, w, r1, True, False)  # flow only (z unread)
    nodal_rate_b(w, ab, rhs, ns, ds, r1)
    for m in range(nb):
        e = 0.0
        for i in range(n):
            dx, dy = rhs[3 * i, m] - v0[i, 0, m], rhs[3 * i + 1, m] - v0[i, 1, m]
            e = max(e, dx * dx + dy * dy)
        err[m] = 0.5 * dt[m] * np.sqrt(e)
    w[:4] = frames
    ab[:, :BAND + 1] = factors
    w[_UX:_UY + 1, :n] = u0
    for k in range(ns + 2):
        for m in range(nb):
            rate[k, m] += 0.5 * (r1[k, m] - r0[k, m])


@njit(cache=True, error_model="numpy")
def step_b(q, z, par, dt, flags, fkind, data, w, ab, rhs, gw, rate, err):
    """:func:`fiber.kernels.step` of every member of the batch, each at its own ``dt[m]``:
    ``q (N + 1, B)`` in place, ``z (3N - 1, B)`` the normals, work ``w (8, N + 1, B)``,
    ``ab (3N - 1, 2 BAND + 1, B)``, ``rhs (3N - 1, B)``, ``gw (N_GW, N + 1, B)``, ``rate``;
    ``err (B,)`` gets the flow term's error estimates (0 for Euler). Leaves the factors of
    ``P`` at the start in ``ab``'s lower band, its frames in ``w`` and the unconstrained rate
    in ``rate``, as the member kernel does (:mod:`fiber.contact.hard` reads them)."""
    ns, nb = q.shape[0] - 2, q.shape[1]
    ell, ds, kT = par[0], par[1], par[3]
    has_flow, noise = flags[0] != 0, flags[1] != 0
    drift = noise and flags[2] != 0
    gb, gn = gw[0], gw[1]
    sc = ell ** 4 / ds
    node_frames_b(q, w[_CS], w[_SN], w[_TX], w[_TY])
    for m in range(nb):
        gb[0, m] = gb[1, m] = 0.0
    for j in range(ns):
        for m in range(nb):
            s = 0.0
            if j > 0:
                s += q[2 + j, m] - q[1 + j, m]
            if j < ns - 1:
                s += q[2 + j, m] - q[3 + j, m]
            gb[2 + j, m] = -sc * s / ds
    if noise or has_flow:
        load_b(q, z, par, dt, fkind, data, w, gn, has_flow, noise)
        for k in range(ns + 2):
            for m in range(nb):
                gb[k, m] += gn[k, m]
    if noise:
        add_bending_noise_b(z, par, ns, gb)
    assemble_b(par, dt, w, ab, ns)
    band_factor_b(ab)
    if drift:
        selected_inverse_b(ab, rhs)
        drift_force_b(par, w, ab, rhs, ns, gw[2], gw[3])
        for k in range(ns + 2):
            for m in range(nb):
                gb[k, m] -= kT * sc * gw[2, k, m]
    # fiber.kernels._solve_rate with the factors in ab
    to_nodal_b(gb, w[_CS], w[_SN], ds, w[_FX], w[_FY])
    nodal_rate_b(w, ab, rhs, ns, ds, rate)
    for m in range(nb):
        err[m] = 0.0
    term = flags[3] if has_flow and flags.shape[0] > 3 else fk.FLOW_EULER
    if term == fk.FLOW_HEUN:
        flow_heun_b(q, rate, par, dt, fkind, data, w, ab, rhs, gw, err)
    for k in range(ns + 2):
        for m in range(nb):
            q[k, m] += dt[m] * rate[k, m]


@njit(cache=True, error_model="numpy")
def batch_work(nq, nb, n_normals):
    """Work arrays of a batch of ``nb`` members with ``nq = N + 1`` coordinates:
    ``(w, ab, rhs, gw, rate, z, err)``."""
    ns = nq - 2
    nr = 3 * (ns + 1) - 1
    return (np.zeros((fk.N_WORK_ROWS, ns + 2, nb)), np.zeros((nr, 2 * BAND + 1, nb)),
            np.zeros((nr, nb)), np.zeros((N_GW, nq, nb)), np.zeros((nq, nb)),
            np.zeros((n_normals, nb)), np.zeros(nb))


@njit(cache=True, error_model="numpy")
def fill_lane_normals(key, counter, z, m, zt):
    """Normals of counter ``counter`` of stream ``key`` into lane ``m`` of ``z`` (``zt``: work
    of length ``z.shape[0]``)."""
    fill_normals(key, counter, zt)
    for k in range(z.shape[0]):
        z[k, m] = zt[k]


@njit(cache=True, error_model="numpy")
def fill_batch_normals(keys, counters, z, zt):
    """:func:`fill_lane_normals` of every member: counter ``counters[m]`` of stream
    ``keys[m]``."""
    for m in range(z.shape[1]):
        fill_lane_normals(keys[m], counters[m], z, m, zt)


@njit(cache=True, parallel=True, error_model="numpy")
def advance_b(q, members, seed, step0, n_steps, par, flags, fkind, data, status, lanes):
    """:func:`fiber.kernels.advance` in batches of ``lanes`` members (batches in parallel):
    the same contract and, member by member, the same numbers bit for bit."""
    m_count, nq = q.shape
    nz = fk.normals_per_step(nq - 1)
    lanes = max(lanes, 1)
    n_batch = (m_count + lanes - 1) // lanes
    dt0 = par[4]
    for bi in prange(n_batch):
        lo = bi * lanes
        nb = min(m_count, lo + lanes) - lo
        w, ab, rhs, gw, rate, z, err = batch_work(nq, nb, nz)
        qb = np.ascontiguousarray(q[lo:lo + nb].T)
        keep = qb.copy()
        dt = np.full(nb, dt0)
        keys = np.empty(nb, np.uint64)
        steps = np.empty(nb, np.uint64)
        zt = np.empty(nz)
        alive = np.ones(nb, np.bool_)
        for m in range(nb):
            keys[m] = stream_key(seed, members[lo + m])
            status[lo + m] = -1
        for k in range(n_steps):
            keep[:, :] = qb
            if flags[1] != 0:
                steps[:] = step0 + k
                fill_batch_normals(keys, steps, z, zt)
            step_b(qb, z, par, dt, flags, fkind, data, w, ab, rhs, gw, rate, err)
            live = 0
            for m in range(nb):
                if not alive[m]:
                    qb[:, m] = keep[:, m]
                    continue
                ok = True
                for j in range(nq):
                    if not np.isfinite(qb[j, m]):
                        ok = False
                if ok:
                    live += 1
                else:
                    qb[:, m] = keep[:, m]
                    status[lo + m] = k
                    alive[m] = False
            if live == 0:
                break
        q[lo:lo + nb] = qb.T
