"""A run killed outright (SIGKILL, no exception handler runs) keeps every frame written before
its last flush, and resuming it gives the file an uninterrupted run writes."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import h5netcdf
import numpy as np

from fiber.output import run_to_file
from fiber.scene import Scene

#: A free Brownian filament (no flow, no pillars: its kernels are cached, the child starts fast).
SCENE = {"filament": {"L_over_a": 1.0, "lp_over_L": 1.0, "nodes": 12},
         "integrator": {"dt": 1e-4, "t_end": 0.06, "save_every": 10, "seed": 5},
         "ensemble": {"size": 3}}

CHILD = textwrap.dedent("""
    import os, signal, sys
    import fiber.output as out
    from fiber.scene import Scene
    out.FLUSH_SECONDS, out.FLUSH_FRAMES = 1e9, 8      # flush every 8 frames
    frames = [0]
    def progress(n):
        frames[0] += 1
        if frames[0] == 45:                           # 40 frames flushed, 5 in the buffer
            os.kill(os.getpid(), signal.SIGKILL)
    out.run_to_file(Scene.from_dict(eval(sys.argv[2])), sys.argv[1], progress=progress)
""")


def _read(path):
    with h5netcdf.File(path, "r") as f:
        return {k: np.array(f[k][...]) for k in f.variables}, f.dimensions["time"].size


def test_killed_run_keeps_its_flushed_frames_and_resumes_exactly(tmp_path):
    path = tmp_path / "killed.nc"
    proc = subprocess.run([sys.executable, "-c", CHILD, str(path), repr(SCENE)],
                          capture_output=True, text=True, env=os.environ | {"PYTHONPATH": "."})
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    data, frames = _read(path)
    assert frames == 41                  # the first frame and the 40 flushed ones
    assert data["step"][-1] == 400 and data["q_last_step"] == 400
    scene = Scene.from_dict(SCENE)
    run_to_file(scene, path, resume=True)
    whole, n = _read(run_to_file(scene, tmp_path / "whole.nc"))
    resumed, m = _read(path)
    assert m == n == scene.integrator.n_steps // 10 + 1
    for k in ("com", "end_to_end", "orientation", "q", "q_last", "step", "time"):
        np.testing.assert_array_equal(resumed[k], whole[k], err_msg=k)
