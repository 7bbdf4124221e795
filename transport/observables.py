"""Transport observables of an ensemble's unwrapped centre of mass (tracers and filaments alike).

Input: run files of :func:`fiber.output.run_to_file` (one, or the chunks of one ensemble): the
centre of mass ``com (member, time, xy)`` of filaments or the position ``x (member, time, xy)``
of tracers, never wrapped into the cell. Definitions (physics.md section 5):

- mean velocity ``U = <xbar(T) - xbar(0)> / T``, standard error from the spread over members;
- ensemble MSD tensor ``Sigma(t) = cov_members(xbar(t) - xbar(0))`` (the covariance of the
  displacement: the initial spread over one cell is constant and drops out of every slope);
- time-averaged MSD tensor ``S(tau) = < (dx - U tau)(dx - U tau)^T >`` over members and all
  time origins, ``dx = xbar(t + tau) - xbar(t)``; for a stationary process (a tracer started
  from the uniform density, a filament from the Gibbs measure) it estimates ``Sigma(tau)``
  with far less noise;
- dispersion tensor ``D = 1/2 dSigma/dt``, fitted by least squares as ``S = A + 2 D tau`` on a
  window ``[t0, 4 t0]`` found automatically (lags up to a quarter of the run for the
  time-averaged estimator): the first ``t0`` (not before ``min_start``) whose slope agrees with
  those of the windows starting at ``2 t0`` and ``4 t0`` within three standard errors of the
  difference (a plateau: a transient bends the MSD one way) and whose halves (split at the
  geometric mean) agree within three; that half-window difference in units of its standard
  error is reported as the window's linearity ``z`` (``linear``: the window passed). Errors are
  those of the chosen window (:class:`_WindowSearch` says why). The window is short on
  purpose: the variance of a time-averaged MSD grows like ``tau^3``, so the slope's error grows
  with ``t1`` while a transient's bias falls with ``t0``. Where statistics are thin a transient
  can hide inside the errors: ``min_start``, a time the physics sets, bounds ``t0``;
- ``D_max`` the largest eigenvalue of ``D`` and the direction of its eigenvector (radians from
  the x axis, in ``(-pi/2, pi/2]``).

Every error bar is a bootstrap over members (members are independent; times within a member
are not): the per-member statistics are resampled, never the frames.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import h5netcdf
import numpy as np

from .figstyle import readable_log_ticks
from .tensors import d_max

#: Bootstrap replicates and the generator seed of their resampling.
N_BOOT, BOOT_SEED = 400, 20261215
#: Largest lag of the time-averaged estimator as a fraction of the run.
MAX_LAG_FRACTION = 0.25
#: Number of (geometrically spaced) lags of the time-averaged estimator.
N_LAGS = 40
#: Automatic fit windows span lags ``[t0, WINDOW_SPAN t0]``.
WINDOW_SPAN = 4.0
#: Agreement (standard errors of the difference) of a window's slope with the windows that
#: start 2x and 4x later: the plateau test of the automatic window.
PLATEAU_Z = 3.0
#: Agreement of the half-window slopes that accepts a fit window (standard errors).
LINEARITY_Z = 3.0
ESTIMATORS = ("time-averaged", "ensemble")
#: Frames of a :class:`Track` (and of :func:`summarize`): the array's, or the laboratory's.
FRAMES = ("array", "lab")
#: Time origins of the time-averaged MSD at lag ``k`` frames: every ``max(1, k // 8)``-th.
ORIGIN_STRIDE = 8
#: Times (evenly spaced frames) at which the ensemble estimator evaluates ``Sigma(t)``.
ENSEMBLE_TIMES = 256


@dataclass(frozen=True)
class Track:
    """Unwrapped centre-of-mass paths of an ensemble: ``com (M, T, 2)`` at ``time (T,)``."""

    time: np.ndarray
    com: np.ndarray
    members: np.ndarray
    time_unit: str = "?"
    length_unit: str = "a"
    #: Lattice spacing (``None`` without a lattice): cell bookkeeping.
    spacing: float | None = None
    attrs: dict[str, Any] = field(default_factory=dict)
    #: The frame of ``com``: ``array`` (as simulated and saved: pillars at ``(i, j) spacing``)
    #: or ``lab`` (turned by the array's :attr:`tilt`, :meth:`in_lab`).
    frame: str = "array"
    #: A rectangular cell's spacing along y (``None``: square, or no lattice).
    spacing_y: float | None = None

    def __post_init__(self):
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {self.frame!r}")

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    @property
    def tilt(self) -> float:
        """The array's tilt against the laboratory axes (``flow.tilt``, radians; 0 if untilted)."""
        return float(self.attrs.get("flow.tilt", 0.0))

    def in_lab(self) -> Track:
        """This track in the laboratory frame: ``com`` turned by :attr:`tilt`. Every figure
        computed from it (mean velocity, dispersion tensor, ``D_max`` and its direction) then
        reads against the laboratory's axes, along which a tilted array's flow is given; the
        cell bookkeeping turns back. The same track if the array is not tilted."""
        if self.frame == "lab":
            return self
        return replace(self, com=rotate(self.com, self.tilt), frame="lab")

    def cells(self) -> np.ndarray:
        """Cell index ``(M, T, 2)`` of every frame (pillar ``(i, j)`` at ``(i, j) spacing``)."""
        if self.spacing is None:
            raise ValueError("this run has no lattice: no cells to count")
        com = self.com if self.frame == "array" else rotate(self.com, -self.tilt)
        return cell_index(com, np.array([self.spacing, self.spacing_y or self.spacing]))

    def cells_traversed(self) -> float:
        """Mean over members of the distance from start to end in units of the spacing (along x)
        (includes the diffusive spread: not zero without flow)."""
        if self.spacing is None:
            return math.nan
        d = self.com[:, -1] - self.com[:, 0]
        return float(np.mean(np.hypot(d[:, 0], d[:, 1])) / self.spacing)

    def skip(self, t: float) -> Track:
        """The track from time ``t`` on (drop a transient)."""
        k = int(np.searchsorted(self.time, self.time[0] + t - 1e-12 * max(t, 1.0)))
        if k >= len(self.time) - 2:
            raise ValueError(f"skip = {t!r} leaves fewer than 3 frames (run lasts "
                             f"{self.duration:g} {self.time_unit})")
        return replace(self, time=self.time[k:], com=self.com[:, k:])


