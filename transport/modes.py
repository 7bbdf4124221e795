"""Transport modes per pillar encounter: trapping, vaulting, squeezing, gliding (physics.md
section 5, the paper's section 3.1), as functions of a filament run's saved frames only.

Input (:func:`load_frames`): the fine-cadence frames of :mod:`fiber.output` among obstacles,
``com``, ``end_to_end``, ``gap``, ``gap_other`` and ``pillar`` per member and frame, and the
scene's ``L/a``, ``mu_bar``, ``theta`` and ``spacing``. Times are in ``tau``; the criteria
below are in the flow's own units, lengths in ``a`` or ``L`` and times in the advective time
``t_L = L / u_inf = (L/a) / mu_bar tau`` (the time the mean flow takes to carry a filament
its own length), so they mean the same at every ``mu_bar``.

The criteria (:class:`Criteria`, defaults in brackets):

- **Encounter**: a maximal run of frames in which some node is within ``contact_gap``
  [0.05 a] of one pillar (the pillar of the closest node); lift-offs from the same pillar
  lasting up to ``merge`` [0.25 t_L] are bridged. An encounter cut by the start or the end of
  the run is *censored*: logged, but left out of fractions and hold-up statistics.
- **Trapping**: the centre of mass is *held*: its speed, averaged over a window of
  ``speed_window`` [1 t_L] centred on the frame, is below ``trap_speed`` [0.1 u_inf], for a
  contiguous stretch of at least ``trap_hold`` [2 t_L] within the encounter. Its hold-up
  time is the total held time within the encounter.
- **Vaulting** (not trapping): the end-to-end vector turns by at least ``vault_turn``
  [pi/2] over the encounter (the filament turns over on the pillar, its contact point a
  hinge) while ``|R_ee|`` stays within ``vault_ree`` [12 %] of ``L`` throughout.
- **Squeezing** (neither): the filament squeezes through a gap: its centre of mass ends the
  encounter in another pore than it began it (pores are the cells between four pillars,
  centred at ``(i + 1/2, j + 1/2) spacing``: it passed the gap beside the pillar while
  touching it) and it is bent there (``|R_ee| < (1 - vault_ree) L`` at some frame). Whether
  it also touched the pillar across the gap (``gap_other < contact_gap``) is logged
  (``two_pillars``); at the paper's point it rarely does (measured: 1 % of the encounters
  at Theta = 0, where 95 % of them pass a gap, folded into a U).
- **Gliding**: every other encounter (it slides along the pillar, or past it and through the
  gap straight, and leaves without reversing its orientation).

The turn angle is the unwrapped change of the end-to-end vector's direction from the first
to the last frame of the encounter (positive counter-clockwise); frames must be frequent enough
that it turns by less than pi/2 between two frames (checked where it decides: in encounters
at ``|R_ee| >= (1 - vault_ree) L``; the direction of a folded filament's short ``R_ee`` may
jump, and such an encounter is no vault whatever its turn). Fractions come with 95 %
bootstrap intervals over members (encounters of one member are not independent).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import h5netcdf
import numpy as np

MODES = ("trapping", "vaulting", "squeezing", "gliding")
#: Frame variables the classifier reads.
FRAME_VARIABLES = ("com", "end_to_end", "gap", "gap_other", "pillar")
N_BOOT, BOOT_SEED = 400, 20261217


@dataclass(frozen=True)
class Criteria:
    """Thresholds of the mode classifier (module docstring); lengths in ``a``, speeds in
    ``u_inf``, times in ``t_L = L / u_inf``."""

    contact_gap: float = 0.05
    merge: float = 0.25
    speed_window: float = 1.0
    trap_speed: float = 0.1
    trap_hold: float = 2.0
    vault_turn: float = math.pi / 2
    vault_ree: float = 0.12

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"Criteria.{f.name} must be a finite number > 0, got {v!r}")
        if self.vault_ree >= 1:
            raise ValueError(f"Criteria.vault_ree must be < 1 (a fraction of L), "
                             f"got {self.vault_ree!r}")


@dataclass(frozen=True)
class Frames:
    """Saved frames of an ensemble among pillars, the classifier's input."""

    time: np.ndarray          # (T,) tau
    com: np.ndarray           # (M, T, 2) a, unwrapped
    end_to_end: np.ndarray    # (M, T, 2) a
    gap: np.ndarray           # (M, T) a
    gap_other: np.ndarray     # (M, T) a
    pillar: np.ndarray        # (M, T, 2) lattice index
    members: np.ndarray       # (M,)
    ell: float                # L / a
    mu_bar: float             # u_inf in a / tau
    theta: float              # the flow's direction in the array's frame (flow.array_theta)
    spacing: np.ndarray       # the cell's sides (S_x, S_y)

    @property
    def t_adv(self) -> float:
        """``t_L = L / u_inf`` in ``tau``."""
        return self.ell / self.mu_bar


