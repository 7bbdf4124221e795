"""Scenes with ``[obstacles]``: TOML round trip, bad input naming the key, ``postarray run``."""
from __future__ import annotations

import math
import tomllib

import h5netcdf
import numpy as np
import pytest

from fiber.contact.stepper import ContactStepper
from fiber.integrate import run_states
from fiber.run import initial_states, stepper_for
from fiber.scene import Scene
from validation.cli import main
from validation.contact_cases import CASES, case_scene, frame_gaps
from validation.scenes import shipped

POLYGON = [[0.5, 0.0], [0.0, 0.45], [-0.5, 0.0], [0.0, -0.45]]
BASE = {"filament": {"L_over_a": 1.0, "nodes": 12, "angle": math.pi / 2, "center": [-0.6, 0.0]},
        "flow": {"kind": "uniform", "mu_bar": 1e3},
        "integrator": {"dt": 1e-6, "t_end": 2e-4, "save_every": 100}}


@pytest.mark.parametrize("obstacles", [
    {"shape": "circle", "diameter": 0.8, "spacing": math.inf, "eps_c": 0.01, "m": 6.0},
    {"shape": "ellipse", "semi_x": 0.5, "semi_y": 0.3, "spacing": 1.5},
    {"shape": "rounded_square", "half_side": 0.5, "corner_radius": 0.2, "push_limit": 0.0},
    {"shape": "polygon", "vertices": POLYGON, "spacing": 2.0},
])
def test_obstacles_toml_round_trip(obstacles):
    scene = Scene.from_dict({**BASE, "obstacles": obstacles})
    text = scene.to_toml()
    assert "[obstacles]" in text and "eps_c = " in text
    back = Scene.from_dict(tomllib.loads(text))
    assert back == scene and back.to_toml() == text
    assert back.obstacles.to_dict()["shape"] == obstacles["shape"]


def test_defaults_and_eps_c_units():
    """Circle diameter 1 a, eps_c = 0.005 in units of L."""
    scene = Scene.from_dict({**BASE, "filament": {**BASE["filament"], "L_over_a": 1.7},
                             "obstacles": {}})
    ob = scene.obstacles
    assert (ob.shape, dict(ob.shape_params)["diameter"], ob.eps_c, ob.m) == (
        "circle", 1.0, 0.005, 4.0)
    st = stepper_for(scene)
    assert isinstance(st, ContactStepper) and st.obstacles.eps_c == pytest.approx(0.0085)


@pytest.mark.parametrize("obstacles, word", [
    ({"eps_c": 1.5}, "eps_c"),
    ({"eps_c": -0.1}, "eps_c"),
    ({"m": 0}, "m must"),
    ({"shape": "hexagon"}, "obstacles.shape"),
    ({"shape": "circle", "semi_x": 0.3}, "semi_x"),
    ({"diameter": -1.0}, "diameter"),
    ({"spacing": 0.9}, "spacing"),
    ({"push_limit": -1.0}, "push_limit"),
])
def test_bad_obstacles_name_the_key(obstacles, word):
    with pytest.raises(ValueError, match=word):
        Scene.from_dict({**BASE, "obstacles": obstacles})


@pytest.mark.parametrize("obstacles, word", [
    ({"rule": "constrained"}, "obstacles.rule must be one of"),
    ({"delta": 0.0}, "delta"),
    ({"delta": 0.5}, "delta"),
    ({"search_radius": -1.0}, "search_radius"),
    ({"scheme": "bounce"}, "obstacles.scheme must be one of"),
])
def test_bad_contact_rule_keys_name_the_key(obstacles, word):
    with pytest.raises(ValueError, match=word):
        Scene.from_dict({**BASE, "obstacles": obstacles})


def test_lattice_flow_gets_its_pillars_as_hard_obstacles():
    """A lattice scene without [obstacles] has hard circular pillars at the flow's spacing; the
    TOML (and so the run file) says so; running without contact needs rule = "none"."""
    d = {**BASE, "flow": {"kind": "lattice", "mu_bar": 10.0, "spacing": 1.3}}
    scene = Scene.from_dict(d)
    ob = scene.obstacles
    assert (ob.rule, ob.shape, ob.spacing) == ("hard", "circle", 1.3)
    assert 'rule = "hard"' in scene.to_toml()
    assert Scene.from_dict(tomllib.loads(scene.to_toml())) == scene
    none = Scene.from_dict({**d, "obstacles": {"spacing": 1.3, "rule": "none"}})
    assert 'rule = "none"' in none.to_toml()
    assert Scene.from_dict({**BASE}).obstacles is None  # no lattice, no pillars


def test_lattice_flow_spacing_must_match_and_start_outside():
    scene = Scene.from_dict({**BASE, "flow": {"kind": "lattice", "mu_bar": 10.0,
                                              "spacing": 1.3}, "obstacles": {"spacing": 1.2}})
    with pytest.raises(ValueError, match="flow.spacing"):
        stepper_for(scene)
    inside = Scene.from_dict({**BASE, "filament": {**BASE["filament"], "center": [0.0, 0.0]},
                              "obstacles": {"spacing": math.inf}})
    with pytest.raises(ValueError, match="filament.center"):
        from fiber.run import simulate

        simulate(inside)
    with pytest.raises(ValueError, match=r"\[obstacles\] must be a table"):
        Scene.from_dict({**BASE, "obstacles": 3})


def test_study_scenes_load():
    for name in CASES:
        scene = case_scene(name)
        assert scene.obstacles is not None and f"contact/{name}" in shipped()
        assert case_scene(name, quick=True).ensemble.size < scene.ensemble.size


def test_postarray_run_writes_contact_statistics(tmp_path, capsys):
    path = tmp_path / "s.toml"
    Scene.from_dict({**BASE, "flow": {"kind": "uniform", "mu_bar": 1e4},
                     "integrator": {"dt": 2e-7, "t_end": 4e-5, "save_every": 50},
                     "obstacles": {"spacing": math.inf}}).save(path)
    out = tmp_path / "r.nc"
    assert main(["run", str(path), "--out", str(out), "--no-progress", "--unvalidated"]) == 0
    scene = Scene.load(path)  # the same run in memory: the file must hold its statistics
    st = stepper_for(scene)
    i = scene.integrator
    run_states(st, initial_states(scene), np.arange(scene.ensemble.size), i.n_steps,
               i.save_every)
    mem = st.stats
    with h5netcdf.File(out, "r") as f:
        for key in ("accepted", "rejected", "rejected_implicit", "mean_dt", "min_gap",
                    "in_contact", "active_steps", "gap_hist", "ep_hist"):
            np.testing.assert_array_equal(f[f"contact_{key}"][...], mem[key], err_msg=key)
        assert f["contact_active_steps"][0] > 0  # it reached the pillar and was pushed
        assert frame_gaps(scene, f["x"][0]).min() > 0  # NumPy signed distance
