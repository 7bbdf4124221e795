"""Point tracers (:mod:`fiber.tracer`): the kernel against its NumPy reference, the walls,
seeding and resume, and scene errors."""
from __future__ import annotations

import math

import h5netcdf
import numpy as np
import pytest

from fiber.output import run_to_file
from fiber.run import scene_from_dict
from fiber.tracer import TracerStepper, advance_tracers_reference, lattice_field, tracer_initial
from flow.obstacle_kernels import circle_gap_reference, lattice_gap_reference


def _scene(**kw):
    d = {"tracer": {"peclet": 10.0}, "flow": {"kind": "lattice", "spacing": 1.2, "theta": 0.4},
         "integrator": {"dt": 2e-4, "t_end": 0.1, "save_every": 50, "seed": 3},
         "ensemble": {"size": 16}}
    for key, value in kw.items():
        sec, k = key.split("__")
        d.setdefault(sec, {})[k] = value
    return scene_from_dict(d)


def _gap(p):
    g, nx, ny = lattice_gap_reference(circle_gap_reference, np.array([0.5]), 1.2, 0, p[:, 0],
                                      p[:, 1])
    return g, np.stack([nx, ny], axis=1)


@pytest.mark.parametrize("scheme,drift", [("reflection", "heun"), ("projection", "euler")])
def test_kernel_matches_numpy_reference(scheme, drift):
    scene = _scene(obstacles__scheme=scheme, integrator__drift=drift, tracer__peclet=30.0)
    st = TracerStepper(scene)
    members = np.arange(16)
    x0 = tracer_initial(scene, members)
    x, hits = x0.copy(), np.zeros(16, np.int64)
    st.advance(x, members, 0, 40, hits)
    ref = advance_tracers_reference(x0, members, 3, 0, 40, 2e-4, 30.0, scheme == "reflection",
                                    lattice_field(scene).velocity, _gap, heun=drift == "heun")
    assert hits.sum() > 0  # the walls were hit, so the reflection path is compared too
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)


def test_no_tracer_ends_a_step_inside_a_pillar_even_at_a_coarse_step():
    # Pe = 100 and dt = 1e-3: an advective step of up to 0.8 a against gaps of 0.2 a
    scene = _scene(tracer__peclet=100.0, integrator__dt=1e-3, integrator__t_end=2.0,
                   integrator__save_every=1, ensemble__size=64)
    st = TracerStepper(scene)
    members = np.arange(64)
    x = tracer_initial(scene, members)
    xs, hits = st.frames(x, members, 0, 2000, 1, np.zeros(64, np.int64))
    assert hits[:, -1].sum() > 1000
    assert st.gaps(xs.reshape(-1, 2)).min() >= -1e-12


def test_initial_draw_is_uniform_over_the_fluid():
    scene = _scene(ensemble__size=4000)
    x = tracer_initial(scene, np.arange(4000))
    st = TracerStepper(scene)
    g = st.gaps(x)
    assert g.min() >= 0
    assert np.all((x >= 0) & (x < 1.2))
    # uniform over the fluid: the share within 0.05 a of a pillar is that band's share of the
    # fluid area, pi (0.55^2 - 0.5^2) / (1.2^2 - pi / 4), within 3 sigma (a density piled up
    # at, or pushed away from, the pillars fails)
    share = math.pi * (0.55**2 - 0.5**2) / (1.2**2 - math.pi / 4)
    frac = np.mean(g < 0.05)
    assert abs(frac - share) < 3 * math.sqrt(share * (1 - share) / 4000)


