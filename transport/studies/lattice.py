"""The paper's lattice studies (Figs 4-9) and the numerical uncertainty of their headline
numbers: the scenes, the sweeps and the per-point analysis they share.

Every study runs filaments at or around the paper's point (physics.md section 5): ``L/a =
0.7``, ``l_p/L = 20``, ``mu_bar = 8e3``, ``lambda/a = 1.2`` (``eps = 0.455``), ``N = 32``, hard
contact (physics.md section 4a), each member started from the Gibbs measure restricted to the
fluid (centre of mass uniform over a cell). Choices stated once here:

- ``dt = DT_MU / mu_bar`` (``6.25e-7 tau`` at ``mu_bar = 8e3``) with the Heun flow term
  (``FLOW_TERM``, :func:`fiber.kernels.flow_heun`): the same flow strain per step at every
  ``mu_bar``, so a cell costs the same number of steps at every flow strength. The step is
  chosen by ``benchmarks/lattice_step.py``: at the paper's point Heun agrees with the ``dt ->
  0`` statistics up to 7.4e-7 tau, where the Euler flow term needs 1e-7 (at 2.5e-7, the
  studies' earlier step, Euler's contact-time fraction was 4 % low); the uncertainty study
  measures what halving it changes;
- run length in cells: ``t_end = cells lambda eps / mu_bar``, the time the mean interstitial
  flow (``u_inf / eps``) takes to cross ``cells`` lattice spacings (the paper: 700 cells;
  filaments lag or lead the fluid, the summary gives the cells they crossed);
- frames every ``SAVE_EVERY`` steps (``t_L / 35`` at ``L/a = 0.7``, ``t_L / 20`` at 0.4;
  ``t_L = L / u_inf``,
  fine enough for the encounter classifier of :mod:`transport.modes`), shapes every
  ``SHAPE_EVERY`` frames;
- the dispersion fit (:mod:`transport.observables`) starts no earlier than
  ``MIN_START_CELLS`` cell-crossing times of the mean flow (the filaments start from the
  equilibrium shape distribution, not the flowing one).

Runs live in content-addressed directories ``RUNS/<tag>-<hash>`` (:func:`sweep_dir`): studies
that share a sweep (Figs 4, 6, 7a, 8 and 9b share the angle sweep) share its runs when given
the same ``--runs`` root, and a killed study resumes where it stopped.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ELL, LP_OVER_L, MU_BAR, SPACING, NODES = 0.7, 20.0, 8e3, 1.2, 32
#: ``dt * mu_bar``: the step's flow strain scale (``dt = 6.25e-7 tau`` at ``mu_bar = 8e3``).
DT_MU = 5e-3
#: The studies' flow term (``[integrator] flow_term``).
FLOW_TERM = "heun"
#: Frames every ``SAVE_EVERY`` steps (2.5e-6 tau at ``mu_bar = 8e3``), shapes every
#: ``SHAPE_EVERY`` frames.
SAVE_EVERY, SHAPE_EVERY = 4, 20
THETAS = (0.0, math.pi / 8, math.pi / 6, math.pi / 4)
PAPER_THETA = math.pi / 6
#: Quick: 8 filaments over 240 cells. A fit window needs the run to outlast the transient by a
#: factor 16 (a window ``[t0, 4 t0]`` and the plateau test's candidates at ``2 t0`` and ``4 t0``);
#: the transient is set by the encounters, not the ensemble's size, so at a given cost the quick
#: run buys length before members (16 x 60: 15 of the 30 points of fig4-fig9b found no window;
#: 8 x 240, twice the cost: all 30; 16 x 240: 29, the 30th at 16 x 480; measured 2026-12-25).
#: Full: 150 filaments over 700 cells (the paper's), 25 per task: six tasks share two workers
#: evenly, and a task's 25 members on one thread take the member-batched contact loop
#: (:func:`fiber.batched.worth_batching`: at least 16 per batch; 1.29x at 32, measured in
#: ``benchmarks/filament_speed.py``).
SETTINGS = {
    True: {"members": 8, "cells": 240, "members_per_task": 4, "min_start_cells": 1.0},
    False: {"members": 150, "cells": 700, "members_per_task": 25, "min_start_cells": 10.0},
}
SEED = 2026


def porosity(spacing: float) -> float:
    """``eps = 1 - pi / (4 (lambda/a)^2)`` (physics.md section 1)."""
    return 1.0 - math.pi / (4.0 * spacing**2)


def cell_time(spacing: float, mu_bar: float) -> float:
    """Time (tau) the mean interstitial flow ``u_inf / eps`` takes to cross one spacing."""
    return spacing * porosity(spacing) / mu_bar


def scene_tables(quick: bool, theta: float = PAPER_THETA, mu_bar: float = MU_BAR,
                 spacing: float = SPACING, ell: float = ELL, nodes: int = NODES,
                 dt_factor: float = 1.0, table_grid: int = 256, rule: str = "hard",
                 members: int | None = None, cells: float | None = None,
                 flow_term: str = FLOW_TERM, flow_tolerance: float = 0.0,
                 lp_over_L: float = LP_OVER_L, physical: dict | None = None,
                 dt_mu_floor: float = 0.0, obstacles: dict | None = None) -> dict:
    """The TOML tables of one lattice scene (module docstring for the choices).

    ``physical``: a ``[physical]`` table (:mod:`fiber.physical`); it sets ``ell``, ``c``,
    ``lp_over_L`` and ``mu_bar`` (the values given for those are ignored) and the scene
    records both forms. ``dt_mu_floor``: the step is ``DT_MU / max(mu_bar, dt_mu_floor)``, so
    that in a weak flow it stays short against the bending relaxation (a length sweep at fixed
    flow reaches small ``mu_bar``); 0 keeps ``DT_MU / mu_bar``. ``obstacles``: the pillar's
    shape table (``shape`` and its parameters; default the circle of diameter ``a``)."""
    s = SETTINGS[quick]
    c = None
    if physical is not None:
        from fiber.physical import Physical

        groups = Physical.from_dict(physical).groups()
        ell, c = groups["filament"]["L_over_a"], groups["filament"]["c"]
        lp_over_L, mu_bar = groups["filament"]["lp_over_L"], groups["flow"]["mu_bar"]
    dt = DT_MU / max(mu_bar, dt_mu_floor) * dt_factor
    save = max(1, round(SAVE_EVERY / dt_factor))
    cells = s["cells"] if cells is None else cells
    frames = max(8, round(cells * cell_time(spacing, mu_bar) / (save * dt)))
    tables: dict[str, dict[str, Any]] = {
        "filament": {"L_over_a": ell, "lp_over_L": lp_over_L, "nodes": nodes,
                     "initial": "equilibrium"},
        "flow": {"kind": "lattice", "mu_bar": mu_bar, "theta": theta, "spacing": spacing,
                 "table_grid": table_grid},
        "integrator": {"dt": dt, "t_end": frames * save * dt, "save_every": save,
                       "shape_every": SHAPE_EVERY * save, "seed": SEED},
        "ensemble": {"size": members or s["members"]},
    }
    if physical is not None:
        tables["filament"]["c"] = c
        tables["physical"] = dict(physical)
    if rule != "hard" or obstacles is not None:
        tables["obstacles"] = {**(obstacles or {}), "spacing": spacing, "rule": rule}
    if flow_term != "euler":  # the scene default is euler
        tables["integrator"]["flow_term"] = flow_term
    if flow_tolerance:
        tables["integrator"]["flow_tolerance"] = flow_tolerance
    return tables


def sweep(quick: bool, grid: dict[str, tuple] | None = None, **fixed):
    """A :class:`transport.sweep.Sweep` over ``grid`` around :func:`scene_tables` ``(**fixed)``."""
    from transport.sweep import Sweep

    return Sweep(scene_tables(quick, **fixed), dict(grid or {}),
                 members_per_task=SETTINGS[quick]["members_per_task"])


def theta_sweep(quick: bool):
    """The paper's point over the flow angles :data:`THETAS` (Figs 4, 6, 7a, 8, 9b)."""
    return sweep(quick, {"flow.theta": THETAS}, theta=0.0)


