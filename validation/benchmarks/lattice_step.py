"""Step size and step cost in the lattice flow: which ``dt`` the statistics allow, and its price.

At two points, the paper's (``L/a = 0.7``, ``mu_bar = 8e3``) and the trapping point (``L/a =
1.7``, ``mu_bar = 4e3``), both at ``l_p/L = 20``, ``Theta = pi/6``, ``lambda/a = 1.2``, 32 nodes,
hard contact, Gibbs start (:func:`transport.studies.lattice.scene_tables`), an ensemble runs a
short window (``--quick``: 8 members x 10 cells, two steps and the paper's; default 64 x 40 cells) for each
flow term and step:

- ``euler``: the explicit flow term, fixed ``dt = f * 2e-3 / mu_bar`` for ``f`` in
  :data:`FACTORS` (``f = 1``: 2.5e-7 tau at ``mu_bar = 8e3``, the studies' step before this
  benchmark; a contact rejection still halves a member's step for a while);
- ``trapezoid``: the flow velocity averaged over the step's ends at the start's mobility
  (:func:`fiber.kernels.flow_correction`), the same steps;
- ``heun``: the flow term averaged over the step's ends with the mobility of each end
  (:func:`fiber.kernels.flow_heun`), the same steps;
- ``heun-adaptive``: ``heun`` with the step chosen from its error estimate
  (``[integrator] flow_tolerance``, :data:`TOLERANCES`, units of ``a``), at most
  :data:`ADAPTIVE_DT_MAX` times the unit step (``f = 1``).

Each run gives the mean velocity (``|U|``, ``u_inf``), ``D_max`` over the window's last two
thirds (``a u_inf``, from the ensemble covariance: :func:`window_d_max`), the trapping share
of encounter time, the gliding share of encounters and the contact-time fraction, with 95 %
intervals (over members). The reference is the ``dt -> 0`` extrapolation: the intercept of
the weighted straight line in ``dt`` (with noise every scheme is first order) through every
fixed-step run up to the unit step (``f = 1``), a decade of steps, so that the intercept is not
set by the scatter of the smallest steps alone. A setting *agrees* when every statistic lies
within the combined interval of it and the reference, familywise 95 % over the five
(Bonferroni: each at 99 %); the largest agreeing step of a scheme is the largest below which
every step agrees. Cost: core-seconds per filament per ``tau`` (run wall time x threads /
members / simulated time, numba threads as set; the runs of one invocation share the
machine's load), then the cost of each scheme at its largest agreeing step, the speed-up over
``euler`` there and over the paper's explicit setting (``euler`` at ``dt = 1e-7``, run beside
the others), and the projected wall time of the Fig 9b sweep (4 angles x 150 filaments x 700
cells on 2 cores) from the paper point's cost.

Runs are kept under ``OUT/runs`` (a killed benchmark resumes; finished runs are reused).
Writes ``OUT/result.json`` and ``OUT/lattice_step.png``. Usage:
``python benchmarks/lattice_step.py --out DIR [--quick]``.
"""
from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import numba
import numpy as np

from fiber import kernels as fk
from fiber.contact.geometry import node_gaps
from fiber.rng import fill_normals
from flow.field import velocity_at
from transport.figstyle import readable_log_ticks
from validation.benchmarks import parse_args, write_result

POINTS = {"paper": {"ell": 0.7, "mu_bar": 8e3}, "trapping": {"ell": 1.7, "mu_bar": 4e3}}
THETA = math.pi / 6
#: The benchmark's unit step is ``BASE_DT_MU / mu_bar`` (2.5e-7 tau at ``mu_bar = 8e3``: the
#: studies' step before the lattice-speed issue); settings are multiples of it.
BASE_DT_MU = 2e-3
#: Steps over ``BASE_DT_MU / mu_bar`` (two decades; ``--quick``, a smoke run of the pipeline:
#: two, beside the paper's step; the run at 0.3 took 60 % of the quick benchmark).
FACTORS = {False: (0.1, 0.3, 1.0, 3.0, 10.0), True: (1.0, 3.0)}
#: Flow tolerances of the adaptive runs (units of ``a``).
TOLERANCES = {False: (1e-4, 3e-4, 1e-3, 3e-3, 1e-2), True: (1e-3,)}
#: Fixed-step schemes (``[integrator] flow_term``).
FIXED = ("euler", "trapezoid", "heun")
#: Largest step of the adaptive runs, over the unit step.
ADAPTIVE_DT_MAX = 10.0
#: The reference line is fitted through the fixed-step runs up to this step over the
#: studies' (one decade of steps, both flow terms).
DT_FIT = 1.0
#: The paper's explicit step (tau).
DT_PAPER = 1e-7
SETTINGS = {True: {"members": 8, "cells": 10}, False: {"members": 64, "cells": 40}}
FIG9B_MEMBER_CELLS = 4 * 150 * 700
CORES = 2
#: A setting agrees when every statistic is within this many combined 95 % half-widths of
#: the reference: Bonferroni over the five statistics (familywise 95 %: z = 2.576 / 1.96).
Z_FAMILY = 2.576 / 1.96
STATS = ("speed", "d_max", "trapping", "gliding", "contact")
LABELS = {"speed": "|U| [u_inf]", "d_max": "D_max [a u_inf]",
          "trapping": "trapping, time share", "gliding": "gliding, count share",
          "contact": "contact-time fraction"}