def test_a_chunk_equals_the_same_members_of_the_whole_run_and_resume_is_exact(tmp_path):
    scene = _scene()
    whole = run_to_file(scene, tmp_path / "whole.nc")
    part = run_to_file(scene, tmp_path / "part.nc", members=np.arange(5, 9))
    with h5netcdf.File(whole) as a, h5netcdf.File(part) as b:
        np.testing.assert_array_equal(a["x"][5:9], b["x"][...])
        assert a.attrs["time_unit"] == "a^2/D0" and a.attrs["kind"] == "tracer"
    import fiber.output as out

    class Stop(Exception):
        pass

    def stop(n):
        raise Stop

    old = out.TRACER_BLOCK_STEPS
    out.TRACER_BLOCK_STEPS = 16 * 50 * 3  # three frames per block
    try:
        with pytest.raises(Stop):
            run_to_file(scene, tmp_path / "cut.nc", progress=stop)
    finally:
        out.TRACER_BLOCK_STEPS = old
    with h5netcdf.File(tmp_path / "cut.nc") as f:
        assert f.dimensions["time"].size == 4
    run_to_file(scene, tmp_path / "cut.nc", resume=True)
    with h5netcdf.File(whole) as a, h5netcdf.File(tmp_path / "cut.nc") as b:
        for k in a.variables:
            np.testing.assert_array_equal(a[k][...], b[k][...], err_msg=k)


def test_free_diffusion_and_uniform_drift_are_exact_in_expectation():
    from transport.observables import Track, fit_dispersion, mean_velocity

    scene = scene_from_dict({"tracer": {"peclet": 5.0, "initial": "point"},
                             "flow": {"kind": "uniform", "theta": 1.0},
                             "integrator": {"dt": 1e-2, "t_end": 40.0, "save_every": 5,
                                            "seed": 1}, "ensemble": {"size": 400}})
    st = TracerStepper(scene)
    members = np.arange(400)
    xs, _ = st.frames(tracer_initial(scene, members), members, 0, 800, 5,
                      np.zeros(400, np.int64))
    com = np.concatenate([np.broadcast_to(np.array(scene.tracer.position), (400, 1, 2)), xs],
                         axis=1)
    track = Track(np.arange(801) * 0.05, com, members)
    U, se = mean_velocity(track)
    assert np.all(np.abs(U - 5.0 * np.array([math.cos(1.0), math.sin(1.0)])) < 3 * se)
    fit = fit_dispersion(track)
    assert np.all(np.abs(fit.D - np.eye(2)) < 3 * fit.stderr)
    assert np.all(fit.stderr < 0.03)


@pytest.mark.parametrize("d,match", [
    ({"tracer": {}, "flow": {"kind": "lattice", "mu_bar": 10.0}}, "flow.mu_bar is refused"),
    ({"tracer": {"peclet": -1.0}}, "tracer.peclet"),
    ({"tracer": {}, "flow": {"kind": "shear"}}, "flow.kind"),
    ({"tracer": {}, "obstacles": {"rule": "evans"}}, "obstacles.rule"),
    ({"tracer": {}, "obstacles": {"scheme": "hold"}}, "obstacles.scheme"),
    ({"tracer": {}, "obstacles": {"push_limit": 1.0}}, "apply to filaments only"),
    ({"tracer": {}, "integrator": {"drift": "rk4"}}, "integrator.drift"),
    ({"tracer": {}, "filament": {}}, "either"),
    ({"tracer": {"initial": "uniform"}}, "needs a pillar lattice"),
    ({"tracer": {"peclet": 5.0}, "obstacles": {"spacing": 1.2}}, "needs a flow"),
    ({"tracer": {}, "flow": {"kind": "uniform"}, "obstacles": {"spacing": 1.2}}, "no Stokes flow"),
    ({"tracer": {"initial": "point", "position": [0.6, "nan"]}}, "tracer.position"),
])
def test_bad_tracer_scenes_name_the_key(d, match):
    with pytest.raises(ValueError, match=match):
        scene_from_dict(d)


def test_tracer_scene_round_trips_through_toml(tmp_path):
    from fiber.run import load_scene

    scene = _scene(obstacles__scheme="projection")
    scene.save(tmp_path / "s.toml")
    again = load_scene(tmp_path / "s.toml")
    assert again == scene and "mu_bar" not in again.to_toml()