def sweep_dir(root: Path, sw, tag: str) -> Path:
    """``root/<tag>-<hash>``: the directory of sweep ``sw``, named by its content."""
    key = hashlib.sha256(json.dumps(sw.manifest(), sort_keys=True).encode()).hexdigest()[:10]
    return Path(root) / f"{tag}-{key}"


@dataclass(frozen=True)
class Group:
    """A sweep of a study and where its runs go."""

    tag: str
    sweep: Any

    def dir(self, root: Path) -> Path:
        return sweep_dir(root, self.sweep, self.tag)

    def point_paths(self, root: Path, point: int) -> list[Path]:
        d = self.dir(root)
        return [t.path(d.resolve()) for t in self.sweep.chunks(point)]


def run_groups(groups: list, root: Path, workers: int | None, attrs: dict | None,
               progress: bool, allow_failed: bool = False,
               budgets: dict[str, float] | None = None,
               failures: list[str] | None = None) -> None:
    """Run the unfinished chunks of ``groups`` as one set of tasks: each a :class:`Group` (every
    point) or a ``(group, point)`` reference (that point only; a group named several times
    runs the union once). ``budgets``: tag -> a wall-clock budget per chunk
    (:func:`transport.sweep.run_chunk`)."""
    from transport.sweep import SweepRun, run_sweeps

    budgets = budgets or {}
    wanted: dict[Path, tuple[Group, set[int] | None]] = {}
    for item in groups:
        g, pts = (item, None) if isinstance(item, Group) else (item[0], {item[1]})
        key = g.dir(root)
        if key in wanted:
            prev = wanted[key][1]
            pts = None if prev is None or pts is None else prev | pts
        wanted[key] = (g, pts)
    run_sweeps([SweepRun(g.sweep, key, budgets.get(g.tag),
                         None if pts is None else frozenset(pts))
                for key, (g, pts) in wanted.items()], workers, progress=progress, attrs=attrs,
               allow_failed=allow_failed, failures=failures)


