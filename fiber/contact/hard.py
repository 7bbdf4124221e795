"""Hard, frictionless contact solved inside the implicit step (numba; physics.md section 4a).

One attempted step from an accepted state ``q0`` (every node outside every pillar):

1. :func:`fiber.kernels.step` gives the unconstrained rate ``r0`` (flow, implicit bending,
   tension, Ito drift, noise) and leaves the factors of the saddle point of
   ``P = R + alpha dt A`` at ``q0`` in ``ab``; ``V0 = J r0`` are its nodal velocities.
2. Contact rows: every node with gap ``g < search_radius`` is a candidate ``(i, p, h)``: node
   ``i``, unit outward normal ``p`` and gap ``h`` of the pillar's supporting line at the
   nearest surface point (for a convex pillar the half-plane ``h + p . dx >= 0`` lies outside
   it, so the linearised condition is conservative). A candidate becomes a row of the LCP below
   only when the step would leave it short of its target: first those the unconstrained step
   violates, then, after each solve, those the rows' contact forces leave violated (their
   linearised gaps need no solve: every row's response ``V^r`` is known at every node;
   :func:`_add_violated`). A candidate left out would carry ``lam = 0``, so the LCP over the
   rows has the solution of the LCP over every candidate, at one back-substitution per row
   instead of per candidate (measured at the paper's point: 22 candidates and 3 rows per step
   on average).
   Among pillars with corners (polygons) the segments are candidates too: physics.md 4a
   constrains nodes only, and a straight segment between two outside nodes can then lie across
   a sharp convex corner (by up to about half its length), which hooks the filament on the
   tip. A segment with a convex corner within ``search_radius`` across it
   (:func:`fiber.contact.geometry.segment_gaps`: ``h`` the distance of the segment's line from
   the corner along its normal ``p``, which lies in the corner's normal cone, so the half-plane
   ``p . (x - v) >= delta`` is outside the pillar) gets a row on its point at the corner's foot
   ``(1 - s) x_j + s x_{j+1}``, whose velocity and unit response are the two nodes' shared as
   ``(1 - s, s)``; the LCP below is unchanged. A segment that crosses a pillar's side within
   its length (an exact test for any polygon, :func:`flow.obstacle_kernels.segment_corner`)
   counts as a gap below zero: the step is repaired, or rejected, as for a node inside. On
   smooth pillars segments are left to the sagitta bound (``ds^2 / (8 R)``) and nothing of
   this runs.
3. Contact forces ``f = sum_r lam_r p_r e_{i_r}`` (``lam >= 0``): nodal velocities
   ``V = V0 + sum_r lam_r V^r``, ``V^r`` the constrained-chain response to a unit force ``p_r``
   on node ``i_r`` (one back-substitution with the same factors). With the Delassus matrix
   ``W_rs = p_r . V^s_{i_r}`` (``p^T J P^{-1} J^T p``, symmetric positive definite) the
   complementarity conditions ``h_r + dt p_r . V_{i_r} >= delta_r``, ``lam_r >= 0``,
   ``lam_r (h_r + dt p_r . V_{i_r} - delta_r) = 0`` are the LCP
   ``w = b + dt W lam >= 0, lam >= 0, lam . w = 0`` with ``b_r = h_r + dt p_r . V0_{i_r} -
   delta_r``, solved exactly by principal pivoting (Murty's least-index rule, finite for a
   P-matrix; :func:`solve_lcp`). This is the projection of the whole step onto the linearised
   admissible set in the metric ``P`` (the Brownian step's inverse covariance), so with noise
   it discretises reflected diffusion (Yan, Zhang & Shelley, J. Chem. Phys. 150, 064109, 2019).
   With ``reflect`` the correction is doubled (:func:`_reflect`): the step's overshoot is
   mirrored instead of projected onto the boundary (symmetric reflection, Bossy, Gobet & Talay
   2004): projection puts an atom of probability on the wall and has weak order 1/2 there,
   which the equilibrium-among-pillars validation measures as an excess of near-wall states.
4. ``q = q0 + dt (r0 + J^+ sum_r lam_r V^r)`` (angles updated exactly, so nodes move on arcs).
   The arcs and a non-convex surface make the true gap differ from the linearised one at
   second order; where a node ends at ``g < delta / 2`` the step is *repaired*: a node with a
   row on the same pillar gets its target raised by the shortfall ``delta - g``, any other
   gets a new row (supporting line of the pillar it entered), and the LCP is solved again with
   the same factors (up to :data:`MAX_REPAIRS` times). A step still leaving a node at
   ``g <= 0`` is rejected by the caller (:mod:`fiber.contact.loop`) and retried with a
   smaller ``dt``; every repair and rejection is counted with its cause.

Schemes (``[obstacles] scheme``, :class:`fiber.contact.params.ObstacleParams`): ``projection``
(the above), ``reflection`` (the correction doubled, :func:`_reflect`) and ``hold``
(:func:`_hold_verdict`: a trial that ends inside only because of its noise is held, the
Metropolis step whose acceptance is the admissible set's indicator; exact for the restricted
Gibbs measure at any ``dt``, used without flow). Measured against the exact sampler
(:mod:`validation.contact_equilibrium`): projection over-weights the wall and converges slowly
in ``dt`` (grid modes that ``dt`` does not resolve are redrawn each step and the redraws that
would enter are put on the wall), reflection under-weights it, hold agrees.

Without a node within ``search_radius`` and without a node ending inside, nothing of 2-4 runs
and the step is :func:`fiber.kernels.step` bit for bit.

Non-local hydrodynamics (``[filament] hydrodynamics = "nonlocal"``,
:func:`hard_step_nonlocal`): step 1 is :func:`fiber.nonlocal_step.rate_nonlocal`, whose
mobility is dense, so the unit responses are columns of the response ``J P^{-1} J^T`` it
returns; steps 2-4 (:func:`resolve`) are shared.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flow.obstacle_kernels import SHAPE_POLYGON

from .. import kernels as fk
from .. import nonlocal_step as nls
from .geometry import node_gaps, node_positions, segment_gaps

#: Contact rows one member can hold per node (a node between two pillars has two, and the
#: segment after it one at a corner).
ROWS_PER_NODE = 3
#: Repair passes of one step before it is left to the caller's reject-and-retry.
MAX_REPAIRS = 4
#: LCP outcome codes.
LCP_OK, LCP_FAILED = 0, 1
#: Verdicts of the ``hold`` scheme on an unconstrained trial (:func:`_hold_verdict`).
TRIAL_ADMISSIBLE, HOLD, CONTACT = 0, 1, 2
#: A row on the same pillar: normals within this cosine.
SAME_PILLAR_COS = 0.9


@njit(cache=True)
def unit_response(ab, rhs, i, px, py, s, n, out, dense=False):
    """Nodal velocities ``out (n, 2)`` of the chain under a unit force ``(px, py)`` at the
    point ``(1 - s) x_i + s x_{i+1}`` (``s = 0``: on node ``i``; the force is shared as
    ``(1 - s, s)`` by the segment's nodes), scaled units, from the factors in ``ab``;
    ``dense``: ``ab`` is the response matrix ``J P^-1 J^T (2N, 2N)`` itself (the non-local
    step, :func:`hard_step_nonlocal`)."""
    if dense:
        for k in range(n):
            out[k, 0] = ab[2 * k, 2 * i] * px + ab[2 * k, 2 * i + 1] * py
            out[k, 1] = ab[2 * k + 1, 2 * i] * px + ab[2 * k + 1, 2 * i + 1] * py
            if s != 0.0:
                ux = ab[2 * k, 2 * i + 2] * px + ab[2 * k, 2 * i + 3] * py
                uy = ab[2 * k + 1, 2 * i + 2] * px + ab[2 * k + 1, 2 * i + 3] * py
                out[k, 0] += s * (ux - out[k, 0])
                out[k, 1] += s * (uy - out[k, 1])
        return
    rhs[:] = 0.0
    rhs[3 * i], rhs[3 * i + 1] = (1.0 - s) * px, (1.0 - s) * py
    if s != 0.0:
        rhs[3 * i + 3], rhs[3 * i + 4] = s * px, s * py
    fk.band_back(ab, rhs, fk.BAND)
    for k in range(n):
        out[k, 0], out[k, 1] = rhs[3 * k], rhs[3 * k + 1]


@njit(cache=True)
def _cholesky_solve(a, b, m, out):
    """Solve ``a[:m, :m] out = b[:m]`` (SPD) in place of a copy; ``False`` if not SPD."""
    L = np.zeros((m, m))
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 1e-300:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, m):
            t = a[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    for i in range(m):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * out[k]
        out[i] = t / L[i, i]
    for i in range(m - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, m):
            t -= L[k, i] * out[k]
        out[i] = t / L[i, i]
    return True


@njit(cache=True)
def solve_lcp(M, b, k, lam, max_iter):
    """Solve ``w = b + M lam >= 0, lam >= 0, lam . w = 0`` for the first ``k`` rows.

    Principal pivoting with Murty's least-index rule (finite for P-matrices; ``M`` here is
    ``dt W``, symmetric positive definite), started from the rows with ``b < 0``. The final
    active set is solved exactly, so ``w = 0`` there to round-off. Returns ``LCP_OK`` or
    ``LCP_FAILED`` (no convergence or a singular active block).
    """
    active = np.zeros(k, dtype=np.bool_)
    idx = np.empty(k, dtype=np.int64)
    sub = np.empty((k, k))
    rhs = np.empty(k)
    sol = np.empty(k)
    scale = 0.0
    for r in range(k):
        active[r] = b[r] < 0.0
        scale = max(scale, abs(b[r]))
    tol = 1e-12 * scale
    for _ in range(max_iter):
        m = 0
        for r in range(k):
            if active[r]:
                idx[m] = r
                m += 1
        for u in range(m):
            rhs[u] = -b[idx[u]]
            for v in range(m):
                sub[u, v] = M[idx[u], idx[v]]
        lam[:k] = 0.0
        if m > 0:
            if not _cholesky_solve(sub, rhs, m, sol):
                return LCP_FAILED
            for u in range(m):
                lam[idx[u]] = sol[u]
        flip = -1
        for r in range(k):
            if active[r]:
                if lam[r] < 0.0:
                    flip = r
                    break
            else:
                wr = b[r]
                for u in range(m):
                    wr += M[r, idx[u]] * lam[idx[u]]
                if wr < -tol:
                    flip = r
                    break
        if flip < 0:
            return LCP_OK
        active[flip] = not active[flip]
    return LCP_FAILED


@njit(cache=True)
def _along(A, i, s, px, py):
    """``p . ((1 - s) A_i + s A_{i+1})``: the normal component of the velocities ``A (n, 2)``
    at a row's point (``s = 0``: node ``i``)."""
    vx, vy = A[i, 0], A[i, 1]
    if s != 0.0:
        vx += s * (A[i + 1, 0] - vx)
        vy += s * (A[i + 1, 1] - vy)
    return px * vx + py * vy