def rotate(xy: np.ndarray, angle: float) -> np.ndarray:
    """Vectors ``xy (..., 2)`` turned counter-clockwise by ``angle`` (radians); ``xy`` itself
    for a zero angle."""
    if angle == 0.0:
        return xy
    c, s = math.cos(angle), math.sin(angle)
    xy = np.asarray(xy)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def cell_index(com: np.ndarray, spacing) -> np.ndarray:
    """Index ``(i, j)`` of the cell (centred on pillar ``(i, j)``) holding each point
    (``spacing``: one, or the sides ``(S_x, S_y)`` of a rectangular cell)."""
    return np.floor(np.asarray(com) / spacing + 0.5).astype(np.int64)


def fold(com: np.ndarray, spacing) -> np.ndarray:
    """Points folded into the centre cell ``[-S/2, S/2)^2`` (``spacing``: one, or the sides
    ``(S_x, S_y)``)."""
    spacing = spacing if np.isscalar(spacing) else np.asarray(spacing, dtype=float)
    return (np.asarray(com) + 0.5 * spacing) % spacing - 0.5 * spacing


def load_track(paths) -> Track:
    """The track of one run file or of several chunks of one ensemble (members concatenated
    and sorted; the chunks must hold the same scene, times and no member twice)."""
    paths = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    if not paths:
        raise ValueError("no run files given")
    coms, members, time, attrs = [], [], None, None
    for p in paths:
        with h5netcdf.File(p, "r") as f:
            if "com" in f.variables:
                com = np.array(f["com"][...])
            elif "x" in f.variables and f["x"].ndim == 3:
                com = np.array(f["x"][...])
            else:
                raise ValueError(f"{p}: no centre-of-mass track (com) or tracer positions (x)")
            t = np.array(f["time"][...])
            a = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
            if time is None:
                time, attrs = t, a
            elif a.get("scene_toml") != attrs.get("scene_toml") or not np.array_equal(t, time):
                raise ValueError(f"{p}: another scene or other times than {paths[0]}")
            coms.append(com)
            members.append(np.array(f["member"][...]))
    members = np.concatenate(members)
    if len(np.unique(members)) != len(members):
        raise ValueError("a member appears in more than one run file")
    order = np.argsort(members)
    com = np.concatenate(coms)[order]
    spacing = attrs.get("obstacles.spacing")
    spacing = float(spacing) if spacing is not None and math.isfinite(float(spacing)) else None
    sy = attrs.get("obstacles.spacing_y")
    return Track(time, com, members[order], str(attrs.get("time_unit", "tau")),
                 str(attrs.get("length_unit", "a")), spacing, attrs,
                 spacing_y=float(sy) if spacing is not None and sy else None)


