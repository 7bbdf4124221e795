"""Hard contact (fiber.contact.hard): LCP, dense reference, complementarity, the cases the paper's
rule cannot hold, bit-identity away from pillars, equilibrium starts."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fiber.contact import hard
from fiber.contact.params import ObstacleParams
from fiber.contact.reference import _lcp_nnls, hard_step_reference
from fiber.contact.stepper import ContactStepper
from fiber.geometry import bent_state, positions
from fiber.initial import initial_states
from fiber.integrate import Stepper, run_states
from fiber.kernels import normals_per_step
from fiber.rng import normals_reference
from fiber.run import stepper_for
from fiber.scene import Ensemble, Filament, Scene
from flow import obstacle_kernels as ok
from flow.field import Uniform
from validation.contact_cases import frame_gaps


def test_lcp_matches_nnls_and_is_complementary():
    rng = np.random.default_rng(1)
    for k in (1, 3, 8, 20):
        a = rng.normal(size=(k, k))
        M = a @ a.T + 0.1 * np.eye(k)
        b = rng.normal(size=k)
        lam = np.zeros(k)
        assert hard.solve_lcp(M, b, k, lam, 50 + 10 * k) == hard.LCP_OK
        w = b + M @ lam
        assert lam.min() >= 0 and w.min() > -1e-12 * np.abs(b).max()
        assert np.abs(lam * w).max() < 1e-12 * np.abs(b).max() * (1 + lam.max())
        np.testing.assert_allclose(lam, _lcp_nnls(M, b), rtol=1e-8, atol=1e-10)


def _pressed(lp=0.5, mu_bar=1e3, dt=1e-5, delta=1e-5, scheme="projection"):
    """Vertical filament just beside a circle (middle nodes 2e-3 a away), flow into it."""
    fil = Filament(L_over_a=1.0, lp_over_L=lp, nodes=12, angle=math.pi / 2,
                   center=(-0.5 - 0.002, 0.013))
    st = ContactStepper(fil, dt, ObstacleParams(spacing=math.inf, delta=delta, scheme=scheme),
                        Uniform(1.0, 0.3), mu_bar=mu_bar, seed=3, ito_drift=False)
    q = initial_states(Scene(filament=fil))[0]
    q[2:] += 0.01 * np.sin(np.arange(fil.nodes - 1))
    return st, q, normals_reference(3, 0, 5, normals_per_step(fil.nodes))


@pytest.mark.parametrize("lp", [math.inf, 0.5])
def test_hard_step_agrees_with_dense_reference(lp):
    """Banded saddle point + principal pivoting = dense mobility + NNLS, contacts active."""
    st, q, z = _pressed(lp)
    out = st.hard_step_once(q, z)
    assert out["lcp"] == hard.LCP_OK and out["active"] > 0
    ref_fn = ok.SHAPE_REFERENCES[st.okind]
    qr, gr, lr, rr = hard_step_reference(q, z, st.par, st.flags, st.fkind, st.data, ref_fn,
                                         st.oparams, st.periods, st.reach, st.ctl[8], st.ctl[9])
    # the reference makes every candidate a row; the kernel only those the step would violate:
    # its rows are reference rows, and the reference's multipliers of the others are zero
    ref_row = {int(i): r for r, (i, _, _, _) in reversed(list(enumerate(rr)))}
    used = [ref_row[int(i)] for i in out["node"]]
    assert 0 < out["rows"] < len(rr) and len(set(used)) == out["rows"]
    np.testing.assert_allclose(out["q"], qr, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out["lam"], lr[used], rtol=1e-7, atol=1e-9 * lr.max())
    assert np.abs(np.delete(lr, used)).max() <= 1e-9 * lr.max()
    assert out["gmin"] == pytest.approx(gr, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("lp, drift", [(math.inf, "forward"), (0.5, "forward"), (0.5, "rfd")])
def test_nonlocal_hard_step_agrees_with_dense_reference(lp, drift):
    """The non-local step's hard contact (dense response ``J P^-1 J^T``, principal pivoting)
    = the dense reference on the non-local step (NNLS), contacts active, with the Ito drift."""
    fil = Filament(L_over_a=1.0, lp_over_L=lp, nodes=12, angle=math.pi / 2,
                   center=(-0.5 - 0.002, 0.013), hydrodynamics="nonlocal")
    st = ContactStepper(fil, 1e-5, ObstacleParams(spacing=math.inf, delta=1e-5,
                                                  scheme="projection"),
                        Uniform(1.0, 0.3), mu_bar=1e3, seed=3, drift=drift)
    assert st.dense
    q = initial_states(Scene(filament=fil))[0]
    q[2:] += 0.01 * np.sin(np.arange(fil.nodes - 1))
    z = normals_reference(3, 0, 5, normals_per_step(fil.nodes))
    zr = np.random.default_rng(0).normal(size=fil.nodes - 1)
    out = st.hard_step_once(q, z, zr)
    assert out["lcp"] == hard.LCP_OK and out["active"] > 0
    qr, gr, lr, rr = hard_step_reference(q, z, st.par, st.flags, st.fkind, st.data,
                                         ok.SHAPE_REFERENCES[st.okind], st.oparams, st.periods,
                                         st.reach, st.ctl[8], st.ctl[9], zr=zr)
    ref_row = {int(i): r for r, (i, _, _, _) in reversed(list(enumerate(rr)))}
    used = [ref_row[int(i)] for i in out["node"]]
    np.testing.assert_allclose(out["q"], qr, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(out["lam"], lr[used], rtol=1e-7, atol=1e-9 * lr.max())
    assert out["gmin"] == pytest.approx(gr, rel=1e-6, abs=1e-12)


def test_active_contacts_meet_the_target_gap_to_round_off():
    """Linearised complementarity after the step: active rows end at exactly their target,
    inactive rows at it or beyond, multipliers non-negative."""
    st, q, z = _pressed(math.inf, mu_bar=1e4, dt=1e-6)
    out = st.hard_step_once(q, z)
    act = out["lam"] > 0
    assert act.any() and out["lam"].min() >= 0
    np.testing.assert_allclose(out["h_lin"][act], out["target"][act], rtol=0,
                               atol=1e-15 + 1e-12 * np.abs(out["gap"]).max())
    assert np.all(out["h_lin"][~act] >= out["target"][~act] - 1e-15)
    # every candidate, a row or left out of the LCP, ends at its target or beyond
    assert len(out["candidates"]) > out["rows"]
    assert np.all(out["cand_h_lin"] >= st.ctl[8] - 1e-15 - 1e-12 * np.abs(out["gap"]).max())
    assert np.abs(out["x_new"] - out["x"]).max() > 1e-4  # the step moved the nodes


def test_hold_keeps_the_state_when_only_the_noise_penetrates():
    """No flow, strong noise beside a pillar: some attempts are held (state unchanged), the
    others move; none ends inside."""
    st, q, _ = _pressed(0.05, mu_bar=0.0, dt=1e-4, scheme="hold")
    held = moved = 0
    for k in range(40):
        z = normals_reference(3, 0, k, normals_per_step(st.filament.nodes))
        out = st.hard_step_once(q, z)
        assert out["gmin"] > 0
        if out["held"]:
            np.testing.assert_array_equal(out["q"], q)
            held += 1
        else:
            moved += 1
    assert held > 0 and moved > 0


def _bent_onto_pillar(rule):
    fil = Filament(L_over_a=2.0, nodes=16, mode=1, amplitude=0.2, center=(0.0, -0.4))
    q = bent_state(16, 2.0, 0.0, 1, 0.2, (0.0, -0.4))[None].copy()
    return ContactStepper(fil, 1e-4, ObstacleParams(spacing=math.inf, rule=rule)), q


def test_hard_contact_holds_the_case_that_defeats_the_papers_rule():
    """Bending alone drives the middle into the pillar (the paper's rule collapses dt there,
    tests/test_contact_step.py): the hard contact holds it at the full dt, no rejection."""
    st, q = _bent_onto_pillar("hard")
    audit = st.attach_audit()
    st.advance(q, np.arange(1), 0, 100)
    s = st.stats
    assert s["rejected"][0] == 0 and s["active_steps"][0] > 50  # so dt stayed at 1e-4
    assert audit.states == 101 and audit.penetrating == 0 and audit.min_gap > 0
    g = frame_gaps(Scene(filament=st.filament, obstacles=ObstacleParams(spacing=math.inf)),
                   positions(q, st.filament.ds))
    assert 0 < g.min() < 1e-3  # resting on the pillar


def test_head_on_1e5_completes_at_the_scene_dt():
    d = {"filament": {"L_over_a": 1.0, "lp_over_L": 20.0, "nodes": 16, "angle": math.pi / 2,
                      "center": [-0.52, 0.0]},
         "flow": {"kind": "uniform", "mu_bar": 1e5},
         "integrator": {"dt": 2e-8, "t_end": 6e-6, "save_every": 50, "seed": 7},
         "ensemble": {"size": 3}, "obstacles": {"shape": "circle", "spacing": math.inf}}
    scene = Scene.from_dict(d)
    st = stepper_for(scene)
    tr = run_states(st, initial_states(scene), np.arange(3), scene.integrator.n_steps, 50)
    s = st.stats
    assert s["active_steps"].sum() > 0.5 * s["accepted"].sum()
    assert s["min_dt"].min() >= scene.integrator.dt / 100
    assert frame_gaps(scene, tr.x).min() > 0
    np.testing.assert_allclose(s["time"], scene.integrator.t_end, rtol=1e-12)


@pytest.mark.parametrize("rule", ["hard", "evans"])
def test_far_obstacle_is_bit_identical_to_the_plain_stepper(rule):
    """A pillar never approached: no rows, repairs, holds or rejections; the same steps and
    noise as the plain integrator, bit for bit, with either rule."""
    fil = Filament(L_over_a=1.0, lp_over_L=5.0, nodes=16, center=(3.0, 0.0))
    plain = Stepper(fil, 1e-5, Uniform(1.0, 0.0), mu_bar=10.0, seed=4)
    walled = ContactStepper(fil, 1e-5, ObstacleParams(spacing=math.inf, rule=rule),
                            Uniform(1.0, 0.0), mu_bar=10.0, seed=4)
    q0 = initial_states(Scene(filament=fil, ensemble=Ensemble(2)))
    qa, qb = q0.copy(), q0.copy()
    plain.advance(qa, np.arange(2), 0, 200)
    walled.advance(qb, np.arange(2), 0, 200)
    s = walled.stats
    assert s["rejected"].sum() == 0 and s["in_contact"].sum() == 0
    assert s["max_rows"].sum() == 0 and s["repairs"].sum() == 0 and s["held"].sum() == 0
    np.testing.assert_array_equal(qb, qa)


EQ = {"filament": {"L_over_a": 1.7, "lp_over_L": 5.0, "nodes": 24, "initial": "equilibrium"},
      "integrator": {"dt": 1e-5, "t_end": 1e-4, "seed": 5},
      "ensemble": {"size": 6},
      "obstacles": {"spacing": 1.2}}


def test_equilibrium_start_is_outside_reproducible_and_per_member():
    scene = Scene.from_dict(EQ)
    q = initial_states(scene)
    x = positions(q, scene.filament.ds)
    assert frame_gaps(scene, x).min() > 0
    np.testing.assert_array_equal(q, initial_states(scene))
    small = dataclasses.replace(scene, ensemble=Ensemble(2))
    np.testing.assert_array_equal(initial_states(small), q[:2])
    other = dataclasses.replace(scene, integrator=dataclasses.replace(scene.integrator, seed=6))
    assert not np.allclose(initial_states(other), q)


def test_equilibrium_start_refuses_an_impossible_lattice():
    d = {**EQ, "filament": {**EQ["filament"], "L_over_a": 50.0, "nodes": 24},
         "obstacles": {"spacing": 1.05}}
    with pytest.raises(ValueError, match="no admissible draw"):
        import fiber.initial as fi

        old = fi.MAX_TRIES
        fi.MAX_TRIES = 2048
        try:
            initial_states(Scene.from_dict(d))
        finally:
            fi.MAX_TRIES = old


def test_reflection_doubles_the_projection_unless_it_crosses_another_row():
    M = np.array([[2.0, -1.5], [-1.5, 2.0]])
    lam = np.array([0.5, 0.0])
    b = np.array([-1.0, 0.1])  # row 1: the mirror image would cross it (0.1 - 1.5 < 0)
    hard._reflect(M, b, 2, lam)
    np.testing.assert_array_equal(lam, [0.5, 0.0])
    b = np.array([-1.0, 2.0])
    hard._reflect(M, b, 2, lam)
    np.testing.assert_array_equal(lam, [1.0, 0.0])
    ob = ObstacleParams(spacing=math.inf)  # auto: hold with noise and no flow, else projection
    assert ob.holds(True, False) and not ob.holds(False, False) and not ob.holds(True, True)
    assert not ob.reflects() and ObstacleParams(spacing=math.inf, scheme="reflection").reflects()
    assert ObstacleParams(spacing=math.inf, scheme="hold").holds(True, True)


@pytest.mark.parametrize("shape", [
    {"shape": "rounded_square", "half_side": 0.5, "corner_radius": 0.1},
    {"shape": "polygon", "vertices": [[0.5, 0.0], [0.0, 0.45], [-0.5, 0.0], [0.0, -0.45]]},
    {"shape": "ellipse", "semi_x": 0.5, "semi_y": 0.3},
])
def test_hard_contact_holds_other_shapes_head_on(shape):
    """Uniform flow drives a noisy filament onto one pillar of each shape (a corner of the
    diamond first): it completes at the scene's dt and no node or saved frame is inside."""
    d = {"filament": {"L_over_a": 1.0, "lp_over_L": 20.0, "nodes": 16, "angle": math.pi / 2,
                      "center": [-0.6, 0.05]},
         "flow": {"kind": "uniform", "mu_bar": 1e4},
         "integrator": {"dt": 2e-7, "t_end": 2e-4, "save_every": 20, "seed": 3},
         "ensemble": {"size": 2}, "obstacles": {**shape, "spacing": math.inf}}
    scene = Scene.from_dict(d)
    st = stepper_for(scene)
    audit = st.attach_audit()
    run_states(st, initial_states(scene), np.arange(2), scene.integrator.n_steps, 20)
    s = st.stats
    assert s["active_steps"].sum() > 0  # it reached the pillar
    assert audit.states == s["accepted"].sum() + 2 and audit.unchecked == 0
    assert audit.penetrating == 0 and audit.min_gap > 0
    assert s["min_dt"].min() >= scene.integrator.dt / 100


