"""The numba step against its NumPy reference, the solvers against dense algebra, the RNG."""
import numpy as np
import pytest

from fiber import kernels
from fiber.geometry import bent_state
from fiber.integrate import Stepper
from fiber.reference import _matrices, advance_reference
from fiber.rng import fill_normals, normals_reference, stream_key
from fiber.scene import Filament
from fiber.statistics import equilibrium_states
from flow.field import Extension, Shear, Uniform


def _states(n, rng):
    q = np.stack([bent_state(n, 1.0, 0.3, 2, 0.05), bent_state(n, 1.0, -1.0, 1, 0.1)])
    q[:, 2:] += 0.1 * rng.standard_normal(q[:, 2:].shape)
    return q


@pytest.mark.parametrize("alpha", ["auto", 0.5, 0.75])
@pytest.mark.parametrize("lp, flow, mu, drift, tol", [
    (np.inf, None, 0.0, True, 1e-12),
    (np.inf, Extension(1.0), 300.0, True, 1e-12),
    (1.0, None, 0.0, False, 1e-12),
    # the reference's drift is a central difference (step 1e-5): truncation ~1e-10 per step
    (1.0, Shear(1.0), 300.0, True, 1e-8),
    (0.5, Uniform(1.0, 0.4), 1e3, True, 1e-8),
    (1.0, None, 0.0, True, 1e-8),
])
def test_kernel_matches_numpy_reference(lp, flow, mu, drift, tol, alpha):
    f = Filament(nodes=12, lp_over_L=lp, c=4.0)
    st = Stepper(f, 1e-4, flow, mu, seed=5, ito_drift=drift, implicitness=alpha)
    q = _states(12, np.random.default_rng(1))
    q1, q2, s = q.copy(), q.copy(), np.empty(2, np.int64)
    members = np.array([3, 7])
    kernels.advance(q1, members, 5, 10, 20, st.par, st.flags, st.fkind, st.data, s)
    advance_reference(q2, members, 5, 10, 20, st.par, st.flags, st.fkind, st.data, s)
    assert np.abs(q1 - q).max() > 1e-3  # something happened
    assert np.abs(q1 - q2).max() < tol * max(1.0, np.abs(q).max())


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_saddle_point_solve_is_generalised_mobility(alpha):
    """(R + alpha dt A)^{-1} g through the banded node system equals the dense q-space solve."""
    n, dt = 10, 1e-5
    f = Filament(nodes=n, c=4.0)
    q = equilibrium_states(1, n, 1.0, 1.0, np.random.default_rng(0))[0]
    par = np.array([1.0, f.ds, f.c, 0.0, dt, alpha, 0.0, 1e-4])
    J, K, _, _, A = _matrices(q[2:], 1.0, f.ds, f.c)
    P = J.T @ K @ J
    P[2:, 2:] += alpha * dt * A
    g = np.random.default_rng(3).standard_normal(n + 1)
    w = np.zeros((kernels.N_WORK_ROWS, n + 1))
    nr = 3 * n - 1
    out = np.zeros(n + 1)
    kernels.node_frames(q[2:], w[kernels._CS], w[kernels._SN], w[kernels._TX], w[kernels._TY])
    kernels._solve_rate(q, g / f.ds, par, w, np.zeros((nr, 15)), np.zeros(nr), out, True)
    ref = np.linalg.solve(P, g)
    assert np.abs(out - ref).max() < 1e-9 * np.abs(ref).max()


def test_generalised_force_round_trip():
    rng = np.random.default_rng(2)
    theta = rng.standard_normal(9)
    cs, sn = np.cos(theta), np.sin(theta)
    g = rng.standard_normal(11)
    fx, fy, back = np.zeros(10), np.zeros(10), np.zeros(11)
    kernels.to_nodal(g, cs, sn, 0.1, fx, fy)
    kernels.to_generalized(fx, fy, cs, sn, 0.1, back)
    J = _matrices(theta, 1.0, 0.1, 4.0)[0]
    assert np.allclose(back, g, atol=1e-13)
    assert np.allclose(J.T @ np.column_stack([fx, fy]).ravel(), g, atol=1e-13)


@pytest.mark.parametrize("n", [1, 94, 95])
def test_rng_matches_reference_and_is_standard_normal(n):
    key = stream_key(7, 3)
    out = np.empty(n)
    fill_normals(key, 12, out)
    assert np.allclose(out, normals_reference(7, 3, 12, n), atol=1e-14)
    big = np.empty(200_000)
    fill_normals(key, 0, big)
    assert abs(big.mean()) < 0.01 and abs(big.var() - 1) < 0.01
    assert abs((big**4).mean() - 3) < 0.05


