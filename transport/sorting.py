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

from .observables import N_BOOT, Track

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


def _mean_path(track: Track, scale: float, grid: np.ndarray, weights: np.ndarray | None):
    """Ensemble-mean COM on ``grid`` (common units); ``weights (B, M)`` gives ``B`` resampled
    means instead."""
    t = scale * (track.time - track.time[0])
    com = track.com - track.com[:, :1]  # from each member's start: the populations start together
    mean = com.mean(axis=0) if weights is None else np.einsum("bm,mtk->btk", weights, com)
    axis = 0 if weights is None else 1
    return np.stack([np.apply_along_axis(lambda y: np.interp(grid, t, y), axis, mean[..., k])
                     for k in range(2)], axis=-1)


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
    d = np.linalg.norm(_mean_path(a, scale_a, grid, None) - _mean_path(b, scale_b, grid, None),
                       axis=-1)
    draws = []
    for track, seed in zip((a, b), BOOT_SEEDS):
        m = track.com.shape[0]
        rng = np.random.default_rng(seed)
        draws.append(rng.multinomial(m, np.full(m, 1.0 / m), size=n_boot).astype(float) / m)
    db = np.linalg.norm(_mean_path(a, scale_a, grid, draws[0])
                        - _mean_path(b, scale_b, grid, draws[1]), axis=-1)
    mean_d, boot = _running_mean(grid, d), _running_mean(grid, db)
    ci = np.percentile(boot, [2.5, 97.5], axis=0).T
    return Separation(grid, mean_d, ci, d, n_boot)
