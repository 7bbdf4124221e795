"""Length sorting: how far apart two filament populations drift (physics.md section 5).

``<d>(T) = (1/T) int_0^T |xbar_1(t) - xbar_2(t)| dt``, with ``xbar_k`` the ensemble-mean centre
of mass of population ``k`` (paper, Fig 10). Two lengths run in different units of time (``tau``
grows as ``L^4 / c``), so each track's times are first multiplied by its scale to a common unit:
its ``mu_bar`` gives times in ``a / u_inf``, the same for every length at a fixed flow
(``mu_bar = tau u_inf / a``). Both paths are put on one grid from their start to the end of the
shorter run, by linear interpolation between frames. The 95 % interval resamples the members of
each population independently: the bootstrap over filaments, as for every statistic of the suite.

The resolution of two bands (chromatography's figure of merit) is how many band widths apart
they are: ``R(T) = |dx(T)| / (sigma_1(T) + sigma_2(T))``, with ``dx`` the separation of the mean
displacements along the direction ``e`` they part in and ``sigma_k`` the spread of population
``k`` along ``e``. Two bands at ``R = 1`` touch at one standard deviation each; at long times
``dx = dU T`` and ``sigma_k^2 = 2 D_k T``, so ``R = |dU| T / (sqrt(2 D_1 T) + sqrt(2 D_2 T))``
grows as ``sqrt(T)`` (:func:`asymptotic_resolution`; for ``D_1 = D_2 = D`` it is
``dU T / (2 sqrt(2 D T))``). :func:`resolution` measures it from the ensembles themselves,
transient included.
"""
from __future__ import annotations

import math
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


def _common_grid(a: Track, b: Track, scale_a: float, scale_b: float, n_times: int):
    for name, s in (("scale_a", scale_a), ("scale_b", scale_b)):
        if not (np.isfinite(s) and s > 0):
            raise ValueError(f"{name} must be > 0 and finite, got {s!r}")
    if n_times < 2:
        raise ValueError(f"n_times must be at least 2, got {n_times!r}")
    end = min(scale_a * (a.time[-1] - a.time[0]), scale_b * (b.time[-1] - b.time[0]))
    if not end > 0:
        raise ValueError("the tracks share no time span (each needs two frames or more)")
    grid = np.linspace(0.0, end, n_times)
    return grid, [_on_grid(a, scale_a, grid), _on_grid(b, scale_b, grid)]


def separation(a: Track, b: Track, scale_a: float = 1.0, scale_b: float = 1.0,
               n_times: int = 200, n_boot: int = N_BOOT) -> Separation:
    """``<d>(T)`` between the ensemble means of ``a`` and ``b`` (module docstring); ``scale_*``
    turns each track's time into the common unit (``mu_bar``: ``a / u_inf``)."""
    grid, paths = _common_grid(a, b, scale_a, scale_b, n_times)
    d = np.linalg.norm(paths[0].mean(axis=0) - paths[1].mean(axis=0), axis=-1)
    means = [np.einsum("bm,mgk->bgk", _boot_weights(p.shape[0], n_boot, seed), p)
             for p, seed in zip(paths, BOOT_SEEDS)]
    db = np.linalg.norm(means[0] - means[1], axis=-1)
    mean_d, boot = _running_mean(grid, d), _running_mean(grid, db)
    ci = np.percentile(boot, [2.5, 97.5], axis=0).T
    return Separation(grid, mean_d, ci, d, n_boot)


@dataclass(frozen=True)
class Resolution:
    """The measured resolution ``R(T)`` of two bands (module docstring) on the grid ``T``
    (common units), with its 95 % bootstrap interval; ``direction``: the unit vector ``e``
    (given, or the mean displacements' difference at the last time, ``b`` minus ``a``); ``separation``
    and ``spread``: ``dx . e`` and ``(sigma_a, sigma_b)`` along ``e``."""

    T: np.ndarray
    R: np.ndarray
    ci95: np.ndarray
    direction: np.ndarray
    separation: np.ndarray
    spread: np.ndarray
    n_boot: int


