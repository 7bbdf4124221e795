"""The member-batched step (fiber.batched) against the member-by-member kernel: bit for bit."""
import numpy as np
import pytest

from fiber import batched, kernels
from fiber.geometry import bent_state
from fiber.integrate import Stepper
from fiber.scene import Filament
from flow.field import Extension, Shear, Uniform

MEMBERS = np.array([0, 3, 4, 9, 11, 12, 20])


def _states(n, m, rng):
    q = np.stack([bent_state(n, 1.0, 0.3 * (k - 3), 1 + k % 3, 0.05) for k in range(m)])
    q[:, 2:] += 0.1 * rng.standard_normal(q[:, 2:].shape)
    return q


SCENES = {
    "brownian": {"lp": 1.0, "flow": None, "mu": 0.0, "alpha": "auto", "term": "euler",
                 "dt": 1e-4},
    "crank-nicolson-extension": {"lp": np.inf, "flow": Extension(1.0), "mu": 300.0,
                                 "alpha": 0.5, "term": "euler", "dt": 1e-4},
    "uniform-theta": {"lp": 0.5, "flow": Uniform(1.0, 0.4), "mu": 1e3, "alpha": 0.75,
                      "term": "euler", "dt": 1e-5},
    "shear-heun": {"lp": 20.0, "flow": Shear(1.0), "mu": 3e3, "alpha": "auto", "term": "heun",
                   "dt": 2e-5},
}


def _stepper(name, nodes=16):
    s = SCENES[name]
    f = Filament(nodes=nodes, lp_over_L=s["lp"], c=4.0)
    return Stepper(f, s["dt"], s["flow"], s["mu"], seed=5, implicitness=s["alpha"],
                   flow_term=s["term"])


@pytest.mark.parametrize("name", sorted(SCENES))
def test_batched_advance_is_the_member_kernel_bit_for_bit(name):
    """Whatever the batch size (1, 3, 8; 7 members: a short last batch), every member's state is
    that of kernels.advance exactly."""
    st = _stepper(name)
    q0 = _states(16, len(MEMBERS), np.random.default_rng(2))
    ref, s_ref = q0.copy(), np.empty(len(q0), np.int64)
    kernels.advance(ref, MEMBERS, 5, 10, 30, st.par, st.flags, st.fkind, st.data, s_ref)
    assert np.abs(ref - q0).max() > 1e-4  # something happened
    for lanes in (1, 3, 8):
        q, s = q0.copy(), np.empty(len(q0), np.int64)
        batched.advance_b(q, MEMBERS, 5, 10, 30, st.par, st.flags, st.fkind, st.data, s, lanes)
        assert np.array_equal(q, ref), (lanes, np.abs(q - ref).max())
        assert np.array_equal(s, s_ref)


def test_batched_step_takes_each_members_own_dt():
    """step_b with a different dt per member: each member's state, rate, flow error estimate
    and the factors left for the contact are those of kernels.step at that member's dt."""
    st = _stepper("shear-heun")
    nq = st.filament.nodes + 1
    m = 5
    q0 = _states(st.filament.nodes, m, np.random.default_rng(3))
    dts = st.dt * np.array([1.0, 0.5, 0.25, 2.0, 0.125])
    z = np.random.default_rng(4).standard_normal((kernels.normals_per_step(nq - 1), m))
    w, ab, rhs, gw, rate, _, err = batched.batch_work(nq, m, z.shape[0])
    qb = np.ascontiguousarray(q0.T)
    batched.step_b(qb, z, st.par, dts, st.flags, st.fkind, st.data, w, ab, rhs, gw, rate, err)
    nr = 3 * (nq - 1) - 1
    for k in range(m):
        par = st.par.copy()
        par[4] = dts[k]
        q = q0[k].copy()
        w1, ab1, rhs1 = np.zeros((kernels.N_WORK_ROWS, nq)), np.zeros((nr, 15)), np.zeros(nr)
        gw1, rate1 = np.zeros((4, nq)), np.zeros(nq)
        e = kernels.step(q, np.ascontiguousarray(z[:, k]), par, st.flags, st.fkind, st.data,
                         w1, ab1, rhs1, gw1, rate1)
        assert np.array_equal(qb[:, k], q)
        assert np.array_equal(rate[:, k], rate1)
        assert err[k] == e and e > 0.0
        assert np.array_equal(ab[:, :kernels.BAND + 1, k], ab1[:, :kernels.BAND + 1])
        assert np.array_equal(w[:4, :, k], w1[:4])


def test_batched_advance_stops_a_member_that_blows_up_as_the_kernel_does():
    """A member whose step is not finite keeps its last finite state and reports the step;
    the others carry on (the same status and states as kernels.advance)."""
    st = _stepper("uniform-theta")
    q0 = _states(16, len(MEMBERS), np.random.default_rng(5))
    q0[2, 5] = np.inf  # an angle without a direction
    ref, s_ref = q0.copy(), np.empty(len(q0), np.int64)
    kernels.advance(ref, MEMBERS, 5, 0, 5, st.par, st.flags, st.fkind, st.data, s_ref)
    assert s_ref[2] == 0 and np.all(np.delete(s_ref, 2) == -1)
    q, s = q0.copy(), np.empty(len(q0), np.int64)
    batched.advance_b(q, MEMBERS, 5, 0, 5, st.par, st.flags, st.fkind, st.data, s, 4)
    assert np.array_equal(s, s_ref)
    assert np.array_equal(q, ref)


def test_stepper_runs_the_batched_step_where_it_applies():
    """Stepper.advance takes the batched step for the Euler and Heun flow terms (and keeps the
    member kernel for the trapezoidal one): the same numbers either way."""
    assert batched.supports(_stepper("shear-heun").flags)
    st = _stepper("shear-heun")
    assert not batched.supports(Stepper(st.filament, st.dt, Shear(1.0), 3e3,
                                        flow_term="trapezoid").flags)
    q0 = _states(16, len(MEMBERS), np.random.default_rng(6))
    ref, s = q0.copy(), np.empty(len(q0), np.int64)
    kernels.advance(ref, MEMBERS, st.seed, 0, 12, st.par, st.flags, st.fkind, st.data, s)
    q = q0.copy()
    st.advance(q, MEMBERS, 0, 12)
    assert np.array_equal(q, ref)


def test_lanes_for_gives_each_thread_a_batch():
    assert batched.lanes_for(7, 2) == 4
    assert batched.lanes_for(1000, 2) == batched.LANES
    assert batched.lanes_for(1, 4) == 1