@njit(cache=True)
def _add_row(i, px, py, s, h, ri, rp, rh, rt, delta, k, ab, rhs, n, V, W, dense):
    """Append row ``k`` (point ``(1 - s) x_i + s x_{i+1}``: node ``i`` for ``s = 0``, else a
    segment's point at a corner; normal, gap ``h``, target ``delta``) with its response and
    its Delassus entries; returns ``k + 1`` (unchanged when the row capacity is full)."""
    if k >= ri.shape[0]:
        return k
    ri[k], rp[k, 0], rp[k, 1], rp[k, 2], rh[k], rt[k] = i, px, py, s, h, delta
    unit_response(ab, rhs, i, px, py, s, n, V[k], dense)
    for r in range(k + 1):
        wv = _along(V[k], ri[r], rp[r, 2], rp[r, 0], rp[r, 1])
        W[r, k] = wv
        W[k, r] = wv
    return k + 1


@njit(cache=True)
def _add_violated(g, p, radius, delta, dt, v0, lam, k, V, crow, scale, ri, rp, rh, rt, ab, rhs,
                  n, W, add, dense):
    """Rows for the candidates without one (``g < radius``, ``crow = -1``) whose linearised gap
    ``g + dt p . (V0 + scale sum_r lam_r V^r)`` falls below ``delta`` (``add``: append them;
    else only count them). Returns the row count with them. Rows of the candidates the step
    leaves admissible would carry ``lam = 0``: leaving them out changes nothing but the cost
    (one back-substitution per row), so the LCP is the one over every candidate."""
    k0 = k
    for i in range(n):
        if crow[i] != -1 or not g[i] < radius:
            continue
        vx, vy = v0[i, 0], v0[i, 1]
        for r in range(k0):
            if lam[r] != 0.0:
                vx += scale * lam[r] * V[r, i, 0]
                vy += scale * lam[r] * V[r, i, 1]
        if g[i] + dt * (p[i, 0] * vx + p[i, 1] * vy) < delta:
            if not add:
                k += 1
                continue
            kk = _add_row(i, p[i, 0], p[i, 1], 0.0, g[i], ri, rp, rh, rt, delta, k, ab, rhs, n,
                          V, W, dense)
            crow[i] = kk - 1 if kk > k else -2  # -2: no room left for its row
            k = kk
    return k


