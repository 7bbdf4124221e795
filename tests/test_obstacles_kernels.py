"""Numba distance kernels: agreement with NumPy references, ellipse precision, lattice search."""
import math

import numpy as np
import pytest
from shape_examples import example_shape

from flow import obstacle_kernels as ok
from flow.shapes import Circle, Ellipse, Polygon, RegularPolygon, RoundedSquare

ARROW = ((0.0, -0.45), (0.45, 0.4), (0.0, 0.1), (-0.45, 0.4))
SHAPES = [Circle(), Circle(0.3), Ellipse(), Ellipse(0.3, 0.45), Ellipse(0.5, 0.02),
          RoundedSquare(), RoundedSquare(0.45, 0.44), Polygon(), Polygon(ARROW),
          Ellipse(0.6, 0.3, 0.7), Ellipse(0.2, 0.5, -2.0), RoundedSquare(0.45, 0.1, 0.4),
          RegularPolygon(3, 1.0, 0.26), RegularPolygon(6), example_shape("polyline"),
          example_shape("geo"), RegularPolygon(3, 1.0, 0.26, rounding=0.04)]
IDS = [f"{s.kind}{i}" for i, s in enumerate(SHAPES)]


def _reference(kind):
    return ok.SHAPE_REFERENCES[kind]


def _hard_points(shape, n=2000, seed=0):
    """Random points plus the awkward ones: centre, axes, boundary, far away."""
    rng = np.random.default_rng(seed)
    hx, hy = shape.half_extent()
    r = max(hx, hy)
    pts = [rng.uniform(-2 * r, 2 * r, (n, 2)), np.zeros((1, 2)),
           np.column_stack([rng.uniform(-2 * r, 2 * r, 50), np.zeros(50)]),
           np.column_stack([np.zeros(50), rng.uniform(-2 * r, 2 * r, 50)]),
           shape.boundary(rng.uniform(0, 2 * math.pi, 100)).T, rng.normal(0, 1e3, (20, 2))]
    return np.concatenate(pts)


@pytest.mark.parametrize("shape", SHAPES, ids=IDS)
def test_kernel_agrees_with_reference(shape):
    kind, params = shape.distance_kernel()
    pts = _hard_points(shape)
    g, normal = np.empty(len(pts)), np.empty_like(pts)
    ok.gaps(kind, params, pts, g, normal)
    gr, nx, ny = _reference(kind)(params, pts[:, 0], pts[:, 1])
    scale = 1.0 + np.hypot(pts[:, 0], pts[:, 1])
    assert np.all(np.abs(g - gr) <= 1e-13 * scale)
    # normals may differ only where the nearest point is not unique (centre of a circle)
    unique = np.hypot(pts[:, 0], pts[:, 1]) > 1e-12
    assert np.allclose(normal[unique], np.column_stack([nx, ny])[unique], atol=1e-9)


@pytest.mark.parametrize("shape", [s for s in SHAPES if isinstance(s, Ellipse)], ids=str)
def test_ellipse_nearest_point_to_machine_precision(shape):
    """The foot ``q = x - g n`` is on the ellipse and ``x - q`` is normal there, to ~1e-14, and
    no dense boundary sample is nearer (a stationary point that is the global minimum)."""
    kind, params = shape.distance_kernel()
    pts = _hard_points(shape, n=20000)[:-20]  # far points: relative precision only
    g, n = np.empty(len(pts)), np.empty_like(pts)
    ok.gaps(kind, params, pts, g, n)
    c, s = math.cos(shape.angle), math.sin(shape.angle)  # body frame of a turned ellipse
    turn = np.array([[c, s], [-s, c]])
    q, n = (pts - g[:, None] * n) @ turn.T, n @ turn.T
    a, b = shape.semi_x, shape.semi_y
    assert np.abs((q[:, 0] / a) ** 2 + (q[:, 1] / b) ** 2 - 1).max() < 1e-14 * max(a, b) / min(a, b)
    grad = np.column_stack([q[:, 0] / a**2, q[:, 1] / b**2])
    grad /= np.hypot(grad[:, 0], grad[:, 1])[:, None]
    assert np.abs(grad - n).max() < 1e-12
    t = np.linspace(0, 2 * math.pi, 200000, endpoint=False)
    dense = shape.boundary(t).T
    sub = slice(None, None, 40)
    brute = np.array([np.hypot(*(p - dense).T).min() for p in pts[sub]])
    assert np.all(brute >= np.abs(g[sub]) - 1e-14)


def _brute_lattice(shape, spacing, x, y, reach=2):
    """Nearest of the (2 reach + 1)^2 pillars around the home cell, by the shape's own method."""
    i, j = np.floor(x / spacing + 0.5), np.floor(y / spacing + 0.5)
    best = np.full(x.shape, np.inf)
    for di in range(-reach, reach + 1):
        for dj in range(-reach, reach + 1):
            local = np.column_stack([x - (i + di) * spacing, y - (j + dj) * spacing])
            best = np.minimum(best, shape.signed_distance(local)[0])
    return best


