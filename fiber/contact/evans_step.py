"""The paper's contact rule as one attempted step (numba; physics.md section 4b, option ``evans``).

One attempted step of a member at an accepted state ``q`` (all gaps ``g > 0``), with the
physics.md section 4 rule applied to the explicit velocity:

1. gaps ``g`` and outward normals ``p`` of the nodes ``x(q)`` (kept from the last acceptance);
2. :func:`fiber.kernels.step` advances ``q`` to a trial state; it leaves the node frames of the
   old ``q`` in ``w`` and the factors of ``P(q) = R + alpha dt A`` in ``ab``;
3. if any node has ``g < eps_c``: the explicit nodal velocity ``F`` (:func:`explicit_velocity`:
   flow, noise and the line tension of the explicit state, i.e. the multiplier of the same
   saddle point with ``alpha = 0`` loaded with the explicit bending force, flow and noise),
   ``Fc`` = the rule (:func:`apply_contact`), and the trial state gets
   ``dt P^{-1} J^T K (Fc - F)`` added with the same factors. By linearity of the solve this is
   exactly the step with the rule applied to the load. The implicit bending force and the Ito
   drift are not modified. Without a node in the layer nothing of this runs, so the step is
   :func:`fiber.kernels.step` bit for bit;
4. gaps at the trial state: the step is rejected if any node has ``g <= 0`` (or the state is
   not finite), or, with ``push_limit > 0``, if some node's contact correction ``dt |Fc - F|``
   exceeds ``push_limit eps_c`` (the rule is explicit and stable only for
   ``dt m |F_n| / eps_c < 2``; beyond that it throws nodes out of the layer by arbitrary
   distances), or (also with ``push_limit > 0``) if a node lands in the layer at less than
   half its old gap (``g_new < min(g_old, eps_c) / 2``): without that a node can land at
   ``g << eps_c`` in one step, where ``(eps_c/g)^m`` is so large that almost every later
   attempt exceeds the push limit and ``dt`` collapses. It is retried with ``shrink dt`` and
   fresh noise.

Rejection diagnosis (:func:`explicit_penetrates`): a rejected step is attributed to the
implicit part (bending, Ito drift) when the explicit-only displacement
``x + dt Fc`` leaves every node outside the pillars.

Known limitation (measured): the rule acts only on the explicit velocity, so the implicit part
of a step can carry a node deep into the layer, where ``dt`` collapses (wrapping, squeezing);
the suite's reference is the hard contact of :mod:`fiber.contact.hard`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from flow.obstacle_kernels import lattice_gap_reference

from .. import kernels as fk
from .evans import apply_contact, apply_contact_reference
from .geometry import node_gaps, node_positions

#: Rows of the per-member work array ``gw`` of :func:`evans_step`: 5 for
#: :func:`fiber.kernels.step`, 2 for the correction, 3 for :func:`explicit_velocity`.
N_GW_ROWS = 10

@njit(cache=True)
def nodal_velocity(par, w, F):
    """Velocity ``F_i = Mhat_i f_i / w_i`` of the scaled nodal forces in ``w`` (frames of q)."""
    ds, c = par[1], par[2]
    n = F.shape[0]
    for i in range(n):
        wr = fk.weight(i, n, ds) / ds
        mxx, mxy, myy = fk.mhat_pow(c, w[fk._TX, i], w[fk._TY, i], 1.0)
        fx, fy = w[fk._FX, i], w[fk._FY, i]
        F[i, 0] = (mxx * fx + mxy * fy) / wr
        F[i, 1] = (mxy * fx + myy * fy) / wr


@njit(cache=True)
def explicit_velocity(q, z, par, flags, fkind, data, w, ab0, rhs0, par0, ge, F, vb):
    """Explicit nodal velocity ``F`` at ``q``: flow ``mu_bar u``, noise (nodal, and the bending
    noise of the theta-method at ``alpha > 1/2``) and the line tension of the explicit state;
    frames of ``q`` in ``w``.

    The tension is the multiplier of the saddle point with ``alpha = 0`` (own band ``ab0``,
    ``rhs0``; ``par0`` work, length of ``par``) loaded with the explicit bending force plus flow
    and noise, as in :func:`fiber.kernels.step`. Its velocity is taken as the constrained
    velocity of that solve less the bending force's ``Mhat f_b / w_i`` (``f_b = D^T (-A theta)``):
    the multiplier of the back-solve belongs to the nodal split of the load that
    :func:`fiber.kernels.to_nodal` makes (all translation on node 0), the difference is the
    tension ``t_i lam_i - t_{i-1} lam_{i-1}`` of the physical nodal loads (drag ``K u`` and noise
    on their own nodes). ``ge``: work ``(3, N + 1)``; ``vb``: work like ``F``.
    """
    ell, ds = par[0], par[1]
    ns = q.shape[0] - 2
    gbend, gsum, rate0 = ge[0], ge[1], ge[2]
    sc = ell ** 4 / ds
    gbend[0] = gbend[1] = 0.0
    for j in range(ns):
        gbend[2 + j] = -sc * fk._lap(q, j, ns) / ds
    gsum[:] = 0.0
    if flags[0] != 0 or flags[1] != 0:
        fk._load(q, z, par, flags, fkind, data, w, gsum, flags[0] != 0, flags[1] != 0)
    if flags[1] != 0:  # the theta-method's bending noise is noise: explicit (alpha > 1/2 only)
        fk.add_bending_noise(z, par, ns, gsum)
    for k in range(ns + 2):
        gsum[k] += gbend[k]
    par0[:] = par
    par0[5] = 0.0
    fk._solve_rate(q, gsum, par0, w, ab0, rhs0, rate0, True)
    fk.to_nodal(gbend, w[fk._CS, :ns], w[fk._SN, :ns], ds, w[fk._FX], w[fk._FY])
    nodal_velocity(par, w, vb)
    for i in range(ns + 1):
        F[i, 0] = rhs0[3 * i] - vb[i, 0]
        F[i, 1] = rhs0[3 * i + 1] - vb[i, 1]


@njit(cache=True)
def correct_step(q, keep, z, par, flags, fkind, data, w, ab, rhs, ab0, rhs0, par0, ge, gtmp, corr,
                 g, p, eps_c, m, F, Fc):
    """Add ``dt P^{-1} J^T K (Fc - F)`` to the trial state ``q`` (``keep``: the old state);
    returns the largest nodal correction ``dt |Fc - F|``.

    Needs the frames of ``keep`` in ``w`` and the factors of ``P(keep)`` in ``ab``, as
    :func:`fiber.kernels.step` leaves them.
    """
    ds, c, dt = par[1], par[2], par[4]
    ns = q.shape[0] - 2
    n = ns + 1
    explicit_velocity(keep, z, par, flags, fkind, data, w, ab0, rhs0, par0, ge, F, Fc)
    apply_contact(F, g, p, eps_c, m, Fc)
    push = 0.0
    for i in range(n):
        push = max(push, dt * math.hypot(Fc[i, 0] - F[i, 0], Fc[i, 1] - F[i, 1]))
    for i in range(n):
        wr = fk.weight(i, n, ds) / ds
        kxx, kxy, kyy = fk.mhat_pow(c, w[fk._TX, i], w[fk._TY, i], -1.0)
        dx, dy = Fc[i, 0] - F[i, 0], Fc[i, 1] - F[i, 1]
        w[fk._FX, i] = wr * (kxx * dx + kxy * dy)
        w[fk._FY, i] = wr * (kxy * dx + kyy * dy)
    fk.to_generalized(w[fk._FX], w[fk._FY], w[fk._CS, :ns], w[fk._SN, :ns], ds, gtmp)
    fk._solve_rate(keep, gtmp, par, w, ab, rhs, corr, False)
    for k in range(ns + 2):
        q[k] += dt * corr[k]
    return push



@njit(cache=True)
def explicit_penetrates(keep, z, par, flags, fkind, data, okind, oparams, periods, reach, w, ab0,
                        rhs0, par0, ge, x, g, p, eps_c, m, F, Fc, gt, pt):
    """``True`` if the explicit-only displacement ``x + dt Fc`` puts a node at ``g <= 0``.

    ``x``, ``g``, ``p``: nodes, gaps and normals of ``keep``.
    """
    fk.node_frames(keep[2:], w[fk._CS], w[fk._SN], w[fk._TX], w[fk._TY])
    explicit_velocity(keep, z, par, flags, fkind, data, w, ab0, rhs0, par0, ge, F, Fc)
    apply_contact(F, g, p, eps_c, m, Fc)
    dt = par[4]
    for i in range(x.shape[0]):
        Fc[i, 0] = x[i, 0] + dt * Fc[i, 0]
        Fc[i, 1] = x[i, 1] + dt * Fc[i, 1]
    return not node_gaps(okind, oparams, periods, reach, Fc, gt, pt) > 0.0


@njit(cache=True)
def evans_step(q, keep, z, par, flags, fkind, data, okind, oparams, periods, reach, eps_c, m, w,
               ab, rhs, ab0, rhs0, par0, gw, rate, x, g, p, F, Fc, xn, gn, pn):
    """One attempted step of ``q`` in place (``keep``: copy of the old state, gaps ``g``, ``p``
    of its nodes ``x``); returns the smallest gap of the trial state (nodes ``xn``, ``gn``,
    ``pn``), ``nan`` if it is not finite, and the largest contact correction ``dt |Fc - F|``.
    ``gw``: work ``(N_GW_ROWS, N + 1)``; ``ab0``, ``rhs0`` (like ``ab``, ``rhs``) and ``par0``
    (like ``par``): work of the explicit tension solve (:func:`explicit_velocity`).
    """
    ds = par[1]
    fk.step(q, z, par, flags, fkind, data, w, ab, rhs, gw[:4], rate)
    near = False
    for i in range(g.shape[0]):
        near = near or g[i] < eps_c
    push = 0.0
    if near:
        push = correct_step(q, keep, z, par, flags, fkind, data, w, ab, rhs, ab0, rhs0, par0, gw[7:],
                            gw[5], gw[6], g, p, eps_c, m, F, Fc)
    for k in range(q.shape[0]):
        if not math.isfinite(q[k]):
            return np.nan, push
    node_positions(q, ds, xn)
    return node_gaps(okind, oparams, periods, reach, xn, gn, pn), push


@njit(cache=True)
def approach_ok(g, gn, eps_c):
    """``False`` if a node lands in the contact layer at less than ``min(g, eps_c) / 2``."""
    for i in range(g.shape[0]):
        if gn[i] < eps_c and gn[i] < 0.5 * min(g[i], eps_c):
            return False
    return True


def contact_velocity_reference(x, F, eps_c, m, ofn_ref, oparams, periods, reach):
    """NumPy reference of the rule on nodes ``x`` with explicit velocity ``F`` ``(n, 2)``."""
    g, nx, ny = lattice_gap_reference(ofn_ref, oparams, periods, reach, x[:, 0], x[:, 1])
    out = np.empty_like(F)
    apply_contact_reference(F, g, np.stack([nx, ny], axis=1), eps_c, m, out)
    return out


def nodal_velocity_reference(par, w, F):
    """NumPy reference of :func:`nodal_velocity`."""
    c = par[2]
    n = F.shape[0]
    wr = np.full(n, 1.0)
    wr[0] = wr[-1] = 0.5
    tx, ty = w[fk._TX, :n], w[fk._TY, :n]
    a, b = 1.0 + 2.0 / c, 2.0
    mxx, mxy, myy = a + (b - a) * tx * tx, (b - a) * tx * ty, a + (b - a) * ty * ty
    fx, fy = w[fk._FX, :n], w[fk._FY, :n]
    F[:, 0] = (mxx * fx + mxy * fy) / wr
    F[:, 1] = (mxy * fx + myy * fy) / wr
