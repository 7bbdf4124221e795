"""Work-precision of the filament integrator: error against cost over N and dt.

(1) Deterministic: relative error of the mode-1 decay rate against ``(beta_1 L)^4 (1 + 2/c)``
over ``N`` (at ``dt lambda = 1e-3``) and over ``dt`` (``N = 32``, error against the fine-dt rate
at the same ``N``), against wall time. (2) Brownian: the bias of ``<a_1^2>``, ``<a_3^2>``, ``<R^2>``
(``l_p/L = 1``, ``c = 8.2103``, relative to the discrete Gibbs values, with standard errors) over
``dt`` at ``N = 32`` and over ``N`` at ``dt = 1e-4``, against the cost per unit simulated time. Writes ``OUT/result.json`` and a figure.
Usage: ``python benchmarks/filament_work_precision.py --out DIR [--quick]``.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from fiber import statistics as st
from fiber.relaxation import measured_rate, rate_reference
from validation.benchmarks import parse_args, write_result
from validation.equilibrium import NODES, sample
from validation.plotting import pyplot, save_figure
from validation.registry import Figure


def _timed(fn, *a):
    t0 = time.perf_counter()
    v = fn(*a)
    return v, time.perf_counter() - t0


def relaxation_rows(quick: bool) -> list[dict]:
    rows = []
    ref = rate_reference(1, 8.2103)
    measured_rate(1, 16, 0.1)  # compile
    for n in ([16, 32, 64] if quick else [16, 32, 64, 128]):
        lam, wall = _timed(measured_rate, 1, n, 1e-3)
        rows.append({"study": "rate vs N", "nodes": n, "dt_lambda": 1e-3,
                     "rel_error": abs(lam / ref - 1), "wall_s": wall})
    fine = measured_rate(1, 32, 2.5e-3)
    for d in ([0.4, 0.2, 0.1] if quick else [0.4, 0.2, 0.1, 0.05]):
        lam, wall = _timed(measured_rate, 1, 32, d)
        rows.append({"study": "rate vs dt", "nodes": 32, "dt_lambda": d,
                     "rel_error": abs(lam / fine - 1), "wall_s": wall})
    return rows


def equilibrium_rows(quick: bool) -> list[dict]:
    """Bias of ``<a_1^2>``, ``<a_3^2>`` and ``<R^2>`` (``l_p/L = 1``, ``c = 8.2103``) against the
    discrete Gibbs values, with standard errors, over ``dt`` at ``N = 32`` and over ``N`` at
    ``dt = 1e-4``, for the plain dynamic step (exact Ito drift)."""
    rows = []
    members, t_end = (32, 0.05) if quick else (256, 0.2)
    grid = [(NODES, dt) for dt in ([1e-3, 1e-4] if quick else [1e-3, 3e-4, 1e-4, 3e-5])]
    grid += [(n, 1e-4) for n in ([16] if quick else [16, 64])]
    for n, dt in grid:
        (q, _), wall = _timed(sample, 1.0, 8.2103, members, t_end, dt, 0, False, n)
        a2 = st.mode_amplitudes(q, 1.0) ** 2
        exact = st.modes_discrete(1.0, 1.0, n)
        row = {"study": "bias vs dt" if n == NODES else "bias vs N", "nodes": n, "dt": dt,
               "wall_s_per_tau_per_filament": wall / t_end / members}
        for name, vals, ref in [("a1", a2[..., 0], exact[0]), ("a3", a2[..., 2], exact[2]),
                                ("R2", st.end_to_end_sq(q, 1.0), st.r2_discrete(1.0, 1.0, n))]:
            per = vals.mean(axis=1)
            row[f"rel_bias_{name}"] = float(per.mean() / ref - 1)
            row[f"rel_stderr_{name}"] = float(per.std(ddof=1) / np.sqrt(members) / ref)
        rows.append(row)
    return rows


def plot(rows: list[dict], path: Path) -> Figure:
    plt = pyplot()

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.8))
    for study in ("rate vs N", "rate vs dt"):
        rr = [r for r in rows if r["study"] == study]
        ax[0].loglog([r["wall_s"] for r in rr], [r["rel_error"] for r in rr], "o-", label=study)
    ax[0].set(xlabel="wall time [s]", ylabel="relative mode-1 rate error")
    ax[0].legend()
    for study, mk in (("bias vs dt", "o-"), ("bias vs N", "s--")):
        rr = [r for r in rows if r["study"] == study]
        for name in ("a1", "a3", "R2"):
            ax[1].errorbar([r["wall_s_per_tau_per_filament"] for r in rr],
                           [abs(r[f"rel_bias_{name}"]) for r in rr],
                           yerr=[r[f"rel_stderr_{name}"] for r in rr], fmt=mk,
                           label=f"{name}, {study}")
        for r in rr:
            ax[1].annotate(f"N={r['nodes']}, dt={r['dt']:g}",
                           (r["wall_s_per_tau_per_filament"], abs(r["rel_bias_a1"])), fontsize=6)
    ax[1].set(xscale="log", yscale="log", xlabel="wall s per tau per filament",
              ylabel="|relative bias| (l_p/L = 1)")
    ax[1].legend(fontsize=6)
    return save_figure(fig, path, "Left: relaxation-rate error vs wall time (over N and dt). "
                                  "Right: equilibrium bias of <a_1^2>, <a_3^2>, <R^2> (l_p/L = 1, error bars: 1 stderr) vs cost over dt and N.", dpi=110)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "filament_wp", argv, repeat=False)
    rows = relaxation_rows(args.quick) + equilibrium_rows(args.quick)
    figure = plot(rows, args.out / "filament_work_precision.png")
    write_result(args.out, "Benchmark: filament work-precision",
                           "Mode-1 decay-rate error and equilibrium biases against "
                           "cost, over N and dt. Shared 2-core machine.", rows, [figure])
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
