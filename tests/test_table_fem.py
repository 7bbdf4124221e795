"""Flow tables from the FEM solve (non-smooth pillars): method choice, lookup against the solve
it samples, agreement with the BEM table on a smooth pillar, cache keys and outline digests."""
from __future__ import annotations

import math

import numpy as np
import pytest
from shape_examples import example_shape

from flow import fem
from flow import table as T
from flow import table_store as TS
from flow.lattice import Lattice
from flow.mesh import MeshSizes
from flow.shapes import Circle, Ellipse, Polygon, PolylineFile, RegularPolygon, RoundedSquare

COARSE = MeshSizes(0.08, corner_ratio=1e-3)


def _fluid_points(lattice, n, seed=0, gap=0.0):
    rng = np.random.default_rng(seed)
    S = lattice.spacing
    pts = rng.uniform(-S / 2, S / 2, (8 * n, 2))
    g, _ = lattice.shape.signed_distance(pts)
    return pts[g > gap][:n]


@pytest.mark.parametrize("shape, method", [
    (Circle(), "bem"), (Ellipse(0.5, 0.3, 0.4), "bem"), (RoundedSquare(), "fem"),
    (RegularPolygon(3), "fem"), (example_shape("polyline"), "fem"), (example_shape("geo"), "fem")])
def test_method_follows_smoothness(shape, method):
    assert T.table_method(Lattice(1.8, shape)) == method


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method must be one of"):
        T.build(Lattice(1.2), 16, method="spectral")


@pytest.fixture(scope="module")
def triangle():
    lattice = Lattice(1.2, RegularPolygon(3))
    return (lattice, T.build(lattice, 128, fem_sizes=COARSE), fem.solve(lattice, sizes=COARSE),
            fem.solve(lattice, sizes=MeshSizes(0.04, corner_ratio=1e-3)))


def test_fem_table_reproduces_its_solve(triangle):
    """Away from the corners (0.05 a) the lookup adds to the FEM solve's own error (against a
    solve at half its ``h``) at most half as much again, up to the wall: in the bulk it equals
    the sampled field to 1e-5 (median; a cubic through a C0 piecewise-quadratic field leaves
    ``h_grid`` times the field's gradient jumps, which are the solve's own error). It is zero
    on the wall and its mean velocity is the asked-for direction."""
    lattice, table, sol, ref = triangle
    assert table.metadata["method"] == "fem" and table.metadata["fem"]["h"] == COARSE.h
    assert not table.quadrant  # no mirror symmetry: the whole cell
    pts = _fluid_points(lattice, 3000, gap=0.002)
    c = lattice.shape.corners()
    pts = pts[np.hypot(*(pts[:, None, :] - c[None]).transpose(2, 0, 1)).min(axis=1) > 0.05]
    for theta in (0.0, math.pi / 6, 2.0):
        flow = T.LatticeFlow(table, theta)
        u_table, u_fem, u_ref = flow.velocity(pts), sol.velocity(pts, theta), ref.velocity(pts, theta)
        interp = np.abs(u_table - u_fem).max(axis=1)
        assert np.median(interp) < 1e-5, np.median(interp)
        solve_err = np.abs(u_fem - u_ref).max()
        assert np.abs(u_table - u_ref).max() <= 1.5 * solve_err, (np.abs(u_table - u_ref).max(),
                                                                    solve_err)
        np.testing.assert_allclose(np.linalg.solve(table.mean_velocity, [math.cos(theta),
                                                                          math.sin(theta)]),
                                   sol.forcing_for(theta), rtol=1e-12)
    wall = lattice.shape.boundary(np.linspace(0, 2 * math.pi, 300, endpoint=False)).T
    wall = wall[np.hypot(*(wall[:, None, :] - c[None]).transpose(2, 0, 1)).min(axis=1) > 0.05]
    assert np.abs(T.LatticeFlow(table, 0.4).velocity(wall)).max() < 1e-6


def test_fem_table_corner_flow_is_bounded(triangle):
    """Near the corners (velocity ~ r^0.54; the band's radius ``R(theta)`` has a kink on the
    corner's ray) the lookup error is a few percent of the local speed at this grid
    (``n = 128``; measured 3.2e-2, and 5e-3 at ``n = 256``)."""
    lattice, table, sol, _ = triangle
    c = lattice.shape.corners()
    rng = np.random.default_rng(4)
    pts = (c[rng.integers(len(c), size=4000)]
           + rng.normal(0.0, 0.03, (4000, 2)))
    g, _ = lattice.shape.signed_distance(pts)
    pts = pts[g > 1e-3]
    u_table, u_fem = T.LatticeFlow(table, 0.3).velocity(pts), sol.velocity(pts, 0.3)
    assert np.all(np.isfinite(u_table))
    assert np.abs(u_table - u_fem).max() < 0.05 * np.abs(u_fem).max()


