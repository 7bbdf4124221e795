"""Independent second implementation of the filament-pillar encounter labels.

This module is written from the definitions alone -- the transport-mode description of the
paper (Sec. 3.1 of ``post_arrays_paper.tex``), ``physics.md`` Sec. 5 and the threshold list
below -- without opening the project's own classifier (``transport/modes.py``), its tests or its
data generator.  Its only purpose is to cross-check that classifier: where two honest readings
of the same words agree, the labels should agree; where they could differ, this module says so
through the ``ambiguous`` flag instead of pretending to a precision the definitions do not have.

Definitions used (lengths in a, times in tau, speeds in u_inf = ``mu_bar``;
advective time t_L = ``ell / mu_bar``):

1. Encounter: a maximal run of frames with ``gap < 0.05`` and one and the same closest pillar.
   Two runs at the same pillar, consecutive in the record (no run at another pillar between),
   are merged when the lift-off between them lasts at most 0.25 t_L; lift-off duration is
   (number of non-contact frames between them) * dt.  The merged encounter spans the lift-off.
   An encounter holding the first or the last frame of the record is censored.
2. Trapping (tested first): the centre-of-mass speed, |com(t + h) - com(t - h)| / (2 h) with
   2 h the nearest whole number of frames to 1 t_L (the window is clipped at the ends of the
   record, where it shrinks), is below 0.1 u_inf on a continuous run of encounter frames whose
   duration (frames * dt) is at least 2 t_L.  Note that a centred 1 t_L window trims about
   half a window off each end of a rest, so a rest of D t_L reads as roughly D - 1 + (a bit).
3. Vaulting: the direction of R_ee turns by at least 90 degrees from the first to the last
   frame of the encounter, the turn being the sum of per-frame signed increments
   atan2(r_k x r_k+1, r_k . r_k+1), and min |R_ee| / L >= 0.88 over the encounter.
4. Squeezing: the pore of the com, floor(com / spacing) componentwise, differs between the
   first and the last frame of the encounter, and min |R_ee| / L < 0.88 (bent at some frame).
5. Gliding: everything else.

Ambiguity.  Each threshold has a margin (the ``MARGIN_*`` constants).  The label is recomputed
with one threshold at a time moved to either edge of its margin (all others nominal); the
encounter is ``ambiguous`` when any such recomputation gives another label.  For the decision
thresholds this is the same as saying "the deciding quantity lies within the margin of its
threshold and that matters", e.g. the longest held run within 15 % of 2 t_L for a label that
hinges on it.  For the encounter boundaries (gap threshold, merge rule) the whole record is
re-segmented, and the encounter is ambiguous when it vanishes or when any perturbed encounter
overlapping it gets another label.  For the end pore, the com of the first and of the last
frame is shifted by up to ``MARGIN_PORE`` in each component; if that can flip "same pore" to
"different pore" (or back) and the flip changes the label, the encounter is ambiguous.  The
reasons are listed in ``why``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

# --- Nominal thresholds (the definitions) ---------------------------------------------------
GAP_CONTACT = 0.05  # contact when the node-to-surface gap is below this (a)
MERGE_LIFTOFF = 0.25  # runs at one pillar merge across a lift-off of at most this (t_L)
SPEED_WINDOW = 1.0  # com speed is displacement over a centred window of this length (t_L)
HELD_SPEED = 0.1  # "at rest": com speed below this (u_inf)
HELD_DURATION = 2.0  # trapping needs a continuous held run at least this long (t_L)
VAULT_TURN_DEG = 90.0  # vaulting needs |turn of R_ee| at least this (degrees)
STRAIGHT_RATIO = 0.88  # straight while |R_ee| / L >= this (12 % of L)

# --- Ambiguity margins (one threshold moved at a time to either edge) -----------------------
MARGIN_GAP = 0.10  # relative change of GAP_CONTACT used to re-segment (0.045 and 0.055 a)
MARGIN_MERGE = 0.10  # relative change of MERGE_LIFTOFF used to re-segment (0.225, 0.275 t_L)
MARGIN_HELD_SPEED = 0.15  # relative change of HELD_SPEED (0.085 and 0.115 u_inf)
MARGIN_HELD_DURATION = 0.15  # relative change of HELD_DURATION (1.7 and 2.3 t_L)
MARGIN_TURN_DEG = 10.0  # absolute change of VAULT_TURN_DEG (80 and 100 degrees)
MARGIN_STRAIGHT = 0.01  # absolute change of STRAIGHT_RATIO (0.87 and 0.89)
MARGIN_PORE = 0.02  # com shift (a, each component) that may move the start or end pore

# Relative tolerance for the "at most" / "at least" comparisons on sums of dt.
_EPS = 1e-9

MODES = ("trapping", "vaulting", "squeezing", "gliding")


@dataclass(frozen=True)
class Thresholds:
    """One set of thresholds; ``replace`` gives the perturbed copies."""

    gap: float = GAP_CONTACT
    merge: float = MERGE_LIFTOFF
    speed: float = HELD_SPEED
    held: float = HELD_DURATION
    turn: float = VAULT_TURN_DEG
    straight: float = STRAIGHT_RATIO


@dataclass(frozen=True)
class _Record:
    """The arrays of one filament, in the units of the module docstring."""

    com: np.ndarray
    ree: np.ndarray
    gap: np.ndarray
    pillar: np.ndarray
    ell: float
    spacing: np.ndarray
    dt: float
    t_l: float
    speed: np.ndarray  # com speed per frame, in u_inf


def _com_speed(com: np.ndarray, dt: float, t_l: float, mu_bar: float) -> np.ndarray:
    """Centred-window com speed in u_inf, window ~ SPEED_WINDOW t_L, clipped at the ends."""
    n = len(com)
    half = max(1, round(0.5 * SPEED_WINDOW * t_l / dt))
    k = np.arange(n)
    hi = np.minimum(k + half, n - 1)
    lo = np.maximum(k - half, 0)
    span = (hi - lo) * dt
    disp = np.linalg.norm(com[hi] - com[lo], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = np.where(span > 0, disp / np.where(span > 0, span, 1.0), np.inf)
    return speed / mu_bar


def _segments(rec: _Record, gap_thr: float, merge_tl: float) -> list[tuple[int, int]]:
    """Encounters as half-open frame ranges [a, b), in time order."""
    touch = rec.gap < gap_thr
    n = len(touch)
    if not touch.any():
        return []
    same = np.ones(n, dtype=bool)
    same[1:] = np.all(rec.pillar[1:] == rec.pillar[:-1], axis=1)
    prev_touch = np.concatenate(([False], touch[:-1]))
    starts = np.flatnonzero(touch & ~(prev_touch & same))
    next_touch = np.concatenate((touch[1:], [False]))
    next_same = np.concatenate((same[1:], [False]))
    stops = np.flatnonzero(touch & ~(next_touch & next_same)) + 1
    runs = [(int(a), int(b), tuple(int(v) for v in rec.pillar[a])) for a, b in zip(starts, stops)]
    limit = merge_tl * rec.t_l * (1.0 + _EPS)
    merged: list[list] = []
    for a, b, p in runs:
        if merged and merged[-1][2] == p and (a - merged[-1][1]) * rec.dt <= limit:
            merged[-1][1] = b
        else:
            merged.append([a, b, p])
    return [(a, b) for a, b, _ in merged]


def _longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-d boolean array."""
    if not mask.any():
        return 0
    padded = np.concatenate(([0], mask.astype(np.int8), [0]))
    edges = np.flatnonzero(np.diff(padded))
    return int((edges[1::2] - edges[::2]).max())