def analyse(paths: list[Path], scene, quick: bool, criteria=None) -> dict[str, Any]:
    """The headline figures of one point: mean velocity, ``D_max`` with its 95 % interval,
    mode fractions, cells crossed; and, under keys starting with ``_``, the dispersion fit, the
    encounter log, the frames and the track (the loaded run, for further analysis)."""
    from transport.modes import Criteria, classify, fractions, load_frames
    from transport.observables import fit_dispersion, load_track, mean_velocity

    track = load_track(paths)
    fl = scene.flow
    min_start = SETTINGS[quick]["min_start_cells"] * cell_time(fl.spacing, fl.mu_bar)
    try:
        fit = fit_dispersion(track, min_start=min_start)
        d_max, d_err, linear = fit.d_max, fit.d_max_stderr, fit.linear
    except ValueError as exc:  # too short a run for a window after min_start
        fit, d_max, d_err, linear = None, math.nan, math.nan, False
        note = str(exc)
    else:
        note = ""
    u, ue = mean_velocity(track)
    frames = load_frames(paths)
    log = classify(frames, criteria)
    fr = fractions(log, frames.members)
    per_uinf = 1.0 / fl.mu_bar              # a/tau -> u_inf
    return {"theta": fl.theta, "mu_bar": fl.mu_bar, "spacing": fl.spacing,
            "porosity": porosity(fl.spacing), "L_over_a": scene.filament.L_over_a,
            "nodes": scene.filament.nodes, "members": int(track.com.shape[0]),
            "duration": track.duration, "cells_traversed": track.cells_traversed(),
            "d_max": d_max, "d_max_ci95": 1.96 * d_err, "d_max_units": "a^2/tau",
            "d_max_a_uinf": d_max * per_uinf, "d_max_a_uinf_ci95": 1.96 * d_err * per_uinf,
            "fit_linear": linear, "fit_note": note,
            "fit_window": list(fit.window) if fit is not None else None,
            "mean_velocity": (u * per_uinf).tolist(),
            "mean_velocity_ci95": (1.96 * ue * per_uinf).tolist(),
            "mean_velocity_units": "u_inf", "modes": fr,
            "contact_time_fraction": float(np.mean(frames.gap
                                                   < (criteria or Criteria()).contact_gap)),
            "_fit": fit, "_log": log, "_frames": frames, "_track": track}


def public(point: dict[str, Any]) -> dict[str, Any]:
    """A point's figures without the arrays (keys starting with ``_``)."""
    return {k: v for k, v in point.items() if not k.startswith("_")}


__all__ = [
    "DT_MU",
    "ELL",
    "MU_BAR",
    "PAPER_THETA",
    "SETTINGS",
    "SPACING",
    "THETAS",
    "Group",
    "analyse",
    "cell_time",
    "porosity",
    "public",
    "run_groups",
    "scene_tables",
    "sweep",
    "sweep_dir",
    "theta_sweep",
]
