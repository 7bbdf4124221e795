"""Speed of the filament integrator: microseconds per filament-step in simple shear.

For N in {16, 32, 64}, ensembles of 1, 64, 1024 filaments, 1 and 2 numba threads, Brownian
(``l_p/L = 20``) and deterministic, ``mu_bar = 1e3``, ``dt = 1e-5``: the median over
``--repeat`` timings and the spread (min-max), compile time excluded (a warm-up call first).
The NumPy reference implementation (dense algebra) is timed in the same run on one filament
and the ratio reference/kernel (1 thread, ensemble 1) reported. Writes ``OUT/result.json``.
Usage: ``python benchmarks/filament_speed.py --out DIR [--quick]``.
"""
from __future__ import annotations

import time

import numba
import numpy as np

from fiber.geometry import bent_state
from fiber.integrate import Stepper
from fiber.reference import advance_reference
from fiber.scene import Filament
from flow.field import Shear
from validation.benchmarks import parse_args, write_result

MU_BAR, DT = 1e3, 1e-5


def _stepper(nodes: int, brownian: bool) -> Stepper:
    fil = Filament(nodes=nodes, lp_over_L=20.0 if brownian else float("inf"))
    return Stepper(fil, DT, Shear(1.0), MU_BAR, seed=1)


def _states(nodes: int, members: int) -> np.ndarray:
    return np.repeat(bent_state(nodes, 1.0, 0.3, 1, 0.01)[None], members, axis=0)


def time_kernel(nodes: int, members: int, threads: int, brownian: bool, repeat: int,
                work: float) -> dict:
    numba.set_num_threads(threads)
    st = _stepper(nodes, brownian)
    q = _states(nodes, members)
    ids = np.arange(members)
    st.advance(q, ids, 0, 2)  # compile / warm
    n_steps = max(5, int(work / (members * nodes)))
    us = []
    for r in range(repeat):
        t0 = time.perf_counter()
        st.advance(q, ids, (r + 1) * n_steps, n_steps)
        us.append((time.perf_counter() - t0) / (n_steps * members) * 1e6)
    return {"nodes": nodes, "members": members, "threads": threads,
            "noise": "brownian" if brownian else "deterministic",
            "us_per_filament_step": float(np.median(us)), "us_min": min(us), "us_max": max(us),
            "steps": n_steps, "repeat": repeat}


def time_reference(nodes: int, brownian: bool, steps: int) -> float:
    st = _stepper(nodes, brownian)
    q = _states(nodes, 1)
    status = np.empty(1, dtype=np.int64)
    advance_reference(q.copy(), np.arange(1), st.seed, 0, 1, st.par, st.flags, st.fkind, st.data,
                      status)  # warm (jitted flow and RNG helpers compile on first call)
    t0 = time.perf_counter()
    advance_reference(q, np.arange(1), st.seed, 0, steps, st.par, st.flags, st.fkind, st.data,
                      status)
    return (time.perf_counter() - t0) / steps * 1e6


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "filament_speed", argv)
    nodes = [16, 32] if args.quick else [16, 32, 64]
    ensembles = [1, 64] if args.quick else [1, 64, 1024]
    repeat = args.repeat or (3 if args.quick else 5)
    work = 2e5 if args.quick else 1e6
    threads_max = numba.config.NUMBA_NUM_THREADS
    rows = []
    for brownian in (True, False):
        for n in nodes:
            ref_us = time_reference(n, brownian, 5 if args.quick else 20)
            for m in ensembles:
                for th in sorted({1, min(2, threads_max)}):
                    row = time_kernel(n, m, th, brownian, repeat, work)
                    row["numpy_reference_us"] = ref_us
                    row["reference_over_kernel"] = ref_us / row["us_per_filament_step"]
                    rows.append(row)
                    print(f"{row['noise']:<13} N={n:<3} M={m:<5} threads={th} "
                          f"{row['us_per_filament_step']:8.2f} us [{row['us_min']:.2f}, "
                          f"{row['us_max']:.2f}]  numpy ref {ref_us:9.1f} us "
                          f"(x{row['reference_over_kernel']:.0f})")
    numba.set_num_threads(threads_max)
    write_result(args.out, "Benchmark: filament integrator speed",
                           "Microseconds per filament-step in shear (mu_bar = 1e3, dt = 1e-5)"
                           f", median of {repeat} (min-max in us_min/us_max), compile time "
                           "excluded; numpy_reference_us is the dense NumPy reference step on "
                           "one filament in the same run. Target: <= 10 us at N = 32, one "
                           "thread, Brownian. Shared 2-core machine: other load possible.", rows)


if __name__ == "__main__":
    main()
