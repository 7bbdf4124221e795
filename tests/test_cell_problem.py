import math
from itertools import pairwise

import numpy as np
import pytest

from flow import Lattice, fem
from transport.cell_problem import d_max, solve_cell_problem

#: references.md s2: D_eff / D0 = sigma* / eps of point tracers among insulating cylinders.
NO_FLOW_DIFFUSIVITY = {0.1: 0.9090852922, 0.2: 0.8331633472, 0.4: 0.7089187111,
                       0.6: 0.5757948642}

DENSE = Lattice(1.2)  # c = 0.545, gaps of 0.2 a


@pytest.fixture(scope="module")
def dense_flows():
    return {h: fem.solve(DENSE, h, use_symmetry=False) for h in (0.1, 0.07, 0.05)}


def _no_flow(c: float, h: float) -> float:
    lat = Lattice.from_area_fraction(c)
    return solve_cell_problem(lat, 0.0, h=h).dispersion[0, 0]


def test_no_flow_matches_reference():
    # measured error 3.1e-8 at h = 0.05 (the Rayleigh formula itself is 1.2e-4 off at c = 0.6)
    assert _no_flow(0.6, 0.05) == pytest.approx(NO_FLOW_DIFFUSIVITY[0.6], abs=1e-7)


def test_no_flow_converges_at_fourth_order():
    # P2 energy error O(h^2) squared (variational D*); measured fit 4.0 (pairs 4.10, 3.90);
    # from above, as the minimum principle requires
    hs = np.array([0.1, 0.07, 0.05])
    errs = np.array([_no_flow(0.4, h) for h in hs]) - NO_FLOW_DIFFUSIVITY[0.4]
    assert np.all(errs > 0)
    assert 3.5 <= np.polyfit(np.log(hs), np.log(errs), 1)[0] <= 4.5


@pytest.mark.parametrize("theta", [0.0, math.pi / 6])
def test_reversed_flow_gives_the_same_dispersion(dense_flows, theta):
    # the skew advection form makes the reversed system the transpose: equal to round-off
    # (measured 5e-15; the plain form (v . grad chi, w) differs by 1e-6 at h = 0.05)
    flow = dense_flows[0.1]
    fwd = solve_cell_problem(DENSE, 10.0, theta, 0.1, flow=flow).dispersion
    rev = solve_cell_problem(DENSE, 10.0, theta + math.pi, 0.1, flow=flow).dispersion
    assert np.max(np.abs(fwd - rev)) <= 1e-11 * np.max(np.abs(fwd))


@pytest.mark.parametrize("theta", [0.0, math.pi / 6, 1.0])
def test_mean_velocity_is_superficial_over_porosity(dense_flows, theta):
    res = solve_cell_problem(DENSE, 37.0, theta, 0.1, flow=dense_flows[0.1])
    want = 37.0 * np.array([math.cos(theta), math.sin(theta)]) / DENSE.porosity
    # measured 7e-9 relative (the P2 geometry's fluid area)
    assert np.allclose(res.mean_velocity, want, rtol=1e-7, atol=1e-7 * np.abs(want).max())
    assert res.porosity == DENSE.porosity and res.peclet == 37.0 and res.theta == theta


@pytest.mark.parametrize("theta", [0.0, math.pi / 6])
@pytest.mark.parametrize("peclet", [1.0, 10.0])
def test_flow_enhances_dispersion(dense_flows, peclet, theta):
    flow = dense_flows[0.1]
    D0 = solve_cell_problem(DENSE, 0.0, h=0.1, flow=flow).dispersion
    D = solve_cell_problem(DENSE, peclet, theta, 0.1, flow=flow).dispersion
    assert np.array_equal(D, D.T) and np.linalg.eigvalsh(D)[0] > 0
    # incompressible flow only adds dispersion: D - D0 is positive semi-definite
    assert np.linalg.eigvalsh(D - D0)[0] >= -1e-9
    if theta == 0.0:
        assert D[0, 0] - D0[0, 0] > 0.1 * peclet  # measured 0.27 (Pe = 1), 8.5 (Pe = 10)


def test_high_peclet_converges_without_stabilisation(dense_flows):
    # Pe = 100 (element Peclet number up to 9 at h = 0.05): relative changes measured
    # 3.2e-4 (h 0.1 -> 0.07) and 6.8e-5 (0.07 -> 0.05), about h^4
    D = [solve_cell_problem(DENSE, 100.0, math.pi / 6, h, flow=dense_flows[h]).dispersion
         for h in (0.1, 0.07, 0.05)]
    changes = [np.max(np.abs(a - b)) / np.max(np.abs(b)) for a, b in pairwise(D)]
    assert changes[1] < 2e-4 and changes[1] < changes[0] / 2.5


def test_given_flow_matches_internal_solve(dense_flows):
    a = solve_cell_problem(DENSE, 10.0, 0.3, 0.1)
    b = solve_cell_problem(DENSE, 10.0, 0.3, 0.1, flow=dense_flows[0.1])
    assert np.allclose(a.dispersion, b.dispersion, rtol=1e-12) and a.dofs == b.dofs


def test_d_max():
    value, angle = d_max(np.diag([1.0, 3.0]))
    assert value == pytest.approx(3.0) and angle == pytest.approx(math.pi / 2)
    for phi in (-1.2, -0.3, 0.0, 0.7, 1.5):
        R = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        value, angle = d_max(R @ np.diag([5.0, 2.0]) @ R.T)
        assert value == pytest.approx(5.0) and angle == pytest.approx(phi)


@pytest.mark.parametrize("kwargs, name", [
    ({"peclet": -1.0}, "peclet"), ({"peclet": math.nan}, "peclet"),
    ({"peclet": math.inf}, "peclet"), ({"peclet": "1"}, "peclet"),
    ({"theta": math.inf}, "theta"), ({"theta": math.nan}, "theta"),
    ({"h": 0.0}, "h"), ({"h": -0.1}, "h"), ({"h": math.nan}, "h"), ({"h": 5.0}, "h"),
])
def test_bad_arguments_raise(kwargs, name):
    args = {"peclet": 1.0, "theta": 0.0, "h": 0.1} | kwargs
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        solve_cell_problem(DENSE, **args)


def test_incompatible_flow_rejected(dense_flows):
    with pytest.raises(ValueError, match="^flow .*same lattice and h"):
        solve_cell_problem(DENSE, 1.0, h=0.05, flow=dense_flows[0.1])
    with pytest.raises(ValueError, match="^flow .*same lattice and h"):
        solve_cell_problem(Lattice(1.3), 1.0, h=0.1, flow=dense_flows[0.1])
    with pytest.raises(ValueError, match="^flow .*use_symmetry=False"):
        solve_cell_problem(DENSE, 1.0, h=0.1, flow=fem.solve(DENSE, 0.1))
