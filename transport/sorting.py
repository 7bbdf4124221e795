"""Length sorting: how far apart two filament populations drift (physics.md section 5).

``<d>(T) = (1/T) int_0^T |xbar_1(t) - xbar_2(t)| dt``, with ``xbar_k`` the ensemble-mean centre
of mass of population ``k`` (paper, Fig 10). Two lengths run in different units of time (``tau``
grows as ``L^4 / c``), so each track's times are first multiplied by its scale to a common unit:
its ``mu_bar`` gives times in ``a / u_inf``, the same for every length at a fixed flow
(``mu_bar = tau u_inf / a``). Both paths are put on one grid from their start to the end of the
shorter run, by linear interpolation between frames. The 95 % interval resamples the members of
each population independently: the bootstrap over filaments, as for every statistic of the suite.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .observables import N_BOOT, Track, _boot_weights

#: Seeds of the two populations' bootstrap draws (independent populations, independent draws).
BOOT_SEEDS = (20261220, 20261221)


@dataclass(frozen=True)
class Separation:
    """``<d>(T)`` on the grid ``T`` (common units), with its 95 % bootstrap interval, and the
    instantaneous distance ``d(t)`` of the ensemble means."""

    T: np.ndarray
    mean_distance: np.ndarray
    ci95: np.ndarray
    distance: np.ndarray
    n_boot: int


def _on_grid(track: Track, scale: float, grid: np.ndarray) -> np.ndarray:
    """Every member's COM displacement from its start, ``(M, G, 2)`` on ``grid`` (common
    units): the populations start together, and the ensemble mean (or a resampled one) of
    these is the mean path on the grid, interpolation being linear."""
    t = scale * (track.time - track.time[0])
    com = track.com - track.com[:, :1]
    return np.stack([np.stack([np.interp(grid, t, member[:, k]) for k in range(2)], axis=-1)
                     for member in com])


def _running_mean(T: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``(1/T) int_0^T d dt`` by the trapezoid rule along the last axis (``d(0)`` at ``T = 0``)."""
    steps = 0.5 * (d[..., 1:] + d[..., :-1]) * np.diff(T)
    integral = np.concatenate([np.zeros(d.shape[:-1] + (1,)), np.cumsum(steps, axis=-1)], -1)
    out = np.empty_like(d)
    out[..., 0] = d[..., 0]
    out[..., 1:] = integral[..., 1:] / T[1:]
    return out


def separation(a: Track, b: Track, scale_a: float = 1.0, scale_b: float = 1.0,
               n_times: int = 200, n_boot: int = N_BOOT) -> Separation:
    """``<d>(T)`` between the ensemble means of ``a`` and ``b`` (module docstring); ``scale_*``
    turns each track's time into the common unit (``mu_bar``: ``a / u_inf``)."""
    for name, s in (("scale_a", scale_a), ("scale_b", scale_b)):
        if not (np.isfinite(s) and s > 0):
            raise ValueError(f"{name} must be > 0 and finite, got {s!r}")
    if n_times < 2:
        raise ValueError(f"n_times must be at least 2, got {n_times!r}")
    end = min(scale_a * (a.time[-1] - a.time[0]), scale_b * (b.time[-1] - b.time[0]))
    if not end > 0:
        raise ValueError("the tracks share no time span (each needs two frames or more)")
    grid = np.linspace(0.0, end, n_times)
    paths = [_on_grid(a, scale_a, grid), _on_grid(b, scale_b, grid)]
    d = np.linalg.norm(paths[0].mean(axis=0) - paths[1].mean(axis=0), axis=-1)
    means = [np.einsum("bm,mgk->bgk", _boot_weights(p.shape[0], n_boot, seed), p)
             for p, seed in zip(paths, BOOT_SEEDS)]
    db = np.linalg.norm(means[0] - means[1], axis=-1)
    mean_d, boot = _running_mean(grid, d), _running_mean(grid, db)
    ci = np.percentile(boot, [2.5, 97.5], axis=0).T
    return Separation(grid, mean_d, ci, d, n_boot)