def _turn_deg(ree: np.ndarray) -> float:
    """Unwrapped signed rotation of R_ee from the first to the last row, in degrees."""
    if len(ree) < 2:
        return 0.0
    r0, r1 = ree[:-1], ree[1:]
    cross = r0[:, 0] * r1[:, 1] - r0[:, 1] * r1[:, 0]
    dot = np.sum(r0 * r1, axis=1)
    return float(np.degrees(np.sum(np.arctan2(cross, dot))))


def _pores(point: np.ndarray, spacing: np.ndarray, shift: float) -> set[tuple[int, ...]]:
    """Pore indices the point can fall in when each component moves by up to ``shift``."""
    per_axis = [
        sorted({int(np.floor((c + s) / S)) for s in (-shift, 0.0, shift)})
        for c, S in zip(point, spacing)
    ]
    return set(itertools.product(*per_axis))


@dataclass(frozen=True)
class _Features:
    """What the decision needs about one encounter (independent of the decision thresholds,
    except the held run, which is recomputed per speed threshold from ``speed``)."""

    speed: np.ndarray
    turn: float
    min_ratio: float
    pore_changed: bool
    pore_uncertain: bool


def _features(rec: _Record, a: int, b: int) -> _Features:
    ratio = np.linalg.norm(rec.ree[a:b], axis=1) / rec.ell
    p0 = tuple(np.floor(rec.com[a] / rec.spacing).astype(int))
    p1 = tuple(np.floor(rec.com[b - 1] / rec.spacing).astype(int))
    s0 = _pores(rec.com[a], rec.spacing, MARGIN_PORE)
    s1 = _pores(rec.com[b - 1], rec.spacing, MARGIN_PORE)
    can_same = bool(s0 & s1)
    can_differ = not (len(s0) == 1 and s0 == s1)
    return _Features(
        speed=rec.speed[a:b],
        turn=_turn_deg(rec.ree[a:b]),
        min_ratio=float(ratio.min()),
        pore_changed=p0 != p1,
        pore_uncertain=can_same and can_differ,
    )


