"""Contact time and contact-episode statistics of accepted steps (fiber.contact.loop)."""
from __future__ import annotations

import numpy as np
import pytest

from fiber.contact import loop as cs

EPS = 0.01


def _run(steps):
    st = np.zeros(cs.N_STATS)
    st[cs.S_MIN_GAP] = st[cs.S_MIN_DT] = np.inf
    st[cs.S_EP_START] = -1.0
    gh, eh = np.zeros(cs.N_GAP_BINS), np.zeros(cs.N_EP_BINS)
    for gmin, dt in steps:
        cs._record_accept(st, gh, eh, gmin, dt, EPS, False)
    return st, eh


def test_episodes_are_runs_of_steps_ending_in_contact():
    """out, in (2 steps), out, in (1 step), out, in (still open): two completed episodes of
    0.3 and 0.5, contact time 0.3 + 0.5 + 0.7, the open one not counted as an episode."""
    steps = [(0.1, 0.1), (0.005, 0.1), (0.002, 0.2), (0.05, 0.4), (0.001, 0.5), (0.5, 0.6),
             (0.003, 0.7)]
    st, eh = _run(steps)
    assert st[cs.S_T_CONTACT] == pytest.approx(1.5)
    assert st[cs.S_EPISODES] == 2 and st[cs.S_EPISODE_TIME] == pytest.approx(0.8)
    assert st[cs.S_IN_CONTACT] == 4 and st[cs.S_TIME] == pytest.approx(2.6)
    assert st[cs.S_EP_START] == pytest.approx(1.9)  # the open episode began at t = 1.9
    edges = np.linspace(cs.EP_LO, cs.EP_HI, cs.N_EP_BINS + 1)
    for d in (0.3, 0.5):
        b = np.searchsorted(edges, np.log10(d)) - 1
        assert eh[b] == 1
    assert eh.sum() == 2


def test_no_contact_no_episode():
    st, eh = _run([(0.5, 0.1)] * 5)
    assert st[cs.S_T_CONTACT] == 0 and st[cs.S_EPISODES] == 0 and eh.sum() == 0
    assert st[cs.S_EP_START] == -1.0


def test_pillar_interactions_and_the_vaulting_criterion():
    """Two contact runs of frames: in the first the filament stays straight (R_ee = L) and its
    end-to-end vector turns by 0.3 rad -- a vault; in the second R_ee drops to 0.8 L on the
    frame after contact (the window is widened by one frame) -- not a vault."""
    from validation.contact_cases import interactions

    gap = np.array([[0.1, 0.001, 0.002, 0.1, 0.1, 0.003, 0.1, 0.1]])
    length = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.8, 1.0])
    angle = np.array([0.0, 0.1, 0.2, 0.3, 0.3, 0.3, 0.3, 0.3])
    ends = (length * np.stack([np.cos(angle), np.sin(angle)]))[None].transpose(0, 2, 1)
    out = interactions(gap, ends, 1.0, 0.005)
    assert [(i["start"], i["stop"], i["vaulting"]) for i in out] == [(0, 4, True), (4, 7, False)]
    assert out[0]["turn"] == pytest.approx(0.3) and out[1]["min_ree"] == pytest.approx(0.8)
