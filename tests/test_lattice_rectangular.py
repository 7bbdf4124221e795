"""Rectangular cells (``Lattice(spacing, shape, spacing_y)``) in the flow layer: the lattice's
geometry and errors, and the flow table against its solve, its NumPy reference and the store.
The comparisons with independent answers (the cell turned by 90 degrees, the solve at half
``h``, the cell problem, exact tracer velocities) are the validation ``lattices``."""
from __future__ import annotations

import math

import numpy as np
import pytest

from flow import Lattice, fem
from flow import table as T
from flow import table_kernels as TK
from flow import table_store as TS
from flow.mesh import MeshSizes
from flow.shapes import Circle, Ellipse, RoundedSquare

SIZES = MeshSizes(0.04)
#: A cell longer along y than along x.
TALL = (1.2, 1.8)


def test_a_rectangular_lattice_has_its_periods_area_and_gaps():
    lat = Lattice(1.2, Circle(), 1.8)
    assert not lat.square and lat.periods == (1.2, 1.8) and lat.cell_area == pytest.approx(2.16)
    assert lat.area_fraction == pytest.approx(math.pi / 4 / 2.16, rel=1e-15)
    assert lat.min_gap == pytest.approx(0.2, abs=1e-15)         # along x, the narrow side
    assert lat.params() == {"spacing": 1.2, "spacing_y": 1.8, **Circle().params()}
    turned = Lattice(1.3, Ellipse(0.5, 0.3, 0.4), 1.9)           # no mirror symmetry: sampled
    b = turned.shape.boundary(np.linspace(0, 2 * math.pi, 3000, endpoint=False)).T
    brute = min(np.hypot(*(b[:, None, :] - b[None, :, :] - [i * 1.3, j * 1.9]).transpose(2, 0, 1)
                         ).min() for i in (-1, 0, 1) for j in (-1, 0, 1) if (i, j) != (0, 0))
    assert turned.min_gap == pytest.approx(brute, abs=2e-4)


def test_a_square_cell_given_twice_is_the_square_lattice():
    same = Lattice(1.2, Circle(), 1.2)
    assert same == Lattice(1.2) and same.square and same.spacing_y is None
    assert same.params() == Lattice(1.2).params()
    assert TS.cache_key(same, 64) == TS.cache_key(Lattice(1.2), 64)
    assert TS.cache_key(Lattice(1.2, Circle(), 1.5), 64) != TS.cache_key(Lattice(1.2), 64)


@pytest.mark.parametrize("args,match", [
    ((1.2, Circle(), 0.9), "spacing_y must exceed the pillar's extent 1 along its axis"),
    ((0.9, Circle(), 1.5), "spacing must exceed the pillar's extent 1 along its axis"),
    ((1.2, Circle(), -1.0), "spacing_y .* must be a finite number > 0 or None"),
    ((1.2, Circle(), math.inf), "spacing_y .* must be a finite number > 0 or None"),
    ((1.2, Circle(), True), "spacing_y .* must be a finite number > 0 or None"),
])
def test_bad_spacing_y_names_the_parameter_and_the_range(args, match):
    with pytest.raises(ValueError, match=match):
        Lattice(*args)


def test_the_bem_refuses_a_rectangular_cell_and_the_table_takes_the_fem():
    from flow import bem

    lat = Lattice(1.2, Circle(), 1.8)
    with pytest.raises(ValueError, match="spacing_y = 1.8: the BEM solve's periodic sums"):
        bem.solve(lat)
    assert T.table_method(lat) == "fem" and T.table_method(Lattice(1.2)) == "bem"
    with pytest.raises(ValueError, match="touching_spacing is defined for square lattices"):
        lat.touching_spacing()


def _fluid(lat, n, seed=0, gap=0.002):
    rng = np.random.default_rng(seed)
    sx, sy = lat.periods
    pts = rng.uniform(-0.5, 0.5, (8 * n, 2)) * [sx, sy]
    g, _ = lat.shape.signed_distance(pts)
    return pts[g > gap][:n]


@pytest.fixture(scope="module")
def cells():
    """The FEM solve of a circle in the tall cell and the table built from it."""
    tall = Lattice(TALL[0], Circle(), TALL[1])
    sol = fem.solve(tall, sizes=SIZES)
    return tall, sol, T.build(tall, 64, fem_sizes=SIZES, solution=sol)


def test_the_rectangular_table_reproduces_its_solve(cells):
    """As for a square cell (tests/test_table_fem.py): in the bulk the lookup equals the solve
    to 1e-5 (median), also one cell over and two up (the wrap), it is zero on the wall, its
    mean velocity is the asked-for direction, and both interpolants equal their NumPy
    references."""
    tall, sol, table = cells
    assert table.quadrant and table.n_y == 96 and table.h_y == pytest.approx(table.h)
    assert table.cart.shape[1:] == (65, 97, 2)
    pts = _fluid(tall, 3000, seed=1)
    far = pts + np.array([3 * 1.2, -2 * 1.8])                  # another cell: the wrap
    for theta in (0.0, math.pi / 6, 2.0):
        flow = T.LatticeFlow(table, theta)
        u_table, u_fem = flow.velocity(pts), sol.velocity(pts, theta)
        assert np.median(np.abs(u_table - u_fem).max(axis=1)) < 1e-5
        np.testing.assert_allclose(flow.velocity(far), u_table, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.solve(table.mean_velocity, [math.cos(theta),
                                                                          math.sin(theta)]),
                                   sol.forcing_for(theta), rtol=1e-12)
    wall = tall.shape.boundary(np.linspace(0, 2 * math.pi, 300, endpoint=False)).T
    assert np.abs(T.LatticeFlow(table, 0.4).velocity(wall)).max() < 1e-6
    for name, (kernel, reference) in TK.INTERPOLANTS.items():
        flow = T.LatticeFlow(table, 0.7, name)
        _, data = flow.kernel()
        got = np.array([kernel(data, x, y) for x, y in far[:300]])
        ref = np.array([reference(data, x, y) for x, y in far[:300]])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12, err_msg=name)


def test_a_rectangular_table_round_trips_through_the_store(cells, tmp_path):
    tall, _, table = cells
    path = TS.save(table, tmp_path / "t.npz")
    back = TS.load(path, expect=tall)
    assert back.lattice == tall and back.n_y == table.n_y
    np.testing.assert_array_equal(back.cart, table.cart)
    with pytest.raises(TS.TableFileError, match="built for"):
        TS.load(path, expect=Lattice(1.2, Circle(), 1.9))
    with pytest.raises(TS.TableFileError, match="built for"):
        TS.load(path, expect=Lattice(1.2))


def test_a_pillar_without_mirror_symmetry_is_tabulated_on_the_whole_cell():
    """A turned rounded square in a 1.4 x 1.7 cell: the whole-cell table (both solves, no
    90-degree shortcut) against its solve."""
    lat = Lattice(1.4, RoundedSquare(0.45, 0.12, 0.3), 1.7)
    sizes = MeshSizes(0.06, corner_ratio=1.0)
    sol = fem.solve(lat, sizes=sizes)
    assert len(sol.fields) == 2
    table = T.build(lat, 48, fem_sizes=sizes, solution=sol)
    assert not table.quadrant and table.cart.shape[1:] == (96, 2 * table.n_y, 2)
    pts = _fluid(lat, 1500, seed=2, gap=0.01)
    for theta in (0.3, 1.9):
        err = np.abs(T.LatticeFlow(table, theta).velocity(pts) - sol.velocity(pts, theta))
        assert np.median(err.max(axis=1)) < 1e-4, np.median(err.max(axis=1))