def _regular(track: Track) -> Track:
    """The track with evenly spaced frames: a shorter last frame (``t_end`` not a multiple of
    the save interval) is dropped; other irregular spacing is refused."""
    gaps = np.diff(track.time)
    if len(gaps) > 1 and not np.allclose(gaps[-1], gaps[0], rtol=1e-9):
        track = replace(track, time=track.time[:-1], com=track.com[:, :-1])
        gaps = gaps[:-1]
    if not np.allclose(gaps, gaps[0], rtol=1e-9):
        raise ValueError("frames are not evenly spaced in time (the lag arithmetic needs it)")
    return track


def _boot_weights(m: int, n_boot: int = N_BOOT, seed: int = BOOT_SEED) -> np.ndarray:
    """Bootstrap resampling weights ``(n_boot, m)`` (multinomial counts over ``m``; the
    resampling is reproducible for a given ``seed``)."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(m, np.full(m, 1.0 / m), size=n_boot).astype(float) / m


def member_velocities(track: Track) -> np.ndarray:
    """Each member's mean velocity ``(M, 2)``, start to end, units length per time."""
    return (track.com[:, -1] - track.com[:, 0]) / track.duration


def mean_velocity(track: Track) -> tuple[np.ndarray, np.ndarray]:
    """``U`` and its standard error (over members), units length per time."""
    u = member_velocities(track)
    m = len(u)
    err = u.std(axis=0, ddof=1) / math.sqrt(m) if m > 1 else np.full(2, np.nan)
    return u.mean(axis=0), err


def velocity_components(track: Track, theta: float) -> tuple[float, float, float, float]:
    """The mean velocity along ``e = (cos theta, sin theta)`` and across it (``e`` turned by
    +90 degrees), with their standard errors: each member's velocity is projected first, so the
    errors hold the covariance of its two components (projecting per-axis errors would not)."""
    u = member_velocities(track)
    e = np.array([math.cos(theta), math.sin(theta)])
    par, perp = u @ e, u @ np.array([-e[1], e[0]])
    m = len(u)
    se = [float(v.std(ddof=1) / math.sqrt(m)) if m > 1 else math.nan for v in (par, perp)]
    return float(par.mean()), float(perp.mean()), se[0], se[1]


def lags(n_frames: int, fraction: float = MAX_LAG_FRACTION, count: int = N_LAGS) -> np.ndarray:
    """Geometrically spaced integer frame lags from 1 to ``fraction * (n_frames - 1)``."""
    top = max(2, int(fraction * (n_frames - 1)))
    return np.unique(np.round(np.geomspace(1, top, count)).astype(int))


