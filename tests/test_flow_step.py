"""The flow term among pillars: the trapezoidal correction and the step chosen from its error."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fiber.contact import loop
from fiber.contact.params import ObstacleParams
from fiber.contact.stepper import ContactStepper
from fiber.initial import initial_states
from fiber.kernels import normals_per_step
from fiber.rng import normals_reference
from fiber.scene import Ensemble, Filament, Integrator, Scene
from flow.field import Extension, NoFlow


def _stepper(flow, term="trapezoid", tol=0.0, dt=2e-5, mu_bar=3e3, lp=20.0):
    fil = Filament(L_over_a=0.8, lp_over_L=lp, nodes=16, center=(-0.9, 0.25), angle=0.4)
    ob = ObstacleParams(spacing=math.inf)
    st = ContactStepper(fil, dt, ob, flow, mu_bar=mu_bar, seed=4, flow_term=term,
                        flow_tolerance=tol)
    q = initial_states(Scene(filament=fil, ensemble=Ensemble(size=3)))
    return st, q


# heun's estimate differences the nodal velocities of the two ends, each in its own frames,
# rather than mapping the rate difference through the start's frames: a few % apart
@pytest.mark.parametrize("term, rel", [("trapezoid", 0.02), ("heun", 0.05)])
def test_flow_error_estimate_is_the_correction_and_vanishes_without_flow(term, rel):
    st, q = _stepper(Extension(1.0), term=term, dt=2e-6)
    z = normals_reference(4, 0, 0, normals_per_step(16))
    out = st.hard_step_once(q[0], z)
    euler, _ = _stepper(Extension(1.0), term="euler", dt=2e-6)
    out_e = euler.hard_step_once(q[0], z)
    assert out["flow_error"] > 0 and out_e["flow_error"] == 0
    # the estimate is the largest nodal displacement between the two flow terms (no contact),
    # linearised at the step's start: exact to first order in the step's rotation
    assert out["rows"] == 0 and out_e["rows"] == 0
    diff = np.hypot(*(out["x_new"] - out_e["x_new"]).T).max()
    assert out["flow_error"] == pytest.approx(diff, rel=rel)
    still, _ = _stepper(NoFlow(), term=term)
    assert still.hard_step_once(q[0], z)["flow_error"] == 0


def test_step_follows_the_flow_tolerance():
    """A tight tolerance shrinks the steps below ``dt_max`` and keeps every accepted estimate
    below the rejection bound; a loose one runs at ``dt_max``; both are reproducible."""
    tight, q = _stepper(Extension(1.0), tol=2e-5)
    q1 = q.copy()
    tight.advance(q1, np.arange(3), 0, 50)
    s = tight.stats
    assert np.all(s["mean_dt"] < 0.7 * tight.dt)
    again, _ = _stepper(Extension(1.0), tol=2e-5)
    q2 = q.copy()
    again.advance(q2, np.arange(3), 0, 50)
    np.testing.assert_array_equal(q1, q2)
    loose, _ = _stepper(Extension(1.0), tol=0.5)
    q3 = q.copy()
    loose.advance(q3, np.arange(3), 0, 50)
    assert np.all(loose.stats["mean_dt"] == pytest.approx(loose.dt, rel=1e-9))
    assert np.all(loose.stats["rejected_flow"] == 0)


@pytest.mark.parametrize("term", ["trapezoid", "heun"])
def test_flow_tolerance_changes_nothing_without_flow(term):
    a, q = _stepper(NoFlow(), term=term, tol=1e-6)
    b, _ = _stepper(NoFlow(), term="euler")
    qa, qb = q.copy(), q.copy()
    a.advance(qa, np.arange(3), 0, 40)
    b.advance(qb, np.arange(3), 0, 40)
    np.testing.assert_array_equal(qa, qb)


def test_flow_factor_bounds():
    assert loop._flow_factor(0.0, 1e-3, 1.25) == 1.25
    assert loop._flow_factor(1.0, 0.0, 1.25) == 1.25
    assert loop._flow_factor(1.0, 1e-6, 1.25) == loop.FLOW_SHRINK_MIN
    assert loop._flow_factor(1e-3, 1e-3, 1.25) == pytest.approx(loop.SAFETY)


@pytest.mark.parametrize("kw, key", [
    ({"flow_term": "rk4"}, "integrator.flow_term"),
    ({"flow_tolerance": -1e-3, "flow_term": "trapezoid"}, "integrator.flow_tolerance"),
    ({"flow_tolerance": 1e-3}, "integrator.flow_tolerance"),   # needs the trapezoid
])
def test_bad_flow_settings_name_the_key(kw, key):
    with pytest.raises(ValueError, match=key):
        Integrator(**kw)


def test_flow_tolerance_needs_the_hard_rule():
    fil = Filament(L_over_a=0.8, nodes=16)
    with pytest.raises(ValueError, match="flow_tolerance"):
        ContactStepper(fil, 1e-5, ObstacleParams(spacing=math.inf, rule="evans"),
                       Extension(1.0), flow_term="trapezoid", flow_tolerance=1e-3)