def test_corner_linearisation_is_conservative_outside_a_convex_pillar():
    """The contact row of a node is ``g + n . dx >= delta``. Outside a convex pillar the signed
    distance is convex, so ``g(x + dx) >= g(x) + n(x) . dx`` for every ``dx``: a node that
    satisfies its row cannot end inside, at a corner too. There ``n`` is the unit vector from
    the corner (its Voronoi region is the corner's normal cone), which lies between the two
    sides' normals; exactly on the corner it is their bisector."""
    from flow import obstacle_kernels as ok
    from flow.shapes import RegularPolygon

    shape = RegularPolygon(3, 1.0, 0.3)
    kind, params = shape.distance_kernel()
    rng = np.random.default_rng(5)
    c = shape.corners()
    x = c[rng.integers(3, size=20000)] + rng.normal(0, 0.05, (20000, 2))
    dx = rng.normal(0, 0.05, x.shape)
    g, n, g1, n1 = np.empty(len(x)), np.empty_like(x), np.empty(len(x)), np.empty_like(x)
    ok.gaps(kind, params, x, g, n)
    ok.gaps(kind, params, x + dx, g1, n1)
    out = g > 0
    assert out.sum() > 5000
    assert np.all(g1[out] >= g[out] + np.sum(n[out] * dx[out], axis=1) - 1e-14)
    v = shape._v
    for k in range(3):  # on each corner: the bisector of the two sides' outward normals
        e0, e1 = v[k] - v[k - 1], v[(k + 1) % 3] - v[k]
        n0 = np.array([e0[1], -e0[0]]) / np.hypot(*e0)
        n2 = np.array([e1[1], -e1[0]]) / np.hypot(*e1)
        gk, nx, ny = ok.shape_gap(kind, params, v[k, 0], v[k, 1])
        b = (n0 + n2) / np.hypot(*(n0 + n2))
        assert gk == 0.0 and np.allclose([nx, ny], b, atol=1e-12)
