"""Figures of ``flow-crosscheck``: field-difference maps and the work-precision diagram."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .plotting import pyplot, save_figure
from .registry import Figure, Outcome


def plot(out: Outcome, outdir: Path) -> list[Figure]:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return [_maps(out.data, outdir), _work_precision(out.data, outdir),
            _table_grids(out.data, outdir), _close(out.data, outdir)]


def _maps(d: dict, outdir: Path) -> Figure:
    plt = pyplot()
    from matplotlib.colors import LogNorm

    f = d["geometries"]["circle_1.2"]["fields"]
    x = f["x"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    panels = [(f["speed"], "|u| / U (BEM)", None),
              (f["fem_diff"], f"|u_FEM - u_BEM| / U, h = {f['h']}", LogNorm(1e-8, 1e-2)),
              (f["table_diff"], "|u_table - u_BEM| / U (default table)", LogNorm(1e-10, 1e-4))]
    for ax, (z, title, norm) in zip(axes, panels):
        zz = np.where(np.isfinite(z), np.maximum(z, 1e-16), np.nan) if norm else z
        im = ax.pcolormesh(x, x, zz, norm=norm, shading="auto", cmap="viridis")
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.85)
    fig.suptitle("lambda/a = 1.2, Theta = 0.3: speed and field differences")
    p = outdir / "flow_crosscheck_maps.png"
    return save_figure(fig, p,
                       "Speed of the BEM flow in the paper's dense lattice (left); difference of "
                       "the finest FEM solve from BEM (middle) and of the default flow table from "
                       "direct BEM evaluation (right), normalised by the superficial velocity. Look for "
                       "differences without structure at the wall or in the gaps (largest "
                       "speed, top and bottom).")


def _work_precision(d: dict, outdir: Path) -> Figure:
    plt = pyplot()

    g = d["geometries"]["circle_1.2"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    bw = d["bem_work_precision"]
    a1.loglog([r["wall_s"] for r in bw], [max(r["drag_error"], 1e-16) for r in bw], "o-",
              label="BEM (N = 24 ... 256)")
    a1.loglog([r["wall_s"] for r in g["fem"]], [abs(r["drag"] / g["drag"] - 1) for r in g["fem"]],
              "s-", label="FEM (h = " + ", ".join(str(r["h"]) for r in g["fem"]) + ")")
    a1.set(xlabel="solve wall time (s)", ylabel="relative drag error", title="drag, lambda/a = 1.2")
    a2.loglog([r["wall_s"] for r in bw], [max(r["max"], 1e-16) for r in bw], "o-", label="BEM")
    a2.loglog([r["wall_s"] for r in g["fem"]], [r["max"] for r in g["fem"]], "s-", label="FEM")
    for interp, mk in (("bicubic-band", "^-"), ("bilinear", "v--")):
        rows = [r for r in g["table"] if r["interpolation"] == interp]
        a2.loglog([r["build_s"] for r in rows], [max(r["bulk"], r["near"], r["gap"]) for r in rows],
                  mk, label=f"table, {interp} (n = " + ", ".join(str(r["n"]) for r in rows) + ")")
    a2.set(xlabel="solve / table-build wall time (s)", ylabel="max velocity error / U",
           title="velocity (BEM 512 nodes as reference)")
    for a in (a1, a2):
        a.legend(fontsize=7)
        a.grid(True, which="both", alpha=0.3)
    p = outdir / "flow_crosscheck_work_precision.png"
    return save_figure(fig, p,
                       "Work-precision at lambda/a = 1.2: error versus wall time for BEM (boundary "
                       "nodes), FEM (mesh size) and the flow table (grid size x interpolation; "
                       "time = build time, lookups cost well under a microsecond each).")


def _table_grids(d: dict, outdir: Path) -> Figure:
    plt = pyplot()

    names = list(d["geometries"])
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.6), sharey=True,
                             sharex=True)
    for ax, name in zip(np.atleast_1d(axes), names):
        rows = d["geometries"][name]["table"]
        for interp, ls in (("bicubic-band", "-"), ("bilinear", "--")):
            rr = [r for r in rows if r["interpolation"] == interp]
            for region, mk in (("bulk", "o"), ("near", "s"), ("gap", "^")):
                ax.loglog([r["n"] for r in rr], [max(r[region], 1e-16) for r in rr], mk + ls,
                          label=f"{interp}, {region}", ms=4)
        ax.axhline(d["tolerances"]["table"], color="gray", lw=0.8, label="tolerance")
        ax.set(title=name, xlabel="grid intervals per quadrant side")
    np.atleast_1d(axes)[0].set_ylabel("max |u_table - u_BEM| / U")
    np.atleast_1d(axes)[0].legend(fontsize=6)
    p = outdir / "flow_crosscheck_table_error.png"
    return save_figure(fig, p,
                       "Table interpolation error against direct BEM in the bulk, within 0.02 a of "
                       "the pillar and in the narrowest gap; the grey line is the tolerance "
                       f"({d['tolerances']['table']:g}) checked at the default grid (only that "
                       "grid for the other geometries). The bicubic-band table (solid) must sit "
                       "below it; bilinear (dashed) is shown for contrast.")


def _close(d: dict, outdir: Path) -> Figure:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, g in d["geometries"].items():
        ax.loglog(d["plain_distances"], np.maximum(g["plain_trapezoid"], 1e-16), "o-",
                  label=name)
    close = d["tolerances"]["close"]
    ax.axhline(close, color="gray", lw=0.8, label=f"upsampled evaluation: < {close:g} (checked)")
    ax.set(xlabel="distance from the pillar wall (a)", ylabel="max velocity error / U",
           title="plain trapezoid evaluation, N = 256")
    ax.legend(fontsize=7)
    p = outdir / "flow_crosscheck_close_evaluation.png"
    return save_figure(fig, p,
                       "What plain trapezoid evaluation of the layer potential loses near the wall "
                       "(against the upsampled close evaluation used everywhere else): errors of order 1 "
                       "within 0.01 a, which is why every near-wall value is upsampled.")