def _tables(point: str, quick: bool, scheme: str, value: float) -> dict:
    from transport.studies.lattice import DT_MU, scene_tables

    s = SETTINGS[quick]
    kw = dict(POINTS[point], theta=THETA, members=s["members"], cells=s["cells"])
    unit = BASE_DT_MU / DT_MU  # the same scenes whatever step the studies take
    if scheme == "heun-adaptive":
        return scene_tables(True, dt_factor=ADAPTIVE_DT_MAX * unit, flow_term="heun",
                            flow_tolerance=value, **kw)
    return scene_tables(True, dt_factor=value * unit, flow_term=scheme, **kw)


def _warm(scene) -> None:
    """Load (or compile) the scene's kernels, so the timed run excludes it."""
    from fiber.initial import initial_states
    from fiber.run import stepper_for

    stepper_for(scene).advance(initial_states(scene)[:1], np.arange(1), 0, 1)


def window_d_max(com: np.ndarray, time_: np.ndarray, boot: int = 400,
                 seed: int = 0) -> tuple[float, float]:
    """``D_max`` of the window's last two thirds from the ensemble's centre-of-mass covariance,
    ``(C(t_end) - C(t_1)) / (2 (t_end - t_1))`` (largest eigenvalue), with the 95 % half-width
    of a bootstrap over members. Short windows leave the time-averaged fit of
    :func:`transport.observables.fit_dispersion` no plateau to test; this needs none."""
    i1 = len(time_) // 3
    d = com[:, -1] - com[:, i1]                      # (M, 2) displacement over the window

    def dmax(x):
        c = np.cov(x.T)
        return float(np.linalg.eigvalsh(c)[-1]) / (2 * (time_[-1] - time_[i1]))

    rng = np.random.default_rng(seed)
    m = len(d)
    b = [dmax(d[rng.integers(0, m, m)]) for _ in range(boot)]
    return dmax(d), float(0.5 * (np.percentile(b, 97.5) - np.percentile(b, 2.5)))


def _run(point: str, quick: bool, scheme: str, value: float, runs: Path) -> dict:
    """Run (or reuse) one setting; its statistics with 95 % half-widths and its cost."""
    import h5netcdf

    from fiber.output import run_to_file
    from fiber.run import scene_from_dict
    from transport.modes import Criteria
    from transport.studies.lattice import analyse

    scene = scene_from_dict(_tables(point, quick, scheme, value))
    path = runs / f"{point}-{scheme}-{value:g}.h5"
    side = path.with_suffix(".json")
    if not side.exists():
        _warm(scene)
        t0 = time.perf_counter()
        run_to_file(scene, path, resume=path.exists())
        wall = time.perf_counter() - t0
        side.write_text(json.dumps({"wall_s": wall, "threads": numba.get_num_threads()}))
    cost = json.loads(side.read_text())
    a = analyse([path], scene, True)
    fr, gl, frames = a["modes"]["trapping"], a["modes"]["gliding"], a["_frames"]
    u, ue = np.array(a["mean_velocity"]), np.array(a["mean_velocity_ci95"])
    speed = float(np.hypot(*u))
    speed_ci = float(np.hypot(*(u * ue)) / speed) if speed > 0 else math.nan
    per_member = np.mean(frames.gap < Criteria().contact_gap, axis=1)
    mc = len(per_member)
    d_max, d_ci = window_d_max(frames.com, frames.time)
    with h5netcdf.File(path, "r") as f:  # written and closed by this process
        mean_dt = float(f.attrs.get("contact_mean_accepted_dt", math.nan))
        rej = float(f.attrs.get("contact_rejection_rate", math.nan))
    t_sim = scene.integrator.n_steps * scene.integrator.dt
    return {
        "point": point, "scheme": scheme, "setting": value,
        "dt_max_tau": scene.integrator.dt, "mean_dt_tau": mean_dt, "rejection_rate": rej,
        "members": int(a["members"]), "cells_traversed": float(np.mean(a["cells_traversed"])),
        "speed": speed, "speed_ci95": speed_ci,
        "d_max": d_max / scene.flow.mu_bar, "d_max_ci95": d_ci / scene.flow.mu_bar,
        "trapping": fr["time_fraction"],
        "trapping_ci95": 0.5 * (fr["time_ci95"][1] - fr["time_ci95"][0]),
        "gliding": gl["fraction"], "gliding_ci95": 0.5 * (gl["ci95"][1] - gl["ci95"][0]),
        "contact": float(per_member.mean()),
        "contact_ci95": (1.96 * float(per_member.std(ddof=1) / math.sqrt(mc)) if mc > 1
                         else math.nan),
        "wall_s": cost["wall_s"], "threads": cost["threads"],
        "s_per_filament_tau": cost["wall_s"] * cost["threads"] / (a["members"] * t_sim),
    }