@njit(cache=True)
def _add_violated_segments(sw, srow, radius, delta, dt, v0, lam, k, V, scale, ri, rp, rh, rt,
                           ab, rhs, n, W, add, dense):
    """:func:`_add_violated` for the segments' corner candidates (``sw[j, 0] < radius``,
    ``srow[j] = -1``; gap ``sw[j, 0]``, normal ``sw[j, 1:3]``, foot ``sw[j, 3]``): a row on
    the segment's point at the corner's foot."""
    k0 = k
    for j in range(n - 1):
        if srow[j] != -1 or not sw[j, 0] < radius:
            continue
        px, py, s = sw[j, 1], sw[j, 2], sw[j, 3]
        vn = _along(v0, j, s, px, py)
        for r in range(k0):
            if lam[r] != 0.0:
                vn += scale * lam[r] * _along(V[r], j, s, px, py)
        if sw[j, 0] + dt * vn < delta:
            if not add:
                k += 1
                continue
            kk = _add_row(j, px, py, s, sw[j, 0], ri, rp, rh, rt, delta, k, ab, rhs, n, V, W,
                          dense)
            srow[j] = kk - 1 if kk > k else -2
            k = kk
    return k


@njit(cache=True)
def filament_gap(okind, oparams, periods, reach, radius, x, g, p, sw):
    """Smallest gap of the filament with nodes ``x``: of its nodes (gaps ``g`` and normals
    ``p`` filled) and, among pillars with corners, of its segments at the corners
    (:func:`fiber.contact.geometry.segment_gaps` into ``sw[:, 0:4]``: gap, normal, foot)."""
    gmin = node_gaps(okind, oparams, periods, reach, x, g, p)
    if okind != SHAPE_POLYGON:  # no corners: nodes only (``sw`` may be a dummy)
        return gmin
    gs = segment_gaps(okind, oparams, periods, reach, radius, x, g, sw[:, 0], sw[:, 1:3],
                      sw[:, 3])
    return gmin if math.isnan(gmin) else min(gmin, gs)


