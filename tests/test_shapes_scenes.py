"""Every pillar shape runs a lattice scene end to end: the shipped shape scenes (a triangle, a
polyline outline, a gmsh outline) and turned or cornered built-in shapes, each with its flow
table (FEM for the non-smooth ones), hard contact and the NumPy audit of every accepted state."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fiber.integrate import run_states
from fiber.run import initial_states, stepper_for
from fiber.scene import Scene
from validation import scenes

STEPS = 120


def _run(scene: Scene):
    scene = dataclasses.replace(scene, integrator=dataclasses.replace(
        scene.integrator, t_end=STEPS * scene.integrator.dt, save_every=40))
    st = stepper_for(scene)
    audit = st.attach_audit()
    members = np.arange(scene.ensemble.size)
    run_states(st, initial_states(scene), members, scene.integrator.n_steps, 40)
    s = st.stats
    assert audit.states == s["accepted"].sum() + len(members) and audit.unchecked == 0
    assert audit.penetrating == 0 and audit.min_gap > 0
    return st


@pytest.mark.parametrize("name", ["shapes/triangle_lattice", "shapes/teardrop_lattice",
                                  "shapes/dshape_lattice"])
def test_shipped_shape_scene_runs(name, tmp_path):
    scene = shipped = scenes.load(name)
    assert scene.obstacles.shape in ("regular_polygon", "polyline", "geo")
    if scene.obstacles.shape == "geo":  # coarser chords: a cheaper FEM table, same path
        ob = dataclasses.replace(scene.obstacles, shape_params=tuple(
            (k, 0.02 if k == "resolution" else v) for k, v in scene.obstacles.shape_params))
        scene = dataclasses.replace(scene, obstacles=ob)
        assert scene.obstacles.obstacle.resolution == 0.02
    _run(scene)
    written = scenes.copy(name, tmp_path)  # the outline travels with the scene
    assert len(written) == (1 if name.startswith("shapes/triangle") else 2)
    from fiber.run import load_scene

    assert load_scene(written[0]).obstacles.obstacle.digest() == shipped.obstacles.obstacle.digest()


@pytest.mark.parametrize("obstacles", [
    {"shape": "ellipse", "semi_x": 0.5, "semi_y": 0.35, "angle": math.pi / 4},
    {"shape": "rounded_square", "half_side": 0.45, "corner_radius": 0.1, "angle": 0.3},
    {"shape": "polygon", "vertices": [[0.45, -0.3], [0.2, 0.45], [-0.4, 0.2], [-0.3, -0.35]]},
], ids=["ellipse_turned", "rounded_square_turned", "irregular_quad"])
def test_built_in_shape_lattice_scene_runs(obstacles):
    d = {"filament": {"L_over_a": 0.7, "lp_over_L": 20.0, "nodes": 16, "center": [0.6, 0.6]},
         "flow": {"kind": "lattice", "mu_bar": 8e3, "theta": math.pi / 6, "spacing": 1.3,
                  "table_grid": 128},
         "integrator": {"dt": 6.25e-7, "flow_term": "heun", "t_end": 1e-4, "save_every": 40,
                        "seed": 2},
         "ensemble": {"size": 2}, "obstacles": {**obstacles, "spacing": 1.3}}
    _run(Scene.from_dict(d))