def reference(rows: list[dict], stat: str, dt_fit: float) -> tuple[float, float]:
    """``dt -> 0`` value of ``stat`` and its 95 % half-width: the weighted straight line in
    ``dt`` through the fixed-step runs (:data:`FIXED`; with noise all are first order) with
    ``dt <= dt_fit``."""
    pts = [r for r in rows if r["scheme"] in FIXED and r["dt_max_tau"] <= dt_fit * (1 + 1e-9)]
    x = np.array([r["dt_max_tau"] for r in pts])
    y = np.array([r[stat] for r in pts])
    s = np.array([r[stat + "_ci95"] for r in pts]) / 1.96
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(s))):
        return math.nan, math.nan
    if not np.any(s > 0):  # e.g. no trapping in any run: nothing to extrapolate
        return float(np.mean(y)), 0.0
    s = np.maximum(s, 1e-3 * s.max())
    w = 1.0 / s**2
    A = np.column_stack([np.ones_like(x), x])
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    coef = cov @ (A.T @ (w * y))
    return float(coef[0]), float(1.96 * math.sqrt(cov[0, 0]))


def agreement(rows: list[dict], dt_fit: float) -> dict[str, tuple[float, float]]:
    """Mark each row's agreement with the reference; returns the references."""
    refs = {stat: reference(rows, stat, dt_fit) for stat in STATS}
    for r in rows:
        ok = True
        for stat, (v, h) in refs.items():
            if not math.isfinite(v):  # not resolved by the reference runs: not judged
                r[stat + "_z"] = math.nan
                continue
            band = math.hypot(r[stat + "_ci95"], h)
            diff = abs(r[stat] - v)
            z = diff / band if band > 0 else (0.0 if diff == 0 else math.inf)
            r[stat + "_z"] = z
            ok = ok and bool(z <= Z_FAMILY)
        r["agrees"] = ok
    return refs


def largest_agreeing(rows: list[dict], scheme: str) -> dict | None:
    """The row of ``scheme`` with the largest (mean) step below which every step agrees."""
    key = "dt_max_tau" if scheme in FIXED else "mean_dt_tau"
    best = None
    for r in sorted((r for r in rows if r["scheme"] == scheme), key=lambda r: r[key]):
        if not r["agrees"]:
            break
        best = r
    return best


@numba.njit(cache=True)
def _t_normals(key, z, reps):
    for k in range(reps):
        fill_normals(key, np.uint64(k), z)


@numba.njit(cache=True)
def _t_step(q, z, par, flags, fkind, data, reps):
    ns = q.shape[0] - 2
    nr = 3 * (ns + 1) - 1
    w = np.zeros((fk.N_WORK_ROWS, ns + 2))
    ab = np.zeros((nr, 2 * fk.BAND + 1))
    rhs, gw, rate, qq = np.zeros(nr), np.zeros((4, q.shape[0])), np.zeros(q.shape[0]), q.copy()
    for _ in range(reps):
        qq[:] = q
        fk.step(qq, z, par, flags, fkind, data, w, ab, rhs, gw, rate)
    return qq


@numba.njit(cache=True)
def _t_lookup(x, fkind, data, reps):
    s = 0.0
    for _ in range(reps):
        for i in range(x.shape[0]):
            s += velocity_at(fkind, data, x[i, 0], x[i, 1])[0]
    return s


