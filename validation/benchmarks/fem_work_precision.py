"""Work-precision of the FEM cell solve: drag error versus wall time over mesh sizes.

Each (c, h) is solved ``--repeat`` times; the table gives the median wall time and its spread
(min-max), the number of unknowns and the relative drag error against the high-precision
references (``shared/references.md`` s1). Writes ``OUT/result.json`` and a figure.
Usage: ``python benchmarks/fem_work_precision.py --out DIR [--quick]``.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from flow import Lattice, fem
from validation.benchmarks import parse_args, write_result
from validation.plotting import pyplot, save_figure
from validation.references import DRAG_HIGH_PRECISION
from validation.registry import Figure


def measure(c: float, h: float, repeat: int) -> dict:
    lat = Lattice.from_area_fraction(c)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        sol = fem.solve(lat, h)
        times.append(time.perf_counter() - t0)
    err = abs(sol.drag / DRAG_HIGH_PRECISION[c] - 1)
    return {"c": c, "h": h, "dofs": sol.dofs, "rel_error": err,
            "wall_s_median": float(np.median(times)), "wall_s_min": min(times),
            "wall_s_max": max(times), "repeat": repeat}


def plot(rows: list[dict], path: Path) -> Figure:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5, 4))
    for c in sorted({r["c"] for r in rows}):
        rr = [r for r in rows if r["c"] == c]
        t = np.array([r["wall_s_median"] for r in rr])
        err = [r["rel_error"] for r in rr]
        lo = t - np.array([r["wall_s_min"] for r in rr])
        hi = np.array([r["wall_s_max"] for r in rr]) - t
        ax.errorbar(t, err, xerr=[lo, hi], fmt="o-", label=f"c = {c}")
    ax.axhline(1e-5, color="gray", lw=0.8, label="1e-5")
    ax.set(xscale="log", yscale="log", xlabel="wall time per solve [s] (mesh + assembly + LU)",
           ylabel="relative drag error")
    ax.legend()
    return save_figure(fig, path, "FEM drag error versus wall time per solve (mesh, assembly, sparse LU) over the "
                                  "mesh size, at two area fractions; the grey line is the "
                                  "1e-5 accuracy the flow validation asks of FEM.")


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "fem_work_precision", argv)
    hs = [0.2, 0.14, 0.1, 0.07] + ([] if args.quick else [0.05, 0.035])
    repeat = args.repeat or (2 if args.quick else 3)
    fem.solve(Lattice(1.2), 0.3)  # warm imports and gmsh before timing
    rows = [measure(c, h, repeat) for c in (0.1, 0.6) for h in hs]
    figure = plot(rows, args.out / "fem_work_precision.png")
    write_result(args.out, "Benchmark: FEM work-precision",
                           "Relative drag error against wall time per solve (median of "
                           f"{repeat}, bars min-max) for self-similar mesh families; "
                           "2-core machine, other load possible.", rows, [figure])
    for r in rows:
        print(f"c={r['c']:<5} h={r['h']:<6} dofs={r['dofs']:<7} err={r['rel_error']:.2e} "
              f"t={r['wall_s_median']:.3f}s [{r['wall_s_min']:.3f}, {r['wall_s_max']:.3f}]")


if __name__ == "__main__":
    main()
