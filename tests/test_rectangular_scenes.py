"""Rectangular cells end to end: the scene keys (``flow.spacing_y``, ``obstacles.spacing_y``),
a filament carried by the FEM-tabulated flow through a rectangular lattice with every accepted
state audited, tracers, and the transport bookkeeping of the cells."""
from __future__ import annotations

import math

import h5netcdf
import numpy as np
import pytest

from fiber.contact.params import ObstacleParams
from fiber.contact.stepper import obstacle_flow
from fiber.integrate import run_states
from fiber.output import contact_track, run_to_file
from fiber.run import initial_states, scene_from_dict, stepper_for
from fiber.scene import Scene
from flow import Lattice
from flow.shapes import Circle
from transport.observables import load_track

SX, SY = 1.3, 1.9


def _filament(**obstacles):
    return {"filament": {"L_over_a": 0.7, "lp_over_L": 20.0, "nodes": 16, "angle": 0.2,
                         "center": [0.0, 0.95]},
            "flow": {"kind": "lattice", "mu_bar": 8e3, "theta": 1.2, "spacing": SX,
                     "spacing_y": SY, "table_grid": 64},
            "integrator": {"dt": 1e-6, "t_end": 2e-3, "save_every": 200, "seed": 4,
                           "shape_every": 200},
            "ensemble": {"size": 3},
            "obstacles": {"shape": "circle", "spacing": SX, "spacing_y": SY, **obstacles}}


def test_the_keys_round_trip_and_are_written_only_when_set():
    scene = Scene.from_dict(_filament())
    assert scene.obstacles.periods == (SX, SY)
    assert scene.obstacles.lattice() == Lattice(SX, Circle(), SY)
    text = scene.to_toml()
    assert f"spacing_y = {SY!r}" in text and text.count("spacing_y") == 2
    import tomllib

    assert Scene.from_dict(tomllib.loads(text)) == scene
    plain = Scene.from_dict({"flow": {"kind": "lattice", "mu_bar": 1.0}})
    assert "spacing_y" not in plain.to_toml() and plain.obstacles.periods == (1.2, 1.2)
    implied = Scene.from_dict({"flow": {"kind": "lattice", "mu_bar": 1.0, "spacing_y": 1.5}})
    assert implied.obstacles.periods == (1.2, 1.5)     # a lattice flow's own pillars


@pytest.mark.parametrize("change,match", [
    ({"obstacles": {"spacing_y": 1.6}}, "flow.spacing_y = 1.9 must equal obstacles.spacing_y"),
    ({"obstacles": {"spacing_y": 3.0}}, (r"obstacles.spacing_y must lie within a factor "
                                         r"sqrt\(3\) of spacing .*allowed: \[0.750555, 2.25167\]")),
    ({"obstacles": {"spacing_y": 0.9}}, "spacing_y must exceed the pillar's extent 1"),
    ({"flow": {"kind": "uniform", "spacing_y": 1.9}}, "flow.spacing_y must be 0 .* for a lattice"),
])
def test_bad_cells_name_the_key_and_the_range(change, match):
    d = _filament()
    for sec, kv in change.items():
        d[sec] = {**d[sec], **kv}
    with pytest.raises(ValueError, match=match):
        scene = scene_from_dict(d)
        stepper_for(scene).advance(initial_states(scene), np.arange(3), 0, 1)


def test_one_pillar_takes_no_spacing_y():
    with pytest.raises(ValueError, match="spacing_y must be 0 for one pillar"):
        ObstacleParams(spacing=math.inf, spacing_y=1.5)


def test_a_filament_crosses_a_rectangular_lattice_and_never_enters_a_pillar(tmp_path):
    """The flow at 1.2 rad climbs the tall cells: the filament passes pillars of other rows
    (pillar indices change along y by more than one), and every accepted state is outside every
    pillar of the rectangular lattice by the audit's own NumPy distance."""
    scene = scene_from_dict(_filament())
    table = obstacle_flow(scene).table
    assert table.metadata["method"] == "fem" and table.lattice.periods == (SX, SY)
    st = stepper_for(scene)
    audit = st.attach_audit()
    run_states(st, initial_states(scene), np.arange(3), scene.integrator.n_steps, 200)
    s = audit.summary()
    assert s["states"] > 1000 and s["penetrating"] == 0 and s["min_gap"] > 0
    assert s["segment_depth"] <= s["sagitta_bound"]     # a chord of a round pillar, no more
    assert st.stats["active_steps"].sum() > 0          # it did touch pillars
    path = run_to_file(scene, tmp_path / "run.nc")
    with h5netcdf.File(path, "r") as f:
        assert f.attrs["obstacles.spacing_y"] == SY
        x = np.array(f["x"][...])
        pillar = np.array(f["pillar"][...])
    assert pillar[..., 1].max() - pillar[..., 1].min() >= 2
    # the saved pillar index is that of the rectangular cell
    again = contact_track(x[:, -1], Circle(), (SX, SY))["pillar"]
    np.testing.assert_array_equal(again, pillar[:, -1])
    track = load_track(path)
    assert track.spacing_y == SY
    cells = track.cells()
    np.testing.assert_array_equal(cells, np.floor(track.com / [SX, SY] + 0.5))


def test_tracers_among_rectangular_cells_start_in_the_fluid_and_stay_there():
    scene = scene_from_dict({
        "tracer": {"peclet": 30.0},
        "flow": {"kind": "lattice", "spacing": SX, "spacing_y": SY, "theta": 1.0,
                 "table_grid": 64},
        "integrator": {"dt": 2e-4, "t_end": 0.4, "save_every": 100, "seed": 3},
        "ensemble": {"size": 64}})
    from fiber.tracer import TracerStepper, tracer_initial

    members = np.arange(64)
    x0 = tracer_initial(scene, members)
    assert x0[:, 0].max() > SX / 2 and x0[:, 1].max() > 1.2   # over the whole tall cell
    assert (x0 < [SX, SY]).all() and (x0 >= 0).all()
    st = TracerStepper(scene)
    xs, hits = st.frames(x0.copy(), members, 0, 2000, 50, np.zeros(64, np.int64))
    assert hits[:, -1].sum() > 0 and st.gaps(xs.reshape(-1, 2)).min() >= -1e-12