def load_frames(paths) -> Frames:
    """The classifier's frames from one filament run file or the chunks of one ensemble."""
    paths = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    if not paths:
        raise ValueError("no run files given")
    parts: dict[str, list] = {k: [] for k in (*FRAME_VARIABLES, "member")}
    time = attrs = None
    for p in paths:
        with h5netcdf.File(p, "r") as f:
            missing = [k for k in FRAME_VARIABLES if k not in f.variables]
            if missing:
                raise ValueError(f"{p}: no {', '.join(missing)} (a filament run among pillars "
                                 "written by this version saves them)")
            t = np.array(f["time"][...])
            a = dict(f.attrs)
            if time is None:
                time, attrs = t, a
            elif a.get("scene_toml") != attrs.get("scene_toml") or not np.array_equal(t, time):
                raise ValueError(f"{p}: another scene or other times than {paths[0]}")
            for k, values in parts.items():
                values.append(np.array(f[k][...]))
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    order = np.argsort(cat["member"])
    mu_bar = float(attrs["flow.mu_bar"])
    if not mu_bar > 0:
        raise ValueError("transport modes need a flow (flow.mu_bar > 0): their times are in "
                         "units of L / u_inf")
    return Frames(time, *(cat[k][order] for k in ("com", "end_to_end", "gap", "gap_other",
                                                   "pillar", "member")),
                  ell=float(attrs["filament.L_over_a"]), mu_bar=mu_bar,
                  # the flow's direction in the array's frame, the frame of the paths
                  theta=float(attrs["flow.theta"]) - float(attrs.get("flow.tilt", 0.0)),
                  spacing=np.array([attrs["obstacles.spacing"],
                                    attrs.get("obstacles.spacing_y") or attrs["obstacles.spacing"]],
                                   dtype=float))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of the runs of ``True`` in ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _encounter_spans(gap, pillar, contact_gap, merge_frames) -> list[tuple[int, int]]:
    """Frame spans ``[a, b)`` of the encounters of one member (same pillar, short lift-offs
    bridged)."""
    spans: list[list[int]] = []
    near = gap < contact_gap
    for a, b in _runs(near):
        # a run may touch several pillars in turn: split it where the closest pillar changes
        change = np.flatnonzero(np.any(pillar[a + 1:b] != pillar[a:b - 1], axis=1)) + a + 1
        for s, e in zip(np.concatenate([[a], change]), np.concatenate([change, [b]])):
            if (spans and e > s and np.array_equal(pillar[spans[-1][0]], pillar[s])
                    and s - spans[-1][1] <= merge_frames):
                spans[-1][1] = int(e)
            else:
                spans.append([int(s), int(e)])
    return [(a, b) for a, b in spans]


def windowed_speed(com: np.ndarray, dt: float, half: int) -> np.ndarray:
    """Centre-of-mass speed ``(T,)`` of one member averaged over ``2 half`` frames around each
    frame (one-sided at the ends)."""
    n = len(com)
    lo = np.clip(np.arange(n) - half, 0, n - 1)
    hi = np.clip(np.arange(n) + half, 0, n - 1)
    span = np.maximum(hi - lo, 1) * dt
    return np.hypot(*(com[hi] - com[lo]).T) / span