def member_msd(track: Track, lag_frames: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Per-member time-averaged MSD ``(M, L, 3)`` (xx, yy, xy) at the given frame lags, the
    displacement taken relative to ``velocity * tau``."""
    dt = float(np.mean(np.diff(track.time)))
    out = np.empty((track.com.shape[0], len(lag_frames), 3))
    for j, k in enumerate(lag_frames):
        stride = max(1, int(k) // ORIGIN_STRIDE)  # overlapping origins add little at long lags
        d = track.com[:, k::stride] - track.com[:, :-k:stride] - velocity * (k * dt)
        out[:, j, 0] = np.mean(d[..., 0] ** 2, axis=1)
        out[:, j, 1] = np.mean(d[..., 1] ** 2, axis=1)
        out[:, j, 2] = np.mean(d[..., 0] * d[..., 1], axis=1)
    return out


def member_displacements(track: Track) -> np.ndarray:
    """``xbar(t) - xbar(0)`` per member, ``(M, T, 2)``."""
    return track.com - track.com[:, :1]


def _slope_weights(t: np.ndarray) -> np.ndarray:
    """Weights ``w`` with ``sum w y`` the least-squares slope of ``y(t)``."""
    tc = t - t.mean()
    return tc / np.sum(tc * tc)


def _tensor(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` (xx, yy, xy) as ``(..., 2, 2)``."""
    out = np.empty(v.shape[:-1] + (2, 2))
    out[..., 0, 0], out[..., 1, 1] = v[..., 0], v[..., 1]
    out[..., 0, 1] = out[..., 1, 0] = v[..., 2]
    return out


@dataclass(frozen=True)
class DispersionFit:
    """``D`` fitted on ``window``, with bootstrap standard errors and the window's linearity."""

    estimator: str
    D: np.ndarray
    stderr: np.ndarray
    d_max: float
    d_max_stderr: float
    direction: float
    window: tuple[float, float]
    #: Half-window slope difference of ``tr D`` in standard errors.
    linearity_z: float
    #: Whether the window passed (automatic: the plateau and the half-window tests;
    #: given: ``|linearity_z| <= LINEARITY_Z``).
    linear: bool
    #: Lags (time) and the MSD tensor ``(L, 3)`` with its 2.5 % and 97.5 % bootstrap band.
    lag: np.ndarray
    msd: np.ndarray
    msd_lo: np.ndarray
    msd_hi: np.ndarray
    #: Intercept ``A`` of the fit (xx, yy, xy).
    intercept: np.ndarray
    #: Bootstrap standard error of ``(D_xx + D_yy) / 2`` (the isotropic part, with the
    #: covariance of the two components).
    half_trace_stderr: float = math.nan
    #: The lower bound the automatic window's start was given.
    min_start: float = 0.0


def fit_dispersion(track: Track, estimator: str = "time-averaged",
                   window: tuple[float, float] | None = None,
                   min_start: float = 0.0) -> DispersionFit:
    """Dispersion tensor of a track (module docstring); ``window`` overrides the automatic one,
    ``min_start`` bounds its start from below (a time the physics says the transient lasts,
    e.g. the diffusion time across a cell: the plateau test can only see transients larger
    than the statistical error)."""
    if not (min_start >= 0 and math.isfinite(min_start)):
        raise ValueError(f"min_start must be >= 0 and finite, got {min_start!r}")
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {ESTIMATORS}, got {estimator!r}")
    track = _regular(track)
    M, T = track.com.shape[:2]
    if M < 2 or T < 8:
        raise ValueError(f"a dispersion fit needs >= 2 members and >= 8 frames, got {M} and {T}")
    U, _ = mean_velocity(track)
    if estimator == "time-averaged":
        k = lags(T)
        tau = k * float(np.mean(np.diff(track.time)))
        per = member_msd(track, k, U)                       # (M, L, 3)
    else:
        idx = np.unique(np.round(np.linspace(1, T - 1, min(T - 1, ENSEMBLE_TIMES))).astype(int))
        tau = track.time[idx] - track.time[0]
        d = member_displacements(track)[:, idx]
        dc = d - d.mean(axis=0)
        per = np.stack([dc[..., 0] ** 2, dc[..., 1] ** 2, dc[..., 0] * dc[..., 1]], axis=-1)
        per *= M / (M - 1)                                  # unbiased covariance
    W = _boot_weights(M)
    mean = per.mean(axis=0)                                 # (L, 3)
    boot = np.einsum("bm,mlc->blc", W, per)                 # (B, L, 3)
    if window is None:
        first = int(np.searchsorted(tau, min_start * (1 - 1e-9)))
        if first >= len(tau):
            raise ValueError(f"min_start = {min_start!r} is beyond the longest lag "
                             f"{tau[-1]:.4g} ({track.time_unit})")
        search = _WindowSearch(tau, mean, boot, first)
        if not search.cands and min_start > 0:
            raise ValueError(f"min_start = {min_start!r}: no fit window [t0, {WINDOW_SPAN:g} t0] "
                             f"with t0 >= min_start fits in the lags (longest {tau[-1]:.4g} "
                             f"{track.time_unit}); allowed min_start <= "
                             f"{tau[-1] / WINDOW_SPAN:.4g}, or run longer")
        i0, i1, z, ok = search.choice
    else:
        t0, t1 = window
        sel = np.flatnonzero((tau >= t0 - 1e-12) & (tau <= t1 + 1e-12))
        if len(sel) < 3:
            raise ValueError(f"fit window {window} holds fewer than 3 lags")
        i0, i1 = int(sel[0]), int(sel[-1]) + 1
        z, ok = _linearity(tau[i0:i1], mean[i0:i1], boot[:, i0:i1])
    w = _slope_weights(tau[i0:i1])
    D = _tensor(0.5 * w @ mean[i0:i1])
    Db = _tensor(0.5 * np.einsum("l,blc->bc", w, boot[:, i0:i1]))
    intercept = mean[i0:i1].mean(axis=0) - 2 * np.array([D[0, 0], D[1, 1], D[0, 1]]) * \
        tau[i0:i1].mean()
    dm, direction = d_max(D)
    dmb = np.array([d_max(b)[0] for b in Db])
    return DispersionFit(estimator, D, Db.std(axis=0, ddof=1), dm, float(dmb.std(ddof=1)),
                         direction, (float(tau[i0]), float(tau[i1 - 1])), float(z), bool(ok),
                         tau, mean, np.percentile(boot, 2.5, axis=0),
                         np.percentile(boot, 97.5, axis=0), intercept,
                         float(np.std(0.5 * (Db[:, 0, 0] + Db[:, 1, 1]), ddof=1)),
                         float(min_start))


def _half_slopes(t, mean, boot):
    tm = math.sqrt(t[0] * t[-1]) if t[0] > 0 else 0.5 * (t[0] + t[-1])
    a, b = t <= tm, t >= tm
    if a.sum() < 2 or b.sum() < 2:
        return None
    tr, trb = mean[:, 0] + mean[:, 1], boot[..., 0] + boot[..., 1]
    wa, wb = _slope_weights(t[a]), _slope_weights(t[b])
    diff = wa @ tr[a] - wb @ tr[b]
    diffb = trb[:, a] @ wa - trb[:, b] @ wb
    return diff, float(np.std(diffb, ddof=1))


def _linearity(t, mean, boot) -> tuple[float, bool]:
    r = _half_slopes(t, mean, boot)
    if r is None:
        return math.nan, False
    z = r[0] / r[1] if r[1] > 0 else math.inf
    return z, abs(z) <= LINEARITY_Z


def _window_end(tau: np.ndarray, i0: int) -> int:
    """End (exclusive) of the window starting at lag ``i0``: lags up to ``WINDOW_SPAN`` times
    ``tau[i0]`` (a longer window adds variance faster than it removes bias: the variance of a
    time-averaged MSD grows like ``tau^3``)."""
    return int(np.searchsorted(tau, WINDOW_SPAN * tau[i0] * (1 + 1e-9), side="right"))


class _WindowSearch:
    """The automatic window (module docstring), as a rule applied to any sample of the MSD.

    Candidates start at lags ``i >= first`` whose window ``[tau_i, 4 tau_i]`` fits with at
    least four lags. A sample (the data, or one bootstrap replicate) accepts candidate ``c``
    when its slope of ``tr S`` agrees with those of the candidates starting 2x and 4x later
    within :data:`PLATEAU_Z` standard errors of the difference and its two halves agree within
    :data:`LINEARITY_Z`; the standard errors come from the bootstrap replicates. The first
    accepted candidate is the window. The thresholds are wide (3 standard errors) so that
    where no transient is resolved the first candidate is taken and the errors, those of that
    window, stay calibrated: a data-driven choice among many windows makes them optimistic
    (2-sigma thresholds: the spread of D over 48 ensembles of drifting Brownian motion was
    1.27x the mean bootstrap error; repeating the choice on every replicate overshot, 0.48x;
    measured). Transients the data cannot resolve are the job of ``min_start``.
    """

    def __init__(self, tau, mean, boot, first: int = 0):
        self.tau, self.mean, self.boot = tau, mean, boot
        cands = [i for i in range(first, len(tau))
                 if WINDOW_SPAN * tau[i] <= tau[-1] * (1 + 1e-9) and _window_end(tau, i) - i >= 4]
        self.cands = cands
        self.ends = [_window_end(tau, i) for i in cands]
        n, B = len(cands), boot.shape[0]
        self.slope = np.empty((B + 1, n, 3))    # row 0: the data, rows 1..B: the replicates
        self.half = np.empty((B + 1, n))
        samples = np.concatenate([mean[None], boot])
        for k, (i0, i1) in enumerate(zip(cands, self.ends)):
            t = tau[i0:i1]
            self.slope[:, k] = 0.5 * np.einsum("l,blc->bc", _slope_weights(t), samples[:, i0:i1])
            tm = math.sqrt(t[0] * t[-1]) if t[0] > 0 else 0.5 * (t[0] + t[-1])
            a, b = t <= tm, t >= tm
            tr = samples[:, i0:i1, 0] + samples[:, i0:i1, 1]
            self.half[:, k] = (tr[:, a] @ _slope_weights(t[a]) - tr[:, b] @ _slope_weights(t[b])
                               if a.sum() >= 2 and b.sum() >= 2 else np.nan)
        trace = self.slope[..., 0] + self.slope[..., 1]
        ok = np.ones((B + 1, n), dtype=bool)
        for k in range(n):
            nxt = [j for j in (self._later(k, 2.0), self._later(k, 4.0)) if j is not None]
            if not nxt:
                ok[:, k] = False
                continue
            for j in nxt:
                diff = trace[:, k] - trace[:, j]
                ok[:, k] &= np.abs(diff) <= PLATEAU_Z * np.std(diff[1:], ddof=1)
            sd = np.std(self.half[1:, k], ddof=1)
            ok[:, k] &= np.abs(self.half[:, k]) <= LINEARITY_Z * sd
        self.ok = ok
        self.half_sd = np.std(self.half[1:], axis=0, ddof=1) if n else np.zeros(0)

    def _later(self, k: int, factor: float):
        j = [m for m, i in enumerate(self.cands)
             if self.tau[i] >= factor * self.tau[self.cands[k]] * (1 - 1e-9)]
        return j[0] if j else None

    def _pick(self, row: int) -> tuple[int, bool]:
        hits = np.flatnonzero(self.ok[row])
        return (int(hits[0]), True) if hits.size else (len(self.cands) - 1, False)

    @property
    def choice(self) -> tuple[int, int, float, bool]:
        """``(i0, i1, z, linear)`` of the data's window (the last candidate if none passes)."""
        if not self.cands:
            return 0, len(self.tau), math.nan, False
        k, found = self._pick(0)
        z = self.half[0, k] / self.half_sd[k] if self.half_sd[k] > 0 else math.nan
        return self.cands[k], self.ends[k], float(z), found


def summarize(paths_or_track, estimator: str = "time-averaged", skip: float = 0.0,
              window: tuple[float, float] | None = None,
              min_start: float = 0.0, frame: str = "array") -> dict[str, Any]:
    """The transport figures of an ensemble (``postarray transport --json``), in the array's
    frame or (``frame="lab"``) the laboratory's (:meth:`Track.in_lab`; the same for an
    untilted array)."""
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    track = paths_or_track if isinstance(paths_or_track, Track) else load_track(paths_or_track)
    if frame == "lab":
        track = track.in_lab()
    if skip > 0:
        track = track.skip(skip)
    return summary(track, *fit_both(track, estimator, window, min_start))


def fit_both(track: Track, estimator: str = "time-averaged",
             window: tuple[float, float] | None = None,
             min_start: float = 0.0) -> tuple[DispersionFit, DispersionFit]:
    """The fit of ``estimator`` (on ``window`` if given) and that of the other estimator."""
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {ESTIMATORS}, got {estimator!r}")
    other = ESTIMATORS[1 - ESTIMATORS.index(estimator)]
    return (fit_dispersion(track, estimator, window, min_start),
            fit_dispersion(track, other, min_start=min_start))


def summary(track: Track, fit: DispersionFit, other: DispersionFit) -> dict[str, Any]:
    """:func:`summarize` from fits already made (:func:`fit_both`)."""
    U, Ue = mean_velocity(track)
    return {"members": int(track.com.shape[0]), "time_unit": track.time_unit,
            "length_unit": track.length_unit, "duration": track.duration,
            "mean_velocity": U.tolist(), "mean_velocity_stderr": Ue.tolist(),
            "dispersion": fit.D.tolist(), "dispersion_stderr": fit.stderr.tolist(),
            "d_max": fit.d_max, "d_max_stderr": fit.d_max_stderr,
            "d_max_direction": fit.direction, "fit_window": list(fit.window),
            "estimator": fit.estimator, "min_start": fit.min_start,
            "linearity": {"z": fit.linearity_z, "linear": fit.linear,
                          "threshold": LINEARITY_Z},
            "cells_traversed": track.cells_traversed(), "spacing": track.spacing,
            "frame": track.frame, "tilt": track.tilt,
            "other_estimator": {"estimator": other.estimator, "dispersion": other.D.tolist(),
                                "dispersion_stderr": other.stderr.tolist(),
                                "fit_window": list(other.window), "d_max": other.d_max,
                                "d_max_stderr": other.d_max_stderr}}


def plot_msd(track: Track, path, fits: tuple[DispersionFit, DispersionFit] | None = None,
             title: str = "") -> Path:
    """Figure: ensemble ``Sigma(t)`` components with 95 % bootstrap bands (left) and the
    time-averaged MSD with the fitted line on its window (right); ``fits`` (either order,
    :func:`fit_both`) are drawn as they are, else both estimators are fitted by default."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {f.estimator: f for f in (fits or fit_both(track))}
    ens, tav = by["ensemble"], by["time-averaged"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    names = [r"$\Sigma_{xx}$", r"$\Sigma_{yy}$", r"$\Sigma_{xy}$"]
    for ax, f, label in ((axes[0], ens, "ensemble"), (axes[1], tav, "time-averaged")):
        for c, (name, col) in enumerate(zip(names, ("C0", "C1", "C2"))):
            ax.plot(f.lag, f.msd[:, c], color=col, lw=1.4, label=name)
            ax.fill_between(f.lag, f.msd_lo[:, c], f.msd_hi[:, c], color=col, alpha=0.25,
                            lw=0)
            comp = (0, 0) if c == 0 else (1, 1) if c == 1 else (0, 1)
            t = np.linspace(*f.window, 20)
            ax.plot(t, f.intercept[c] + 2 * f.D[comp] * t, "k--", lw=0.9)
        ax.axvspan(*f.window, color="0.9", zorder=-1)
        ax.set_xlabel(f"{'time' if label == 'ensemble' else 'lag'} [{track.time_unit}]")
        ax.set_ylabel(f"MSD [{track.length_unit}$^2$]")
        ax.set_title(f"{label}: D_max = {f.d_max:.4g} ± {f.d_max_stderr:.2g} "
                     f"(window {f.window[0]:.3g}..{f.window[1]:.3g})", fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(title or f"{track.com.shape[0]} members; bands: 95 % bootstrap over members; "
                 "dashed: fit on the grey window", fontsize=9)
    readable_log_ticks(fig)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
