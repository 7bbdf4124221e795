"""Work-precision of the BEM cell solve and of the flow table.

BEM: relative drag error against the high-precision references (``shared/references.md`` s1)
versus wall time per solve (median of ``--repeat``) over boundary nodes ``N``. Table: at
``lambda/a = 1.2``, build time, lookup cost per point from numba and max velocity error against
direct BEM (all fluid samples: bulk, near wall, gap) over grid size and interpolation.
Writes ``OUT/result.json`` and a figure. Usage: ``python benchmarks/flow_work_precision.py
--out DIR [--quick]``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from flow import Lattice, bem
from flow.table import LatticeFlow, build
from validation.benchmarks import parse_args, write_result
from validation.flow_crosscheck import deliberately_coarse, sample_points
from validation.plotting import pyplot, save_figure
from validation.references import DRAG_HIGH_PRECISION
from validation.registry import Figure

from .lookup_timing import time_lookup


def measure_bem(c: float, n: int, repeat: int) -> dict:
    lat = Lattice.from_area_fraction(c)
    with deliberately_coarse():
        sols = [bem.solve(lat, bem.BEMSettings(n_boundary=n)) for _ in range(repeat)]
    t = [s.wall_s for s in sols]
    return {"kind": "bem", "c": c, "n_boundary": n, "dofs": sols[0].dofs,
            "rel_error": abs(sols[0].drag / DRAG_HIGH_PRECISION[c] - 1),
            "wall_s_median": float(np.median(t)), "wall_s_min": min(t), "wall_s_max": max(t)}


def measure_tables(grids: list[int]) -> list[dict]:
    lat = Lattice(1.2)
    sol = bem.solve(lat)
    s = sample_points(lat, 4000)
    direct = {k: sol.velocity(p, 0.3) for k, p in s.items()}
    rows = []
    for n in grids:
        t0 = time.perf_counter()
        table = build(lat, n)
        build_s = time.perf_counter() - t0
        for interp in ("bicubic-band", "bilinear"):
            flow = LatticeFlow(table, 0.3, interp)
            err = max(float(np.max(np.hypot(*(flow.velocity(p) - direct[k]).T)))
                      for k, p in s.items())
            rows.append({"kind": "table", "spacing": 1.2, "n": n, "interpolation": interp,
                         "build_s": build_s, "lookup_ns": time_lookup(flow), "max_error": err})
    return rows


def plot(rows: list[dict], path: Path) -> Figure:
    plt = pyplot()

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for c in sorted({r["c"] for r in rows if r["kind"] == "bem"}):
        rr = [r for r in rows if r["kind"] == "bem" and r["c"] == c]
        a1.loglog([r["wall_s_median"] for r in rr], [max(r["rel_error"], 1e-16) for r in rr],
                  "o-", label=f"BEM, c = {c}")
    a1.axhline(1e-8, color="gray", lw=0.8, label="1e-8 target")
    a1.set(xlabel="wall time per solve [s]", ylabel="relative drag error vs references")
    a1.legend(fontsize=8)
    for interp, mk in (("bicubic-band", "^-"), ("bilinear", "v--")):
        rr = [r for r in rows if r["kind"] == "table" and r["interpolation"] == interp]
        a2.loglog([r["build_s"] for r in rr], [r["max_error"] for r in rr], mk, label=interp)
        for r in rr:
            a2.annotate(f"n={r['n']}, {r['lookup_ns']:.0f} ns", (r["build_s"], r["max_error"]),
                        fontsize=6)
    a2.axhline(1e-4, color="gray", lw=0.8, label="1e-4")
    a2.set(xlabel="table build time [s]", ylabel="max |u_table - u_BEM| / U",
           title="lambda/a = 1.2 (labels: grid, lookup cost)")
    a2.legend(fontsize=8)
    return save_figure(fig, path, "BEM drag error vs wall time (left); table max error vs "
                                  "build time, labelled with grid and lookup cost (right). Look for BEM reaching the "
                                  "1e-8 target in well under a second and the bicubic table "
                                  "below 1e-4 at the default grid (256).")


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "flow_work_precision", argv)
    repeat = args.repeat or (2 if args.quick else 3)
    ns = [32, 48, 64, 96, 128, 256] + ([] if args.quick else [384, 512])
    with deliberately_coarse():  # load numba caches before timing
        bem.solve(Lattice(1.2), bem.BEMSettings(n_boundary=32))
    rows = [measure_bem(c, n, repeat) for c in (0.1, 0.6) for n in ns]
    rows += measure_tables([64, 256] if args.quick else [64, 128, 256, 512])
    figure = plot(rows, args.out / "flow_work_precision.png")
    write_result(args.out, "Benchmark: BEM and flow-table work-precision",
                           "BEM drag error against wall time per solve (median of "
                           f"{repeat}) over boundary nodes; flow-table error against build time "
                           "and lookup cost over grid and interpolation. 2-core machine, other "
                           "load possible.", rows, [figure])
    for r in rows:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
