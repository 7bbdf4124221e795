"""A tilted array (``flow.tilt``): the scene key, its equivalence with the untilted array at
``theta - tilt`` (bit for bit, filaments and tracers), and the laboratory frame of the
transport figures (:meth:`transport.observables.Track.in_lab`)."""
from __future__ import annotations

import math
import tomllib

import h5netcdf
import numpy as np
import pytest

from fiber.output import run_to_file
from fiber.run import scene_from_dict
from fiber.scene import Scene
from transport.observables import Track, load_track, mean_velocity, rotate, summarize

TILT = 0.3


def _filament(**flow):
    return {"filament": {"L_over_a": 0.7, "lp_over_L": 5.0, "nodes": 12, "center": [0.0, 0.65]},
            "flow": {"kind": "uniform", "mu_bar": 2e3, **flow},
            "integrator": {"dt": 2e-6, "t_end": 4e-3, "save_every": 100, "seed": 5},
            "ensemble": {"size": 3},
            "obstacles": {"shape": "circle", "spacing": 1.3}}


def _tracer(**flow):
    return {"tracer": {"peclet": 20.0},
            "flow": {"kind": "lattice", "spacing": 1.2, **flow},
            "integrator": {"dt": 2e-4, "t_end": 0.2, "save_every": 50, "seed": 3},
            "ensemble": {"size": 8}}


def _read(path):
    with h5netcdf.File(path, "r") as f:
        return {k: np.array(f[k][...]) for k in f.variables}, dict(f.attrs)


def test_the_key_round_trips_and_is_written_only_when_set():
    plain = Scene.from_dict(_filament())
    assert "tilt" not in plain.to_toml()                    # earlier scenes keep their text
    assert plain.flow.array_theta == plain.flow.theta == 0.0
    tilted = Scene.from_dict(_filament(theta=0.1, tilt=TILT))
    assert f"tilt = {TILT!r}" in tilted.to_toml()
    assert Scene.from_dict(tomllib.loads(tilted.to_toml())) == tilted
    assert tilted.flow.array_theta == pytest.approx(0.1 - TILT, abs=1e-15)
    tracer = scene_from_dict(_tracer(tilt=TILT))
    assert "tilt" in tracer.to_toml() and "tilt" not in scene_from_dict(_tracer()).to_toml()


@pytest.mark.parametrize("flow,match", [
    ({"tilt": 4.0}, r"flow.tilt must be in \[-pi, pi\]"),
    ({"tilt": math.nan}, r"flow.tilt must be in \[-pi, pi\]"),
    ({"kind": "shear", "tilt": 0.2}, "flow.tilt must be 0 unless flow.kind is 'uniform'"),
])
def test_bad_tilt_names_the_key_and_the_range(flow, match):
    with pytest.raises(ValueError, match=match):
        Scene.from_dict(_filament(**flow))


def test_a_tilted_array_is_the_untilted_one_at_theta_minus_tilt(tmp_path):
    """Flow along the laboratory's x through an array tilted by 0.3: the same run, bit for bit,
    as flow at -0.3 through the untilted array (paths in the array's frame)."""
    a, attrs = _read(run_to_file(Scene.from_dict(_filament(tilt=TILT)), tmp_path / "a.nc"))
    b, _ = _read(run_to_file(Scene.from_dict(_filament(theta=-TILT)), tmp_path / "b.nc"))
    assert attrs["flow.tilt"] == TILT
    assert np.abs(a["com"][:, -1] - a["com"][:, 0]).max() > 0.3       # it moved, among pillars
    for k in ("com", "end_to_end", "orientation", "q"):
        assert np.array_equal(a[k], b[k]), k


def test_a_tilted_tracer_array_is_the_untilted_one_at_theta_minus_tilt(tmp_path):
    a, _ = _read(run_to_file(scene_from_dict(_tracer(theta=0.2, tilt=TILT)), tmp_path / "a.nc"))
    b, _ = _read(run_to_file(scene_from_dict(_tracer(theta=0.2 - TILT)), tmp_path / "b.nc"))
    assert np.array_equal(a["x"], b["x"])


def test_the_laboratory_frame_turns_the_figures_by_the_tilt(tmp_path):
    path = run_to_file(Scene.from_dict(_filament(tilt=TILT)), tmp_path / "a.nc")
    track = load_track(path)
    lab = track.in_lab()
    assert track.frame == "array" and lab.frame == "lab" and lab.tilt == TILT
    assert lab.in_lab() is lab
    np.testing.assert_allclose(lab.com, rotate(track.com, TILT), rtol=0, atol=1e-14)
    assert np.array_equal(lab.cells(), track.cells())          # cells are the array's
    U, _ = mean_velocity(track)
    UL, _ = mean_velocity(lab)
    np.testing.assert_allclose(UL, rotate(U, TILT), rtol=1e-12, atol=1e-12)
    # in the laboratory the flow runs along x: the mean velocity's angle there is the array
    # frame's angle plus the tilt
    assert math.atan2(UL[1], UL[0]) == pytest.approx(math.atan2(U[1], U[0]) + TILT, abs=1e-12)
    window = (float(track.time[2] - track.time[0]), float(track.time[8] - track.time[0]))
    s_arr, s_lab = (summarize(path, window=window, frame=f) for f in ("array", "lab"))
    assert (s_arr["frame"], s_lab["frame"], s_lab["tilt"]) == ("array", "lab", TILT)
    R = np.array([[math.cos(TILT), -math.sin(TILT)], [math.sin(TILT), math.cos(TILT)]])
    np.testing.assert_allclose(s_lab["dispersion"], R @ np.array(s_arr["dispersion"]) @ R.T,
                               rtol=1e-9, atol=1e-12)
    assert s_lab["d_max"] == pytest.approx(s_arr["d_max"], rel=1e-9)
    turn = (s_lab["d_max_direction"] - s_arr["d_max_direction"] - TILT + math.pi / 2) % math.pi
    assert turn - math.pi / 2 == pytest.approx(0.0, abs=1e-9)    # axes: modulo pi
    with pytest.raises(ValueError, match="frame must be one of"):
        summarize(path, frame="world")
    with pytest.raises(ValueError, match="frame must be one of"):
        Track(track.time, track.com, track.members, frame="world")


def test_an_untilted_track_is_its_own_laboratory_frame(tmp_path):
    track = load_track(run_to_file(Scene.from_dict(_filament()), tmp_path / "a.nc"))
    assert track.tilt == 0.0 and np.array_equal(track.in_lab().com, track.com)
