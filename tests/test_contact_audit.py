"""The independent re-check of accepted states (fiber.contact.audit) finds what it must."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fiber.contact.audit import StateAudit
from fiber.contact.loop import _trace
from fiber.contact.params import ObstacleParams
from fiber.contact.stepper import ContactStepper
from fiber.run import initial_states
from fiber.scene import Filament, Scene
from flow.field import Uniform
from flow.shapes import make_shape


def _straight(x0, y0, angle, segments, ds):
    return np.r_[x0, y0, np.full(segments, angle)]


def test_node_inside_a_far_cell_is_found_with_its_depth():
    """A node 1e-3 inside the pillar of cell (3, -2) of a lattice: counted, gap exact."""
    audit = StateAudit(make_shape("circle"), 1.2, 0.05)
    x0, y0 = 3 * 1.2 + 0.5 - 1e-3, -2 * 1.2  # first node just inside, filament along +y
    audit.add(_straight(x0, y0, math.pi / 2, 10, 0.05)[None])
    assert audit.penetrating == 1 and audit.min_gap == pytest.approx(-1e-3, abs=1e-14)


def test_chord_depth_equals_the_sagitta():
    """A segment whose two ends sit on the circle cuts it by exactly the sagitta, the bound."""
    ds, r = 0.04, 0.5
    audit = StateAudit(make_shape("circle"), math.inf, ds)
    y = math.sqrt(r * r - ds * ds / 4) + 1e-13  # both ends just outside
    audit.add(_straight(-ds / 2, y, 0.0, 1, ds)[None])
    sag = r - math.sqrt(r * r - ds * ds / 4)
    assert audit.penetrating == 0 and audit.cutting == 1
    assert audit.segment_depth == pytest.approx(sag, rel=1e-8)
    assert audit.sagitta_bound == pytest.approx(sag, rel=1e-12)


def test_corner_cut_has_no_curvature_bound():
    """A diamond's corner (1, 0) cut by a vertical segment at x = 0.99 whose ends lie outside:
    depth 0.01 / sqrt(2) measured; no sagitta bound for a polygon."""
    shape = make_shape("polygon", vertices=[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    audit = StateAudit(shape, math.inf, 0.1)
    audit.add(_straight(0.99, -0.05, math.pi / 2, 1, 0.1)[None])
    assert audit.penetrating == 0
    assert audit.segment_depth == pytest.approx(0.01 / math.sqrt(2), rel=1e-6)
    assert math.isinf(audit.sagitta_bound) and shape.min_curvature_radius() == 0.0


def test_min_curvature_radius_of_the_ellipse_matches_the_generic_estimate():
    e = make_shape("ellipse", semi_x=0.6, semi_y=0.4)
    t = np.linspace(0.0, 2 * math.pi, 20001)
    d1, d2 = e.boundary(t, 1), e.boundary(t, 2)
    kappa = np.abs(d1[0] * d2[1] - d1[1] * d2[0]) / np.hypot(d1[0], d1[1]) ** 3
    assert e.min_curvature_radius() == pytest.approx(1 / kappa.max(), rel=1e-8)


def test_trace_stores_then_counts():
    trace, n = np.zeros((1, 2, 3)), np.zeros(1, dtype=np.int64)
    for k in range(3):
        _trace(trace, n, 0, np.full(3, float(k + 1)))
    assert n[0] == 3 and trace[0, :, 0].tolist() == [1.0, 2.0]


def test_audit_sees_every_accepted_state_and_catches_a_kernel_that_lets_nodes_in():
    """Uniform flow presses a filament onto a pillar. The stepper's contact uses a pillar of
    diameter 0.98 (a stand-in for a wrong gap kernel); an audit of the true pillar (diameter 1)
    counts every accepted state and finds the nodes inside, which the loop's own statistics
    cannot show."""
    fil = Filament(L_over_a=1.0, nodes=12, angle=math.pi / 2, center=(-0.53, 0.0))
    st = ContactStepper(fil, 1e-6, ObstacleParams(shape_params=(("diameter", 0.98),), spacing=math.inf),
                        Uniform(1.0, 0.0), mu_bar=1e4)
    audit = st.attach_audit()
    st.audit = StateAudit(make_shape("circle", diameter=1.0), math.inf, fil.ds)
    q = initial_states(Scene(filament=fil))
    st.advance(q, np.arange(1), 0, 400)
    s = st.stats
    assert st.audit.states == s["accepted"][0] + 1 and st.audit.unchecked == 0
    assert s["penetrating"][0] == 0 and s["min_gap"][0] > 0  # the loop sees nothing wrong
    assert st.audit.penetrating > 0 and st.audit.min_gap < -1e-3
    assert audit.states == 0  # the replaced audit got nothing
