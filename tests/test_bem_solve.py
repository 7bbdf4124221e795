"""BEM cell solve: drag vs references, spectral convergence, force balance, no slip, ellipse vs FEM."""
import numpy as np
import pytest

from flow import Circle, Ellipse, Lattice, bem, fem
from flow.solution import signed_distance
from validation.flow_crosscheck import line_flux
from validation.references import DRAG_HIGH_PRECISION


@pytest.mark.parametrize("c", [0.05, 0.2, 0.6])
def test_drag_matches_high_precision_reference(c):
    sol = bem.solve(Lattice.from_area_fraction(c))
    assert abs(sol.drag / DRAG_HIGH_PRECISION[c] - 1) <= 1e-8


@pytest.mark.parametrize("lattice", [Lattice.from_area_fraction(0.4), Lattice(1.6, Ellipse())],
                         ids=["circle", "ellipse"])
def test_spectral_convergence_in_boundary_nodes(lattice):
    top = bem.solve(lattice, bem.BEMSettings(n_boundary=128)).drag
    ns = np.array([16, 20, 24, 28, 32])
    errs = np.array([abs(bem.solve(lattice, bem.BEMSettings(n_boundary=int(n))).drag / top - 1)
                     for n in ns])
    rate = -np.polyfit(ns, np.log(errs), 1)[0]  # log(err) linear in N: exponential convergence
    assert rate >= 0.5
    local_order = np.diff(np.log(errs)) / np.diff(np.log(ns))
    assert local_order[-1] < local_order[0] < -5  # algebraic order keeps growing


@pytest.mark.parametrize("shape", [Circle(), Ellipse(0.6, 0.4), Ellipse(0.35, 0.55)])
def test_force_balance_and_no_slip(shape):
    lattice = Lattice(1.5, shape)
    sol = bem.solve(lattice)
    S2 = lattice.spacing**2
    for f in sol.fields:  # pillar force F = G S^2 along the forcing (Stokeslet strength = -F)
        np.testing.assert_allclose(f.centre[:2], -S2 * f.direction, atol=1e-9 * S2)
        assert f.residual < 1e-12
    assert sol.no_slip_residual() < 1e-10


@pytest.mark.parametrize("theta", [0.0, 0.4, np.pi / 2])
def test_superficial_velocity_of_combined_field(theta):
    lattice = Lattice(1.6, Ellipse())
    sol = bem.solve(lattice)
    S = lattice.spacing
    for axis, target in ((0, np.cos(theta)), (1, np.sin(theta))):
        # interior lines: on x = -S/2 the mean velocity is the normalised flux by definition
        for offset in (-0.35, 0.1):
            flux = line_flux(lambda p: sol.velocity(p, theta), lattice, axis, offset) / S
            assert flux == pytest.approx(target, abs=1e-10)


def test_ellipse_agrees_with_fem_at_fem_rate():
    lattice = Lattice(1.6, Ellipse(0.6, 0.4))
    sol = bem.solve(lattice)
    S = lattice.spacing
    p = np.random.default_rng(0).uniform(-S / 2, S / 2, (1500, 2))
    p = p[signed_distance(lattice.shape, p)[0] > 0]
    hs = [0.1, 0.05]
    diffs, drags = [], []
    for h in hs:
        fs = fem.solve(lattice, h)
        drags.append(abs(fs.drag / sol.drag - 1))
        diffs.append(np.max(np.abs(fs.velocity(p, 0.6) - sol.velocity(p, 0.6))))
    assert drags[-1] < 1e-5 and diffs[-1] < 1e-3
    order = np.polyfit(np.log(hs), np.log(diffs), 1)[0]
    assert order >= 2.3  # Taylor-Hood P2 velocity: O(h^3)


def test_inside_points_rejected():
    sol = bem.solve(Lattice(1.2), bem.BEMSettings(n_boundary=64))
    with pytest.raises(ValueError, match="inside"):
        sol.velocity(np.array([[0.1, 0.2]]))


@pytest.mark.parametrize("kwargs, word", [({"n_boundary": 15}, "n_boundary"),
                                          ({"n_proxy": 2}, "n_proxy"),
                                          ({"proxy_radius": 3.0}, "proxy_radius"),
                                          ({"wall_order": 0}, "wall_order")])
def test_settings_validated(kwargs, word):
    with pytest.raises(ValueError, match=word):
        bem.BEMSettings(**kwargs)


def test_non_smooth_pillars_refused_or_flagged():
    from flow import Polygon, RoundedSquare
    from flow.table import build

    for shape in (Polygon(), RoundedSquare()):  # corners; curvature jumps (C1 only)
        with pytest.raises(ValueError, match="smooth"):
            bem.solve(Lattice(1.5, shape))
        with pytest.raises(ValueError, match="smooth"):  # asked for by name
            build(Lattice(1.5, shape), 32, bem_settings=bem.BEMSettings(n_boundary=64),
                  method="bem")
