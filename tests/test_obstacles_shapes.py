"""Obstacle shapes: parametrisation, exact signed distance vs brute force, area, meshing."""
import math

import numpy as np
import pytest
from matplotlib.path import Path
from shape_examples import example_shape

from flow import fem
from flow import obstacle_kernels as ok
from flow.lattice import Lattice
from flow.mesh import MeshSizes, build_cell_mesh
from flow.shapes import (
    SHAPES,
    Circle,
    Ellipse,
    GeoFile,
    Polygon,
    PolylineFile,
    RegularPolygon,
    RoundedSquare,
    make_shape,
)

ARROW = ((0.0, -0.45), (0.45, 0.4), (0.0, 0.1), (-0.45, 0.4))  # non-convex, one reflex vertex
SHAPE_CASES = [Circle(), Ellipse(), Ellipse(0.3, 0.45), RoundedSquare(), RoundedSquare(0.45, 0.3),
               Polygon(), Polygon(ARROW), Polygon(((0.5, -0.5), (0.5, 0.5), (-0.5, 0.5),
                                                    (-0.5, -0.5))),
               Ellipse(0.6, 0.3, 0.7), RoundedSquare(0.45, 0.1, -0.4), RegularPolygon(5, 0.9, 0.2),
               example_shape("polyline"), example_shape("geo"),
               RegularPolygon(3, 1.0, 0.3, rounding=0.05), Polygon(ARROW[:2] + ((-0.2, 0.3),),
                                                                   rounding=0.02)]
IDS = [f"{s.kind}{i}" for i, s in enumerate(SHAPE_CASES)]
N_DENSE = 40000


def _dense(shape):
    t = np.linspace(0.0, 2 * math.pi, N_DENSE, endpoint=False)
    b = shape.boundary(t).T
    step = np.max(np.hypot(*(np.roll(b, -1, axis=0) - b).T))
    return b, step


def _points(shape, n=300, seed=1):
    hx, hy = shape.half_extent()
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.6, 1.6, (n, 2)) * max(hx, hy)


@pytest.mark.parametrize("shape", SHAPE_CASES, ids=IDS)
def test_signed_distance_matches_brute_force(shape):
    """|g| is the distance to a dense boundary sampling (within half the sample step); the sign
    is the even-odd inside test of that sampling; the foot ``x - g n`` lies on the boundary."""
    pts = _points(shape)
    b, step = _dense(shape)
    g, n = shape.signed_distance(pts)
    brute = np.sqrt(((pts[:, None, :] - b[None]) ** 2).sum(-1)).min(axis=1)
    assert np.all(brute - np.abs(g) >= -1e-12)
    assert np.all(brute - np.abs(g) <= step / 2 + 1e-12)
    clear = np.abs(g) > 1e-3
    inside = Path(b).contains_points(pts)
    assert np.array_equal((g < 0)[clear], inside[clear])
    foot = pts - g[:, None] * n
    foot_dist = np.sqrt(((foot[:, None, :] - b[None]) ** 2).sum(-1)).min(axis=1)
    assert foot_dist.max() <= step / 2 + 1e-12


@pytest.mark.parametrize("shape", SHAPE_CASES, ids=IDS)
def test_normal_is_unit_outward_gradient(shape):
    """``n`` is a unit vector equal to the gradient of ``g`` (central differences)."""
    pts = _points(shape, seed=2)
    g, n = shape.signed_distance(pts)
    assert np.allclose(np.hypot(n[:, 0], n[:, 1]), 1.0, atol=1e-14)
    d = 1e-6
    grad = np.column_stack([(shape.signed_distance(pts + e)[0] - shape.signed_distance(pts - e)[0])
                            / (2 * d) for e in (np.array([d, 0.0]), np.array([0.0, d]))])
    err = np.hypot(*(grad - n).T)
    assert np.quantile(err, 0.99) < 1e-6  # the medial axis (kinks of g) has measure zero


