"""Contact at convex corners (issue 15): a segment between two outside nodes must not lie across
a polygon's corner. The corner kernel (flow.obstacle_kernels.segment_corner) against the audit's
independent golden-section search, its lattice folding, and the hard step's segment rows."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fiber.contact.audit import StateAudit
from fiber.integrate import run_states
from fiber.run import initial_states, stepper_for
from fiber.scene import Scene
from flow import obstacle_kernels as ok
from flow.shapes import Polygon, RegularPolygon

SHAPES = [RegularPolygon(3, 1.0, 0.3),
          Polygon(((0.5, -0.1), (0.2, 0.4), (-0.45, 0.2), (-0.3, -0.35)))]


def _segments_near(shape, rng, count, ell):
    """Segments of length ``ell`` around the corners of ``shape`` with both ends outside."""
    c = shape.corners()
    mid = c[rng.integers(len(c), size=count)] + rng.normal(0.0, 0.6 * ell, (count, 2))
    phi = rng.uniform(0.0, 2 * math.pi, count)
    d = 0.5 * ell * np.column_stack([np.cos(phi), np.sin(phi)])
    a, b = mid - d, mid + d
    outside = (shape.signed_distance(a)[0] > 0) & (shape.signed_distance(b)[0] > 0)
    return a[outside], b[outside]


@pytest.mark.parametrize("shape", SHAPES, ids=["triangle", "quadrilateral"])
def test_segment_corner_finds_exactly_the_cuts(shape):
    """Over random segments with outside ends: the kernel says ``h < 0`` exactly where the
    audit's golden-section search on the NumPy signed distance finds a cut, and ``-h`` bounds the
    cut's depth (the way out along the normal is at least as deep as any point is inside). A
    corner the segment clears (``0 <= h < inf``) lies at distance ``h`` from the segment's point
    at ``s``, and that point is its nearest on the segment."""
    ell = 0.0625
    rng = np.random.default_rng(11)
    a, b = _segments_near(shape, rng, 40000, ell)
    _, params = shape.distance_kernel()
    out = np.array([ok.segment_corner(params, *a[i], *b[i], 0.05) for i in range(len(a))])
    h, n, s = out[:, 0], out[:, 1:3], out[:, 3]
    audit = StateAudit(shape, math.inf, ell)
    depth = audit.cut_depth(np.stack([a, b], axis=1))
    cut = depth > 0.0
    assert 1000 < cut.sum() < len(a) - 1000  # both kinds are well represented
    np.testing.assert_array_equal(h < 0, cut)
    assert np.all(-h[cut] >= depth[cut] - 1e-12)
    clear = np.isfinite(h) & (h >= 0)
    assert clear.sum() > 1000
    p = a[clear] + s[clear, None] * (b[clear] - a[clear])
    v = p - h[clear, None] * n[clear]  # the corner behind the point along the normal
    corners = shape.corners()
    assert np.min(np.hypot(*(v[:, None, :] - corners[None]).transpose(2, 0, 1)), axis=1).max() \
        < 1e-12
    t = (b[clear] - a[clear]) / ell
    assert np.abs(np.sum((v - p) * t, axis=1)).max() < 1e-12  # p is the foot of v


def test_lattice_segment_corner_folds_over_the_neighbours():
    """A segment near a lattice point's neighbour's corner is found as for the one pillar at the
    origin, shifted (``reach = 1``: the neighbours of a shape without mirror symmetry)."""
    shape = RegularPolygon(3, 1.0, 0.3)
    kind, params = shape.distance_kernel()
    S = 1.3
    rng = np.random.default_rng(3)
    a, b = _segments_near(shape, rng, 4000, 0.0625)
    for shift in (np.array([S, 0.0]), np.array([-2 * S, 3 * S]), np.array([0.0, -S])):
        for i in range(0, len(a), 7):
            one = ok.segment_corner(params, *a[i], *b[i], 0.05)
            lat = ok.lattice_segment_corner(kind, params, (S, S), 1, 0.05, *(a[i] + shift),
                                            *(b[i] + shift))
            if math.isinf(one[0]):
                assert math.isinf(lat[0]) or lat[0] >= 0.0  # at most a farther pillar's corner
            else:
                np.testing.assert_allclose(lat, one, rtol=0, atol=1e-12)


def test_no_corner_rows_on_smooth_pillars():
    """Smooth shapes have no corner kernel: ``h = inf`` whatever the segment."""
    for kind in (ok.SHAPE_CIRCLE, ok.SHAPE_ELLIPSE, ok.SHAPE_ROUNDED):
        assert math.isinf(ok.lattice_segment_corner(kind, np.array([0.5, 0, 0, 0]), (1.2, 1.2), 1,
                                                    0.05, -0.6, -0.1, -0.6, 0.1)[0])


def _tip_scene(mu_bar=1e4, dt=2e-7, t_end=3e-4, tip_angle=0.0, y0=0.0):
    return Scene.from_dict({
        "filament": {"L_over_a": 1.0, "lp_over_L": 20.0, "nodes": 17, "angle": math.pi / 2,
                     "center": [-0.505, y0]},
        "flow": {"kind": "uniform", "mu_bar": mu_bar},
        "integrator": {"dt": dt, "t_end": t_end, "save_every": 50, "seed": 8},
        "ensemble": {"size": 2},
        "obstacles": {"shape": "regular_polygon", "sides": 3, "angle": math.pi / 2 + tip_angle,
                      "spacing": math.inf}})


def test_a_step_onto_a_tip_between_nodes_is_stopped_by_a_segment_row():
    """A straight filament just upstream of a triangle's tip, the tip between nodes 7 and 8: a
    step that would carry the segment across the tip gets a segment row (weight strictly
    between 0 and 1, on node 7), whose active multiplier brings the segment's point to its
    target gap to round-off; the result has no node inside and no segment across the tip."""
    scene = _tip_scene(y0=1.0 / 32)  # nodes at y = -0.5 + k / 16 + 1/32: the tip at y = 0
    st = stepper_for(scene)
    q = initial_states(scene)[0]
    st.par[4] = 2e-6  # a free step would carry the segment 5.6e-3 a, past the tip (5e-3 a)
    out = st.hard_step_once(q, np.zeros(3 * 17 - 1))
    seg = out["weight"] > 0
    assert seg.any() and np.all(out["weight"][seg] < 1)
    assert set(out["node"][seg]) == {7} and out["rows"] == 1  # the segment row alone
    act = seg & (out["lam"] > 0)
    assert act.any()
    np.testing.assert_allclose(out["h_lin"][act], out["target"][act], rtol=0, atol=1e-12)
    assert out["gmin"] > 0 and out["gaps_new"].min() > 0
    shape = RegularPolygon(3, 1.0, math.pi / 2)
    assert StateAudit(shape, math.inf, 1 / 16).cut_depth(out["x_new"][None])[0] == 0.0
    assert np.abs(out["x_new"] - out["x"]).max() > 1e-4


@pytest.mark.parametrize("tip_angle", [0.0, 0.1])
def test_no_accepted_state_has_a_segment_across_a_tip(tip_angle):
    """Uniform flow presses a stiff filament broadside onto a triangle's tip (on the axis and
    0.1 rad beside it): every accepted state is audited, with no node inside and no segment
    across the tip (before the segment rows the tip hooked a segment 0.055 a deep), and the step
    does not collapse."""
    scene = _tip_scene(tip_angle=tip_angle)
    st = stepper_for(scene)
    audit = st.attach_audit()
    run_states(st, initial_states(scene), np.arange(2), scene.integrator.n_steps, 50)
    s = st.stats
    assert s["active_steps"].sum() > 100
    assert audit.states == s["accepted"].sum() + 2 and audit.unchecked == 0
    assert audit.penetrating == 0 and audit.min_gap > 0
    assert audit.cutting == 0 and audit.segment_depth == 0.0
    assert s["min_dt"].min() >= scene.integrator.dt / 100
