"""The transport-mode classifier (transport.modes) on synthetic encounters with a known answer."""
from __future__ import annotations

import math

import numpy as np
import pytest

from transport.modes import MODES, Criteria, Frames, ccdf, classify, dominant, fractions

ELL, MU, S = 0.7, 8e3, 1.2
T_ADV = ELL / MU          # L / u_inf in tau
DT = T_ADV / 20           # 20 frames per advective time


def frames(n, com, ee, gap, gap_other=None, pillar=None) -> Frames:
    """One member's synthetic frames (arrays of length ``n``)."""
    t = DT * np.arange(n)
    gap_other = np.full(n, np.inf) if gap_other is None else gap_other
    pillar = np.zeros((n, 2), np.int32) if pillar is None else pillar
    return Frames(t, com[None], ee[None], gap[None], gap_other[None], pillar[None],
                  np.array([0]), ELL, MU, 0.0, S)


def moving(n, speed=2.0, start=(0.3, 0.6)):
    """COM moving along x at ``speed`` u_inf."""
    t = DT * np.arange(n)
    return np.column_stack([start[0] + speed * MU * t, np.full(n, start[1])])


def straight(n, angle=0.0):
    return np.tile([ELL * math.cos(angle), ELL * math.sin(angle)], (n, 1))


def contact(n, a, b, inside=0.01, outside=0.3):
    g = np.full(n, outside)
    g[a:b] = inside
    return g


def only(log):
    assert len(log["mode"]) == 1, log
    return MODES[log["mode"][0]]


def test_glide_past_a_pillar():
    n = 200
    log = classify(frames(n, moving(n), straight(n), contact(n, 50, 90)))
    assert only(log) == "gliding"
    assert log["duration"][0] == pytest.approx(40 * DT)
    assert not log["censored"][0]
    assert log["hold_up"][0] == 0.0


def test_trap_holds_the_centre_of_mass():
    n = 400
    com = moving(n)
    com[100:300] = com[100]          # held for 200 frames = 10 t_L
    com[300:] = com[100] + (com[300:] - com[300])
    log = classify(frames(n, com, straight(n), contact(n, 90, 310)))
    assert only(log) == "trapping"
    # held frames: the windowed speed is below 0.1 u_inf inside the plateau (less a half window)
    assert 180 * DT <= log["hold_up"][0] <= 210 * DT


def test_a_short_stop_is_not_a_trap():
    n = 400
    com = moving(n)
    com[100:130] = com[100]          # 30 frames = 1.5 t_L < trap_hold = 2 t_L
    com[130:] = com[100] + (com[130:] - com[130])
    assert only(classify(frames(n, com, straight(n), contact(n, 90, 140)))) == "gliding"


def test_vault_turns_over_at_full_length():
    n = 200
    ang = np.concatenate([np.zeros(60), np.linspace(0, math.pi, 40), np.full(100, math.pi)])
    ee = np.column_stack([ELL * np.cos(ang), ELL * np.sin(ang)])
    log = classify(frames(n, moving(n), ee, contact(n, 55, 105)))
    assert only(log) == "vaulting"
    assert log["turn"][0] == pytest.approx(math.pi, abs=1e-9)
    assert log["min_ree"][0] == pytest.approx(1.0)


def test_a_bent_turn_is_not_a_vault():
    n = 200
    ang = np.concatenate([np.zeros(60), np.linspace(0, math.pi, 40), np.full(100, math.pi)])
    r = np.full(n, ELL)
    r[70:90] = 0.6 * ELL             # folded on the way: |R_ee| leaves the 12 % band
    ee = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    slow = moving(n, speed=0.2)      # stays in its pore: not a squeeze either
    log = classify(frames(n, slow, ee, contact(n, 55, 105)))
    assert only(log) == "gliding"
    assert log["min_ree"][0] == pytest.approx(0.6)


def test_squeeze_passes_a_gap_bent():
    n = 200
    com = moving(n, start=(-0.3, 0.6))   # from pore -1 into pore 2 during the contact
    bent = straight(n) * 0.5             # |R_ee| = L / 2: folded
    log = classify(frames(n, com, bent, contact(n, 5, 40)))
    assert only(log) == "squeezing"
    assert log["pore_change"][0] and not log["two_pillars"][0]
    # straight through the gap: a glide
    assert only(classify(frames(n, com, straight(n), contact(n, 5, 40)))) == "gliding"
    # bent but staying in its pore: a glide; touching the pillar across the gap is logged
    g2 = np.full(n, 0.4)
    g2[10:30] = 0.02
    com = moving(n, speed=0.2, start=(0.3, 0.6))
    log = classify(frames(n, com, bent, contact(n, 5, 40), gap_other=g2))
    assert only(log) == "gliding" and log["two_pillars"][0] and not log["pore_change"][0]