def _lattice_points(spacing, n=3000, seed=4):
    """Uniform points over many cells, points near cell corners, and a long filament."""
    rng = np.random.default_rng(seed)
    corner = spacing * (rng.integers(-3, 4, (n, 2)) + 0.5) + rng.normal(0, 0.02 * spacing, (n, 2))
    s = np.linspace(0, 7.3 * spacing, 400)  # a filament spanning 7 cells, diagonally
    line = np.column_stack([0.2 + s * math.cos(0.3), -0.1 + s * math.sin(0.3)])
    return np.concatenate([rng.uniform(-5, 5, (n, 2)) * spacing, corner, line,
                           rng.uniform(-1, 1, (50, 2)) * 1e3 * spacing])


@pytest.mark.parametrize("shape", SHAPES, ids=IDS)
@pytest.mark.parametrize("spacing_factor", [1.05, 1.6, 4.0])
def test_lattice_gap_is_nearest_pillar(shape, spacing_factor):
    """``lattice_gap`` with the shape's reach equals the brute-force nearest of 5x5 pillars;
    kernel and reference agree."""
    hx, hy = shape.half_extent()
    spacing = spacing_factor * 2 * max(hx, hy)
    kind, params = shape.distance_kernel()
    reach = 0 if shape.mirror_symmetric else 1
    pts = _lattice_points(spacing)
    g, n = np.empty(len(pts)), np.empty_like(pts)
    ok.lattice_gaps(kind, params, (spacing, spacing), reach, pts, g, n)
    tol = 1e-13 * (1 + np.abs(pts).max(axis=1))
    assert np.all(np.abs(g - _brute_lattice(shape, spacing, pts[:, 0], pts[:, 1])) <= tol + 1e-9)
    gr, nx, ny = ok.lattice_gap_reference(_reference(kind), params, spacing, reach, pts[:, 0],
                                          pts[:, 1])
    assert np.all(np.abs(g - gr) <= tol)


RECT_SHAPES = [Circle(), Ellipse(0.6, 0.3, 0.7), Polygon(ARROW), RegularPolygon(3, 1.0, 0.26),
               RoundedSquare(0.45, 0.1, 0.4)]


@pytest.mark.parametrize("shape", RECT_SHAPES, ids=lambda s: s.kind)
@pytest.mark.parametrize("aspect", [1 / math.sqrt(3), 0.7, 1.3, math.sqrt(3)])
def test_rectangular_lattice_gap_is_nearest_pillar(shape, aspect):
    """Cells ``S_x x S_y`` up to the aspect ``sqrt(3)`` the contact allows: the kernel with the
    shape's reach equals the brute-force nearest of 5x5 pillars, and its reference agrees."""
    hx, hy = shape.half_extent()
    sx = 1.05 * 2 * max(hx, hy) * max(1.0, 1.0 / aspect)
    periods = (sx, sx * aspect)
    kind, params = shape.distance_kernel()
    reach = 0 if shape.mirror_symmetric else 1
    pts = _lattice_points(sx) * [1.0, aspect]
    g, n = np.empty(len(pts)), np.empty_like(pts)
    ok.lattice_gaps(kind, params, periods, reach, pts, g, n)
    P = np.array(periods)
    home = np.floor(pts / P + 0.5)
    best = np.full(len(pts), np.inf)
    for di in range(-2, 3):
        for dj in range(-2, 3):
            best = np.minimum(best, shape.signed_distance(pts - (home + [di, dj]) * P)[0])
    tol = 1e-13 * (1 + np.abs(pts).max(axis=1))
    assert np.all(np.abs(g - best) <= tol + 1e-9)
    gr, _, _ = ok.lattice_gap_reference(_reference(kind), params, periods, reach, pts[:, 0],
                                        pts[:, 1])
    assert np.all(np.abs(g - gr) <= tol)


def test_home_pillar_alone_is_wrong_for_an_asymmetric_polygon():
    """Why the 3x3 search exists: near the cell corners the nearest surface of the arrow
    polygon can belong to a neighbour's pillar."""
    shape, spacing = Polygon(ARROW), 1.0
    kind, params = shape.distance_kernel()
    pts = _lattice_points(spacing)
    g0, g1, n = np.empty(len(pts)), np.empty(len(pts)), np.empty_like(pts)
    ok.lattice_gaps(kind, params, (spacing, spacing), 0, pts, g0, n)
    ok.lattice_gaps(kind, params, (spacing, spacing), 1, pts, g1, n)
    assert np.sum(g0 > g1 + 1e-6) > 10


def test_infinite_spacing_is_one_pillar():
    kind, params = Circle().distance_kernel()
    pts = np.array([[3.0, 4.0], [0.0, 0.6], [-1e6, 0.0]])
    g, n = np.empty(3), np.empty_like(pts)
    ok.lattice_gaps(kind, params, (math.inf, math.inf), 0, pts, g, n)
    assert np.allclose(g, [4.5, 0.1, 1e6 - 0.5])
    assert np.allclose(n, [[0.6, 0.8], [0.0, 1.0], [-1.0, 0.0]])
