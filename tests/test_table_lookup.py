"""Flow table: numba lookups vs NumPy references, accuracy vs direct BEM, symmetry, VelocityField."""
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from flow import Ellipse, Lattice, bem
from flow.field import VelocityField, velocity_at
from flow.shapes import Shape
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
    kind, data = LatticeFlow(tables[32], THETA, interp).kernel()
    ref = INTERPOLANTS[interp][1]
    pts = np.vstack([np.random.default_rng(1).uniform(-3, 3, (300, 2)),
                     sample_points(lattice, 200)["near"][:100]])
    got = np.array([velocity_at(kind, data, x, y) for x, y in pts])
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
    kind, data = flow.kernel()
    assert data.dtype == np.float64 and data.ndim == 1
    p = np.array([[0.55, 0.1], [0.3, -0.45]])
    S = lattice.spacing
    np.testing.assert_allclose(flow.velocity(p + [3 * S, -2 * S]), flow.velocity(p), atol=1e-12)
    assert velocity_at(kind, data, 0.1, 0.2) == (0.0, 0.0)
    assert velocity_at(kind, data, S + 0.49, 0.0) == (0.0, 0.0)


# interior lines (on the cell edge the mean velocity is the normalised flux by definition)
@pytest.mark.parametrize("axis, offset", [(0, -0.35), (0, 0.2), (1, 0.0), (1, 0.45)])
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


@dataclass(frozen=True)
class TiltedEllipse(Shape):
    """Ellipse rotated by ``angle``: smooth, star-shaped, no mirror symmetry (test-only shape)."""

    kind: ClassVar[str] = "tilted_ellipse"
    semi_x: float = 0.55
    semi_y: float = 0.38
    angle: float = 0.5

    def boundary(self, t, derivative=0):
        t, k = np.asarray(t, float), derivative % 4
        c, s = np.cos(t), np.sin(t)
        ex, ey = self.semi_x * [c, -s, -c, s][k], self.semi_y * [s, c, -s, -c][k]
        ca, sa = np.cos(self.angle), np.sin(self.angle)
        return np.stack([ca * ex - sa * ey, sa * ex + ca * ey])

    def half_extent(self):
        ca, sa = np.cos(self.angle), np.sin(self.angle)
        return (float(np.hypot(self.semi_x * ca, self.semi_y * sa)),
                float(np.hypot(self.semi_x * sa, self.semi_y * ca)))

    def area(self):
        return np.pi * self.semi_x * self.semi_y

    def distance_kernel(self):  # contact is not exercised by these tests
        raise NotImplementedError


@pytest.fixture(scope="module")
def tilted():
    lattice = Lattice(1.6, TiltedEllipse())
    return lattice, bem.solve(lattice), build(lattice, 48)


def test_whole_cell_table_for_pillar_without_mirror_symmetry(tilted):
    lattice, sol, table = tilted
    assert table.metadata["domain"] == "cell" and table.cart.shape == (2, 96, 96, 2)
    assert abs(sol.fields[0].mean_velocity[1]) > 1e-3  # anisotropic: x forcing drives y flow too
    s = sample_points(lattice, 1500)
    for theta in (0.0, 0.4):
        flow = LatticeFlow(table, theta)
        for p in s.values():
            assert np.abs(flow.velocity(p) - sol.velocity(p, theta)).max() < 1e-4
        flux = [line_flux(flow.velocity, lattice, ax, 0.1) / lattice.spacing for ax in (0, 1)]
        np.testing.assert_allclose(flux, [np.cos(theta), np.sin(theta)], atol=1e-6)


def test_bem_agrees_with_fem_without_mirror_symmetry(tilted):
    from flow import fem

    lattice, sol, _ = tilted
    fs = fem.solve(lattice, 0.05)
    p = sample_points(lattice, 1500)["bulk"]
    assert abs(fs.drag / sol.drag - 1) < 1e-5
    assert np.abs(fs.velocity(p, 0.4) - sol.velocity(p, 0.4)).max() < 5e-4