def resolution(a: Track, b: Track, scale_a: float = 1.0, scale_b: float = 1.0,
               n_times: int = 200, n_boot: int = N_BOOT, direction=None) -> Resolution:
    """``R(T) = |dx . e| / (sigma_a + sigma_b)`` of two populations started together (module
    docstring); ``scale_*`` as in :func:`separation`. Each needs two members or more.
    ``direction``: ``e`` given (say the mean flow's, where a device reads its bands; a
    direction taken from the data is biased toward the noise when the drifts differ little);
    default the direction the mean displacements part in at the last time."""
    for name, t in (("a", a), ("b", b)):
        if t.com.shape[0] < 2:
            raise ValueError(f"population {name} needs >= 2 members for a spread, "
                             f"got {t.com.shape[0]}")
    grid, paths = _common_grid(a, b, scale_a, scale_b, n_times)
    diff = (paths[1].mean(axis=0)[-1] - paths[0].mean(axis=0)[-1] if direction is None
            else np.asarray(direction, dtype=float))
    norm = float(np.hypot(*diff))
    if not norm > 0:
        raise ValueError("the populations end at the same mean position: no direction to "
                         "measure a resolution along" if direction is None else
                         f"direction must be a non-zero 2-vector, got {direction!r}")
    e = diff / norm
    proj = [p @ e for p in paths]                                   # (M, G) each

    def bands(weights):
        out = []
        for p, w in zip(proj, weights):
            m = len(p)
            mean = w @ p
            var = (w @ p ** 2 - mean ** 2) * m / (m - 1)
            out.append((mean, np.sqrt(np.clip(var, 0.0, None))))
        return out

    (ma, sa), (mb, sb) = bands([np.full(len(p), 1.0 / len(p)) for p in proj])
    with np.errstate(divide="ignore", invalid="ignore"):
        R = np.abs(mb - ma) / (sa + sb)
        (mab, sab), (mbb, sbb) = bands([_boot_weights(len(p), n_boot, seed)
                                        for p, seed in zip(proj, BOOT_SEEDS)])
        Rb = np.abs(mbb - mab) / (sab + sbb)
    ci = np.full((len(grid), 2), np.nan)                # R(0) = 0/0: no interval
    ok = np.isfinite(Rb).any(axis=0)
    if ok.any():  # no interpolation: a resampling of one distinct member has R = inf
        ci[ok, 0] = np.nanpercentile(Rb[:, ok], 2.5, axis=0, method="lower")
        ci[ok, 1] = np.nanpercentile(Rb[:, ok], 97.5, axis=0, method="higher")
    return Resolution(grid, R, ci, e, mb - ma, np.stack([sa, sb], axis=-1), n_boot)


def asymptotic_resolution(du: float, du_se: float, d_a: float, d_a_se: float, d_b: float,
                          d_b_se: float, T) -> tuple[np.ndarray, np.ndarray]:
    """``R(T) = |dU| T / (sqrt(2 D_a T) + sqrt(2 D_b T))`` from the drift difference along
    ``e`` and the two dispersion coefficients along ``e`` (module docstring), with a 95 %
    half-width from the standard errors (``*_se``; the populations independent, first-order
    propagation: ``R`` is ``|dU| sqrt(T)`` over ``sqrt(2) (sqrt(D_a) + sqrt(D_b))``, so its
    relative error does not depend on ``T``)."""
    for name, v in (("d_a", d_a), ("d_b", d_b)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0 and finite, got {v!r}")
    T = np.asarray(T, dtype=float)
    sa, sb = math.sqrt(d_a), math.sqrt(d_b)
    R = abs(du) * np.sqrt(T) / (math.sqrt(2.0) * (sa + sb))
    rel = math.sqrt((du_se / du) ** 2 + ((d_a_se / (2 * sa)) ** 2 + (d_b_se / (2 * sb)) ** 2)
                    / (sa + sb) ** 2) if du else math.inf
    return R, 1.96 * rel * R