@njit(cache=True)
def _apply(q, keep, rate, lam, k, V, dt, cs, sn, ds, dV):
    """``q = keep + dt (rate + J^+ sum_r lam_r V^r)``; ``dV`` (n, 2) work."""
    n = dV.shape[0]
    dV[:, :] = 0.0
    for r in range(k):
        if lam[r] != 0.0:
            for i in range(n):
                dV[i, 0] += lam[r] * V[r, i, 0]
                dV[i, 1] += lam[r] * V[r, i, 1]
    q[0] = keep[0] + dt * (rate[0] + dV[0, 0])
    q[1] = keep[1] + dt * (rate[1] + dV[0, 1])
    for j in range(n - 1):
        dth = (-sn[j] * (dV[j + 1, 0] - dV[j, 0]) + cs[j] * (dV[j + 1, 1] - dV[j, 1])) / ds
        q[2 + j] = keep[2 + j] + dt * (rate[2 + j] + dth)


@njit(cache=True)
def _hold_verdict(q, keep, z, par, flags, fkind, data, okind, oparams, periods, reach, radius, w,
                  ab, rhs, gnoise, rate_n, rate, xn, gn, pn, sw):
    """The ``hold`` scheme's verdict on the unconstrained trial ``q``: ``TRIAL_ADMISSIBLE``
    (every node outside; nodes, gaps and normals of ``q`` in ``xn``, ``gn``, ``pn``), ``HOLD``
    (a node inside, but not without the step's noise: the penetration is the noise's, and the
    step is held) or ``CONTACT`` (the deterministic part penetrates: contact forces).

    Holding (Metropolis with the indicator of the admissible set as the acceptance) keeps the
    restricted Gibbs measure exactly for a step that is reversible with respect to the free one,
    as the theta-method with its bending noise is for a frozen mobility
    (``P^{-1} R A^{-1} = A^{-1} - dt P^{-1}`` is symmetric), whatever ``dt`` and however many
    grid modes ``dt`` leaves unresolved; projecting or mirroring a redraw of those modes instead
    puts too much or too little weight on the wall. A trial whose deterministic part (flow,
    bending, tension, drift) penetrates is left to the contact forces (a pressed filament
    slides). Frames of ``keep`` in ``w``, factors in ``ab``. Admissible: every node outside
    and no segment across a corner (:func:`filament_gap`; ``sw (N, 4)`` work).
    """
    ds = par[1]
    ns = q.shape[0] - 2
    node_positions(q, ds, xn)
    if filament_gap(okind, oparams, periods, reach, radius, xn, gn, pn, sw) > 0.0:
        return TRIAL_ADMISSIBLE
    gnoise[:] = 0.0
    fk._load(keep, z, par, flags, fkind, data, w, gnoise, False, True)
    fk.add_bending_noise(z, par, ns, gnoise)
    fk._solve_rate(keep, gnoise, par, w, ab, rhs, rate_n, False)
    dt = par[4]
    for k in range(q.shape[0]):
        rate_n[k] = keep[k] + dt * (rate[k] - rate_n[k])
    node_positions(rate_n, ds, xn)
    return HOLD if filament_gap(okind, oparams, periods, reach, radius, xn, gn, pn, sw) > 0.0 \
        else CONTACT


