"""Study ``tracer-dispersion``: point tracers in the paper's lattice (``lambda/a = 1.2``), the
mean velocity and the largest dispersion coefficient ``D_max`` versus the flow angle Theta, at
fixed Peclet numbers, with 95 % confidence intervals (bootstrap over members).

The reference point of every filament study: a tracer has no length, so whatever the filaments
of Figs 9-10 add to ``D_max(Theta)`` is their own. Quick: Pe = 10 at four angles, 64 tracers
over 30 ``a^2/D0``; full: Pe = 1 and 10 at seven angles, 256 tracers over 60 ``a^2/D0``. The fit
window starts no earlier than the cell diffusion time ``S^2/D0 = 1.44`` (at Pe = 1 the MSD bends
until then). Runs go through the sweep (:mod:`transport.sweep`, resumable, dask).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..figstyle import readable_log_ticks
from . import Study, register

NAME = "tracer-dispersion"
SPACING = 1.2
#: Earliest start of the fit window: the cell's diffusion time S^2 / D0.
MIN_START = SPACING**2
SETTINGS = {
    True: {"theta": [0.0, math.pi / 12, math.pi / 6, math.pi / 4], "peclet": [10.0],
           "members": 64, "t_end": 30.0},
    False: {"theta": [k * math.pi / 24 for k in range(7)], "peclet": [1.0, 10.0],
            "members": 256, "t_end": 60.0},
}


def sweep(quick: bool):
    from transport.sweep import Sweep

    s = SETTINGS[quick]
    base = {"tracer": {"peclet": 10.0, "initial": "uniform"},
            "flow": {"kind": "lattice", "spacing": SPACING, "theta": 0.0},
            "integrator": {"dt": 2.5e-4, "t_end": s["t_end"], "save_every": 40, "seed": 1},
            "ensemble": {"size": s["members"]}}
    return Sweep(base, {"flow.theta": tuple(s["theta"]), "tracer.peclet": tuple(s["peclet"])},
                 members_per_task=16)


def scenes(quick: bool) -> list:
    return list(sweep(quick).scenes)


def run(out: Path, quick: bool, workers: int | None = None, attrs: dict | None = None,
        progress: bool = True, runs: Path | None = None) -> dict[str, Any]:
    from transport.sweep import collect, run_sweep

    from .lattice import sweep_dir

    sw = sweep(quick)
    where = sweep_dir(runs, sw, "tracers") if runs else out / "runs"
    run_sweep(sw, where, workers, progress=progress, attrs=attrs)
    ds = collect(sw, where, min_start=MIN_START)
    data = out / "tracer_dispersion.nc"
    ds.to_netcdf(data, engine="h5netcdf")
    points = []
    for th in ds["flow.theta"].values:
        for pe in ds["tracer.peclet"].values:
            p = ds.sel({"flow.theta": th, "tracer.peclet": pe})
            points.append({"theta": float(th), "peclet": float(pe),
                           "d_max": float(p.d_max), "d_max_ci95": 1.96 * float(p.d_max_stderr),
                           "mean_velocity": p.mean_velocity.values.tolist(),
                           "mean_velocity_ci95": (1.96 * p.mean_velocity_stderr.values).tolist(),
                           "linear": bool(p.linear), "members": int(p.members)})
    figure = plot(ds, out / "tracer_dispersion.png")
    return {"study": NAME, "quick": quick, "data": data.name, "figures": [figure.name],
            "units": {"length": "a", "time": "a^2/D0"}, "min_start": MIN_START,
            "points": points}


def plot(ds, path: Path) -> Path:
    """D_max(Theta) per Pe with 95 % CIs, and the angle between the flow and the tracers' mean
    velocity (zero for point tracers: their stationary density is uniform over the fluid, so
    they move with the mean fluid velocity)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    deg = np.degrees(ds["flow.theta"].values)
    for k, pe in enumerate(ds["tracer.peclet"].values):
        p = ds.sel({"tracer.peclet": pe})
        d, e = p.d_max.values, 1.96 * p.d_max_stderr.values
        a.errorbar(deg, d, e, marker="o", capsize=3, color=f"C{k}", label=f"Pe = {pe:g}")
        u, su = p.mean_velocity.values, p.mean_velocity_stderr.values
        lag = np.degrees(ds["flow.theta"].values - np.arctan2(u[:, 1], u[:, 0]))
        # standard error of the angle of U (components' errors, first order)
        s_lag = np.degrees(np.hypot(u[:, 0] * su[:, 1], u[:, 1] * su[:, 0])
                           / np.sum(u**2, axis=1))
        b.errorbar(deg, lag, 1.96 * s_lag, marker="o", capsize=3, color=f"C{k}",
                   label=f"Pe = {pe:g}")
    a.set_xlabel("flow angle Theta [deg]")
    a.set_ylabel(r"$D_{max}$ [$D_0$]")
    a.set_title(r"largest dispersion coefficient, 95 % CI")
    b.axhline(0.0, color="0.5", lw=0.8)
    b.set_xlabel("flow angle Theta [deg]")
    b.set_ylabel("Theta - angle of U [deg]")
    b.set_title("mean velocity along the flow (0 expected), 95 % CI")
    for ax in (a, b):
        ax.legend()
    readable_log_ticks(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


register(Study(NAME, "Point tracers: D_max and mean velocity versus flow angle",
               __doc__.split("\n\n")[0], scenes, run))
