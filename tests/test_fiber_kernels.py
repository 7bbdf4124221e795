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


@pytest.mark.parametrize("lp, flow, mu, drift, tol", [
    (np.inf, None, 0.0, True, 1e-12),
    (np.inf, Extension(1.0), 300.0, True, 1e-12),
    (1.0, None, 0.0, False, 1e-12),
    # the RFD divides by delta = 1e-4: round-off amplified accordingly
    (1.0, Shear(1.0), 300.0, True, 1e-8),
    (0.5, Uniform(1.0, 0.4), 1e3, True, 1e-8),
])
def test_kernel_matches_numpy_reference(lp, flow, mu, drift, tol):
    f = Filament(nodes=12, lp_over_L=lp, c=4.0)
    st = Stepper(f, 1e-4, flow, mu, seed=5, ito_drift=drift)
    q = _states(12, np.random.default_rng(1))
    q1, q2, s = q.copy(), q.copy(), np.empty(2, np.int64)
    members = np.array([3, 7])
    kernels.advance(q1, members, 5, 10, 20, st.par, st.flags, st.fn, st.data, s)
    advance_reference(q2, members, 5, 10, 20, st.par, st.flags, st.fn, st.data, s)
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


def test_rfd_drift_estimates_divergence_of_implicit_mobility():
    """Mean of the one-sided RFD of the reference equals the finite-difference div P^{-1}."""
    n, dt, alpha = 8, 1e-5, 0.5
    f = Filament(nodes=n, c=4.0)
    q = equilibrium_states(1, n, 1.0, 1.0, np.random.default_rng(5))[0]

    def pinv(theta):
        J, K, _, _, A = _matrices(theta, 1.0, f.ds, f.c)
        P = J.T @ K @ J
        P[2:, 2:] += alpha * dt * A
        return np.linalg.inv(P)

    h = 1e-6
    div = sum((pinv(q[2:] + h * e)[:, 2 + j] - pinv(q[2:] - h * e)[:, 2 + j]) / (2 * h)
              for j, e in enumerate(np.eye(n - 1)))
    rng = np.random.default_rng(0)
    base = pinv(q[2:])
    samples = []
    for _ in range(4000):
        wt = rng.standard_normal(n - 1)
        g = np.r_[0.0, 0.0, wt]
        samples.append((pinv(q[2:] + 1e-6 * wt) @ g - base @ g) / 1e-6)
    samples = np.array(samples)
    err = np.abs(samples.mean(0) - div)
    assert np.all(err < 5 * samples.std(0) / np.sqrt(len(samples)) + 1e-6 * np.abs(div).max())