def test_rng_streams_differ_between_members_and_steps():
    a, b, c = np.empty(8), np.empty(8), np.empty(8)
    fill_normals(stream_key(1, 0), 0, a)
    fill_normals(stream_key(1, 1), 0, b)
    fill_normals(stream_key(1, 0), 1, c)
    assert not np.allclose(a, b) and not np.allclose(a, c)


@pytest.mark.parametrize("n, c, alpha, dt", [(8, 4.0, 0.5, 1e-5), (12, 8.2103, 0.5, 1e-4),
                                         (10, 2.0, 1.0, 1e-3), (9, 4.0, 0.0, 1e-4)])
def test_exact_drift_is_divergence_of_implicit_mobility(n, c, alpha, dt):
    """The O(N) drift of the kernel (selected inverse) equals kT div P^{-1} by dense differences."""
    from fiber.reference import divergence_reference
    from flow.field import NoFlow

    f = Filament(nodes=n, lp_over_L=1.0, c=c)
    q = equilibrium_states(1, n, 1.0, 1.0, np.random.default_rng(n))[0]
    par = np.array([f.L_over_a, f.ds, c, f.kT, dt, alpha, 0.0, 0.0])
    fn, data = NoFlow().kernel()
    nr = 3 * n - 1

    def advanced(drift):
        qq = q.copy()
        kernels.step(qq, np.zeros(kernels.normals_per_step(n)), par,
                     np.array([0, 1, drift], dtype=np.int64), fn, data,
                     np.zeros((kernels.N_WORK_ROWS, n + 1)), np.zeros((nr, 2 * kernels.BAND + 1)),
                     np.zeros(nr), np.zeros((4, n + 1)), np.zeros(n + 1))
        return qq

    d_kernel = (advanced(1) - advanced(0)) / dt  # z = 0: the drift is the only difference
    d_ref = f.kT * divergence_reference(q[2:], f.L_over_a, f.ds, c, alpha * dt)
    assert np.abs(d_ref).max() > 1.0  # a drift worth testing
    assert np.abs(d_kernel - d_ref).max() < 1e-8 * np.abs(d_ref).max()


def test_selected_inverse_matches_dense_inverse():
    """In-band entries of the saddle-point inverse from the LDL^T factors equal the dense ones."""
    n = 9
    f = Filament(nodes=n, c=4.0)
    q = equilibrium_states(1, n, 1.0, 1.0, np.random.default_rng(2))[0]
    par = np.array([1.0, f.ds, f.c, 0.0, 1e-4, 0.5, 0.0, 0.0])
    w = np.zeros((kernels.N_WORK_ROWS, n + 1))
    kernels.node_frames(q[2:], w[kernels._CS], w[kernels._SN], w[kernels._TX], w[kernels._TY])
    nr, b = 3 * n - 1, kernels.BAND
    ab = np.zeros((nr, 2 * b + 1))
    kernels._assemble(par, w, ab, n - 1)
    dense = np.zeros((nr, nr))
    for i in range(nr):  # the assembly fills the lower band (the matrix is symmetric)
        for j in range(max(0, i - b), i + 1):
            dense[i, j] = dense[j, i] = ab[i, b + j - i]
    J, K, _, _, A = _matrices(q[2:], 1.0, f.ds, f.c)  # it is the saddle point of R + alpha dt A
    P = J.T @ K @ J
    P[2:, 2:] += 0.5 * 1e-4 * A
    g = np.random.default_rng(4).standard_normal(n + 1)
    out = np.zeros(n + 1)
    kernels._solve_rate(q, g / f.ds, par, w, ab.copy(), np.zeros(nr), out, True)
    assert np.allclose(out, np.linalg.solve(P, g), rtol=1e-9, atol=1e-12)
    zd = np.zeros(nr)
    kernels.band_factor(ab, b)
    kernels.selected_inverse(ab, zd, b)
    inv = np.linalg.inv(dense)
    for i in range(nr):
        assert abs(zd[i] - inv[i, i]) < 1e-10 * np.abs(inv).max()
        for j in range(i + 1, min(nr, i + b + 1)):
            assert abs(ab[i, b + j - i] - inv[i, j]) < 1e-10 * np.abs(inv).max()
    rhs = np.random.default_rng(0).standard_normal(nr)
    x = rhs.copy()
    kernels.band_back(ab, x, b)  # the factors survive the selected inversion
    assert np.allclose(dense @ x, rhs, atol=1e-10 * np.abs(rhs).max())