def test_encounters_split_by_pillar_and_merged_over_short_lift_offs():
    n = 300
    g = contact(n, 20, 60)
    g[40:43] = 0.2                   # a 3-frame lift-off (< 0.25 t_L = 5 frames): bridged
    g[150:200] = 0.01
    pillar = np.zeros((n, 2), np.int32)
    pillar[100:] = [1, 0]            # the second contact is with the next pillar
    log = classify(frames(n, moving(n), straight(n), g, pillar=pillar))
    assert len(log["mode"]) == 2
    assert log["duration"][0] == pytest.approx(40 * DT)
    assert log["pillar"].tolist() == [[0, 0], [1, 0]]
    g[40:50] = 0.2                   # 10 frames: two encounters at the same pillar
    assert len(classify(frames(n, moving(n), straight(n), g, pillar=pillar))["mode"]) == 3


def test_censored_encounters_are_logged_but_not_counted():
    n = 200
    log = classify(frames(n, moving(n), straight(n), contact(n, 0, 30)))
    assert log["censored"].tolist() == [True]
    f = fractions(log)
    assert f["encounters"]["count"] == 0 and math.isnan(f["gliding"]["fraction"])


def test_unresolved_turn_is_refused():
    n = 100
    ang = np.zeros(n)
    ang[50:] = 2.0                   # a 2 rad jump between two frames
    ee = np.column_stack([ELL * np.cos(ang), ELL * np.sin(ang)])
    with pytest.raises(ValueError, match="save_every"):
        classify(frames(n, moving(n), ee, contact(n, 40, 60)))
    # a folded filament's short R_ee may flip between frames: no vault to resolve, no error
    log = classify(frames(n, moving(n, speed=0.2), 0.5 * ee, contact(n, 40, 60)))
    assert only(log) == "gliding"


@pytest.mark.parametrize("key,value", [("contact_gap", 0.0), ("trap_hold", math.inf),
                                       ("vault_ree", 1.5), ("trap_speed", -1.0)])
def test_bad_criteria_name_the_parameter(key, value):
    with pytest.raises(ValueError, match=key):
        Criteria(**{key: value})


def test_fractions_with_intervals_over_members():
    # 3 members: member 0 glides 3 times, member 1 is trapped once, member 2 has no encounter
    log = {"member": np.array([0, 0, 0, 1]), "mode": np.array([3, 3, 3, 0]),
           "censored": np.zeros(4, bool), "duration": np.array([1.0, 1.0, 1.0, 9.0])}
    f = fractions(log, members=np.array([0, 1, 2]))
    assert f["gliding"]["fraction"] == pytest.approx(0.75)
    assert f["trapping"]["fraction"] == pytest.approx(0.25)
    assert f["vaulting"]["fraction"] == 0.0
    lo, hi = f["gliding"]["ci95"]
    assert lo <= 0.75 <= hi and hi - lo > 0.1       # three members: a wide interval
    assert f["encounters"] == {"count": 4, "members": 3}
    assert sum(f[m]["fraction"] for m in MODES) == pytest.approx(1.0)
    # by time, the one long trap outweighs the three glides
    assert f["trapping"]["time_fraction"] == pytest.approx(0.75)
    assert f["gliding"]["time_fraction"] == pytest.approx(0.25)
    lo, hi = f["trapping"]["time_ci95"]
    assert lo <= 0.75 <= hi


def test_dominant_mode_counts_each_members_first_encounters():
    """Member 0 glides 5 times then is trapped 10 times; member 1 squeezes 4 times. Over all
    encounters trapping leads (10 of 19); over each member's first 5, gliding does (5 of 9)."""
    mem = np.array([0] * 15 + [1] * 4)
    mode = np.array([3] * 5 + [0] * 10 + [2] * 4)
    start = np.concatenate([np.arange(15.0), np.arange(4.0)])
    order = np.random.default_rng(1).permutation(len(mem))     # the log's order is irrelevant
    log = {"member": mem[order], "mode": mode[order], "start": start[order],
           "censored": np.zeros(len(mem), bool)}
    every = dominant(log, first=None)
    assert (every["mode"], every["encounters"]) == ("trapping", 19)
    assert every["fraction"] == pytest.approx(10 / 19)
    early = dominant(log, first=5)
    assert (early["mode"], early["runner_up"], early["encounters"]) == ("gliding", "squeezing", 9)
    assert early["fraction"] == pytest.approx(5 / 9)
    # two members: a resampling draws member 1 twice about a quarter of the time, and then
    # squeezing leads; the probability says the call is not decided
    assert 0.55 < early["probability"] < 0.95
    # by time: member 1's four squeezes last 10 each, the rest 1: squeezing holds 40 of 55
    log["duration"] = np.where(log["mode"] == 2, 10.0, 1.0)
    timed = dominant(log, first=None, by="time")
    assert (timed["mode"], timed["by"]) == ("squeezing", "time")
    assert timed["fraction"] == pytest.approx(40 / 55) and timed["encounters"] == 19
    with pytest.raises(ValueError, match="by must be"):
        dominant(log, by="length")