def test_fem_and_bem_tables_agree_on_a_turned_ellipse():
    """The two solvers, one table layout: a turned ellipse (whole cell, both unit solves)."""
    lattice = Lattice(1.5, Ellipse(0.5, 0.3, 0.6))
    bem_t = T.build(lattice, 48)
    fem_t = T.build(lattice, 48, method="fem", fem_sizes=MeshSizes(0.05))
    assert bem_t.metadata["method"] == "bem" and fem_t.metadata["method"] == "fem"
    pts = _fluid_points(lattice, 1500, seed=2, gap=0.01)
    for theta in (0.0, 1.1):
        ub, uf = T.LatticeFlow(bem_t, theta).velocity(pts), T.LatticeFlow(fem_t, theta).velocity(pts)
        assert np.abs(ub - uf).max() < 2e-3 * np.abs(ub).max()
    assert fem_t.drag == pytest.approx(bem_t.drag, rel=1e-4)


def test_cache_key_holds_method_settings_and_outline(tmp_path, monkeypatch):
    lat = Lattice(1.2, RegularPolygon(3))
    key = TS.cache_key(lat, 64)
    assert TS.cache_key(lat, 64, fem_sizes=COARSE) != key
    assert TS.cache_key(Lattice(1.2, RegularPolygon(3, angle=0.1)), 64) != key
    circle = Lattice(1.2)
    assert TS.cache_key(circle, 64) != TS.cache_key(circle, 64, method="fem")
    outline = tmp_path / "p.txt"
    outline.write_text("0.5 0\n0 0.4\n-0.5 0\n0 -0.4\n")
    a = Lattice(1.5, PolylineFile(str(outline), centre=False))
    outline.write_text("0.45 0\n0 0.4\n-0.5 0\n0 -0.4\n")
    b = Lattice(1.5, PolylineFile(str(outline), centre=False))  # same name, new content
    assert a.params() == b.params() and TS.cache_key(a, 64) != TS.cache_key(b, 64)
    same = Lattice(1.5, Polygon(((0.45, 0), (0, 0.4), (-0.5, 0), (0, -0.4))))
    assert TS.cache_key(same, 64) == TS.cache_key(b, 64)  # a polygon is its vertices


def test_cached_fem_table_rejects_a_changed_outline(tmp_path, monkeypatch):
    monkeypatch.setenv("POSTARRAY_CACHE", str(tmp_path / "cache"))
    outline = tmp_path / "diamond.txt"
    outline.write_text("# a diamond\n0.5 0\n0 0.4\n-0.5 0\n0 -0.4\n0.5 0\n")
    lat = Lattice(1.5, PolylineFile(str(outline)))
    table = TS.cached_table(lat, 32, fem_sizes=MeshSizes(0.1))
    path = TS.save(table, tmp_path / "t.npz")
    assert TS.load(path, expect=lat).metadata["shape_digest"] == lat.shape.digest()
    outline.write_text("0.45 0\n0 0.4\n-0.5 0\n0 -0.4\n")
    with pytest.raises(TS.TableFileError, match="the outline file changed"):
        TS.load(path, expect=Lattice(1.5, PolylineFile(str(outline))))


def test_sharp_tips_get_a_wider_band():
    """A large triangle (area pi/4 at eps = 0.66) fails the default band's stencil check; the
    build takes the next width, records it, and the lookup still reproduces its solve."""
    side = math.sqrt(math.pi / math.sqrt(3))
    lattice = Lattice(math.sqrt(math.pi / 4 / 0.34),
                      RegularPolygon(3, 2 * side / math.sqrt(3), math.radians(15)))
    with pytest.raises(RuntimeError, match="stencils"):
        T.check_stencils(lattice, 256)
    band = T.band_for(lattice, 256)
    assert band["w"] > T.BAND_W and band["extent"] == band["w"] + 2
    table = T.build(lattice, 256, fem_sizes=COARSE)
    assert table.band_geometry == band and table.band.shape[2] == table.nrho + 1
    sol = fem.solve(lattice, sizes=COARSE)
    pts = _fluid_points(lattice, 1000, seed=3, gap=0.01)
    err = np.abs(T.LatticeFlow(table, 0.5).velocity(pts) - sol.velocity(pts, 0.5)).max(axis=1)
    assert np.median(err) < 1e-4
