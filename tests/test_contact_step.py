"""The paper's contact rule as a step (fiber.contact.evans_step): dense reference,
non-penetration, reproducibility, and no-obstacle scenes untouched."""
from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

from fiber import kernels
from fiber.contact import evans_step as es
from fiber.contact import geometry as cg
from fiber.contact import loop as cs
from fiber.contact.params import ObstacleParams
from fiber.contact.reference import (
    _constraints,
    evans_step_reference,
    explicit_velocity_reference,
)
from fiber.contact.stepper import ContactStepper
from fiber.integrate import PAR_RESERVED, Stepper, resolve_implicitness
from fiber.kernels import BAND, N_WORK_ROWS, normals_per_step
from fiber.reference import _matrices
from fiber.rng import normals_reference
from fiber.run import initial_states, simulate, stepper_for
from fiber.scene import Ensemble, Filament, Scene
from flow import obstacle_kernels as ok
from flow.field import Uniform
from validation.contact_cases import frame_gaps

HEAD_ON = {"filament": {"L_over_a": 1.0, "lp_over_L": 20.0, "nodes": 16,
                        "angle": math.pi / 2, "center": [-0.52, 0.0]},
           "flow": {"kind": "uniform", "mu_bar": 1e5},
           "integrator": {"dt": 2e-8, "t_end": 6e-6, "save_every": 50, "seed": 7},
           "ensemble": {"size": 3},
           "obstacles": {"shape": "circle", "spacing": math.inf, "rule": "evans"}}


def _kernel_step(q, z, stepper: ContactStepper):
    n = len(q) - 1
    nq = len(q)
    nr = 3 * n - 1
    x, p, g = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    cg.node_positions(q, stepper.par[1], x)
    cg.node_gaps(stepper.okind, stepper.oparams, stepper.periods, stepper.reach, x, g, p)
    qn = q.copy()
    out = es.evans_step(
        qn, q.copy(), z, stepper.par, stepper.flags, stepper.fkind, stepper.data, stepper.okind,
        stepper.oparams, stepper.periods, stepper.reach, stepper.ctl[cs.C_EPS], 4.0,
        np.zeros((N_WORK_ROWS, nq)), np.zeros((nr, 2 * BAND + 1)), np.zeros(nr),
        np.zeros((nr, 2 * BAND + 1)), np.zeros(nr), np.empty_like(stepper.par),
        np.zeros((es.N_GW_ROWS, nq)), np.zeros(nq), x, g, p, np.empty((n, 2)),
        np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty((n, 2)))
    return qn, out


def _pressed(lp, mu_bar, drift=True):
    """Vertical filament with its middle nodes inside the contact layer of a circle, pushed on
    by uniform flow (and noise for finite ``lp``)."""
    fil = Filament(L_over_a=1.0, lp_over_L=lp, nodes=12, angle=math.pi / 2,
                   center=(-0.5 - 0.002, 0.013))
    st = ContactStepper(fil, 1e-7, ObstacleParams(spacing=math.inf, rule="evans"),
                        Uniform(1.0, 0.3),
                        mu_bar=mu_bar, seed=3, ito_drift=drift)
    q = initial_states(Scene(filament=fil))[0]
    q[2:] += 0.01 * np.sin(np.arange(fil.nodes - 1))  # bent: the explicit bending force is on
    # weak noise (scaled normals): the flow decides which way the layer nodes go
    return st, q, 0.02 * normals_reference(3, 0, 5, normals_per_step(fil.nodes))


@pytest.mark.parametrize("lp", [math.inf, 0.5])
def test_step_agrees_with_dense_reference(lp):
    """Kernel step (banded saddle points + correction) = dense NumPy step. The Ito drift is off:
    it is the plain step's (fiber.kernels vs fiber.reference), not the contact step's."""
    st, q, z = _pressed(lp, 1e3, drift=False)
    qk, (gk, pk) = _kernel_step(q, z, st)
    ref_fn = ok.SHAPE_REFERENCES[st.okind]
    qr, gr, pr = evans_step_reference(q, z, st.par, st.flags, st.fkind, st.data, ref_fn,
                                      st.oparams, st.periods, st.reach, st.ctl[cs.C_EPS], 4.0)
    assert pk > 0  # the rule acted
    np.testing.assert_allclose(qk, qr, rtol=1e-9, atol=1e-12)
    assert gk == pytest.approx(gr, rel=1e-7, abs=1e-13)
    assert pk == pytest.approx(pr, rel=1e-7)