@njit(cache=True)
def _reflect(M, b, k, lam):
    """``lam -> 2 lam`` (the mirror image of the unconstrained step in the admissible set's
    linearised boundary, metric ``P``) when that leaves every row admissible; else keep the
    projection (a corner where the mirror image would cross another row)."""
    scale = 0.0
    for r in range(k):
        scale = max(scale, abs(b[r]))
    for r in range(k):
        wr = b[r]
        for s in range(k):
            wr += 2.0 * M[r, s] * lam[s]
        if wr < -1e-12 * scale:
            return
    for r in range(k):
        lam[r] *= 2.0


@njit(cache=True)
def hard_step(q, keep, z, par, flags, fkind, data, okind, oparams, periods, reach, delta, radius,
              w, ab, rhs, gw, rate, x, g, p, xn, gn, pn, ri, rp, rh, rt, V, W, M, b, lam, dV, v0,
              reflect=False, hold=False):
    """One attempted hard-contact step of ``q`` in place (``keep``: copy of ``q``; ``x``, ``g``,
    ``p``: nodes, gaps, normals of ``keep``).

    Returns ``(gmin, rows, active, repairs, lcp, held, err)``: the smallest gap of the result (nodes
    ``xn``, gaps ``gn``, normals ``pn``; ``nan`` if not finite), the contact rows used, those
    with ``lam > 0``, the repair passes, and ``LCP_OK``/``LCP_FAILED``. ``lam[:rows]`` holds
    the multipliers (scaled force units); ``held``: the step was held (``hold``, see
    :func:`_hold_verdict`; ``q`` is then ``keep``); ``err``: the flow term's error estimate
    (:func:`fiber.kernels.step`; 0 for the Euler term). Row work (``R = ROWS_PER_NODE * N``):
    ``ri (R,)``, ``rp (R, 3)`` (normal, and the weight ``s`` of node ``ri + 1`` in a
    segment row's point; 0 for a node row), ``rh``, ``rt``, ``b``, ``lam (R,)``, ``V (R, N, 2)``, ``W``,
    ``M (R, R)``; ``dV``, ``v0 (N, 2)``; ``gw`` at least ``(6, N + 1)``.
    """
    err = fk.step(q, z, par, flags, fkind, data, w, ab, rhs, gw[:4], rate)
    if hold:
        sw = np.empty((x.shape[0] if okind == SHAPE_POLYGON else 1, 4))
        verdict = _hold_verdict(q, keep, z, par, flags, fkind, data, okind, oparams, periods, reach,
                                radius, w, ab, rhs, gw[4], gw[5], rate, xn, gn, pn, sw)
        if verdict != CONTACT:
            return _no_contact(q, keep, verdict, x, g, p, xn, gn, pn, err)
    gmin, k, active, repairs, status = resolve(
        q, keep, rate, w[fk._CS], w[fk._SN], par, okind, oparams, periods, reach, delta, radius,
        ab, rhs, False, x, g, p, xn, gn, pn, ri, rp, rh, rt, V, W, M, b, lam, dV, v0, reflect)
    return gmin, k, active, repairs, status, False, err