def _decide(f: _Features, rec: _Record, thr: Thresholds, pore_changed: bool) -> tuple[str, str]:
    """Apply rules 2-5 in order; return (mode, reason)."""
    held = _longest_run(f.speed < thr.speed) * rec.dt / rec.t_l
    if held >= thr.held * (1.0 - _EPS):
        return "trapping", f"held {held:.3g} t_L at v < {thr.speed:.3g} u_inf"
    straight = f.min_ratio >= thr.straight
    if abs(f.turn) >= thr.turn and straight:
        return "vaulting", f"turn {f.turn:.1f} deg, min|Ree|/L {f.min_ratio:.3f}"
    if pore_changed and not straight:
        return "squeezing", f"pore changed, min|Ree|/L {f.min_ratio:.3f}"
    return "gliding", (
        f"held {held:.3g} t_L, turn {f.turn:.1f} deg, min|Ree|/L {f.min_ratio:.3f}, "
        f"pore {'changed' if pore_changed else 'same'}"
    )


def _mode(rec: _Record, a: int, b: int, thr: Thresholds) -> str:
    f = _features(rec, a, b)
    return _decide(f, rec, thr, f.pore_changed)[0]


def _decision_doubts(f: _Features, rec: _Record, mode: str) -> list[str]:
    """Reasons the label flips when one decision threshold moves within its margin."""
    base = Thresholds()
    moves = {
        "held speed": ("speed", HELD_SPEED * MARGIN_HELD_SPEED),
        "held duration": ("held", HELD_DURATION * MARGIN_HELD_DURATION),
        "turn": ("turn", MARGIN_TURN_DEG),
        "straightness": ("straight", MARGIN_STRAIGHT),
    }
    doubts = []
    for name, (field, delta) in moves.items():
        nominal = getattr(base, field)
        for value in (nominal - delta, nominal + delta):
            other = _decide(f, rec, replace(base, **{field: value}), f.pore_changed)[0]
            if other != mode:
                doubts.append(f"{name} at {value:.3g} gives {other}")
                break
    if f.pore_uncertain:
        other = _decide(f, rec, base, not f.pore_changed)[0]
        if other != mode:
            doubts.append(f"com within {MARGIN_PORE} a of a pore boundary ({other} possible)")
    return doubts