def _kernel_explicit_velocity(st, q, z):
    n, nq = len(q) - 1, len(q)
    nr = 3 * n - 1
    w = np.zeros((N_WORK_ROWS, nq))
    kernels.node_frames(q[2:], w[kernels._CS], w[kernels._SN], w[kernels._TX], w[kernels._TY])
    F = np.empty((n, 2))
    es.explicit_velocity(q, z, st.par, st.flags, st.fkind, st.data, w, np.zeros((nr, 2 * BAND + 1)),
                         np.zeros(nr), np.empty_like(st.par), np.zeros((3, nq)), F,
                         np.empty((n, 2)))
    return F


@pytest.mark.parametrize("lp", [math.inf, 0.5])
def test_explicit_velocity_has_the_explicit_tension(lp):
    """F = flow + noise + tension of the explicit state: equals the dense saddle point's (the
    multiplier of the physical nodal loads); adding the bending velocity gives a rigid-rod
    velocity (C v = 0), which flow + noise alone is not; the tension is on (F != flow + noise)."""
    st, q, z = _pressed(lp, 10.0)  # gentle flow: the tension is a few % of it
    F = _kernel_explicit_velocity(st, q, z)
    ref = explicit_velocity_reference(q, z, st.par, st.flags, st.fkind, st.data)
    np.testing.assert_allclose(F, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    f = st.filament
    _, K, _, D, A = _matrices(q[2:], f.L_over_a, f.ds, f.c)
    C = _constraints(q[2:], f.nodes)
    vb = np.linalg.solve(K, -D.T @ (A @ q[2:]))  # bending velocity (natural nodal force)
    v = F.ravel() + vb
    assert np.abs(C @ v).max() < 1e-9 * np.abs(v).max()
    th = 0.3
    flow = st.par[6] * np.tile([math.cos(th), math.sin(th)], f.nodes)
    if math.isinf(lp):  # no noise: F - flow is the tension velocity alone
        assert np.abs(F.ravel() - flow).max() > 1e-2 * np.abs(flow).max()
        assert np.abs(C @ (flow + vb)).max() > 1e-2 * np.abs(flow).max()


def test_node_positions_and_velocity_agree_with_reference():
    rng = np.random.default_rng(0)
    q = np.r_[0.3, -0.2, np.cumsum(rng.normal(0, 0.2, 9))]
    a, b = np.empty((10, 2)), np.empty((10, 2))
    cg.node_positions(q, 0.1, a)
    cg.node_positions_reference(q, 0.1, b)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)
    par = np.array([1.0, 0.1, 8.2103, 0.0, 1e-6, 0.5, 1.0, 1e-6])
    w = rng.normal(size=(N_WORK_ROWS, 11))
    t = rng.normal(size=(2, 11))
    w[0], w[1] = t / np.hypot(*t)
    es.nodal_velocity(par, w, a)
    es.nodal_velocity_reference(par, w, b)
    np.testing.assert_allclose(a, b, rtol=1e-13)


def _head_on(**obst) -> Scene:
    d = {**HEAD_ON, "obstacles": {**HEAD_ON["obstacles"], **obst}}
    return Scene.from_dict(d)


@pytest.mark.parametrize("push_limit", [0.5, 0.0])
def test_head_on_never_penetrates(push_limit):
    """mu_bar = 1e5 broadside onto a pillar: pressed for most steps, rejections happen, and no
    accepted state (every one re-checked by the NumPy audit, independent of the loop's own
    acceptance test) has a node inside."""
    scene = _head_on(push_limit=push_limit)
    st = stepper_for(scene)
    audit = st.attach_audit()
    from fiber.integrate import run_states

    if push_limit == 0:
        # the bare paper rule: its dt can collapse below dt_min for some seeds (the run stops
        # with an error; validation contact.<case>.completed reports that for the suite's
        # cases). What it must never do is accept a step with a node inside the pillar.
        try:
            run_states(st, initial_states(scene), np.arange(3), scene.integrator.n_steps, 50)
        except RuntimeError as exc:
            assert "step size fell below" in str(exc)
        s = st.stats
        assert s["rejected"].sum() > 0 and s["accepted"].sum() > 100
        assert audit.states == s["accepted"].sum() + 3 and audit.unchecked == 0
        assert audit.penetrating == 0 and audit.min_gap > 0
        return
    tr = run_states(st, initial_states(scene), np.arange(3), scene.integrator.n_steps, 50)
    s = st.stats
    assert s["in_contact"].sum() > 0.5 * s["accepted"].sum()
    assert s["rejected"].sum() > 0
    assert audit.states == s["accepted"].sum() + 3 and audit.unchecked == 0
    assert audit.penetrating == 0 and 0 < audit.min_gap <= frame_gaps(scene, tr.x).min()
    assert np.allclose(s["time"], scene.integrator.t_end, rtol=1e-12)