@njit(cache=True)
def _no_contact(q, keep, verdict, x, g, p, xn, gn, pn, err):
    """``hard_step``'s outputs for a trial admitted or held by the ``hold`` scheme (a held
    trial returns ``q`` to ``keep``)."""
    if verdict == TRIAL_ADMISSIBLE:
        return gn.min(), 0, 0, 0, LCP_OK, False, err
    q[:] = keep
    xn[:, :] = x
    gn[:] = g
    pn[:, :] = p
    return g.min(), 0, 0, 0, LCP_OK, True, err


@njit(cache=True)
def hard_step_nonlocal(q, keep, z, zr, par, flags, fkind, data, gauss, okind, oparams, periods,
                       reach, delta, radius, R, rhs, rate, rate_n, x, g, p, xn, gn, pn, ri, rp,
                       rh, rt, V, W, M, b, lam, dV, v0, reflect=False, hold=False):
    """:func:`hard_step` with the non-local step (:func:`fiber.nonlocal_step.rate_nonlocal`):
    the same rows, LCP and repairs (:func:`resolve`), with the unit responses read from the
    dense response ``R = J P^-1 J^T (2N, 2N)`` of the start instead of back-substitutions.
    ``zr (N - 1)``: the drift's normals; ``gauss``: the operator's four Gauss arrays
    ``(gxf, gwf, gxn, gwn)``; ``rate_n (N + 1)`` work. Same returns; a mobility that is not
    positive definite returns ``gmin = nan`` (a rejection)."""
    ok, err = nls.rate_nonlocal(keep, z, zr, par, flags, fkind, data, gauss[0], gauss[1],
                                gauss[2], gauss[3], rate, rate_n, R)
    if not ok:
        q[:] = keep
        return np.nan, 0, 0, 0, LCP_OK, False, err
    dt = par[4]
    for k in range(q.shape[0]):
        q[k] = keep[k] + dt * rate[k]
    if hold:
        verdict = TRIAL_ADMISSIBLE
        sw = np.empty((x.shape[0] if okind == SHAPE_POLYGON else 1, 4))
        node_positions(q, par[1], xn)
        if not filament_gap(okind, oparams, periods, reach, radius, xn, gn, pn, sw) > 0.0:
            # the deterministic part alone (the noise's rate taken out): held if admissible
            for k in range(q.shape[0]):
                rate_n[k] = keep[k] + dt * (rate[k] - rate_n[k])
            node_positions(rate_n, par[1], xn)
            verdict = HOLD if filament_gap(okind, oparams, periods, reach, radius, xn, gn, pn,
                                           sw) > 0.0 else CONTACT
        if verdict != CONTACT:
            return _no_contact(q, keep, verdict, x, g, p, xn, gn, pn, err)
    ns = q.shape[0] - 2
    cs, sn, tx, ty = np.empty(ns), np.empty(ns), np.empty(ns + 1), np.empty(ns + 1)
    fk.node_frames(keep[2:], cs, sn, tx, ty)                  # the frames of keep
    gmin, k, active, repairs, status = resolve(
        q, keep, rate, cs, sn, par, okind, oparams, periods, reach, delta, radius, R, rhs, True,
        x, g, p, xn, gn, pn, ri, rp, rh, rt, V, W, M, b, lam, dV, v0, reflect)
    return gmin, k, active, repairs, status, False, err


