"""Adaptive ensemble loop among pillars (numba): per-member ``dt``, reject and retry.

:func:`advance_contact` runs each member for a span of simulated time with its own step size
(``shrink`` after a rejection, ``grow`` after an acceptance at the full step, capped at
``dt_max``; the last step is clipped to end on the span), each attempt made by the scene's
rule: ``RULE_HARD`` (:func:`fiber.contact.hard.hard_step`, the reference) or ``RULE_EVANS``
(:func:`fiber.contact.evans_step.evans_step`, the paper's rule). Member ``m``'s attempt ``k``
draws the normals of counter ``counters[m] + k`` of its own stream, so results per member do
not depend on the ensemble size, the thread count or other members' rejections.

A step is accepted when every node ends outside every pillar (gap ``g > 0``; with the paper's
rule also within its push and approach limits). Every rejection is counted with its cause, and
the hard rule's repair passes (:mod:`fiber.contact.hard`) are counted too.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from flow.obstacle_kernels import SHAPE_POLYGON

from .. import batched as fb
from .. import kernels as fk
from ..nonlocal_step import RFD_OFFSET
from ..rng import fill_normals, stream_key
from . import hard
from .evans_step import N_GW_ROWS, approach_ok, evans_step, explicit_penetrates
from .geometry import node_gaps, node_positions

#: Columns of the per-member statistics array.
#: ``S_T_CONTACT``: simulated time of accepted steps that end in contact (``g < eps_c``);
#: ``S_EPISODES``, ``S_EPISODE_TIME``: completed contact episodes (runs of accepted steps ending
#: in contact) and their summed duration; ``S_EP_START``: clock (``S_TIME``) when the current
#: episode began, -1 out of contact.
S_ACCEPTED, S_REJECTED, S_REJ_IMPLICIT, S_TIME, S_MIN_GAP, S_PENETRATING, S_IN_CONTACT, \
    S_MIN_DT, S_REJ_NONFINITE, S_REJ_PUSH, S_REJ_APPROACH, S_T_CONTACT, S_EPISODES, \
    S_EPISODE_TIME, S_EP_START = range(15)
#: Hard rule: ``S_REPAIRS`` repair passes, ``S_REPAIRED`` accepted steps that needed one,
#: ``S_ACTIVE`` active contacts summed over accepted steps, ``S_ACTIVE_STEPS`` accepted steps
#: with one, ``S_REJ_LCP`` attempts whose LCP failed, ``S_MAX_ROWS`` most contact rows in a step.
#: ``S_HELD``: accepted steps held by the ``hold`` scheme
#: (:func:`fiber.contact.hard._hold_verdict`).
#: ``S_REJ_INSIDE``: attempts rejected with a node still inside after the repairs.
#: ``S_REJ_FLOW``: attempts rejected for a flow error estimate above ``REJECT_FLOW`` times the
#: tolerance (``flow_tolerance > 0``).
S_REPAIRS, S_REPAIRED, S_ACTIVE, S_ACTIVE_STEPS, S_REJ_LCP, S_MAX_ROWS, S_HELD, \
    S_REJ_INSIDE, S_REJ_FLOW = range(15, 24)
N_STATS = 24
#: Contact-episode durations: bins of log10(duration / tau) from EP_LO to EP_HI.
EP_LO, EP_HI, N_EP_BINS = -9.0, 0.0, 54
#: Per-accepted-step minimum gap histogram: bins of log10(g / a) from GAP_LO to GAP_HI.
GAP_LO, GAP_HI, N_GAP_BINS = -8.0, 0.0, 64
#: Attempts and rejections binned by log2(dt_max / dt).
N_DT_BINS = 48
#: Entries of the control array ``ctl``.
C_EPS, C_M, C_DT_MAX, C_SHRINK, C_GROW, C_DT_MIN, C_PUSH, C_RULE, C_DELTA, C_RADIUS, \
    C_REFLECT, C_HOLD, C_FLOW_TOL = range(13)
N_CTL = 13
#: Flow-error step control (``ctl[C_FLOW_TOL] > 0``): the next step is ``dt * SAFETY *
#: sqrt(tol / err)`` (the estimate is the Euler step's local error, ``O(dt^2)``), within
#: ``[FLOW_SHRINK_MIN, grow]`` times ``dt`` and at most ``dt_max``; an attempt whose estimate
#: exceeds ``REJECT_FLOW`` times the tolerance is rejected and retried at that smaller step.
SAFETY, FLOW_SHRINK_MIN, REJECT_FLOW = 0.9, 0.2, 3.0
#: Values of ``ctl[C_RULE]``.
RULE_EVANS, RULE_HARD = 0, 1


@njit(cache=True)
def _record_episode(st, eh, gmin, dt, eps_c):
    """Contact time and episodes after an accepted step of ``dt`` ending at gap ``gmin``."""
    if gmin < eps_c:
        st[S_T_CONTACT] += dt
        if st[S_EP_START] < 0.0:
            st[S_EP_START] = st[S_TIME] - dt
    elif st[S_EP_START] >= 0.0:
        d = st[S_TIME] - dt - st[S_EP_START]
        st[S_EPISODES] += 1
        st[S_EPISODE_TIME] += d
        st[S_EP_START] = -1.0
        lg = math.log10(d) if d > 0.0 else EP_LO
        b = int((lg - EP_LO) / (EP_HI - EP_LO) * N_EP_BINS)
        eh[min(max(b, 0), N_EP_BINS - 1)] += 1


@njit(cache=True)
def _record_accept(st, gh, eh, gmin, dt, eps_c, clipped):
    st[S_ACCEPTED] += 1
    st[S_TIME] += dt
    _record_episode(st, eh, gmin, dt, eps_c)
    st[S_MIN_GAP] = min(st[S_MIN_GAP], gmin)
    if not clipped:  # a step clipped to end a span is not the controller's choice
        st[S_MIN_DT] = min(st[S_MIN_DT], dt)
    if gmin <= 0.0:
        st[S_PENETRATING] += 1
    if gmin < eps_c:
        st[S_IN_CONTACT] += 1
    lg = math.log10(gmin) if gmin > 0.0 else GAP_LO
    b = int((lg - GAP_LO) / (GAP_HI - GAP_LO) * N_GAP_BINS)
    gh[min(max(b, 0), N_GAP_BINS - 1)] += 1


@njit(cache=True)
def _record_hard(st, rows, active, repairs, accepted, held):
    """Hard-rule counts of one attempt (repairs always; contacts and holds of accepted steps)."""
    st[S_REPAIRS] += repairs
    if held:
        st[S_HELD] += 1.0
    st[S_MAX_ROWS] = max(st[S_MAX_ROWS], rows)
    if accepted:
        st[S_ACTIVE] += active
        if repairs > 0:
            st[S_REPAIRED] += 1.0
        if active > 0:
            st[S_ACTIVE_STEPS] += 1.0


@njit(cache=True)
def _reject_cause(st, gmin, push, close, push_max):
    """Count a rejected attempt of the paper's rule by cause (penetration is classified by the
    caller, which needs the explicit-only displacement)."""
    if math.isnan(gmin):
        st[S_REJ_NONFINITE] += 1
        return False
    if close and push <= push_max:
        st[S_REJ_APPROACH] += 1
        return False
    if gmin > 0.0:
        st[S_REJ_PUSH] += 1
        return False
    return True


@njit(cache=True)
def _flow_factor(err, tol, grow):
    """Next step over this one: ``grow`` without a flow tolerance (``tol = 0``) or error, else
    ``SAFETY sqrt(tol / err)`` within ``[FLOW_SHRINK_MIN, grow]``."""
    if tol <= 0.0 or err <= 0.0:
        return grow
    return min(grow, max(FLOW_SHRINK_MIN, SAFETY * math.sqrt(tol / err)))


@njit(cache=True)
def _trace(trace, trace_n, m, qm):
    """Store accepted state ``qm`` of member ``m`` (when the trace has room) and count it."""
    k = trace_n[m]
    if k < trace.shape[1]:
        trace[m, k] = qm
    trace_n[m] = k + 1


@njit(cache=True)
def _node_work(n):
    """Per-member node work: positions, normals, two force arrays, the attempt's positions and
    normals, gaps before and after."""
    return (np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)),
            np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n))


@njit(cache=True)
def _row_work(cap, n):
    """Per-member contact-row work of :func:`fiber.contact.hard.resolve` for ``cap`` rows."""
    return (np.empty(cap, np.int64), np.empty((cap, 3)), np.empty(cap), np.empty(cap),
            np.empty((cap, n, 2)), np.empty((cap, cap)), np.empty((cap, cap)), np.empty(cap),
            np.zeros(cap))


@njit(cache=True)
def _starts_inside(qm, ds, okind, oparams, periods, reach, x, g, p):
    """Nodes, gaps and normals of ``qm`` into ``x``, ``g``, ``p``; whether a node is inside."""
    node_positions(qm, ds, x)
    return not node_gaps(okind, oparams, periods, reach, x, g, p) > 0.0


@njit(cache=True)
def _clip(dt, t, t_span):
    """The attempt's ``dt``: the last step ends on the span (no sliver left; a full step that
    ends on it up to round-off keeps ``dt`` exactly). Returns ``(dt, ends, clipped)``."""
    rem = t_span - t
    ends = dt >= rem - 1e-6 * dt
    clipped = ends and abs(rem - dt) > 1e-9 * dt
    return (rem if clipped else dt), ends, clipped


@njit(cache=True)
def _attempt_bin(att, dt, dt_max):
    """Count an attempt in its ``dt`` bin (``log2(dt_max / dt)``); returns the bin."""
    b = min(int(math.log2(dt_max / dt) + 1e-9), N_DT_BINS - 1)
    att[b] += 1
    return b


@njit(cache=True)
def _hard_verdict(st, gmin, rows, active, repairs, held, err, tol):
    """A hard-rule attempt: accepted (every node outside, the flow error within
    ``REJECT_FLOW`` tolerances) or not, and whether for the flow error; counted."""
    accept = gmin > 0.0
    flow_reject = accept and tol > 0.0 and err > REJECT_FLOW * tol
    accept = accept and not flow_reject
    _record_hard(st, rows, active, repairs, accept, held)
    return accept, flow_reject


@njit(cache=True)
def _hard_reject_cause(st, flow_reject, lcp, gmin):
    if flow_reject:
        st[S_REJ_FLOW] += 1
    elif lcp != hard.LCP_OK:
        st[S_REJ_LCP] += 1
    elif math.isnan(gmin):
        st[S_REJ_NONFINITE] += 1
    else:
        st[S_REJ_INSIDE] += 1


@njit(cache=True)
def _accept(st, gh, eh, gmin, dt, eps_c, clipped, ends, t, t_span, x, g, p, xn, gn, pn, trace,
            trace_n, mm, qm, dts, err, tol, grow, dt_max):
    """Book an accepted step (its nodes become the current ones, the trace, the next
    ``dt``); returns the clock after it."""
    _record_accept(st, gh, eh, gmin, dt, eps_c, clipped)
    x[:, :] = xn
    g[:] = gn
    p[:, :] = pn
    _trace(trace, trace_n, mm, qm)
    if not clipped:
        dts[mm] = min(dt * _flow_factor(err, tol, grow), dt_max)
    return t_span if ends else t + dt


@njit(cache=True, parallel=True)
def advance_contact(q, members, seed, t_span, par, flags, fkind, data, okind, oparams, periods, reach,
                    ctl, n_normals, dts, counters, stats, gap_hist, att_hist, rej_hist, ep_hist,
                    status, trace, trace_n):
    """Advance every member ``q[m]`` by simulated time ``t_span`` with reject-and-retry steps.

    ``ctl`` (:data:`N_CTL` entries): ``eps_c`` (the paper's layer, and for both rules the gap
    below which a step counts as in contact), ``m``, ``dt_max``, ``shrink``, ``grow``,
    ``dt_min``, ``push_limit`` (paper's rule), ``rule``, ``delta`` and ``search_radius`` (hard
    rule; units of ``a``), ``reflect`` (hard rule: 1 mirrors the overshoot, 0 projects) and
    ``hold`` (hard rule: 1 holds a step whose penetration is its noise's). ``n_normals``:
    normals per attempt,
    :func:`fiber.kernels.normals_per_step`; ``dts[m]`` (step size) and ``counters[m]``
    (attempts so far) carry over between calls; ``stats (M, N_STATS)``, ``gap_hist
    (M, N_GAP_BINS)``, ``att_hist``/``rej_hist (M, N_DT_BINS)``, ``ep_hist (M, N_EP_BINS)``
    (contact-episode durations) accumulate; ``stats[:, S_EP_START]`` starts at -1.
    ``status[m]``: -1 done, 1 ``dt`` fell below ``dt_min``, 2 the state penetrates at the start.
    ``trace (M, K, N + 1)``: every accepted state of this call, in order, for an independent
    re-check (:mod:`fiber.contact.audit`); ``trace_n[m]`` counts member ``m``'s accepted steps
    of the call (states beyond ``K`` are counted, not stored; ``K = 0`` traces nothing).
    :func:`advance_contact_nonlocal` is the same loop for the non-local step.
    """
    m_count, nq = q.shape
    ns = nq - 2
    n = ns + 1
    nr = 3 * n - 1
    eps_c, mexp, dt_max, shrink, grow, dt_min = ctl[0], ctl[1], ctl[2], ctl[3], ctl[4], ctl[5]
    push_max = ctl[6] * eps_c if ctl[6] > 0.0 else np.inf
    is_hard = ctl[C_RULE] == RULE_HARD
    delta, radius = ctl[C_DELTA], ctl[C_RADIUS]
    reflect, hold = ctl[C_REFLECT] != 0.0, ctl[C_HOLD] != 0.0
    tol = ctl[C_FLOW_TOL]
    for mm in prange(m_count):
        w = np.zeros((fk.N_WORK_ROWS, ns + 2))
        ab = np.zeros((nr, 2 * fk.BAND + 1))
        rhs = np.zeros(nr)
        gw = np.zeros((N_GW_ROWS, nq))
        ab0, rhs0, par0 = np.zeros((nr, 2 * fk.BAND + 1)), np.zeros(nr), np.empty_like(par)
        rate, keep = np.zeros(nq), np.empty(nq)
        z = np.zeros(n_normals)
        x, p, F, Fc, xn, pn, g, gn = _node_work(n)
        ri, rp, rh, rt, V, W, M, bb, lam = _row_work(hard.ROWS_PER_NODE * n, n)
        parm = par.copy()
        key = stream_key(seed, members[mm])
        st = stats[mm]
        status[mm] = -1
        if _starts_inside(q[mm], par[1], okind, oparams, periods, reach, x, g, p):
            status[mm] = 2
            continue
        t = 0.0
        while t < t_span:
            dt, ends, clipped = _clip(dts[mm], t, t_span)
            parm[4] = dt
            keep[:] = q[mm]
            if flags[1] != 0:
                fill_normals(key, counters[mm], z)
            counters[mm] += 1
            b = _attempt_bin(att_hist[mm], dt, dt_max)
            err, flow_reject = 0.0, False
            if is_hard:
                gmin, rows, active, repairs, lcp, held, err = hard.hard_step(
                    q[mm], keep, z, parm, flags, fkind, data, okind, oparams, periods, reach, delta,
                    radius, w, ab, rhs, gw, rate, x, g, p, xn, gn, pn, ri, rp, rh, rt, V, W, M,
                    bb, lam, F, Fc, reflect, hold)
                accept, flow_reject = _hard_verdict(st, gmin, rows, active, repairs, held, err,
                                                    tol)
                close, push = False, 0.0
            else:
                gmin, push = evans_step(q[mm], keep, z, parm, flags, fkind, data, okind, oparams,
                                        periods, reach, eps_c, mexp, w, ab, rhs, ab0, rhs0, par0,
                                        gw, rate, x, g, p, F, Fc, xn, gn, pn)
                close = push_max < np.inf and gmin > 0.0 and not approach_ok(g, gn, eps_c)
                accept = gmin > 0.0 and push <= push_max and not close
            if accept:
                t = _accept(st, gap_hist[mm], ep_hist[mm], gmin, dt, eps_c, clipped, ends, t,
                            t_span, x, g, p, xn, gn, pn, trace, trace_n, mm, q[mm], dts, err, tol,
                            grow, dt_max)
                continue
            q[mm] = keep
            rej_hist[mm, b] += 1
            st[S_REJECTED] += 1
            if is_hard:
                _hard_reject_cause(st, flow_reject, lcp, gmin)
            elif _reject_cause(st, gmin, push, close, push_max) and not explicit_penetrates(
                    keep, z, parm, flags, fkind, data, okind, oparams, periods, reach, w, ab0, rhs0,
                    par0, gw[7:], x, g, p, eps_c, mexp, F, Fc, gn, pn):
                st[S_REJ_IMPLICIT] += 1
            dts[mm] = dt * (_flow_factor(err, tol, grow) if flow_reject else shrink)
            if dts[mm] < dt_min:
                status[mm] = 1
                break


@njit(cache=True, parallel=True)
def advance_contact_nonlocal(q, members, seed, t_span, par, flags, fkind, data, okind, oparams,
                             periods, reach, ctl, n_normals, dts, counters, stats, gap_hist,
                             att_hist, rej_hist, ep_hist, status, trace, trace_n, gauss):
    """:func:`advance_contact` (hard rule) with the non-local step
    (:func:`fiber.contact.hard.hard_step_nonlocal`, the operator's Gauss arrays ``gauss``);
    the drift's normals of attempt ``k`` are counter ``RFD_OFFSET + counters[m] + k`` of the
    member's stream. A loop of its own, so that the local one does not compile the dense
    step."""
    m_count, nq = q.shape
    ns = nq - 2
    n = ns + 1
    eps_c, dt_max, shrink, grow, dt_min = ctl[0], ctl[2], ctl[3], ctl[4], ctl[5]
    delta, radius = ctl[C_DELTA], ctl[C_RADIUS]
    reflect, hold = ctl[C_REFLECT] != 0.0, ctl[C_HOLD] != 0.0
    tol = ctl[C_FLOW_TOL]
    for mm in prange(m_count):
        R, rhs = np.zeros((2 * n, 2 * n)), np.zeros(3 * n - 1)
        rate, rate_n, keep = np.zeros(nq), np.zeros(nq), np.empty(nq)
        z, zr = np.zeros(n_normals), np.zeros(ns)
        x, p, F, Fc, xn, pn, g, gn = _node_work(n)
        ri, rp, rh, rt, V, W, M, bb, lam = _row_work(hard.ROWS_PER_NODE * n, n)
        parm = par.copy()
        key = stream_key(seed, members[mm])
        st = stats[mm]
        status[mm] = -1
        if _starts_inside(q[mm], par[1], okind, oparams, periods, reach, x, g, p):
            status[mm] = 2
            continue
        t = 0.0
        while t < t_span:
            dt, ends, clipped = _clip(dts[mm], t, t_span)
            parm[4] = dt
            keep[:] = q[mm]
            if flags[1] != 0:
                fill_normals(key, counters[mm], z)
                fill_normals(key, RFD_OFFSET + counters[mm], zr)
            counters[mm] += 1
            b = _attempt_bin(att_hist[mm], dt, dt_max)
            gmin, rows, active, repairs, lcp, held, err = hard.hard_step_nonlocal(
                q[mm], keep, z, zr, parm, flags, fkind, data, gauss, okind, oparams, periods,
                reach, delta, radius, R, rhs, rate, rate_n, x, g, p, xn, gn, pn, ri, rp, rh, rt,
                V, W, M, bb, lam, F, Fc, reflect, hold)
            accept, flow_reject = _hard_verdict(st, gmin, rows, active, repairs, held, err, tol)
            if accept:
                t = _accept(st, gap_hist[mm], ep_hist[mm], gmin, dt, eps_c, clipped, ends, t,
                            t_span, x, g, p, xn, gn, pn, trace, trace_n, mm, q[mm], dts, err, tol,
                            grow, dt_max)
                continue
            q[mm] = keep
            rej_hist[mm, b] += 1
            st[S_REJECTED] += 1
            _hard_reject_cause(st, flow_reject, lcp, gmin)
            dts[mm] = dt * (_flow_factor(err, tol, grow) if flow_reject else shrink)
            if dts[mm] < dt_min:
                status[mm] = 1
                break


@njit(cache=True)
def _has_candidate(g, radius):
    """Whether a node of gaps ``g`` lies within the search radius (a contact candidate)."""
    for i in range(g.shape[0]):
        if g[i] < radius:
            return True
    return False


@njit(cache=True)
def _free_result(q, ds, okind, oparams, periods, reach, radius, xn, gn, pn, sw):
    """:func:`fiber.contact.hard.resolve` of a step from a state without a contact candidate
    (no row to add): ``(gmin, finite)``, the smallest gap of the result (``nan`` if it is not
    finite). A finite result closer than ``delta / 2`` to a pillar (or with a gap that is not
    a number) needs the repair passes of the full resolve."""
    for j in range(q.shape[0]):
        if not math.isfinite(q[j]):
            return np.nan, False
    node_positions(q, ds, xn)
    gmin = hard.filament_gap(okind, oparams, periods, reach, radius, xn, gn, pn, sw)
    return gmin, True


@njit(cache=True, parallel=True)
def advance_contact_b(q, members, seed, t_span, par, flags, fkind, data, okind, oparams,
                      periods, reach, ctl, n_normals, dts, counters, stats, gap_hist, att_hist,
                      rej_hist, ep_hist, status, trace, trace_n, lanes):
    """:func:`advance_contact` (hard rule, no ``hold``) with the unconstrained step of a batch
    of ``lanes`` members at once (:func:`fiber.batched.step_b`, each member at its own ``dt``),
    and the contact (:func:`fiber.contact.hard.resolve`) only for the members with a candidate
    node within the search radius or a result that needs repair: the others take the
    gap check alone. Each round, every member of a batch still short of ``t_span`` makes one
    attempt. Member by member, the same arithmetic as :func:`advance_contact`: the same states,
    statistics and trace, bit for bit, whatever ``lanes``."""
    m_count, nq = q.shape
    ns = nq - 2
    n = ns + 1
    nr = 3 * n - 1
    ds = par[1]
    eps_c, dt_max, shrink, grow, dt_min = ctl[0], ctl[2], ctl[3], ctl[4], ctl[5]
    delta, radius = ctl[C_DELTA], ctl[C_RADIUS]
    reflect = ctl[C_REFLECT] != 0.0
    tol = ctl[C_FLOW_TOL]
    corners = okind == SHAPE_POLYGON
    lanes = max(lanes, 1)
    n_batch = (m_count + lanes - 1) // lanes
    for bi in prange(n_batch):
        lo = bi * lanes
        nb = min(m_count, lo + lanes) - lo
        w, ab, rhs, gw, rate, z, err = fb.batch_work(nq, nb, n_normals)
        qb = np.ascontiguousarray(q[lo:lo + nb].T)
        keepb = qb.copy()
        zt = np.zeros(n_normals)
        X, G, Pn = np.empty((nb, n, 2)), np.empty((nb, n)), np.empty((nb, n, 2))
        t, dtl = np.zeros(nb), np.full(nb, dt_max)
        ends, clipped = np.zeros(nb, np.bool_), np.zeros(nb, np.bool_)
        trying, alive = np.zeros(nb, np.bool_), np.ones(nb, np.bool_)
        bins = np.zeros(nb, np.int64)
        keys = np.empty(nb, np.uint64)
        # one member's contact work (the members' contacts are resolved one after another)
        q_s, keep_s, rate_s = np.empty(nq), np.empty(nq), np.empty(nq)
        cs_s, sn_s = np.empty(ns + 2), np.empty(ns + 2)
        ab_s, rhs_s = np.zeros((nr, 2 * fk.BAND + 1)), np.zeros(nr)
        _, _, F, Fc, xn, pn, _, gn = _node_work(n)
        ri, rp, rh, rt, V, W, M, bb, lam = _row_work(hard.ROWS_PER_NODE * n, n)
        sw = np.empty((1, 8))
        parm = par.copy()
        for l in range(nb):
            mm = lo + l
            keys[l] = stream_key(seed, members[mm])
            status[mm] = -1
            if _starts_inside(q[mm], ds, okind, oparams, periods, reach, X[l], G[l], Pn[l]):
                status[mm] = 2
                alive[l] = False
        while True:
            some = False
            for l in range(nb):
                mm = lo + l
                for k in range(nq):
                    keepb[k, l] = qb[k, l]
                trying[l] = alive[l] and t[l] < t_span
                if not trying[l]:
                    continue
                some = True
                dtl[l], ends[l], clipped[l] = _clip(dts[mm], t[l], t_span)
                if flags[1] != 0:
                    fb.fill_lane_normals(keys[l], counters[mm], z, l, zt)
                counters[mm] += 1
                bins[l] = _attempt_bin(att_hist[mm], dtl[l], dt_max)
            if not some:
                break
            fb.step_b(qb, z, par, dtl, flags, fkind, data, w, ab, rhs, gw, rate, err)
            for l in range(nb):
                if not trying[l]:
                    for k in range(nq):  # a member done with its span keeps its state
                        qb[k, l] = keepb[k, l]
                    continue
                mm = lo + l
                st = stats[mm]
                dt = dtl[l]
                for k in range(nq):
                    q_s[k] = qb[k, l]
                rows, active, repairs, lcp = 0, 0, 0, hard.LCP_OK
                full = corners or _has_candidate(G[l], radius)
                if not full:
                    gmin, finite = _free_result(q_s, ds, okind, oparams, periods, reach,
                                                radius, xn, gn, pn, sw[:, 4:])
                    full = finite and not gmin >= 0.5 * delta
                if full:
                    for k in range(nq):
                        keep_s[k], rate_s[k] = keepb[k, l], rate[k, l]
                    for k in range(ns + 2):
                        cs_s[k], sn_s[k] = w[fk._CS, k, l], w[fk._SN, k, l]
                    for i in range(nr):
                        for c in range(fk.BAND + 1):
                            ab_s[i, c] = ab[i, c, l]
                    parm[4] = dt
                    gmin, rows, active, repairs, lcp = hard.resolve(
                        q_s, keep_s, rate_s, cs_s, sn_s, parm, okind, oparams, periods, reach,
                        delta, radius, ab_s, rhs_s, False, X[l], G[l], Pn[l], xn, gn, pn, ri,
                        rp, rh, rt, V, W, M, bb, lam, F, Fc, reflect)
                accept, flow_reject = _hard_verdict(st, gmin, rows, active, repairs, False,
                                                    err[l], tol)
                if accept:
                    for k in range(nq):
                        qb[k, l] = q_s[k]
                    t[l] = _accept(st, gap_hist[mm], ep_hist[mm], gmin, dt, eps_c, clipped[l],
                                   ends[l], t[l], t_span, X[l], G[l], Pn[l], xn, gn, pn, trace,
                                   trace_n, mm, q_s, dts, err[l], tol, grow, dt_max)
                    continue
                for k in range(nq):
                    qb[k, l] = keepb[k, l]
                rej_hist[mm, bins[l]] += 1
                st[S_REJECTED] += 1
                _hard_reject_cause(st, flow_reject, lcp, gmin)
                dts[mm] = dt * (_flow_factor(err[l], tol, grow) if flow_reject else shrink)
                if dts[mm] < dt_min:
                    status[mm] = 1
                    alive[l] = False
        for l in range(nb):
            for k in range(nq):
                q[lo + l, k] = qb[k, l]