@pytest.mark.parametrize("shape", SHAPE_CASES, ids=IDS)
def test_parametrisation_periodic_ccw_and_consistent(shape):
    """``boundary(t)`` is 2 pi-periodic, counter-clockwise (positive shoelace area equal to
    ``area()``), on the zero level of ``g``, with derivatives that match finite differences and
    the outward normal ``(y', -x') / |x'|`` of the distance kernel."""
    b, _ = _dense(shape)
    x, y = b.T
    shoelace = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert shoelace == pytest.approx(shape.area(), rel=1e-7)
    t = np.random.default_rng(3).uniform(0, 2 * math.pi, 200)
    assert np.allclose(shape.boundary(t + 2 * math.pi), shape.boundary(t), atol=1e-12)
    g, n = shape.signed_distance(shape.boundary(t).T)
    assert np.abs(g).max() < 1e-12
    d = 1e-6
    for k in (1, 2):
        fd = (shape.boundary(t + d, k - 1) - shape.boundary(t - d, k - 1)) / (2 * d)
        exact = shape.boundary(t, k)
        smooth_here = np.all(np.abs(fd - exact) < 1e-4, axis=0)
        assert smooth_here.mean() > 0.97  # junctions of pieces are a finite set
    x1 = shape.boundary(t, 1)
    normal = np.stack([x1[1], -x1[0]]) / np.hypot(x1[0], x1[1])
    away_from_corners = np.abs(np.sum(normal.T * n, axis=1)) > 0.5
    assert np.allclose(normal.T[away_from_corners], n[away_from_corners], atol=1e-9)


def test_rounded_polygon_is_the_rounded_square_for_a_square():
    """A square of half-side 0.5 rounded by 0.1 is the rounded square of half-side 0.6 and
    corner radius 0.1, whose distance is its own closed form: distance, normal, area,
    perimeter, extent, curvature radius and the points where the arcs begin all agree."""
    sq = Polygon(((0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5)), rounding=0.1)
    rs = RoundedSquare(0.6, 0.1)
    pts = _points(rs, 4000, seed=4)
    g, n = sq.signed_distance(pts)
    gr, nr = rs.signed_distance(pts)
    outside = gr > 0  # inside, the polygon's distance is to its own sides, not the offset's
    assert outside.sum() > 1000
    np.testing.assert_allclose(g[outside], gr[outside], rtol=0, atol=1e-14)
    np.testing.assert_allclose(n[outside], nr[outside], rtol=0, atol=1e-12)
    assert sq.area() == pytest.approx(rs.area(), rel=1e-14)
    assert sq.perimeter == pytest.approx(rs.perimeter, rel=1e-14)
    assert sq.half_extent() == pytest.approx(rs.half_extent(), rel=1e-14)
    assert sq.min_curvature_radius() == 0.1 and len(sq.corners()) == 0
    key = np.lexsort(sq.grading_points().T)
    np.testing.assert_allclose(sq.grading_points()[key],
                               rs.grading_points()[np.lexsort(rs.grading_points().T)],
                               atol=1e-14)
    kind, params = sq.distance_kernel()
    gk = np.array([ok.shape_gap(kind, params, *p)[0] for p in pts[outside][:200]])
    np.testing.assert_allclose(gk, gr[outside][:200], rtol=0, atol=1e-14)


def test_rounding_needs_a_convex_polygon():
    with pytest.raises(ValueError, match="convex"):
        Polygon(ARROW, rounding=0.05)
    with pytest.raises(ValueError, match="rounding"):
        RegularPolygon(3, rounding=-0.1)
    assert RegularPolygon(3).params() == {"shape": "regular_polygon", "sides": 3,
                                          "diameter": 1.0, "angle": 0.0}  # keys as before
    assert RegularPolygon(3, rounding=0.05).digest() != RegularPolygon(3).digest()


def test_area_closed_forms():
    assert RoundedSquare(0.5, 0.2).area() == pytest.approx(1.0 - (4 - math.pi) * 0.04, rel=1e-15)
    assert Polygon(((0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5))).area() == 1.0
    assert Polygon().area() == pytest.approx(3 * math.sqrt(3) / 16, rel=1e-14)


def test_flags():
    assert all(cls.smooth for cls in (Circle, Ellipse))
    assert not Polygon.smooth and not RoundedSquare.smooth  # corners; curvature jumps
    assert RoundedSquare.fourfold and RoundedSquare().mirror_symmetric
    assert not (Polygon.fourfold or Polygon().mirror_symmetric)
    assert Ellipse().mirror_symmetric and not Ellipse(angle=0.3).mirror_symmetric
    assert RoundedSquare(angle=0.3).fourfold and not RoundedSquare(angle=0.3).mirror_symmetric
    assert not any(c.smooth for c in (RegularPolygon, PolylineFile, GeoFile))