@njit(cache=True)
def resolve(q, keep, rate, cs, sn, par, okind, oparams, periods, reach, delta, radius, ab, rhs,
            dense, x, g, p, xn, gn, pn, ri, rp, rh, rt, V, W, M, b, lam, dV, v0, reflect):
    """Steps 2-4 of the module docstring for the unconstrained rate ``rate`` from ``keep``
    (frames ``cs``, ``sn`` of ``keep``; unit responses from ``ab``, banded factors or, with
    ``dense``, the response matrix): rows, LCP, ``q``, repairs. Returns ``(gmin, rows,
    active, repairs, lcp)``; ``gmin`` is :func:`filament_gap` of the result (nodes, and
    segments at corners).

    Among pillars with corners the segments' corner candidates of ``keep``
    (:func:`fiber.contact.geometry.segment_gaps`) enter like the nodes': a row on the point of
    the segment at the corner's foot, its response the segment's nodes' shared as ``(1 - s,
    s)``; a result whose segment lies across a corner is repaired the same way."""
    ds, dt = par[1], par[4]
    n = x.shape[0]
    vx, vy = rate[0], rate[1]  # nodal velocities of the unconstrained step, V0 = J rate
    for i in range(n):
        if i > 0:
            vx -= ds * rate[1 + i] * sn[i - 1]
            vy += ds * rate[1 + i] * cs[i - 1]
        v0[i, 0], v0[i, 1] = vx, vy
    # segments' corner candidates of keep (columns 0-3) and of the result (4-7); none (and no
    # work beyond a dummy) without corners
    corners = okind == SHAPE_POLYGON
    sw = np.empty((n if corners else 1, 8))
    srow = np.full(n if corners else 1, -1, dtype=np.int64)
    if corners:
        segment_gaps(okind, oparams, periods, reach, radius, x, g, sw[:, 0], sw[:, 1:3],
                     sw[:, 3])
    # candidates: nodes within the search radius; a candidate is made a row only when the
    # step would violate it: the first pass of _add_violated (no rows, lam = 0) takes those
    # the unconstrained step violates, later passes those the rows' forces leave violated
    crow = np.full(n, -1, dtype=np.int64)
    k = 0
    repairs, status, solved = 0, LCP_OK, False
    lam[:] = 0.0
    while True:
        while True:  # rows for the candidates the current contact forces leave violated
            if k > 0:
                for r in range(k):
                    b[r] = rh[r] + dt * _along(v0, ri[r], rp[r, 2], rp[r, 0], rp[r, 1]) - rt[r]
                    for s in range(k):
                        M[r, s] = dt * W[r, s]
                status = solve_lcp(M, b, k, lam, 50 + 10 * k)
                if status != LCP_OK:
                    return np.nan, k, 0, repairs, status
            k_new = _add_violated(g, p, radius, delta, dt, v0, lam, k, V, crow, 1.0, ri, rp,
                                  rh, rt, ab, rhs, n, W, True, dense)
            if corners:
                k_new = _add_violated_segments(sw, srow, radius, delta, dt, v0, lam, k_new, V,
                                               1.0, ri, rp, rh, rt, ab, rhs, n, W, True, dense)
            if k_new == k:
                break
            k = k_new
        if k > 0:
            if reflect:
                _reflect(M, b, k, lam)
                more = _add_violated(g, p, radius, delta, dt, v0, lam, k, V, crow, 2.0, ri, rp,
                                     rh, rt, ab, rhs, n, W, False, dense)
                if corners:
                    more = _add_violated_segments(sw, srow, radius, delta, dt, v0, lam, more, V,
                                                  2.0, ri, rp, rh, rt, ab, rhs, n, W, False,
                                                  dense)
                if more > k:
                    for r in range(k):  # the mirror image crosses a candidate: project
                        lam[r] *= 0.5
            _apply(q, keep, rate, lam, k, V, dt, cs, sn, ds, dV)
            solved = True
        for j in range(q.shape[0]):
            if not math.isfinite(q[j]):
                return np.nan, k, 0, repairs, status
        node_positions(q, ds, xn)
        gmin = filament_gap(okind, oparams, periods, reach, radius, xn, gn, pn, sw[:, 4:])
        if gmin >= 0.5 * delta or repairs >= MAX_REPAIRS:
            break
        repairs += 1
        for i in range(n):
            if gn[i] >= 0.5 * delta:
                continue
            hit = -1
            for r in range(k):
                if (ri[r] == i and rp[r, 2] == 0.0
                        and rp[r, 0] * pn[i, 0] + rp[r, 1] * pn[i, 1] > SAME_PILLAR_COS):
                    hit = r
            if hit >= 0:
                rt[hit] += delta - gn[i]
            elif (crow[i] == -1 and g[i] < radius
                  and p[i, 0] * pn[i, 0] + p[i, 1] * pn[i, 1] > SAME_PILLAR_COS):
                # the candidate row of this pillar, left out so far, with the raised target
                k = _add_row(i, p[i, 0], p[i, 1], 0.0, g[i], ri, rp, rh, rt,
                             2.0 * delta - gn[i], k, ab, rhs, n, V, W, dense)
                crow[i] = k - 1
            else:  # supporting line of the pillar entered, as seen from the old position
                h = gn[i] + pn[i, 0] * (x[i, 0] - xn[i, 0]) + pn[i, 1] * (x[i, 1] - xn[i, 1])
                k = _add_row(i, pn[i, 0], pn[i, 1], 0.0, h, ri, rp, rh, rt, delta, k, ab, rhs,
                             n, V, W, dense)
        if corners:
            k = _repair_segments(sw, srow, x, xn, gn, radius, delta, k, ri, rp, rh, rt, ab, rhs,
                                 n, V, W, dense)
    active = 0
    if solved:
        for r in range(k):
            if lam[r] > 0.0:
                active += 1
    return gmin, k, active, repairs, status


