"""Geometry queries of a filament among pillars: node positions and their gaps (numba).

Gaps and outward normals come from the shape's signed distance folded over the lattice
(:func:`flow.obstacle_kernels.lattice_gap`). Among pillars with corners the straight segment
between two outside nodes can still cut a pillar at a convex corner (by up to about half its
length at a sharp tip; on a smooth pillar only by the sagitta ``ds^2 / (8 R)``):
:func:`segment_gaps` measures it (:func:`flow.obstacle_kernels.lattice_segment_corner`), and
the hard contact constrains it (:mod:`fiber.contact.hard`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flow.obstacle_kernels import lattice_gap, lattice_segment_corner


@njit(cache=True)
def node_positions(q, ds, x):
    """Node positions ``x (N, 2)`` of the state ``q = (X0, Y0, theta_0..)``."""
    x[0, 0], x[0, 1] = q[0], q[1]
    for j in range(q.shape[0] - 2):
        x[j + 1, 0] = x[j, 0] + ds * np.cos(q[2 + j])
        x[j + 1, 1] = x[j, 1] + ds * np.sin(q[2 + j])


def node_positions_reference(q, ds, x):
    """NumPy reference of :func:`node_positions`."""
    th = np.asarray(q[2:], dtype=float)
    x[0] = q[0], q[1]
    x[1:, 0] = q[0] + np.cumsum(ds * np.cos(th))
    x[1:, 1] = q[1] + np.cumsum(ds * np.sin(th))


@njit(cache=True)
def node_gaps(okind, oparams, periods, reach, x, g, p):
    """Gaps ``g`` and normals ``p`` of the nodes ``x``; returns the smallest gap (nan-aware)."""
    best = np.inf
    for i in range(x.shape[0]):
        g[i], p[i, 0], p[i, 1] = lattice_gap(okind, oparams, periods, reach, x[i, 0], x[i, 1])
        if not g[i] >= best:  # also catches nan
            best = g[i]
    return best


@njit(cache=True)
def segment_gaps(okind, oparams, periods, reach, radius, x, g, sh, sp, ss):
    """Corner gaps of the segments ``(x_j, x_{j+1})`` of nodes ``x`` (gaps ``g``): ``sh[j]``
    the signed distance of the segment's line from the convex corner nearest across it,
    ``sp[j]`` the segment's normal away from it, ``ss[j]`` the corner's foot on the segment
    (:func:`flow.obstacle_kernels.segment_corner`); ``inf`` where no corner lies within
    ``radius`` (segments whose nodes are too far for one, by ``|grad g| = 1``: along the
    segment ``g >= (g_j + g_{j+1} - l) / 2``, are skipped) and for shapes without corners.
    Returns the smallest."""
    best = np.inf
    n = x.shape[0]
    for j in range(n - 1):
        ell = np.hypot(x[j + 1, 0] - x[j, 0], x[j + 1, 1] - x[j, 1])
        sh[j] = np.inf
        if 0.5 * (g[j] + g[j + 1] - ell) < radius:
            sh[j], sp[j, 0], sp[j, 1], ss[j] = lattice_segment_corner(
                okind, oparams, periods, reach, radius, x[j, 0], x[j, 1], x[j + 1, 0],
                x[j + 1, 1])
            if sh[j] > radius:
                sh[j] = np.inf
        best = min(best, sh[j])
    return best

