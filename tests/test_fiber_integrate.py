"""Integrator behaviour: reproducible streams, errors, relaxation, flows.

Inextensibility is not tested: the state is tangent angles of fixed-length segments, so the
length of every reconstructed filament is exact by construction.
"""
import numba
import numpy as np
import pytest

from fiber import Filament, Scene, integrate, positions, simulate
from fiber.geometry import beam_beta, bent_state, state_from_positions
from fiber.integrate import NonFiniteError, Stepper, run_states
from fiber.relaxation import measured_rate, rate_reference
from fiber.scene import Ensemble, Flow, Integrator
from flow.field import Shear


def _brownian(members, threads):
    numba.set_num_threads(threads)
    try:
        f = Filament(nodes=16, lp_over_L=1.0)
        st = Stepper(f, 1e-4, Shear(1.0), 50.0, seed=9)
        q = np.repeat(bent_state(16, 1.0, 0.2)[None], len(members), axis=0)
        st.advance(q, np.asarray(members), 0, 50)
        return q
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_member_result_independent_of_ensemble_size_and_threads():
    one = _brownian([5], 1)
    many = _brownian(list(range(12)), 2)
    assert np.array_equal(one[0], many[5])
    assert not np.allclose(many[4], many[5])


def test_resume_in_pieces_equals_one_run():
    f = Filament(nodes=16, lp_over_L=2.0)
    st = Stepper(f, 1e-4, seed=4)
    q = np.repeat(bent_state(16, 1.0)[None], 3, axis=0)
    a = q.copy()
    st.advance(a, np.arange(3), 0, 40)
    b = q.copy()
    st.advance(b, np.arange(3), 0, 15)
    st.advance(b, np.arange(3), 15, 25)
    assert np.array_equal(a, b)


def test_integrate_rejects_mismatched_positions():
    f = Filament(nodes=16)
    x = positions(bent_state(16, 2.0), 2.0 / 15)[None]
    with pytest.raises(ValueError, match="ds"):
        integrate(x, None, f, 1e-4, 1)
    x[0, 3, 0] += 0.1
    with pytest.raises(ValueError, match="segment lengths"):
        state_from_positions(x)


def test_non_finite_state_is_reported_with_member_and_step():
    f = Filament(nodes=16)
    st = Stepper(f, 1e-4)
    q = np.repeat(bent_state(16, 1.0)[None], 2, axis=0)
    q[1, 5] = np.nan
    with pytest.raises(NonFiniteError, match="member 1, step 0") as err:
        st.advance(q, np.arange(2), 0, 10)
    assert err.value.member == 1 and np.all(np.isfinite(q[0]))


@pytest.mark.parametrize("mode", [1, 2])
def test_relaxation_rate_converges_to_beam_theory(mode):
    """(beta_n L)^4 (1 + 2/c) within 0.5 % at N = 96 and second order in N."""
    assert beam_beta(1) == pytest.approx(4.730041, abs=1e-6)
    e = [abs(measured_rate(mode, n, 0.01) / rate_reference(mode, 8.2103) - 1) for n in (33, 65)]
    assert e[1] < 5e-3
    assert np.log2(e[0] / e[1]) == pytest.approx(2.0, abs=0.3)


def test_rigid_rod_translates_with_uniform_flow():
    scene = Scene(Filament(nodes=16, angle=0.7), Flow("uniform", 100.0, theta=0.3),
                  Integrator(dt=1e-4, t_end=1e-2, save_every=50), Ensemble(2))
    traj = simulate(scene)
    com = traj.x.mean(axis=2)
    shift = com[:, -1] - com[:, 0]
    assert np.allclose(shift, [100.0 * 1e-2 * np.cos(0.3), 100.0 * 1e-2 * np.sin(0.3)], atol=1e-9)
    assert np.allclose(traj.x[:, -1] - com[:, -1:], traj.x[:, 0] - com[:, :1], atol=1e-9)


def test_rod_in_shear_rotates_like_jeffery_slender_limit():
    """A straight rod with local drag rotates as ``dphi/dt = -mu_bar sin^2 phi`` (any c); the
    explicit flow term makes the error first order in dt."""
    f = Filament(nodes=16, angle=1.0)
    mu, t_end = 100.0, 5e-3
    exact = np.arctan(1.0 / (1.0 / np.tan(1.0) + mu * t_end))
    err = []
    for dt in (2e-5, 1e-5):
        n = round(t_end / dt)
        traj = run_states(Stepper(f, dt, Shear(1.0), mu), bent_state(16, 1.0, 1.0)[None],
                          np.arange(1), n, n)
        err.append(abs(traj.q[0, -1, 2] - exact))
    assert err[1] < 2e-4
    assert np.log2(err[0] / err[1]) == pytest.approx(1.0, abs=0.15)


def test_implicitness_auto_and_errors():
    """'auto' is Crank-Nicolson without noise and backward Euler (+ bending noise) with it."""
    from fiber.integrate import resolve_implicitness

    assert resolve_implicitness("auto", noise=False) == 0.5
    assert resolve_implicitness(None, noise=True) == 1.0
    assert resolve_implicitness("auto", noise=True, metropolis=True) == 0.5
    assert resolve_implicitness(0.7, noise=True) == 0.7
    for bad in (0.4, 1.5, "cn", float("nan")):
        with pytest.raises(ValueError, match="implicitness"):
            resolve_implicitness(bad, noise=True)
    with pytest.raises(ValueError, match="metropolis"):
        resolve_implicitness(1.0, noise=True, metropolis=True)
    st = Stepper(Filament(nodes=8, lp_over_L=1.0), 1e-4)
    assert st.par[5] == 1.0 and st.implicitness == 1.0
    assert Stepper(Filament(nodes=8), 1e-4).par[5] == 0.5
