"""The member-batched contact loop (advance_contact_b) against the member-by-member one:
the same states, statistics and accepted states, bit for bit, whatever the batch size."""
import copy
import math

import numpy as np
import pytest

import fiber.batched as fb
from fiber.contact.stepper import contact_stepper_for
from fiber.initial import initial_states
from fiber.scene import Scene

PRESSED = {"filament": {"L_over_a": 1.0, "lp_over_L": 20.0, "nodes": 16,
                        "angle": math.pi / 2, "center": [-0.53, 0.0]},
           "flow": {"kind": "uniform", "mu_bar": 1e5},
           "integrator": {"dt": 4e-7, "t_end": 8e-5, "save_every": 50, "seed": 7},
           "ensemble": {"size": 5},
           "obstacles": {"shape": "circle", "spacing": math.inf, "rule": "hard"}}
SQUARE = {"shape": "polygon", "vertices": [[0.45, -0.45], [0.45, 0.45], [-0.45, 0.45],
                                           [-0.45, -0.45]]}


def _run(d, batched):
    scene = Scene.from_dict(d)
    st = contact_stepper_for(scene)
    assert st.batchable
    st.batched = "always" if batched else "never"
    audit = st.attach_audit()
    q = initial_states(scene)
    n = scene.integrator.n_steps
    st.advance(q, np.arange(len(q)), 0, n // 2)
    st.advance(q, np.arange(len(q)), n // 2, n - n // 2)
    return q, copy.deepcopy(st._state), audit


@pytest.mark.parametrize("case", ["circle-heun", "square-euler", "circle-reflect"])
def test_batched_contact_loop_is_the_member_loop_bit_for_bit(case, monkeypatch):
    """A filament pressed onto a pillar (mu_bar = 1e5: contact rows, repairs and rejections in
    most steps; dt = 4e-7 makes some rejections), on a circle with the Heun flow term, on a square (segment rows at corners),
    and with the reflection scheme: every state, statistic, histogram and audited state of the
    batched loop (batches of 1, 2 and 8) equals the member loop's."""
    d = copy.deepcopy(PRESSED)
    if case == "circle-heun":
        d["integrator"]["flow_term"] = "heun"
    elif case == "square-euler":
        d["obstacles"].update(SQUARE)
    else:
        d["obstacles"]["scheme"] = "reflection"
    q_ref, s_ref, a_ref = _run(d, False)
    stats = s_ref["stats"]
    from fiber.contact import loop as cs
    assert stats[:, cs.S_ACTIVE_STEPS].sum() > 0 and stats[:, cs.S_REPAIRS].sum() > 0
    assert stats[:, cs.S_REJECTED].sum() > 0
    for lanes in (1, 2, 8):  # the batch size the loop takes (it does not change the numbers)
        monkeypatch.setattr(fb, "LANES", lanes)
        q, s, a = _run(d, True)
        assert np.array_equal(q, q_ref), lanes
        for k in s_ref:
            assert np.array_equal(s[k], s_ref[k]), (lanes, k)
        assert (a.states, a.unchecked, a.min_gap) == (a_ref.states, a_ref.unchecked, a_ref.min_gap)
        assert a.states > 0