def _boundary_doubts(rec: _Record, a: int, b: int, mode: str) -> list[str]:
    """Reasons the label flips when the encounter is re-segmented within the margins."""
    base = Thresholds()
    doubts = []
    variants = [
        ("gap", base.gap * (1 - MARGIN_GAP), base.merge),
        ("gap", base.gap * (1 + MARGIN_GAP), base.merge),
        ("merge", base.gap, base.merge * (1 - MARGIN_MERGE)),
        ("merge", base.gap, base.merge * (1 + MARGIN_MERGE)),
    ]
    for name, gap_thr, merge_tl in variants:
        value = gap_thr if name == "gap" else merge_tl
        segs = _segments(rec, gap_thr, merge_tl)
        if (a, b) in segs:
            continue
        overlap = [(pa, pb) for pa, pb in segs if pa < b and pb > a]
        if not overlap:
            doubts.append(f"{name} at {value:.3g}: encounter vanishes")
            continue
        others = {_mode(rec, pa, pb, base) for pa, pb in overlap} - {mode}
        if others:
            doubts.append(f"{name} at {value:.3g}: {'/'.join(sorted(others))}")
    return doubts


def label(time, com, end_to_end, gap, pillar, ell, mu_bar, spacing) -> list[dict]:
    """Label every filament-pillar encounter of one record.

    Parameters follow the module docstring: ``time (T,)`` in tau at regular cadence,
    ``com (T, 2)`` and ``end_to_end (T, 2)`` in a, ``gap (T,)`` in a, ``pillar (T, 2)`` lattice
    indices of the closest pillar, ``ell = L / a``, ``mu_bar = u_inf`` in a / tau and
    ``spacing = (Sx, Sy)`` in a.  Returns one dict per encounter in time order with keys
    ``start``, ``stop`` (frames [start, stop)), ``mode``, ``censored``, ``ambiguous`` and ``why``.
    """
    time = np.asarray(time, dtype=float)
    n = len(time)
    if n == 0:
        return []
    dt = float(np.median(np.diff(time))) if n > 1 else 1.0
    t_l = float(ell) / float(mu_bar)
    com = np.asarray(com, dtype=float).reshape(n, 2)
    rec = _Record(
        com=com,
        ree=np.asarray(end_to_end, dtype=float).reshape(n, 2),
        gap=np.asarray(gap, dtype=float).reshape(n),
        pillar=np.asarray(pillar).astype(np.int64).reshape(n, 2),
        ell=float(ell),
        spacing=np.asarray(spacing, dtype=float).reshape(2),
        dt=dt,
        t_l=t_l,
        speed=_com_speed(com, dt, t_l, float(mu_bar)),
    )
    out = []
    for a, b in _segments(rec, GAP_CONTACT, MERGE_LIFTOFF):
        f = _features(rec, a, b)
        mode, why = _decide(f, rec, Thresholds(), f.pore_changed)
        doubts = _decision_doubts(f, rec, mode) + _boundary_doubts(rec, a, b, mode)
        if doubts:
            why += "; ambiguous: " + "; ".join(doubts)
        out.append(
            {
                "start": a,
                "stop": b,
                "mode": mode,
                "censored": bool(a == 0 or b == n),
                "ambiguous": bool(doubts),
                "why": why,
            }
        )
    return out


# --- Self-check on synthetic tracks ---------------------------------------------------------


def _track(t_end, dt, com_fn, ree_fn, contacts, pillar=(1, 1), far=0.4, touch=0.02):
    """Synthetic record: ``contacts`` is a list of (t0, t1) intervals with gap ``touch``."""
    t = np.arange(0.0, t_end + 0.5 * dt, dt)
    gap = np.full(t.shape, far)
    for t0, t1 in contacts:
        gap[(t >= t0) & (t < t1)] = touch
    pil = np.tile(np.asarray(pillar), (len(t), 1))
    return t, com_fn(t), ree_fn(t), gap, pil