def classify(frames: Frames, criteria: Criteria | None = None) -> dict[str, np.ndarray]:
    """The encounter log of an ensemble: one entry per encounter (module docstring), as arrays
    ``member``, ``pillar (n, 2)``, ``start`` and ``duration`` (tau), ``mode`` (index into
    :data:`MODES`), ``turn`` (rad), ``min_ree`` (over ``L``), ``hold_up`` (tau),
    ``two_pillars`` and ``pore_change`` (bool), ``censored`` (bool)."""
    cr = criteria or Criteria()
    t = frames.time
    if len(t) < 3:
        raise ValueError(f"mode classification needs >= 3 frames, got {len(t)}")
    dt = float(np.median(np.diff(t)))
    ta = frames.t_adv
    merge_frames = round(cr.merge * ta / dt)
    half = max(1, round(0.5 * cr.speed_window * ta / dt))
    hold_frames = max(1, math.ceil(cr.trap_hold * ta / dt))
    u_inf = frames.mu_bar
    S = frames.spacing
    out: dict[str, list] = {k: [] for k in ("member", "pillar", "start", "duration", "mode",
                                            "turn", "min_ree", "hold_up", "two_pillars",
                                            "pore_change", "censored")}
    for m in range(len(frames.members)):
        com, ee = frames.com[m], frames.end_to_end[m]
        psi = np.unwrap(np.arctan2(ee[:, 1], ee[:, 0]))
        jumps = np.abs(np.diff(psi))
        speed = windowed_speed(com, dt, half) / u_inf
        held = speed < cr.trap_speed
        ree = np.hypot(ee[:, 0], ee[:, 1]) / frames.ell
        for a, b in _encounter_spans(frames.gap[m], frames.pillar[m], cr.contact_gap,
                                     merge_frames):
            straight_enough = float(ree[a:b].min()) >= 1.0 - cr.vault_ree
            if straight_enough and b - a > 1 and jumps[a:b - 1].max() > 0.5 * math.pi:
                raise ValueError(f"member {frames.members[m]}: the end-to-end vector turns by "
                                 f"{jumps[a:b - 1].max():.2f} rad between two frames at "
                                 f"t = {t[a]:.4g}; save frames more often (integrator."
                                 "save_every) to resolve the turn angle")
            inside = held[a:b]
            runs = [e - s for s, e in _runs(inside)]
            trapped = bool(runs) and max(runs) >= hold_frames
            turn = float(psi[b - 1] - psi[a])
            min_ree = float(ree[a:b].min())
            two = bool(np.any(frames.gap_other[m, a:b] < cr.contact_gap))
            pore_a = np.floor(com[a] / S)
            pore_b = np.floor(com[b - 1] / S)
            pore_change = bool(np.any(pore_a != pore_b))
            if trapped:
                mode = 0
            elif abs(turn) >= cr.vault_turn and min_ree >= 1.0 - cr.vault_ree:
                mode = 1
            elif pore_change and min_ree < 1.0 - cr.vault_ree:
                mode = 2
            else:
                mode = 3
            out["member"].append(int(frames.members[m]))
            out["pillar"].append(frames.pillar[m, a].astype(np.int64))
            out["start"].append(float(t[a]))
            out["duration"].append(float(t[b - 1] - t[a]) + dt)
            out["mode"].append(mode)
            out["turn"].append(turn)
            out["min_ree"].append(min_ree)
            out["hold_up"].append(float(inside.sum()) * dt if trapped else 0.0)
            out["two_pillars"].append(two)
            out["pore_change"].append(pore_change)
            out["censored"].append(a == 0 or b == len(t))
    dtypes = {"member": np.int64, "mode": np.int64, "two_pillars": bool, "pore_change": bool,
              "censored": bool}
    log = {k: np.array(v, dtype=dtypes.get(k, float)) for k, v in out.items()}
    log["pillar"] = log["pillar"].reshape(-1, 2).astype(np.int64)
    return log


