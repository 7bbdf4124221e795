"""Geometry queries of a filament among pillars: node positions and their gaps (numba).

Gaps and outward normals come from the shape's signed distance folded over the lattice
(:func:`flow.obstacle_kernels.lattice_gap`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from flow.obstacle_kernels import lattice_gap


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
def node_gaps(okind, oparams, spacing, reach, x, g, p):
    """Gaps ``g`` and normals ``p`` of the nodes ``x``; returns the smallest gap (nan-aware)."""
    best = np.inf
    for i in range(x.shape[0]):
        g[i], p[i, 0], p[i, 1] = lattice_gap(okind, oparams, spacing, reach, x[i, 0], x[i, 1])
        if not g[i] >= best:  # also catches nan
            best = g[i]
    return best

