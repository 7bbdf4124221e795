"""The Metropolis-adjusted step (fiber.metropolis) against dense NumPy algebra and the Gibbs law."""
import numpy as np
import pytest

from fiber import kernels
from fiber import metropolis as mh
from fiber import statistics as st
from fiber.integrate import Stepper
from fiber.reference import _matrices, advance_metropolis_reference, log_acceptance_reference
from fiber.scene import Filament
from flow.field import Shear


def _frames(q):
    w = np.zeros((kernels.N_WORK_ROWS, len(q) - 1))
    kernels.node_frames(q[2:], w[kernels._CS], w[kernels._SN], w[kernels._TX], w[kernels._TY])
    return w


@pytest.mark.parametrize("n, c", [(8, 2.0), (12, 4.0), (17, 8.2103)])
def test_dense_resistance_is_jt_k_j(n, c):
    f = Filament(nodes=n, lp_over_L=1.0, c=c, L_over_a=0.7)
    st_ = Stepper(f, 1e-4)
    q = st.equilibrium_states(1, n, f.L_over_a, f.L_over_a, np.random.default_rng(n))[0]
    w = _frames(q)
    R = np.zeros((n + 1, n + 1))
    mh.resistance_dense(q[2:], st_.par, w[kernels._TX], w[kernels._TY], np.zeros((n, 3)), R)
    J, K, _, _, _ = _matrices(q[2:], f.L_over_a, f.ds, f.c)
    ref = J.T @ K @ J
    assert np.abs(R - ref).max() < 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("dt", [1e-6, 1e-4, 1e-2])
def test_log_acceptance_matches_dense_reference(dt):
    n = 12
    f = Filament(nodes=n, lp_over_L=1.0, c=4.0)
    par = Stepper(f, dt, metropolis=True).par
    rng = np.random.default_rng(2)
    q = st.equilibrium_states(2, n, 1.0, 1.0, rng)
    a, b = q[0], q[1].copy()
    b[2:] = a[2:] + 0.05 * rng.standard_normal(n - 1)
    mats = np.zeros((3, n + 1, n + 1))
    work = (_frames(a), np.zeros((n, 3)), mats[0], mats[1], mats[2], np.zeros(n + 1),
            np.zeros(n + 1))
    got = mh.log_acceptance(a, b, par, *work)
    ref = log_acceptance_reference(a, b, par)
    assert abs(got - ref) < 1e-8 * max(1.0, abs(ref))


def test_kernel_matches_numpy_reference():
    n, m, steps = 12, 3, 40
    f = Filament(nodes=n, lp_over_L=1.0, c=4.0)
    s = Stepper(f, 1e-4, seed=5, metropolis=True)
    q = st.equilibrium_states(m, n, 1.0, 1.0, np.random.default_rng(0))
    q1, q2 = q.copy(), q.copy()
    status, a1, a2 = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m, np.int64)
    members = np.array([4, 0, 9])
    mh.advance_mh(q1, members, 5, 7, steps, s.par, s.flags, s.fkind, s.data, status, a1)
    advance_metropolis_reference(q2, members, 5, 7, steps, s.par, s.flags, s.fkind, s.data, status,
                                 a2)
    assert np.array_equal(a1, a2)
    assert 0 < a1.sum() < m * steps  # both accepted and rejected moves were exercised
    assert np.abs(q1 - q2).max() < 1e-10


@pytest.mark.parametrize("lp, flow", [(np.inf, None), (1.0, Shear(1.0))])
def test_metropolis_refuses_flow_and_deterministic_runs(lp, flow):
    with pytest.raises(ValueError, match="metropolis"):
        Stepper(Filament(nodes=10, lp_over_L=lp), 1e-4, flow, 10.0, metropolis=True)


def _z_scores(metropolis):
    """``(mean - exact) / stderr`` of ``<a_n^2>`` (n = 1..3) and ``<R^2>`` from exact Gibbs
    samples after 200 steps (0.2 tau, over 100 mode-1 relaxation times) and 40 frames; the
    acceptance rate. ``metropolis=False`` runs the Metropolis chain's proposal alone:
    Crank-Nicolson without the Ito drift."""
    n, m, lp = 16, 256, 1.0
    f = Filament(nodes=n, lp_over_L=lp, c=8.2103)
    kw = {"metropolis": True} if metropolis else {"implicitness": 0.5, "ito_drift": False}
    s = Stepper(f, 1e-3, seed=3, **kw)
    q = st.equilibrium_states(m, n, 1.0, lp, np.random.default_rng(5))
    s.advance(q, np.arange(m), 0, 200)
    frames = []
    for k in range(40):
        s.advance(q, np.arange(m), 200 + 10 * k, 10)
        frames.append(np.c_[st.mode_amplitudes(q, 1.0, 3) ** 2, st.end_to_end_sq(q, 1.0)])
    per_member = np.mean(frames, axis=0)
    mean, se = per_member.mean(axis=0), per_member.std(axis=0, ddof=1) / np.sqrt(m)
    exact = np.r_[st.modes_discrete(1.0, lp, n, 3), st.r2_discrete(1.0, lp, n)]
    acc = s.accepted / s.proposed if metropolis else np.nan
    return (mean - exact) / se, acc


def test_metropolis_removes_the_bias_of_its_own_proposal():
    """N = 16, l_p/L = 1, dt = 1e-3 tau, from exact Gibbs samples. The proposal alone drifts
    away from the Gibbs law (measured: <a_1^2> +22 %, z = 13.6; <a_3^2> -15 %, z = -12.6); the
    same proposal with the Metropolis-Hastings accept/reject keeps it (measured |z| <= 0.9)."""
    z_prop, _ = _z_scores(False)
    assert z_prop[0] > 8 and z_prop[2] < -8, z_prop
    z_mh, acc = _z_scores(True)
    assert np.all(np.abs(z_mh) < 4), z_mh
    assert 0.05 < acc < 1.0


def test_member_result_independent_of_ensemble():
    n = 10
    s = Stepper(Filament(nodes=n, lp_over_L=1.0), 1e-4, seed=2, metropolis=True)
    q = st.equilibrium_states(5, n, 1.0, 1.0, np.random.default_rng(4))
    big = q.copy()
    s.advance(big, np.arange(5), 0, 30)
    small = q[[3, 1]].copy()
    s.advance(small, np.array([3, 1]), 0, 30)
    assert np.array_equal(small, big[[3, 1]])
    assert s.proposed == 7 * 30 and 0 < s.accepted < s.proposed
