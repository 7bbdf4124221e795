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


def _timed(fn, *a, repeat: int = 1):
    """``fn(*a)`` and its wall time, the best of ``repeat`` calls (short runs are noisy)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        v = fn(*a)
        best = min(best, time.perf_counter() - t0)
    return v, best


def relaxation_rows(quick: bool) -> list[dict]:
    rows = []
    ref = rate_reference(1, 8.2103)
    measured_rate(1, 16, 0.1)  # compile
    for n in ([16, 32, 64] if quick else [16, 32, 64, 128]):
        lam, wall = _timed(measured_rate, 1, n, 1e-3, repeat=3)
        rows.append({"study": "rate vs N", "nodes": n, "dt_lambda": 1e-3,
                     "rel_error": abs(lam / ref - 1), "wall_s": wall})
    fine = measured_rate(1, 32, 2.5e-3)
    for d in ([0.4, 0.2, 0.1] if quick else [0.4, 0.2, 0.1, 0.05]):
        lam, wall = _timed(measured_rate, 1, 32, d, repeat=3)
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
    """Left: the deterministic rate error against wall time, each point labelled by its N or
    dt. Right: the Brownian biases on a linear axis in percent with 95 % CIs, one group per
    (N, dt) with its cost; a hollow marker is within its CI of zero (below the statistical
    resolution of the run)."""
    plt = pyplot()

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1, 1.3]})
    for study, key, fmt in (("rate vs N", "nodes", "N={:d}"), ("rate vs dt", "dt_lambda",
                                                               "dt λ₁={:g}")):
        rr = [r for r in rows if r["study"] == study]
        line, = ax[0].loglog([r["wall_s"] for r in rr], [r["rel_error"] for r in rr], "o-",
                             label=study)
        for r in rr:
            ax[0].annotate(fmt.format(r[key]), (r["wall_s"], r["rel_error"]), fontsize=7,
                           xytext=(5, -3), textcoords="offset points", color=line.get_color())
    ax[0].set(xlabel="wall time, best of 3 [s]", ylabel="relative mode-1 rate error")
    ax[0].legend(fontsize=8)
    eq = [r for r in rows if r["study"] in ("bias vs dt", "bias vs N")]
    eq.sort(key=lambda r: (r["nodes"], -r["dt"]))
    names = ("a1", "a3", "R2")
    labels = {"a1": "<a₁²>", "a3": "<a₃²>", "R2": "<R²>"}
    for j, name in enumerate(names):
        xs = np.arange(len(eq)) + (j - 1) * 0.22
        b = np.array([100 * r[f"rel_bias_{name}"] for r in eq])
        ci = np.array([100 * 1.96 * r[f"rel_stderr_{name}"] for r in eq])
        color = f"C{j}"
        ax[1].errorbar(xs, b, yerr=ci, fmt="none", capsize=2, color=color)
        sig = np.abs(b) > ci
        ax[1].plot(xs[sig], b[sig], "o", color=color, label=labels[name])
        ax[1].plot(xs[~sig], b[~sig], "o", mfc="white", color=color)
    ax[1].plot([], [], "o", mfc="white", color="0.4", label="within its 95 % CI of 0")
    ax[1].axhline(0, color="k", lw=0.8)
    ax[1].set_xticks(np.arange(len(eq)), [
        f"N={r['nodes']}\ndt={r['dt']:g}\n{r['wall_s_per_tau_per_filament']:.2g} s/τ"
        for r in eq], fontsize=7)
    ax[1].set(ylabel="relative bias vs exact discrete [%]",
              title="l_p/L = 1, c = 8.2103 (cost: wall s per τ per filament)")
    ax[1].title.set_fontsize(9)
    ax[1].legend(fontsize=7, ncol=2)
    return save_figure(fig, path, (
        "Left: relaxation-rate error against wall time, over N (continuum reference) and dt "
        "(fine-dt reference at N = 32): second order in both. Right: equilibrium biases of "
        "<a₁²>, <a₃²>, <R²> against the exact discrete Gibbs values with 95 % CIs, per (N, dt) "
        "with its cost; hollow markers are below the run's statistical resolution. Look for "
        "biases that stay within their CIs as dt grows: the step keeps the Gibbs measure."),
        dpi=110)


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
