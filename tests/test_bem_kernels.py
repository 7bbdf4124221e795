"""Stokes kernels (Stokes equations, tractions, jump relations) and the close-evaluation kernel."""
import numpy as np
import pytest

from flow import Lattice, bem
from flow import bem_kernels as K
from flow import bem_quadrature as Q

H = 1e-4
X0 = np.array([0.7, 0.4])
Y = np.array([[0.1, -0.2]])
N = np.array([[0.6, 0.8]])
DENS = np.array([0.3, -0.7])


def _fields(kind):
    """(velocity(x), traction(x, nu)) of a unit source of the given kind at ``Y``."""
    if kind == "double_layer":
        return (lambda x: K.double_layer_velocity(x[None], Y, N, np.ones(1)) @ DENS,
                lambda x, nu: K.double_layer_traction(x[None], nu[None], Y, N, np.ones(1)) @ DENS)
    if kind == "stokeslet":
        return (lambda x: K.stokeslet_velocity(x[None], Y) @ DENS,
                lambda x, nu: K.stokeslet_traction(x[None], nu[None], Y) @ DENS)
    return (lambda x: K.rotlet_velocity(x[None], Y[0])[:, 0],
            lambda x, nu: K.rotlet_traction(x[None], nu[None], Y[0])[:, 0])


def _grad(f, x, h=H):
    return np.array([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(2)]).T


@pytest.mark.parametrize("kind", ["double_layer", "stokeslet", "rotlet"])
def test_kernels_solve_stokes_and_tractions_match(kind):
    u, T = _fields(kind)
    G = _grad(u, X0)
    assert abs(np.trace(G)) < 1e-7  # incompressible
    nus = [np.array([1.0, 0.0]), np.array([0.6, -0.8])]

    def pressure(x):  # from the traction on nu = e_x: t = -p nu + (G + G^T) nu
        g = _grad(u, x)
        return -(T(x, nus[0]) - (g + g.T) @ nus[0])[0]

    for nu in nus:  # the traction formula is consistent for every normal
        np.testing.assert_allclose(T(X0, nu), -pressure(X0) * nu + (G + G.T) @ nu, atol=1e-7)
    h = 1e-3  # momentum: lap u = grad p
    lap = sum((u(X0 + h * e) - 2 * u(X0) + u(X0 - h * e)) / h**2 for e in np.eye(2))
    gp = np.array([(pressure(X0 + h * e) - pressure(X0 - h * e)) / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(lap, gp, atol=2e-5 * max(1.0, np.abs(lap).max()))


def test_double_layer_of_constant_density():
    n = 128
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    y = np.column_stack([0.6 * np.cos(t), 0.4 * np.sin(t)])
    d1 = np.column_stack([-0.6 * np.sin(t), 0.4 * np.cos(t)])
    sp = np.hypot(*d1.T)
    nrm = np.column_stack([d1[:, 1], -d1[:, 0]]) / sp[:, None]
    M = K.double_layer_velocity(np.array([[0.1, 0.05], [1.0, 0.3]]), y, nrm, sp * 2 * np.pi / n)
    u = M @ np.concatenate([np.full(n, 0.4), np.full(n, -1.0)])
    np.testing.assert_allclose(u, [-0.4, 0.0, 1.0, 0.0], atol=1e-12)  # -tau inside, 0 outside


def test_upsample_is_exact_for_trig_polynomials():
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    f = lambda s: np.column_stack([np.cos(3 * s) + 0.2 * np.sin(7 * s), np.sin(s) + np.cos(8 * s)])
    t4 = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    np.testing.assert_allclose(Q.upsample(f(t), 4), f(t4), atol=1e-13)


@pytest.fixture(scope="module")
def dense():
    return bem.solve(Lattice(1.2), bem.BEMSettings(n_boundary=128))


def _near_points(sol, distances, m=16):
    t = np.linspace(0, 2 * np.pi, m, endpoint=False) + 0.13
    b, d1 = sol.lattice.shape.boundary(t).T, sol.lattice.shape.boundary(t, 1).T
    nrm = np.column_stack([d1[:, 1], -d1[:, 0]]) / np.hypot(*d1.T)[:, None]
    return np.vstack([b + d * nrm for d in distances])


def test_numba_evaluate_matches_numpy_reference(dense):
    pts = np.vstack([_near_points(dense, [1e-2, 1e-3], 6), [[0.55, 0.0], [-0.3, 0.59]]])
    f, L = dense.fields[0], dense._levels
    args = (L["nodes"], L["normals"], L["weights"], f.level_density, L["offsets"],
            L["spacing_max"], L["shifts"], f.centre, dense.proxies, f.proxy)
    out, ref = np.empty_like(pts), np.empty_like(pts)
    c1, c2 = np.zeros(len(pts), np.int64), np.zeros(len(pts), np.int64)
    Q.evaluate(pts, *args, out, c1)
    Q.evaluate_reference(pts, *args, ref, c2)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_array_equal(c1, c2)


def test_close_evaluation_converges_where_plain_trapezoid_fails(dense):
    from validation.flow_crosscheck import plain_trapezoid_error

    fine = bem.solve(Lattice(1.2), bem.BEMSettings(n_boundary=256))
    pts = _near_points(dense, [1e-2, 1e-3, 1e-4, 1e-6])
    U = np.linalg.norm(dense.fields[0].mean_velocity)
    err = np.abs(dense.unit_velocity(dense.fields[0], pts) - fine.unit_velocity(fine.fields[0], pts))
    assert err.max() / U < 1e-9
    plain = plain_trapezoid_error(dense, (1e-1, 1e-2, 1e-3))
    assert plain[0] < 1e-5 and plain[1] > 1e-2 and plain[2] > plain[1]