@pytest.mark.parametrize("term", ["trapezoid", "heun"])
@pytest.mark.parametrize("lp, flow, mu, tol", [
    (np.inf, Extension(1.0), 300.0, 1e-12),
    (1.0, Shear(1.0), 300.0, 1e-8),
    (0.5, Extension(-1.0), 1e3, 1e-8),
])
def test_corrected_flow_terms_match_numpy_reference(lp, flow, mu, tol, term):
    f = Filament(nodes=12, lp_over_L=lp, c=4.0)
    st = Stepper(f, 1e-4, flow, mu, seed=5, flow_term=term)
    q = _states(12, np.random.default_rng(1))
    q1, q2, s = q.copy(), q.copy(), np.empty(2, np.int64)
    members = np.array([3, 7])
    kernels.advance(q1, members, 5, 10, 20, st.par, st.flags, st.fkind, st.data, s)
    advance_reference(q2, members, 5, 10, 20, st.par, st.flags, st.fkind, st.data, s)
    q3, s3 = q.copy(), np.empty(2, np.int64)
    euler = Stepper(f, 1e-4, flow, mu, seed=5)
    kernels.advance(q3, members, 5, 10, 20, euler.par, euler.flags, euler.fkind, euler.data, s3)
    assert np.abs(q1 - q3).max() > 1e3 * tol  # the correction did something
    assert np.abs(q1 - q2).max() < tol * max(1.0, np.abs(q).max())


def test_corrected_flow_terms_are_second_order_where_the_mobility_is_fixed():
    """A straight rod on the stretching axis of a planar extension translates rigidly,
    ``dx_com/dt = rate x_com`` (its drag is tangential and uniform, its tangent never turns):
    Euler converges at order 1, the trapezoidal and Heun flow terms at order 2."""
    f = Filament(L_over_a=1.0, nodes=10, lp_over_L=np.inf, c=4.0)
    q0 = np.zeros((1, 11))
    q0[0, 0] = 0.5  # rod along x from 0.5 to 1.5: x_com = 1
    rate, t_end = 1.0, 2e-3
    exact = 1.0 * np.exp(rate * 1e3 * t_end)
    orders = {}
    for term in ("euler", "trapezoid", "heun"):
        errs = []
        for n in (32, 64, 128):
            st = Stepper(f, t_end / n, Extension(rate), 1e3, flow_term=term)
            q, s = q0.copy(), np.empty(1, np.int64)
            kernels.advance(q, np.arange(1), 0, 0, n, st.par, st.flags, st.fkind, st.data, s)
            errs.append(abs(q[0, 0] + 0.5 - exact))  # first node at x_com - L/2
        orders[term] = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders["euler"] - 1.0) < 0.1), orders
    assert np.all(np.abs(orders["trapezoid"] - 2.0) < 0.1), orders
    assert np.all(np.abs(orders["heun"] - 2.0) < 0.1), orders


def test_heun_flow_term_is_second_order_where_the_rod_turns():
    """A straight rod centred in simple shear turns rigidly, ``dtheta/dt = -rate sin^2 theta``
    (``cot theta = cot theta_0 + rate t``), whatever its drag anisotropy. Its drag turns with
    it: the trapezoidal term, whose mobility is the step's start, stays first order; Heun in the
    flow term, with the mobility of each end, is second order."""
    f = Filament(L_over_a=1.0, nodes=10, lp_over_L=np.inf, c=4.0)
    th0, rate, mu, t_end = 2.0, 1.0, 1e3, 1e-3
    q0 = np.zeros((1, 11))
    q0[0, :2] = -0.5 * np.cos(th0), -0.5 * np.sin(th0)
    q0[0, 2:] = th0
    cot = 1.0 / np.tan(th0) + rate * mu * t_end
    exact = np.arctan2(1.0, cot)
    orders = {}
    for term in ("euler", "trapezoid", "heun"):
        errs = []
        for n in (32, 64, 128):
            st = Stepper(f, t_end / n, Shear(rate), mu, flow_term=term)
            q, s = q0.copy(), np.empty(1, np.int64)
            kernels.advance(q, np.arange(1), 0, 0, n, st.par, st.flags, st.fkind, st.data, s)
            errs.append(abs(q[0, 2] - exact))
        orders[term] = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders["euler"] - 1.0) < 0.15), orders
    assert np.all(orders["trapezoid"] < 1.2), orders    # measured 0.76, 0.90 (towards 1)
    assert np.all(np.abs(orders["heun"] - 2.0) < 0.1), orders