def test_results_per_member_independent_of_ensemble_and_threads():
    scene = _head_on()
    full = simulate(scene).q
    st = stepper_for(scene)
    from fiber.integrate import run_states

    q1 = run_states(st, initial_states(scene)[1:2], np.array([1]), scene.integrator.n_steps,
                    50).q
    assert st.stats["rejected"][0] > 0  # with rejections
    np.testing.assert_array_equal(full[1], q1[0])
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = simulate(scene).q
    finally:
        numba.set_num_threads(old)
    np.testing.assert_array_equal(full, single)


def test_no_obstacle_scene_does_no_contact_work_and_is_bit_identical():
    d = {k: v for k, v in HEAD_ON.items() if k != "obstacles"}
    scene = Scene.from_dict(d)
    assert scene.obstacles is None and "[obstacles]" not in scene.to_toml()
    st = stepper_for(scene)
    assert type(st) is Stepper
    f, i = scene.filament, scene.integrator
    q = initial_states(scene)
    alpha = resolve_implicitness(i.implicitness, noise=f.kT > 0)
    par = np.array([f.L_over_a, f.ds, f.c, f.kT, i.dt, alpha, 1e5, PAR_RESERVED])
    kind, data = Uniform(1.0, 0.0).kernel()
    status = np.empty(len(q), dtype=np.int64)
    kernels.advance(q, np.arange(len(q)), 7, 0, i.n_steps, par, np.array([1, 1, 1]), kind, data,
                    status)
    np.testing.assert_array_equal(simulate(scene).q[:, -1], q)


def test_run_file_has_contact_statistics_and_out_of_order_advance_is_refused(tmp_path):
    from fiber.output import run_to_file

    scene = dataclasses.replace(_head_on(), ensemble=Ensemble(1))
    scene = dataclasses.replace(scene, integrator=dataclasses.replace(scene.integrator,
                                                                      t_end=2e-6))
    path = run_to_file(scene, tmp_path / "r.nc")
    import h5netcdf

    with h5netcdf.File(path, "r") as fh:
        assert fh["contact_accepted"][0] > 0 and "contact_rejected" in fh.variables
    st = stepper_for(scene)
    with pytest.raises(ValueError, match="restore its checkpoint first"):
        st.advance(initial_states(scene), np.arange(1), 50, 50)


def _bent_onto_pillar(push_limit: float, rule: str = "evans"):
    """No flow, no noise: a mode-1 bent filament (L/a = 2, ends up) under a pillar whose
    straightening drives its middle up into the pillar -- the implicit bending force alone."""
    from fiber.geometry import bent_state

    fil = Filament(L_over_a=2.0, nodes=16, mode=1, amplitude=0.2, center=(0.0, -0.4))
    q = bent_state(16, 2.0, 0.0, 1, 0.2, (0.0, -0.4))[None].copy()
    st = ContactStepper(fil, 1e-4, ObstacleParams(spacing=math.inf, push_limit=push_limit,
                                                  rule=rule))
    return st, q


def test_bending_alone_defeats_the_reference_rule_and_is_measured():
    """Without flow and noise the explicit velocity is the line tension alone; the implicit
    bending force pushes the middle in past it: every rejection is classified as caused by the
    implicit part, and dt collapses."""
    st, q = _bent_onto_pillar(0.0)
    audit = st.attach_audit()
    with pytest.raises(RuntimeError, match="step size fell below"):
        st.advance(q, np.arange(1), 0, 100)
    s = st.stats
    assert s["rejected"][0] > 10 and s["rejected_implicit"][0] == s["rejected"][0]
    assert audit.states == s["accepted"][0] + 1 and audit.penetrating == 0
