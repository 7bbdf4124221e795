"""Timing of velocity lookups from numba (the way the filament integrator calls them)."""
from __future__ import annotations

import time

import numpy as np
from numba import njit

from flow.field import velocity_at


@njit(cache=True)
def _sweep(kind, data, pts):
    s = 0.0
    for i in range(pts.shape[0]):
        ux, uy = velocity_at(kind, data, pts[i, 0], pts[i, 1])
        s += ux + uy
    return s


def time_lookup(flow, n: int = 400_000, seed: int = 0) -> float:
    """Best of three sweeps over ``n`` random points in a 5 x 5 block of cells, ns per point."""
    kind, data = flow.kernel()
    S = float(data[0])
    pts = np.random.default_rng(seed).uniform(-2.5 * S, 2.5 * S, (n, 2))
    _sweep(kind, data, pts[:8])
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        _sweep(kind, data, pts)
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e9
