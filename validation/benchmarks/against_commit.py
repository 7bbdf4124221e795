"""Throughput at the paper's point against another commit, measured in one run.

A speed-up is a ratio of two timings on the same machine at the same time (this machine's
identical runs differ by up to 1.3x). This makes a git worktree of ``--base`` in a temporary
directory and times the same measurement in it and in this checkout alternately, ``--repeat``
times, each in a fresh process on one numba thread with its own checkout's code (``PYTHONPATH``):
``--members`` filaments at the paper's point (:func:`transport.studies.lattice.scene_tables`,
full-mode scene: ``L/a = 0.7``, ``l_p/L = 20``, ``mu_bar = 8e3``, Theta = pi/6, hard contact,
Heun at the studies' step), advanced by the stepper over ``--cells`` cell-crossing times of the
mean flow from the Gibbs start, the kernels' load or compile excluded by a first call of 10
steps. The stepping alone is timed (no frames written). Reports cells per core-second (filaments
x cells / wall seconds) of both, the ratio per repeat, its median and spread, and the first
call's time (the cache load) in each; the worktree's kernels compile once first (numba's
cache is keyed by the source path too). Not run by the report (it needs git and a second
checkout). Usage: ``python benchmarks/against_commit.py --out DIR --base REV [--members 32]
[--cells 30] [--repeat 3]``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from validation.benchmarks import write_result

_ROOT = Path(__file__).resolve().parents[2]
#: Run in each checkout (its own ``transport``, ``fiber``): prints one JSON line.
MEASURE = """
import json, sys, time
import numba
numba.set_num_threads(1)
import numpy as np
from fiber.initial import initial_states
from fiber.run import scene_from_dict, stepper_for
from transport.studies.lattice import MU_BAR, SPACING, cell_time, scene_tables
members, cells = int(sys.argv[1]), float(sys.argv[2])
scene = scene_from_dict(scene_tables(False, members=members, cells=cells))
st = stepper_for(scene)
q = initial_states(scene)
ids = np.arange(len(q))
t0 = time.perf_counter()
st.advance(q, ids, 0, 10)
first = time.perf_counter() - t0
n = int(round(cells * cell_time(SPACING, MU_BAR) / st.dt))
t0 = time.perf_counter()
st.advance(q, ids, 10, n)
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "first_call_s": first, "steps": n,
                  "cells_per_core_s": len(q) * cells / wall}))
"""


def measure(checkout: Path, members: int, cells: float) -> dict:
    """One measurement in a fresh process with ``checkout``'s code."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", MEASURE, str(members), str(cells)], env=env,
                         cwd=checkout, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"measurement in {checkout} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--base", required=True, help="the commit to compare with (any git rev)")
    ap.add_argument("--members", type=int, default=32)
    ap.add_argument("--cells", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    for name, value in (("--members", args.members), ("--cells", args.cells),
                        ("--repeat", args.repeat)):
        if not value > 0:
            ap.error(f"{name} must be > 0, got {value}")
    args.out.mkdir(parents=True, exist_ok=True)
    rev = subprocess.run(["git", "rev-parse", "--short", args.base], cwd=_ROOT,
                         capture_output=True, text=True, check=True).stdout.strip()
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=_ROOT,
                          capture_output=True, text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), rev], cwd=_ROOT,
                       check=True, capture_output=True)
        try:
            for where in (base, _ROOT):  # compile both into the cache first
                measure(where, args.members, 0.2)
            runs = {"base": [], "head": []}
            for _ in range(args.repeat):
                for name, where in (("base", base), ("head", _ROOT)):
                    runs[name].append(measure(where, args.members, args.cells))
                    print(f"{name} ({rev if name == 'base' else head}): "
                          f"{runs[name][-1]['cells_per_core_s']:.1f} cells per core-second")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=_ROOT,
                           check=False, capture_output=True)
    ratio = [h["cells_per_core_s"] / b["cells_per_core_s"]
             for b, h in zip(runs["base"], runs["head"])]
    rows = [{"commit": rev if k == "base" else head, "which": k, "repeat": i,
             **{f: r[f] for f in ("cells_per_core_s", "wall_s", "first_call_s", "steps")}}
            for k, v in runs.items() for i, r in enumerate(v)]
    rows.append({"which": "head / base", "ratio_median": sorted(ratio)[len(ratio) // 2],
                 "ratio_min": min(ratio), "ratio_max": max(ratio)})
    print(f"head / base: x{rows[-1]['ratio_median']:.2f} [{min(ratio):.2f}, {max(ratio):.2f}]")
    write_result(args.out, f"Throughput at the paper's point: {head} against {rev}",
                 f"{args.members} filaments x {args.cells} cells at the paper's point (full-mode "
                 "scene), one numba thread, alternately in each checkout, fresh processes; "
                 "cells per core-second, compile excluded.", rows)


if __name__ == "__main__":
    main()
