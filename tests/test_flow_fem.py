import math

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

from flow import Ellipse, Lattice, fem
from validation.references import DRAG_HIGH_PRECISION


@pytest.fixture(scope="module")
def dense():
    return fem.solve(Lattice(1.2), 0.1)


# The drag's order of convergence in h is a check of validation ``flow-drag`` (run in CI by
# tests/test_validations.py), in the asymptotic range h <= 0.07 where it is measured.


def test_default_resolution_meets_tolerance_dense():
    sol = fem.solve(Lattice.from_area_fraction(0.6))
    assert abs(sol.drag / DRAG_HIGH_PRECISION[0.6] - 1) <= 1e-5


def _line_flux(sol, axis, pos, theta):
    """Flux through the cell line ``x_axis = pos`` by Gauss-Legendre on fluid sub-intervals."""
    S = sol.lattice.spacing
    g, w = leggauss(20)
    r = 0.5 * sol.lattice.shape.diameter
    ivs = [(-S / 2, S / 2)]
    if abs(pos) < r:
        b = math.sqrt(r * r - pos * pos)
        ivs = [(-S / 2, -b), (b, S / 2)]
    total = 0.0
    for lo, hi in ivs:
        edges = np.linspace(lo, hi, 11)
        for a, b in zip(edges[:-1], edges[1:]):
            s = 0.5 * (a + b) + 0.5 * (b - a) * g
            pts = np.column_stack([np.full_like(s, pos), s] if axis == 0 else [s, np.full_like(s, pos)])
            total += 0.5 * (b - a) * np.sum(w * sol.velocity(pts, theta)[:, axis])
    return total / S


@pytest.mark.parametrize("theta", [0.0, math.pi / 6])
@pytest.mark.parametrize("pos", [0.0, 0.3, 0.55])
def test_mass_conservation(dense, theta, pos):
    # measured: at most 3.6e-5 (pos = 0.55, theta = pi/6)
    assert _line_flux(dense, 0, pos, theta) == pytest.approx(math.cos(theta), abs=1e-4)
    assert _line_flux(dense, 1, pos, theta) == pytest.approx(math.sin(theta), abs=1e-4)


def test_no_slip_and_inside_rejected(dense):
    t = np.linspace(0, 2 * np.pi, 97)
    on = 0.5 * np.column_stack([np.cos(t), np.sin(t)])
    assert np.abs(dense.velocity(on, 0.3)).max() < 2e-6  # measured 4.8e-7
    with pytest.raises(ValueError, match="inside the pillar"):
        dense.velocity(np.array([[0.1, 0.1]]))


def test_periodic_wrap(dense):
    p = np.array([[0.3, 0.55], [0.56, -0.2]])
    shift = p + np.array([3 * 1.2, -2 * 1.2])
    assert np.allclose(dense.velocity(p, 0.4), dense.velocity(shift, 0.4), atol=1e-12)


def test_rotation_matches_explicit_y_solve():
    lat = Lattice(1.2)
    sym = fem.solve(lat, 0.1)
    full = fem.solve(lat, 0.1, use_symmetry=False)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.6, 0.6, (400, 2))
    pts = pts[np.hypot(*pts.T) > 0.52]
    vs, vf = sym.velocity(pts, math.pi / 3), full.velocity(pts, math.pi / 3)
    assert np.max(np.abs(vs - vf)) < 1e-3 * np.max(np.abs(vf))  # measured 4.4e-4


def test_ellipse_solves_both_directions():
    sol = fem.solve(Lattice(1.6, Ellipse(0.6, 0.4)), 0.1)
    assert len(sol.fields) == 2 and all(f.u is not None for f in sol.fields)
    # mirror symmetry: x-driven mean flow has no y part (to discretisation error);
    # flow along the long axis is easier
    mx, my = sol.fields[0].mean_velocity, sol.fields[1].mean_velocity
    # mesh not symmetric; measured 4.7e-8 and 1.9e-7
    assert abs(mx[1]) < 1e-6 * mx[0] and abs(my[0]) < 1e-6 * my[1]
    assert mx[0] > my[1]
    v = sol.velocity(np.array([[0.75, 0.75]]), math.pi / 4)
    assert np.all(np.isfinite(v))


def test_export_roundtrip(dense, tmp_path):
    import meshio

    path = tmp_path / "cell.vtu"
    fem.export(dense, str(path))
    m = meshio.read(path)
    assert "triangle6" in m.cells_dict
    u = m.point_data["velocity_x_driven"]
    assert u.shape == (m.points.shape[0], 3)
    # measured 8.8e-7
    assert np.allclose(u[:, :2], dense.velocity(m.points[:, :2], 0.0), atol=3e-6, rtol=0)


def test_partial_pivoting_fallback_agrees(monkeypatch):
    lat = Lattice(1.3)
    fast = fem.solve(lat, 0.15).drag
    real = fem._factorise
    monkeypatch.setattr(fem, "_factorise", lambda K, symmetric: real(K, symmetric=False))
    assert fem.solve(lat, 0.15).drag == pytest.approx(fast, rel=1e-11)