@numba.njit(cache=True)
def _t_gaps(x, okind, op, sp, reach, reps):
    n = x.shape[0]
    g, p, s = np.empty(n), np.empty((n, 2)), 0.0
    for _ in range(reps):
        s += node_gaps(okind, op, sp, reach, x, g, p)
    return s


def profile(reps: int, repeat: int = 5) -> list[dict]:
    """Microseconds (best of ``repeat``, one thread) of the parts of one step at the paper's
    point, from a flowing state: normals, the free step (bending, tension, noise, drift), the
    flow lookups, the step with flow (Euler, trapezoid), the gaps of the nodes, and the whole
    contact loop's accepted step (hard contact; per nominal step)."""
    from fiber.contact.geometry import node_positions
    from fiber.initial import initial_states
    from fiber.rng import stream_key
    from fiber.run import scene_from_dict, stepper_for

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    out = []
    for term in FIXED:
        scene = scene_from_dict(_tables("paper", True, term, 1.0))
        st = stepper_for(scene)
        q0 = initial_states(scene)[:1]
        st.advance(q0, np.arange(1), 0, 4000)          # into the flow, kernels loaded
        q = q0[0].copy()
        z = np.zeros(3 * scene.filament.nodes - 1)
        key = np.uint64(stream_key(1, 0))
        _t_normals(key, z, 1)
        x = np.empty((len(q) - 1, 2))
        node_positions(q, st.par[1], x)

        def best(f, *a):
            f(*a[:-1], 2)
            t = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                f(*a)
                t.append(time.perf_counter() - t0)
            return min(t) / a[-1] * 1e6

        free = st.flags.copy()
        free[0] = 0
        parts = {"normals (3N - 1)": best(_t_normals, key, z, reps)}
        if term == "euler":
            parts["step without flow (bending, tension, noise, Ito drift)"] = best(
                _t_step, q, z, st.par, free, st.fkind, st.data, reps)
            parts["flow lookups (N nodes)"] = best(_t_lookup, x, st.fkind, st.data, reps)
            parts["gaps of the nodes"] = best(_t_gaps, x, st.okind, st.oparams, st.periods,
                                              st.reach, reps)
        parts[f"step with flow ({term})"] = best(_t_step, q, z, st.par, st.flags, st.fkind,
                                                 st.data, reps)
        n = 4 * reps
        t0 = time.perf_counter()
        st.advance(q0, np.arange(1), 4000, n)
        parts[f"contact loop, per nominal step ({term})"] = (time.perf_counter() - t0) / n * 1e6
        for k, v in parts.items():
            out.append({"case": "step profile", "part": k, "us": v, "nodes": 32,
                        "threads": 1})
    numba.set_num_threads(threads)
    return out


