"""Contact with pillars (physics.md section 4) as pure numba kernels, with NumPy references.

The reference rule acts on the explicit part ``F`` of the nodal velocity (flow, tension,
noise). Where the gap ``g`` to the nearest pillar is below the cut-off ``eps_c``, the normal
part ``F_n = p . F`` (``p`` the unit outward normal) becomes::

    F_n  ->  max(F_n, (1 - (eps_c / g)^m) F_n),

and the tangential part is kept: an outward ``F_n`` is unchanged, an inward one is reversed
with a factor that grows without bound as ``g -> 0`` (the paper's appendix with its ``min``
corrected). A step that leaves any node at ``g <= 0`` is rejected (:func:`penetrates`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flow.obstacle_kernels import lattice_gap, lattice_gap_reference


@njit(cache=True)
def apply_contact(F, g, p, eps_c, m, out):
    """Contact rule on the explicit velocity ``F`` ``(n, 2)`` into ``out`` (may alias ``F``).

    ``g`` ``(n,)`` gaps, ``p`` ``(n, 2)`` unit outward normals; ``g > 0`` wherever
    ``g < eps_c`` (the rule is applied to accepted states only).
    """
    for i in range(F.shape[0]):
        fx, fy = F[i, 0], F[i, 1]
        if g[i] < eps_c:
            if not g[i] > 0.0:
                raise ValueError("contact rule applied at a node with gap g <= 0 (inside a pillar)")
            nx, ny = p[i, 0], p[i, 1]
            fn = nx * fx + ny * fy
            dn = max(fn, (1.0 - (eps_c / g[i]) ** m) * fn) - fn
            fx += dn * nx
            fy += dn * ny
        out[i, 0] = fx
        out[i, 1] = fy


def apply_contact_reference(F, g, p, eps_c, m, out):
    """NumPy reference of :func:`apply_contact`."""
    F, g, p = np.asarray(F, dtype=float), np.asarray(g, dtype=float), np.asarray(p, dtype=float)
    near = g < eps_c
    if np.any(near & ~(g > 0)):
        raise ValueError("contact rule applied at a node with gap g <= 0 (inside a pillar)")
    fn = np.sum(F * p, axis=1)
    with np.errstate(divide="ignore"):
        factor = np.where(near, 1.0 - (eps_c / np.where(near, g, 1.0)) ** m, 1.0)
    dn = np.where(near, np.maximum(fn, factor * fn) - fn, 0.0)
    out[...] = F + dn[:, None] * p


@njit(cache=True)
def contact_velocity(okind, params, periods, reach, x, F, eps_c, m, out, g, normal):
    """Gaps of the nodes ``x`` ``(n, 2)`` (into ``g``, ``normal``) and the contact rule on ``F``."""
    for i in range(x.shape[0]):
        g[i], normal[i, 0], normal[i, 1] = lattice_gap(okind, params, periods, reach,
                                                       x[i, 0], x[i, 1])
    apply_contact(F, g, normal, eps_c, m, out)


@njit(cache=True)
def member_min_gap(okind, params, periods, reach, x, out):
    """Smallest gap over the nodes of each member of ``x`` ``(M, N, 2)`` into ``out`` ``(M,)``."""
    for k in range(x.shape[0]):
        best = np.inf
        for i in range(x.shape[1]):
            g, _, _ = lattice_gap(okind, params, periods, reach, x[k, i, 0], x[k, i, 1])
            best = min(best, g)
        out[k] = best


@njit(cache=True)
def penetrates(okind, params, periods, reach, x, out):
    """``out[k] = True`` if any node of member ``k`` of ``x`` ``(M, N, 2)`` has ``g <= 0``."""
    gaps = np.empty(x.shape[0])
    member_min_gap(okind, params, periods, reach, x, gaps)
    for k in range(x.shape[0]):
        out[k] = gaps[k] <= 0.0


def member_min_gap_reference(fn, params, periods, reach, x, out):
    """NumPy reference of :func:`member_min_gap` (``fn`` a vectorised ``*_reference`` kernel)."""
    g, _, _ = lattice_gap_reference(fn, params, periods, reach, x[..., 0], x[..., 1])
    out[...] = g.min(axis=1)


def penetrates_reference(fn, params, periods, reach, x, out):
    """NumPy reference of :func:`penetrates`."""
    gaps = np.empty(x.shape[0])
    member_min_gap_reference(fn, params, periods, reach, x, gaps)
    out[...] = gaps <= 0.0


@njit(cache=True)
def member_max_push(F, Fc, out):
    """Largest contact correction ``|Fc - F|`` per member of ``(M, N, 2)`` velocities.

    Optional step-acceptance test beside :func:`penetrates`: the rule's repulsion grows like
    ``g^-m``, so explicit Euler is stable only while ``dt m |F_n| eps_c^m / g^(m+1) < 2``; at
    ``g = eps_c`` that is ``dt |Fc - F| < (2 / m) eps_c``. Rejecting a trial state whose
    correction exceeds ``push_limit * eps_c / dt`` keeps a node that lands deep in the contact
    layer from being thrown far out on the next step.
    """
    for k in range(F.shape[0]):
        best = 0.0
        for i in range(F.shape[1]):
            best = max(best, np.hypot(Fc[k, i, 0] - F[k, i, 0], Fc[k, i, 1] - F[k, i, 1]))
        out[k] = best


def member_max_push_reference(F, Fc, out):
    """NumPy reference of :func:`member_max_push`."""
    d = np.asarray(Fc, dtype=float) - np.asarray(F, dtype=float)
    out[...] = np.hypot(d[..., 0], d[..., 1]).max(axis=1)


@njit(cache=True)
def next_dt(dt, rejected, dt_max, shrink, grow):
    """Step size after a step of ``dt``: ``shrink dt`` if rejected, else ``min(grow dt, dt_max)``.

    The one rule of :class:`fiber.contact.AdaptiveStep`, callable from an njit integrator loop.
    """
    return dt * shrink if rejected else min(dt * grow, dt_max)


@njit(cache=True)
def next_dts(dt, rejected, dt_max, shrink, grow, out):
    """:func:`next_dt` for every member: ``dt``, ``rejected`` ``(M,)`` into ``out`` ``(M,)``."""
    for k in range(dt.shape[0]):
        out[k] = next_dt(dt[k], rejected[k], dt_max, shrink, grow)
