"""Kernels that take a flow or a pillar shape load from numba's on-disk cache in a new process.

They take the flow and the shape as integer kinds (:func:`flow.field.velocity_at`,
:func:`flow.obstacle_kernels.shape_gap`); a kernel that took the lookup function itself would be
typed by that function object, differ in every process, miss the cache and recompile (minutes
for the contact loop) in every process, CI and report worker.
"""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = """
import numpy as np
from flow.field import Uniform
from flow.obstacle_kernels import lattice_gaps
from flow.shapes import Ellipse
from fiber import kernels

kind, data = Uniform(1.0, 0.3).kernel()
q = np.zeros((2, 9))
q[:, 2:] = 0.1 * np.random.default_rng(0).normal(size=(2, 7))
par = np.array([1.0, 1.0 / 7, 4.0, 1.0, 1e-4, 1.0, 10.0, 0.0])
status = np.empty(2, dtype=np.int64)
kernels.advance(q, np.arange(2), 1, 0, 3, par, np.array([1, 1, 1]), kind, data, status)
skind, params = Ellipse(0.4, 0.3).distance_kernel()
pts = np.random.default_rng(1).uniform(-2, 2, (5, 2))
lattice_gaps(skind, params, (1.5, 1.5), 1, pts, np.empty(5), np.empty((5, 2)))
print(len(kernels.advance.stats.cache_misses), len(lattice_gaps.stats.cache_misses))
"""


def _misses(cache: Path) -> list[int]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    return [int(v) for v in out.split()]


def test_flow_and_shape_kernels_load_from_the_cache_in_a_new_process(tmp_path):
    assert _misses(tmp_path) == [1, 1]   # compiled and saved by the first process
    assert _misses(tmp_path) == [0, 0]   # loaded by the second