def _plot(rows, refs, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(POINTS), len(STATS), figsize=(16, 6.2), squeeze=False)
    style = {"euler": ("C0", "o"), "trapezoid": ("C1", "s"), "heun": ("C3", "D"),
             "heun-adaptive": ("C2", "^")}
    for i, point in enumerate(POINTS):
        for j, stat in enumerate(STATS):
            ax = axes[i, j]
            v, h = refs[point][stat]
            if math.isfinite(v):
                ax.axhspan(v - h, v + h, color="0.85", label="dt -> 0 (95 %)")
                ax.axhline(v, color="0.4", lw=1)
            for scheme, (c, m) in style.items():
                rs = [r for r in rows if r["point"] == point and r["scheme"] == scheme]
                key = "dt_max_tau" if scheme in FIXED else "mean_dt_tau"
                x = np.array([r[key] for r in rs])
                order = np.argsort(x)
                ax.errorbar(x[order], np.array([r[stat] for r in rs])[order],
                            yerr=np.array([r[stat + "_ci95"] for r in rs])[order], color=c,
                            marker=m, ms=4, capsize=2, lw=1,
                            label=scheme + ("" if scheme in FIXED else " (mean dt)"))
            ax.set_xscale("log")
            ax.set_title(f"{point}: {LABELS[stat]}", fontsize=9)
            if i == len(POINTS) - 1:
                ax.set_xlabel("dt [tau]")
    axes[0, 0].legend(fontsize=7)
    readable_log_ticks(fig)
    fig.tight_layout()
    path = out / "lattice_step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    from validation.registry import Figure

    args = parse_args(__doc__, "lattice_step", argv, repeat=False)
    runs = args.out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows, refs, summary = [], {}, []
    for point in POINTS:
        fs, ts = FACTORS[args.quick], TOLERANCES[args.quick]
        f_paper = DT_PAPER * POINTS[point]["mu_bar"] / BASE_DT_MU
        settings = ([("euler", f) for f in sorted({*fs, f_paper})]
                    + [("trapezoid", f) for f in fs] + [("heun", f) for f in fs]
                    + [("heun-adaptive", t) for t in ts])
        pr = []
        for scheme, value in settings:
            r = _run(point, args.quick, scheme, value, runs)
            pr.append(r)
            print(f"{point:9s} {scheme:9s} {value:8.3g}: dt {r['mean_dt_tau']:.3g} |U| "
                  f"{r['speed']:.3f}±{r['speed_ci95']:.3f} D {r['d_max']:.3f}±"
                  f"{r['d_max_ci95']:.3f} trap {r['trapping']:.3f}±{r['trapping_ci95']:.3f} "
                  f"glide {r['gliding']:.3f}±{r['gliding_ci95']:.3f} "
                  f"contact {r['contact']:.3f}±{r['contact_ci95']:.3f} "
                  f"{r['s_per_filament_tau']:.1f} s/fil/tau", flush=True)
        refs[point] = agreement(pr, DT_FIT * BASE_DT_MU / POINTS[point]["mu_bar"])
        rows += pr
        base = largest_agreeing(pr, "euler")
        paper_cost = next(r for r in pr if r["scheme"] == "euler"
                          and r["setting"] == f_paper)["s_per_filament_tau"]
        for scheme in (*FIXED, "heun-adaptive"):
            best = largest_agreeing(pr, scheme)
            row = {"point": point, "scheme": scheme, "case": "largest agreeing step"}
            if best is None:
                row.update(agrees=False)
            else:
                cost = best["s_per_filament_tau"]
                row.update(agrees=True, setting=best["setting"], dt_max_tau=best["dt_max_tau"],
                           mean_dt_tau=best["mean_dt_tau"], s_per_filament_tau=cost,
                           speedup_over_euler=(base["s_per_filament_tau"] / cost
                                               if base else math.nan),
                           speedup_over_paper_dt=paper_cost / cost,
                           paper_dt_s_per_filament_tau=paper_cost)
                if point == "paper":
                    cell = 1.2 * (1 - math.pi / (4 * 1.2**2)) / POINTS[point]["mu_bar"]
                    row["fig9b_projected_min_on_2_cores"] = (
                        FIG9B_MEMBER_CELLS * cell * cost / CORES / 60)
            summary.append(row)
    prof = profile(2000 if args.quick else 20000)
    for s in summary + prof:
        print(json.dumps(s))
    fig = _plot(rows, refs, args.out)
    # the report's table: one row per point and scheme, the same columns; every run, the
    # references and the profile go to OUT/details.json (the figure shows the runs)
    cols = ("point", "scheme", "agrees", "dt_max_tau", "mean_dt_tau", "s_per_filament_tau",
            "speedup_over_euler", "speedup_over_paper_dt", "fig9b_projected_min_on_2_cores")
    table = [{c: s.get(c, math.nan if c not in ("point", "scheme") else s[c]) for c in cols}
             for s in summary]
    details = {"runs": rows, "references": {p: {k: {"value": v, "ci95": h}
                                                for k, (v, h) in ref.items()}
                                            for p, ref in refs.items()},
               "profile": prof, "settings": SETTINGS[args.quick]}
    (args.out / "details.json").write_text(json.dumps(details, indent=1, default=float) + "\n")
    profile_text = "; ".join(f"{p['part']} {p['us']:.1f}" for p in prof)
    doc = re.sub(r":\w+:`([^`]+)`", r"\1", __doc__.split("\n\n")[1].replace("\n", " "))
    doc = doc.replace("``", "")
    write_result(
        args.out, "Benchmark: lattice step size and step cost (dt accuracy)",
        doc + f" This run: {SETTINGS[args.quick]['members']} filaments x "
        f"{SETTINGS[args.quick]['cells']} cells per setting"
        + (" (quick: a smoke run of the pipeline; 8 filaments resolve no dt effect, the "
           "README has the measured table)" if args.quick else "")
        + ". Table: per point and scheme, the largest step below which every step agrees "
        "(NaN: none agrees), its cost (core-seconds per filament per tau) and speed-ups; every "
        "run and the references are in details.json. Step profile at the paper's point (us, "
        f"one core, N = 32): {profile_text}.",
        table, [Figure(fig, "Statistics of the short window against the step (mean step for the "
                             "adaptive runs), with 95 % intervals; grey: the dt -> 0 "
                             "extrapolation (fixed-step runs up to the unit step). Look for the "
                             "step where a scheme leaves the grey band.")])


if __name__ == "__main__":
    main()
