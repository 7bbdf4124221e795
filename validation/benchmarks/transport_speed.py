"""Transport speed: tracer steps per core-second, lattice cells per core-second for a filament
at the paper's point, and the projected wall time of the paper's Fig 9b sweep.

Measured in one run, numba on one thread (per core), compile time excluded by a warm-up;
median of ``--repeat`` runs with min-max beside it:

- point tracers (:mod:`fiber.tracer`), 64 members, in the lattice at ``lambda/a = 1.2``:
  pure diffusion, and the lattice flow at ``Pe = 10`` with the Heun drift;
- a filament at the paper's point (``L/a = 0.7``, ``l_p/L = 20``, ``mu_bar = 8e3``,
  ``Theta = pi/6``, ``lambda/a = 1.2``, 32 nodes, hard contact, Gibbs start): unit cells
  traversed (mean displacement of the centre of mass over the spacing) per core-second, at two
  largest steps: the advertised ``0.1 / mu_bar`` (whose accuracy in the lattice is not
  established) and ``2.5e-7 tau``, the step the lattice-speed issue measured as needed;
- the Fig 9b sweep (7 angles x 150 filaments x 700 cells) projected onto 2 cores from that
  rate: target under one hour.

Writes ``OUT/result.json``. Usage: ``python benchmarks/transport_speed.py --out DIR [--quick]``.
"""
from __future__ import annotations

import math
import time

import numba
import numpy as np

from fiber.run import scene_from_dict, stepper_for
from fiber.tracer import TracerStepper, tracer_initial
from validation.benchmarks import parse_args, write_result

PAPER = {"filament": {"L_over_a": 0.7, "lp_over_L": 20.0, "nodes": 32, "initial": "equilibrium"},
         "flow": {"kind": "lattice", "mu_bar": 8e3, "theta": math.pi / 6, "spacing": 1.2},
         "integrator": {"dt": 0.1 / 8e3, "t_end": 1.0, "save_every": 1, "seed": 1},
         "ensemble": {"size": 1}}
FIG9B_CELLS = 7 * 150 * 700
#: The step the lattice-speed issue measured as needed at the paper's point (the explicit flow
#: term against a wall shear of about 150 u_inf/a): 1e-7..2.5e-7 tau; its upper end.
DT_ACCURATE = 2.5e-7
CORES = 2


def tracer_rate(peclet: float, steps: int, repeat: int, members: int = 64) -> dict:
    d = {"tracer": {"peclet": peclet}, "integrator": {"dt": 2.5e-4, "t_end": 1.0, "seed": 1},
         "ensemble": {"size": members}}
    d["flow" if peclet > 0 else "obstacles"] = ({"kind": "lattice", "spacing": 1.2}
                                                if peclet > 0 else {"spacing": 1.2})
    scene = scene_from_dict(d)
    st = TracerStepper(scene)
    m = np.arange(members)
    x = tracer_initial(scene, m)
    hits = np.zeros(members, np.int64)
    st.frames(x, m, 0, 1, 10, hits)  # compile / load
    rates = []
    for k in range(repeat):
        t0 = time.perf_counter()
        st.frames(x, m, 10 + k * steps, 1, steps, hits)
        rates.append(members * steps / (time.perf_counter() - t0))
    return {"case": f"tracer Pe={peclet:g}", "unit": "steps per core-second",
            "median": float(np.median(rates)), "min": min(rates), "max": max(rates),
            "ns_per_step": 1e9 / float(np.median(rates)), "repeat": repeat}


def filament_rate(t_span: float, repeat: int, members: int, dt: float) -> dict:
    from fiber.initial import initial_states

    scene = scene_from_dict({**PAPER, "ensemble": {"size": members},
                             "integrator": {**PAPER["integrator"], "dt": dt}})
    q0 = initial_states(scene)
    m = np.arange(members)
    stepper_for(scene).advance(q0.copy(), m, 0, 1)  # load or compile the kernels
    n = round(t_span / scene.integrator.dt)
    rates, cells = [], []
    for _ in range(repeat):
        st = stepper_for(scene)
        q = q0.copy()
        x0 = _com(q, scene)
        t0 = time.perf_counter()
        st.advance(q, m, 0, n)
        wall = time.perf_counter() - t0
        c = float(np.mean(np.hypot(*(_com(q, scene) - x0).T)) / 1.2)
        cells.append(c)
        rates.append(c * members / wall)
    return {"case": f"filament, paper's point, dt_max {dt:.3g}", "unit": "cells per core-second",
            "dt_max_tau": dt,
            "median": float(np.median(rates)), "min": min(rates), "max": max(rates),
            "members": members, "t_span_tau": t_span, "cells_per_member": float(np.mean(cells)),
            "repeat": repeat}


def _hours(rate: float) -> float:
    return FIG9B_CELLS / (rate * CORES) / 3600 if rate > 0 else math.inf


def _com(q, scene):
    from fiber.geometry import positions

    return positions(q, scene.filament.ds).mean(axis=1)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "transport_speed", argv)
    numba.set_num_threads(1)
    repeat = args.repeat or (3 if args.quick else 5)
    rows = [tracer_rate(0.0, 20_000 if args.quick else 100_000, repeat),
            tracer_rate(10.0, 10_000 if args.quick else 50_000, repeat)]
    for dt, label in ((0.1 / 8e3, "advertised 0.1/mu_bar"), (DT_ACCURATE, "issue 20's step")):
        span = {True: (2e-3, 5e-4), False: (1e-2, 2e-3)}[args.quick][dt == DT_ACCURATE]
        fil = filament_rate(span, repeat, 1 if args.quick else 2, dt)
        fil["step"] = label
        fil["fig9b_projected_hours_on_2_cores"] = _hours(fil["median"])
        fil["fig9b_range_hours"] = [_hours(fil["max"]), _hours(fil["min"])]
        fil["target_hours"] = 1.0
        rows.append(fil)
    for r in rows:
        print(f"{r['case']:<26} {r['median']:12.4g} {r['unit']} (min {r['min']:.4g}, "
              f"max {r['max']:.4g})", flush=True)
    for r in rows[2:]:
        print(f"Fig 9b (7 x 150 x 700 cells) on {CORES} cores at {r['step']}: "
              f"{r['fig9b_projected_hours_on_2_cores']:.2f} h (target < 1 h)")
    write_result(
        args.out, "Benchmark: transport speed (tracers, filament cells, Fig 9b projection)",
        f"Median of {repeat} runs in one process, numba on one thread, compile excluded; "
        "tracers: 64 members at lambda/a = 1.2 (pure diffusion; Pe = 10 lattice flow, Heun); "
        "filament: the paper's point (L/a 0.7, l_p/L 20, mu_bar 8e3, Theta pi/6, 32 nodes, "
        "hard contact) at dt_max = 0.1/mu_bar (advertised) and 2.5e-7 tau (the lattice-speed "
        "issue's accurate step), cells = mean COM displacement / spacing; Fig 9b "
        f"projection = {FIG9B_CELLS} cells / (rate x {CORES} cores), target under one hour.",
        rows)


if __name__ == "__main__":
    main()