def _self_check() -> bool:
    spacing = (2.0, 2.0)

    def line(x0, vx, y0, vy=0.0):
        return lambda t: np.column_stack((x0 + vx * t, y0 + vy * t))

    def fixed(rx, ry):
        return lambda t: np.column_stack((np.full(t.shape, rx), np.full(t.shape, ry)))

    def held_com(t_hold, duration):
        # approach at 1 u_inf along x, rest for ``duration``, slide off along +y at 1 u_inf
        def com(t):
            x = np.minimum(t, t_hold)
            y = 2.0 + np.clip(t - t_hold - duration, 0.0, None)
            return np.column_stack((x, y))

        return com

    def rotating(length, t0, t1, turn):
        def ree(t):
            th = turn * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
            return length * np.column_stack((np.cos(th), np.sin(th)))

        return ree

    half_turn = rotating(1.485, 1.0, 2.0, np.pi)  # |R_ee| = 0.99 L for ell = 1.5
    # (name, ell, mu_bar, track, expected modes, censored flags, ambiguous flags or None)
    cases = [
        (
            "straight slide past a pillar",
            1.0,
            1.0,
            _track(5.0, 0.01, line(0.3, 1.0, 2.55), fixed(1.0, 0.0), [(1.2, 2.4)]),
            ["gliding"],
            [False],
            [False],
        ),
        (
            "held 3 t_L in contact (reads 2.2 t_L through the window)",
            1.0,
            1.0,
            _track(7.0, 0.01, held_com(1.5, 3.0), fixed(0.0, 0.6), [(1.4, 4.8)]),
            ["trapping"],
            [False],
            [True],
        ),
        (
            "held 4 t_L in contact",
            1.0,
            1.0,
            _track(8.0, 0.01, held_com(1.5, 4.0), fixed(0.0, 0.6), [(1.4, 5.8)]),
            ["trapping"],
            [False],
            [False],
        ),
        (
            "straight, turns 180 deg in contact (t_L = 0.5)",
            1.5,
            3.0,
            _track(3.0, 0.005, line(0.3, 1.5, 2.7), half_turn, [(0.9, 2.1)]),
            ["vaulting"],
            [False],
            [False],
        ),
        (
            "straight, turns 85 deg in contact",
            1.0,
            1.0,
            _track(
                4.0,
                0.01,
                line(0.3, 0.5, 2.7),
                rotating(1.0, 1.0, 2.0, np.radians(85.0)),
                [(0.9, 2.1)],
            ),
            ["gliding"],
            [False],
            [True],
        ),
        (
            "bent, crosses into the next pore",
            1.0,
            1.0,
            _track(4.0, 0.01, line(0.5, 1.0, 2.7), fixed(0.6, 0.1), [(1.0, 2.0)]),
            ["squeezing"],
            [False],
            [False],
        ),
        (
            "two touches 0.2 t_L apart, record starts in contact",
            1.0,
            1.0,
            _track(
                4.0,
                0.01,
                line(0.3, 1.0, 2.55),
                fixed(1.0, 0.0),
                [(0.0, 0.5), (1.2, 1.6), (1.8, 2.3)],
            ),
            ["gliding", "gliding"],
            [True, False],
            [False, False],
        ),
    ]
    ok = True
    for name, ell, mu_bar, (t, c, r, g, p), modes, cens, amb in cases:
        res = label(t, c, r, g, p, ell, mu_bar, spacing)
        good = (
            [e["mode"] for e in res] == modes
            and [e["censored"] for e in res] == cens
            and (amb is None or [e["ambiguous"] for e in res] == amb)
        )
        ok &= good
        print(f"{'ok  ' if good else 'FAIL'} {name}")
        for e in res:
            print(
                f"     [{e['start']}, {e['stop']}) {e['mode']:9s} censored={e['censored']!s:5s}"
                f" ambiguous={e['ambiguous']!s:5s} {e['why']}"
            )
    return ok


if __name__ == "__main__":
    raise SystemExit(0 if _self_check() else 1)
