"""``postarray run --resume`` for obstacle scenes: an interrupted and resumed run equals an
uninterrupted one (frames, states and contact statistics), and no saved frame is lost."""
from __future__ import annotations

import math

import h5netcdf
import numpy as np
import pytest

from fiber.output import run_to_file
from fiber.scene import Scene

#: Pressed onto a pillar with noise: rejections and step-size changes in every span.
SCENE = {"filament": {"L_over_a": 1.0, "lp_over_L": 0.5, "nodes": 16,
                      "angle": math.pi / 2, "center": [-0.52, 0.0]},
         "flow": {"kind": "uniform", "mu_bar": 1e4},
         "integrator": {"dt": 2e-7, "t_end": 2e-5, "save_every": 20, "seed": 11},
         "ensemble": {"size": 2},
         "obstacles": {"shape": "circle", "spacing": math.inf}}


class Interrupt(Exception):
    pass


def _read(path):
    with h5netcdf.File(path, "r") as f:
        return {k: np.array(f[k][...]) for k in f.variables}


@pytest.mark.parametrize("rule", ["hard", "evans"])
def test_interrupted_and_resumed_equals_uninterrupted(tmp_path, rule):
    scene = Scene.from_dict({**SCENE, "obstacles": {**SCENE["obstacles"], "rule": rule}})
    whole = _read(run_to_file(scene, tmp_path / "whole.nc"))
    if rule == "evans":
        assert whole["contact_rejected"].sum() > 0  # the adaptive state matters
    else:
        assert whole["contact_active_steps"].sum() > 0  # pressed: contact forces act

    frames = []

    def stop_after_three(n):
        frames.append(n)
        if len(frames) == 3:
            raise Interrupt

    part = tmp_path / "part.nc"
    with pytest.raises(Interrupt):
        run_to_file(scene, part, progress=stop_after_three)
    cut = _read(part)
    assert len(cut["time"]) == 4  # initial frame and the three saved before the interrupt
    np.testing.assert_array_equal(cut["q"], whole["q"][:, :4])
    run_to_file(scene, part, resume=True)
    again = _read(part)
    assert set(again) == set(whole)
    for k, v in whole.items():
        np.testing.assert_array_equal(again[k], v, err_msg=k)


def test_resume_of_a_finished_run_changes_nothing(tmp_path):
    scene = Scene.from_dict(SCENE)
    path = run_to_file(scene, tmp_path / "r.nc")
    before = _read(path)
    run_to_file(scene, path, resume=True)
    after = _read(path)
    for k, v in before.items():
        np.testing.assert_array_equal(after[k], v, err_msg=k)


def test_cli_resume_continues_an_interrupted_obstacle_run(tmp_path, capsys):
    from validation.cli import main

    toml = tmp_path / "s.toml"
    Scene.from_dict(SCENE).save(toml)
    scene = Scene.load(toml)
    whole = _read(run_to_file(scene, tmp_path / "whole.nc"))

    def stop(n):
        raise Interrupt

    part = tmp_path / "part.nc"
    with pytest.raises(Interrupt):
        run_to_file(scene, part, progress=stop)
    assert main(["run", str(toml), "--out", str(part), "--resume", "--no-progress",
                 "--unvalidated"]) == 0  # the gate has its own tests (test_gate.py)
    again = _read(part)
    np.testing.assert_array_equal(again["q"], whole["q"])
    np.testing.assert_array_equal(again["contact_accepted"], whole["contact_accepted"])
