"""Flow table: numba lookups vs NumPy references, accuracy vs direct BEM, symmetry, VelocityField."""
import numpy as np
import pytest

from flow import Ellipse, Lattice, bem
from flow.field import VelocityField
from flow.table import LatticeFlow, build
from flow.table_kernels import INTERPOLANTS
from validation.flow_crosscheck import line_flux, sample_points

THETA = 0.37


@pytest.fixture(scope="module")
def dense():
    lattice = Lattice(1.2)
    return lattice, bem.solve(lattice), {n: build(lattice, n) for n in (32, 64, 128)}


@pytest.fixture(scope="module")
def ellipse():
    lattice = Lattice(1.6, Ellipse(0.6, 0.4))
    return lattice, bem.solve(lattice), build(lattice, 48)


@pytest.mark.parametrize("interp", sorted(INTERPOLANTS))
def test_numba_lookup_matches_numpy_reference(dense, interp):
    lattice, _, tables = dense
    fn, data = LatticeFlow(tables[32], THETA, interp).kernel()
    ref = INTERPOLANTS[interp][1]
    pts = np.vstack([np.random.default_rng(1).uniform(-3, 3, (300, 2)),
                     sample_points(lattice, 200)["near"][:100]])
    got = np.array([fn(data, x, y) for x, y in pts])
    want = np.array([ref(data, x, y) for x, y in pts])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


def test_default_interpolation_error_and_order(dense):
    lattice, sol, tables = dense
    s = sample_points(lattice, 2000)
    direct = {k: sol.velocity(p, THETA) for k, p in s.items()}
    errs = []
    for table in tables.values():
        flow = LatticeFlow(table, THETA)
        errs.append(max(np.abs(flow.velocity(p) - direct[k]).max() for k, p in s.items()))
    assert errs[1] <= 1e-4  # n = 64 already meets the target
    order = -np.polyfit(np.log(list(tables)), np.log(errs), 1)[0]
    assert order >= 2.5  # cubic Lagrange: O(h^4) asymptotically
    bilinear = LatticeFlow(tables[128], THETA, "bilinear")
    assert np.abs(bilinear.velocity(s["near"]) - direct["near"]).max() > 100 * errs[-1]


def test_ellipse_table_combines_both_unit_solves(ellipse):
    lattice, sol, table = ellipse
    assert table.cart.shape[0] == 2  # no 4-fold symmetry: x and y solves stored
    s = sample_points(lattice, 1500)
    for theta in (0.0, 0.9, np.pi / 2):
        flow = LatticeFlow(table, theta)
        for p in s.values():
            assert np.abs(flow.velocity(p) - sol.velocity(p, theta)).max() < 1e-4


def test_velocity_field_interface_periodic_and_zero_inside(dense):
    lattice, _, tables = dense
    flow = LatticeFlow(tables[64], THETA)
    assert isinstance(flow, VelocityField)
    fn, data = flow.kernel()
    assert data.dtype == np.float64 and data.ndim == 1
    p = np.array([[0.55, 0.1], [0.3, -0.45]])
    S = lattice.spacing
    np.testing.assert_allclose(flow.velocity(p + [3 * S, -2 * S]), flow.velocity(p), atol=1e-12)
    assert fn(data, 0.1, 0.2) == (0.0, 0.0) and fn(data, S + 0.49, 0.0) == (0.0, 0.0)


@pytest.mark.parametrize("axis, offset", [(0, -0.6), (0, 0.2), (1, 0.0), (1, 0.45)])
def test_table_flux_equals_superficial_velocity(dense, axis, offset):
    lattice, _, tables = dense
    flow = LatticeFlow(tables[128], THETA)
    flux = line_flux(flow.velocity, lattice, axis, offset) / lattice.spacing
    assert flux == pytest.approx([np.cos(THETA), np.sin(THETA)][axis], abs=1e-6)


@pytest.mark.parametrize("kwargs, word", [({"n": 4}, "grid"), ({"interpolation": "spline"},
                                                                "interpolation")])
def test_bad_table_arguments(kwargs, word):
    with pytest.raises(ValueError, match=word):
        build(Lattice(1.2), **kwargs)


def test_too_coarse_grid_for_gap_rejected():
    with pytest.raises(ValueError, match="gap"):
        build(Lattice.from_area_fraction(0.6), 16)


def test_band_too_thin_for_eccentric_pillar_rejected():
    from flow.table import check_stencils

    check_stencils(Lattice(1.5, Ellipse(0.6, 0.2)), 64)  # moderate aspect ratio: covered
    with pytest.raises(RuntimeError, match="eccentric"):
        check_stencils(Lattice(1.5, Ellipse(0.65, 0.1)), 64)