@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_registry_round_trip_and_kernel(kind):
    """Every registered shape rebuilds from its parameters and provides a distance kernel."""
    shape = example_shape(kind)
    params = dict(shape.params())
    assert make_shape(params.pop("shape"), **params) == shape
    kind, data = shape.distance_kernel()
    assert data.dtype == np.float64 and kind in ok.SHAPE_REFERENCES


@pytest.mark.parametrize("kwargs, key", [
    (dict(half_side=0.5, corner_radius=0.5), "corner_radius"),
    (dict(half_side=0.5, corner_radius=0.0), "corner_radius"),
    (dict(half_side=-1.0), "half_side"),
])
def test_rounded_square_rejects_bad_input(kwargs, key):
    with pytest.raises(ValueError, match=key):
        RoundedSquare(**kwargs)


@pytest.mark.parametrize("vertices, words", [
    (((0, 0), (1, 0)), ">= 3"),
    (((0.5, 0), (0, -0.5), (-0.5, 0)), "counter-clockwise"),
    (((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (0.2, -0.7)), "simple"),
    (((1, 1), (2, 1), (1, 2)), "centre"),
    (((0.5, 0), (0.5, 0), (0, 0.5), (-0.5, -0.5)), "repeat"),
])
def test_polygon_rejects_bad_input(vertices, words):
    with pytest.raises(ValueError, match=words):
        Polygon(vertices)


@pytest.mark.parametrize("shape", [RoundedSquare(), RoundedSquare(0.4, 0.05), Polygon(),
                                   Polygon(ARROW), RegularPolygon(3, rounding=0.05)],
                         ids=["rs", "rs_sharp", "triangle", "arrow", "rounded_triangle"])
def test_new_shapes_mesh(shape):
    """gmsh meshes the cell; the fluid area is ``S^2 - area`` (up to the chords of the arcs)."""
    cell = build_cell_mesh(Lattice(2.0, shape), MeshSizes(0.1))
    a = cell.p[:, cell.t]
    area = 0.5 * np.abs((a[0, 1] - a[0, 0]) * (a[1, 2] - a[1, 0])
                        - (a[0, 2] - a[0, 0]) * (a[1, 1] - a[1, 0])).sum()
    tol = 1e-12 if isinstance(shape, Polygon) and not shape.rounding else 1e-3
    assert area == pytest.approx(4.0 - shape.area(), abs=tol)


def test_rounded_square_fem_solve():
    """The FEM cell solve runs; an explicit y-driven solve on the same (not symmetric) mesh
    matches the rotated x-driven field the 4-fold symmetry uses (measured: mean velocity within
    1.9e-6 relative, cross-flow 2.8e-7 of the main flow)."""
    lat = Lattice(2.0, RoundedSquare())
    sol = fem.solve(lat, 0.1)
    mx, _ = (f.mean_velocity for f in sol.unit_fields())
    _, fy = (f.mean_velocity for f in fem.solve(lat, 0.1, use_symmetry=False).unit_fields())
    assert np.isfinite(sol.drag) and sol.drag > 0
    assert fy == pytest.approx([-mx[1], mx[0]], abs=1e-5 * mx[0])
    assert abs(mx[1]) < 1e-6 * mx[0]


def test_rounded_square_drag_between_inscribed_and_circumscribed_circles():
    """Stokes drag grows with the obstacle (minimum dissipation: a larger pillar shrinks the set
    of admissible flows), so the rounded square's lies between its two bounding circles'."""
    shape = RoundedSquare(0.5, 0.1)
    outer = 2 * (math.sqrt(2) * (shape.half_side - shape.corner_radius) + shape.corner_radius)
    drags = [fem.solve(Lattice(2.0, s), 0.1).drag for s in (Circle(1.0), shape, Circle(outer))]
    assert drags[0] < drags[1] < drags[2]


def test_polygon_fem_solve():
    """The FEM cell solve runs for a polygon (not 4-fold: x and y are solved); the permeability
    tensor (mean velocity per unit forcing) is symmetric (reciprocity, exact for Galerkin) and
    positive definite."""
    sol = fem.solve(Lattice(2.0, Polygon()), 0.1)
    assert len(sol.fields) == 2 and all(f.u is not None for f in sol.fields)
    M = np.column_stack([f.mean_velocity for f in sol.fields])
    assert abs(M[0, 1] - M[1, 0]) < 1e-9 * np.abs(M).max()
    assert np.all(np.linalg.eigvalsh(M) > 0)