@njit(cache=True)
def _repair_segments(sw, srow, x, xn, gn, radius, delta, k, ri, rp, rh, rt, ab, rhs, n, V, W,
                     dense):
    """The repair of :func:`resolve` for segments the result leaves short of a corner
    (``sw[j, 4] < delta / 2``) with both nodes outside (a node inside is repaired first: the
    segment's corner gap means nothing then). The segment's row on that corner gets its
    target raised by the shortfall; a candidate of ``keep`` left out so far gets its row with
    the raised target; otherwise a new row on the corner (the result's normal and foot) with
    the gap as seen from ``keep``: along the normal where ``keep``'s segment lay on the
    outside of the corner, else (the corner lay beyond the segment's end, and came under it
    in the step) its distance from ``keep``'s segment. Returns the row count."""
    for j in range(n - 1):
        hn = sw[j, 4]
        if not hn < 0.5 * delta or gn[j] < 0.5 * delta or gn[j + 1] < 0.5 * delta:
            continue
        nx, ny, s = sw[j, 5], sw[j, 6], sw[j, 7]
        hit = -1
        for r in range(k):
            if (ri[r] == j and rp[r, 2] != 0.0
                    and rp[r, 0] * nx + rp[r, 1] * ny > SAME_PILLAR_COS):
                hit = r
        if hit >= 0:
            rt[hit] += delta - hn
        elif (srow[j] == -1 and sw[j, 0] < radius
              and sw[j, 1] * nx + sw[j, 2] * ny > SAME_PILLAR_COS):
            k = _add_row(j, sw[j, 1], sw[j, 2], sw[j, 3], sw[j, 0], ri, rp, rh, rt,
                         2.0 * delta - hn, k, ab, rhs, n, V, W, dense)
            srow[j] = k - 1
        else:
            # the corner: the foot of the result's point, hn behind it along the normal
            vx = (1.0 - s) * xn[j, 0] + s * xn[j + 1, 0] - hn * nx
            vy = (1.0 - s) * xn[j, 1] + s * xn[j + 1, 1] - hn * ny
            px = (1.0 - s) * x[j, 0] + s * x[j + 1, 0]
            py = (1.0 - s) * x[j, 1] + s * x[j + 1, 1]
            h = nx * (px - vx) + ny * (py - vy)
            if h < 0.0:
                ex, ey = x[j + 1, 0] - x[j, 0], x[j + 1, 1] - x[j, 1]
                t = ((vx - x[j, 0]) * ex + (vy - x[j, 1]) * ey) / (ex * ex + ey * ey)
                t = min(1.0, max(0.0, t))
                h = math.hypot(x[j, 0] + t * ex - vx, x[j, 1] + t * ey - vy)
            k = _add_row(j, nx, ny, s, h, ri, rp, rh, rt, delta, k, ab, rhs, n, V, W, dense)
    return k