def test_dominant_mode_is_decided_by_many_members_and_absent_without_encounters():
    rng = np.random.default_rng(2)
    mem = np.repeat(np.arange(40), 10)
    mode = np.where(rng.random(400) < 0.7, 3, 1)               # 70 % gliding, 30 % vaulting
    log = {"member": mem, "mode": mode, "start": np.tile(np.arange(10.0), 40),
           "censored": np.zeros(400, bool)}
    d = dominant(log)
    assert d["mode"] == "gliding" and d["probability"] == 1.0 and d["runner_up"] == "vaulting"
    none = dominant({"member": np.array([0]), "mode": np.array([3]), "start": np.array([0.0]),
                     "censored": np.array([True])})
    assert none["mode"] is None and none["encounters"] == 0


def test_ccdf():
    x, p = ccdf(np.array([3.0, 1.0, 2.0]))
    assert x.tolist() == [1.0, 2.0, 3.0]
    assert p.tolist() == pytest.approx([1.0, 2 / 3, 1 / 3])


def _excerpt(data, i: int) -> Frames:
    """Excerpt ``i`` of a ``tests/data`` file as one member's frames; ``params_i`` is ``(L/a,
    mu_bar, theta, spacing...)``, the spacing one number (square cell) or its two sides."""
    ell, mu, theta, *spacing = data[f"params_{i}"]
    return Frames(data[f"time_{i}"], *(data[f"{k}_{i}"][None] for k in (
        "com", "end_to_end", "gap", "gap_other", "pillar")), np.array([0]), float(ell),
        float(mu), float(theta), float(spacing[0]) if len(spacing) == 1 else np.array(spacing))


def _picked():
    """Hand-picked simulated encounters (tests/data/make_encounters.py): the mode read off each
    one's conformation sequence by eye."""
    from pathlib import Path

    data = np.load(Path(__file__).parent / "data" / "encounters.npz")
    n = len([k for k in data.files if k.startswith("mode_")])
    for i in range(n):
        yield str(data[f"mode_{i}"]), int(data[f"offset_{i}"]), _excerpt(data, i)


@pytest.mark.parametrize("expected,offset,fr", list(_picked()),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_hand_picked_simulated_encounters(expected, offset, fr):
    log = classify(fr)
    k = int(np.flatnonzero(np.isclose(log["start"], fr.time[offset]))[0])
    assert not log["censored"][k]
    assert MODES[log["mode"][k]] == expected


def _labelled():
    """Encounters drawn at random (stratified by the independent rule's label) and labelled by
    ``tests/independent_modes.py``, written from the paper's definitions without the classifier
    (tests/data/make_labelled.py)."""
    from pathlib import Path

    data = np.load(Path(__file__).parent / "data" / "labelled_encounters.npz")
    n = len([k for k in data.files if k.startswith("mode_")])
    for i in range(n):
        a, b = (int(v) for v in data[f"span_{i}"])
        yield (str(data[f"source_{i}"]), str(data[f"mode_{i}"]),
               bool(data[f"ambiguous_{i}"]), a, b, _excerpt(data, i))


def _overlapping(log, fr, a: int, b: int) -> int | None:
    """The classifier's encounter overlapping frames ``[a, b)`` most (the two rules may draw
    an encounter's edges a frame or a short lift-off apart)."""
    dt = float(np.median(np.diff(fr.time)))
    best, most = None, 0
    for k in range(len(log["start"])):
        s = round(float(log["start"][k] - fr.time[0]) / dt)
        e = s + round(float(log["duration"][k]) / dt)
        overlap = min(b, e) - max(a, s)
        if overlap > most:
            best, most = k, overlap
    return best


def test_the_classifier_agrees_with_an_independent_rule_on_random_encounters():
    """Every encounter the independent rule labels unambiguously (its decision is not within a
    stated margin of a threshold, ``tests/independent_modes.py``) gets the same mode from the
    classifier; each mode is represented."""
    cases = list(_labelled())
    clear = [c for c in cases if not c[2]]
    disagree = []
    for source, mode, _, a, b, fr in clear:
        log = classify(fr)
        k = _overlapping(log, fr, a, b)
        got = None if k is None else MODES[log["mode"][k]]
        if got != mode:
            disagree.append(f"{source}: independent {mode}, classifier {got}")
    assert not disagree, "; ".join(disagree)
    assert {c[1] for c in clear} == set(MODES)
    assert len(clear) >= 0.75 * len(cases)
