import math

import numpy as np
import pytest

from flow import Circle, Ellipse, Lattice, make_shape
from flow.mesh import MeshSizes, build_cell_mesh


@pytest.mark.parametrize("spacing", [0.0, -1.0, math.nan, math.inf, 1.0, 0.9, "2"])
def test_bad_spacing_names_parameter(spacing):
    with pytest.raises(ValueError, match="spacing"):
        Lattice(spacing)


@pytest.mark.parametrize("c", [0.0, -0.1, math.pi / 4, 0.8, math.nan])
def test_bad_area_fraction(c):
    with pytest.raises(ValueError, match="area_fraction"):
        Lattice.from_area_fraction(c)


@pytest.mark.parametrize("kwargs, name", [({"diameter": 0.0}, "diameter"),
                                          ({"diameter": math.inf}, "diameter")])
def test_bad_shape(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Circle(**kwargs)


def test_shape_registry_rejects_unknown():
    with pytest.raises(ValueError, match="shape must be one of"):
        make_shape("hexagon")
    with pytest.raises(ValueError, match="unknown parameter"):
        make_shape("circle", radius=1.0)


def test_ellipse_must_fit_cell():
    with pytest.raises(ValueError, match="spacing"):
        Lattice(1.1, Ellipse(semi_x=0.6, semi_y=0.3))


def test_porosity_matches_physics_md():
    # physics.md s1: lambda/a = 1.2 gives eps = 0.455 (the paper's "eps = 0.45")
    assert Lattice(1.2).porosity == pytest.approx(1 - math.pi / (4 * 1.44))
    assert round(Lattice(1.2).porosity, 3) == 0.455


@pytest.mark.parametrize("h", [0.0, -0.1, math.nan, 10.0])
def test_bad_mesh_size_fails_before_meshing(h, monkeypatch):
    import gmsh

    monkeypatch.setattr(gmsh, "initialize", lambda *a, **k: pytest.fail("gmsh was called"))
    with pytest.raises(ValueError, match="h"):
        build_cell_mesh(Lattice(1.2), MeshSizes(h))


@pytest.mark.parametrize("shape", [Circle(), Ellipse(0.6, 0.4), Ellipse(0.3, 0.5)])
def test_signed_distance(shape):
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1, 1, (200, 2))
    g, n = shape.signed_distance(pts)
    foot = pts - g[:, None] * n
    t = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    b = shape.boundary(t).T
    brute = np.min(np.linalg.norm(pts[:, None] - b[None], axis=2), axis=1)
    # never farther than a boundary sample, and within the sampling error (~delta^2 / 8d) of it
    assert np.all(np.abs(g) <= brute + 1e-12)
    assert np.allclose(np.abs(g), brute, atol=1e-5)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    g_foot, _ = shape.signed_distance(foot)
    assert np.max(np.abs(g_foot)) < 1e-9


@pytest.mark.parametrize("shape", [Circle(0.8), Ellipse(0.6, 0.4)])
def test_boundary_derivatives_and_orientation(shape):
    t = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    d = 1e-6
    fd1 = (shape.boundary(t + d) - shape.boundary(t - d)) / (2 * d)
    fd2 = (shape.boundary(t + d, 1) - shape.boundary(t - d, 1)) / (2 * d)
    assert np.allclose(fd1, shape.boundary(t, 1), atol=1e-8)
    assert np.allclose(fd2, shape.boundary(t, 2), atol=1e-8)
    tt = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    x, x1 = shape.boundary(tt), shape.boundary(tt, 1)
    area = 0.5 * np.sum(x[0] * x1[1] - x[1] * x1[0]) * (2 * np.pi / tt.size)
    assert area == pytest.approx(shape.area(), rel=1e-10)  # positive: counter-clockwise


@pytest.mark.parametrize("shape", [Circle(), Ellipse(0.6, 0.4)])
def test_mesh_is_periodic(shape):
    lat = Lattice(1.6, shape)
    m = build_cell_mesh(lat, MeshSizes(0.15))
    S = lat.spacing
    for axis in (0, 1):
        lo = np.sort(m.p[1 - axis, np.abs(m.p[axis] + S / 2) < 1e-12])
        hi = np.sort(m.p[1 - axis, np.abs(m.p[axis] - S / 2) < 1e-12])
        assert lo.size == hi.size > 5
        assert np.max(np.abs(lo - hi)) < 1e-12
    g, _ = shape.signed_distance(m.p.T)
    assert g.min() > -1e-9  # no vertex inside the pillar


def test_gmsh_failure_says_what_was_meshed(monkeypatch):
    import gmsh

    def boom(dim):
        raise Exception("synthetic meshing failure")

    monkeypatch.setattr(gmsh.model.mesh, "generate", boom)
    with pytest.raises(RuntimeError, match=r"meshing the unit cell spacing=1\.3.*synthetic"):
        build_cell_mesh(Lattice(1.3), MeshSizes(0.2))