def _per_member(log: dict[str, np.ndarray], members: np.ndarray | None = None,
                first: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``members`` and, per member and mode, the count of uncensored encounters and the time
    spent in them; ``first``: only each member's first ``first`` of them (by start)."""
    keep = ~log["censored"]
    mem, mode = log["member"][keep], log["mode"][keep]
    dur = log["duration"][keep] if "duration" in log else np.ones(len(mem))
    if first is not None:
        start = log["start"][keep] if "start" in log else np.arange(len(mem), dtype=float)
        order = np.lexsort((start, mem))
        mem, mode, dur = mem[order], mode[order], dur[order]
        rank = np.arange(len(mem)) - np.searchsorted(mem, mem)   # position within its member
        sel = rank < first
        mem, mode, dur = mem[sel], mode[sel], dur[sel]
    members = np.unique(log["member"]) if members is None else np.asarray(members)
    counts = np.zeros((len(members), len(MODES)))
    times = np.zeros_like(counts)
    index = {int(v): i for i, v in enumerate(members)}
    for m, k, d in zip(mem, mode, dur):
        counts[index[int(m)], k] += 1
        times[index[int(m)], k] += d
    return members, counts, times


def fractions(log: dict[str, np.ndarray], members: np.ndarray | None = None
              ) -> dict[str, dict[str, Any]]:
    """Mode fractions over the uncensored encounters of ``log``: by count (``fraction``) and
    by time (``time_fraction``, the share of the time spent in encounters: a few long traps
    can outweigh many short glides), each with its 95 % bootstrap interval over members
    (``members``: every member of the ensemble, including those without an encounter; default
    those in the log). Also the encounter count and members (``encounters``)."""
    members, counts, times = _per_member(log, members)
    n = len(members)
    out: dict[str, dict[str, Any]] = {}
    if n == 0 or counts.sum() == 0:
        for name in MODES:
            out[name] = {"fraction": math.nan, "ci95": [math.nan, math.nan],
                         "time_fraction": math.nan, "time_ci95": [math.nan, math.nan]}
        out["encounters"] = {"count": 0, "members": n}
        return out
    rng = np.random.default_rng(BOOT_SEED)
    w = rng.multinomial(n, np.full(n, 1.0 / n), size=N_BOOT).astype(float)

    def shares(per_member):
        boot = w @ per_member                                   # (B, modes)
        tot = boot.sum(axis=1, keepdims=True)
        b = np.divide(boot, tot, out=np.full_like(boot, np.nan), where=tot > 0)
        return per_member.sum(axis=0) / per_member.sum(), b

    f, fb = shares(counts)
    tf, tb = shares(times)
    for k, name in enumerate(MODES):
        out[name] = {"fraction": float(f[k]),
                     "ci95": [float(v) for v in np.nanpercentile(fb[:, k], [2.5, 97.5])],
                     "time_fraction": float(tf[k]),
                     "time_ci95": [float(v) for v in np.nanpercentile(tb[:, k], [2.5, 97.5])]}
    out["encounters"] = {"count": int(counts.sum()), "members": n}
    return out


def dominant(log: dict[str, np.ndarray], members: np.ndarray | None = None,
             first: int | None = 100, by: str = "count") -> dict[str, Any]:
    """The dominant mode of an ensemble (the paper's Fig 10b): the mode of most of the
    encounters pooled over members (``by="count"``), or of most of the time spent in them
    (``by="time"``: a few long traps can outweigh many short glides), each member's first
    ``first`` uncensored encounters (the paper: "the dominant events during the interaction of
    the polymer with one hundred pillars"; ``None``: all). ``probability``: the share of
    bootstrap resamplings of the members in which it still leads (near 1: decided; near 1/2: a
    tie with ``runner_up``). ``mode`` is ``None`` without an encounter."""
    if by not in ("count", "time"):
        raise ValueError(f"by must be 'count' or 'time', got {by!r}")
    members, counts, times = _per_member(log, members, first)
    weights = counts if by == "count" else times
    out = {"encounters": int(counts.sum()), "members": len(members), "first": first, "by": by}
    total = weights.sum(axis=0)
    if not total.sum() > 0:
        return out | {"mode": None, "fraction": math.nan, "probability": math.nan,
                      "runner_up": None, "runner_up_fraction": math.nan}
    order = np.argsort(-total, kind="stable")
    rng = np.random.default_rng(BOOT_SEED)
    n = len(members)
    boot = rng.multinomial(n, np.full(n, 1.0 / n), size=N_BOOT).astype(float) @ weights
    top = np.argmax(boot, axis=1)           # a tie goes to the mode first in MODES
    frac = total / total.sum()
    return out | {"mode": MODES[order[0]], "fraction": float(frac[order[0]]),
                  "probability": float(np.mean(top == order[0])),
                  "runner_up": MODES[order[1]], "runner_up_fraction": float(frac[order[1]])}


def ccdf(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Empirical complementary CDF ``P(X >= x)`` at the sorted values."""
    x = np.sort(np.asarray(values, dtype=float))
    return x, 1.0 - np.arange(len(x)) / max(len(x), 1)


def log_dataset(log: dict[str, np.ndarray], criteria: Criteria | None = None):
    """The encounter log as an :class:`xarray.Dataset` (dimension ``encounter``), the
    criteria as attributes."""
    import xarray as xr

    cr = criteria or Criteria()
    data = {k: (("encounter",), v) for k, v in log.items() if k not in ("pillar", "mode")}
    data["pillar"] = (("encounter", "xy"), log["pillar"])
    data["mode"] = (("encounter",), np.array([MODES[k] for k in log["mode"]], dtype=object))
    ds = xr.Dataset(data)
    for k in ("start", "duration", "hold_up"):
        ds[k].attrs["units"] = "tau"
    ds["turn"].attrs["units"] = "rad"
    ds["min_ree"].attrs["units"] = "L"
    ds.attrs.update({f"criteria.{k}": v for k, v in asdict(cr).items()})
    return ds


def criteria_text(criteria: Criteria | None = None) -> str:
    """The criteria in words (captions, README)."""
    c = criteria or Criteria()
    return (f"encounter: a node within {c.contact_gap:g} a of a pillar; trapping: COM speed "
            f"< {c.trap_speed:g} u_inf for >= {c.trap_hold:g} L/u_inf; vaulting: R_ee turns by "
            f">= {math.degrees(c.vault_turn):.0f} deg with |R_ee| >= {1 - c.vault_ree:.2f} L; "
            "squeezing: bent (|R_ee| below that) through the gap into another pore; gliding: "
            "the rest")


__all__ = ["MODES", "Criteria", "Frames", "ccdf", "classify", "criteria_text", "dominant",
           "fractions", "load_frames", "log_dataset", "windowed_speed"]

