"""Validation ``transport``: the transport pipeline on Brownian point tracers, where exact
answers exist (physics.md section 6, references.md section 2).

- **Pure diffusion** among reflecting circular pillars: ``D_eff / D_0 = sigma* / eps`` (the
  references.md table) at ``c = 0.1, 0.2, 0.4, 0.6`` (quick: 0.1 and 0.6) within the
  family-wise tolerance ``z se + b`` (:mod:`validation.error_model`; ``se`` bootstrap over
  members, ``b = K dt`` the reflection's measured bias, :data:`BIAS_K`), the 95 % CI
  half-width below 0.5 % (quick 1 %), and the fit window's plateau and linearity tests passed.
  ``D_eff`` is the mean of ``D_xx`` and ``D_yy`` from the time-averaged MSD on the automatic
  window. The step is chosen per ``c`` so that the measured bias of the reflection scheme is a
  fraction of the tolerance (the bias grows with the wall area per fluid area: measured +2.1 %
  at ``c = 0.1, dt = 1e-2`` and +2.6 % at ``c = 0.6, dt = 1e-3``).
- **Observed order of the bias in** ``dt`` at ``c = 0.6`` (three steps a factor 2 apart,
  bias against the exact value): reflection of the overshoot has weak order 1 (Bossy, Gobet &
  Talay 2004), within 0.25; full mode also the projection onto the wall, order 1/2 (Asmussen,
  Glynn & Pitman 1995), within 0.15.
- **Mean velocity with flow** (the tabulated BEM flow at ``lambda/a = 1.2``): the uniform
  density is stationary, so ``U = Pe e_Theta / eps`` exactly; along and across the flow within
  ``z se + b`` at ``Pe = 10, 100`` and ``Theta = 0, pi/6``. The standard errors project each
  member's velocity first (:func:`transport.observables.velocity_components`: the covariance of
  its components is in them). ``b`` is the reflection's bias measured by
  :mod:`validation.transport_bias` (:data:`VELOCITY_BIAS`; full mode measures it again). A
  standard error below 1 % of ``|U|`` keeps the comparison's teeth.
- **Dispersion with flow** against Brenner's cell problem (:mod:`transport.cell_problem`,
  finite elements on the suite's periodic mesh with the FEM Stokes flow: independent of every
  trajectory and of the BEM table): ``D_xx, D_yy, D_xy`` at ``Pe = 1, 10`` (full: also 100) and
  ``Theta = 0, pi/6`` within ``z se + b`` (``b``: the reflection's bias of the dispersion,
  :data:`DISPERSION_BIAS`), with the relative CI half-width of ``D_max`` below 8 % and the fit
  window's tests passed; the cell problem's own convergence in ``h`` (observed order, fourth
  for P2) and its ``Pe = 0`` limit against the references.md table.
- **The filament pipeline on a known case**: a Brownian filament among the pillars without
  flow (hard contact, Gibbs start) has a short-time COM diffusivity equal to the free
  filament's, ``kT tr(C J R^-1 J^T C^T) / 2`` from the mobility of the discrete model, within
  the family-wise tolerance.
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from fiber.output import run_to_file
from fiber.run import scene_from_dict
from flow.lattice import Lattice
from transport import cell_problem as cp
from transport.observables import (
    Track,
    fit_dispersion,
    load_track,
    mean_velocity,
    velocity_components,
)

from . import seeds
from .check import compare
from .error_model import Z, stat_compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register
from .transport_bias import (
    FLOW_SPACING,
    SEED,
    THETAS,
    VELOCITY_PE,
    VELOCITY_RUNS,
    case_sequence,
    tracer_scene,
)

#: references.md section 2: ``D_eff / D_0`` of point tracers among insulating cylinders.
D_EFF_TABLE = {0.1: 0.9090852922, 0.2: 0.8331633472, 0.4: 0.7089187111, 0.6: 0.5757948642}
SRC_DEFF = "references.md s2: sigma*/eps (Rayleigh with Perrins, McKenzie & McPhedran 1979)"
#: CI half-width bound of D_eff: the acceptance's 0.5 % in full mode; quick mode runs a third
#: of the samples and asserts the resolution it has (1 %).
DEFF_CI_TOL = {False: 0.005, True: 0.01}
#: Measured bias of the reflection scheme, D_eff(dt)/D_eff - 1 = K dt (order 1): K = 2.1, 4,
#: 10, 21 at c = 0.1, 0.2, 0.4, 0.6 (256 members; validation order check and the scans in the
#: issue notes). Steps are chosen for K dt = 0.25 %, a quarter of the tolerance (at 0.5 % a
#: quick run came within 0.02 % of it at c = 0.6); run sizes (members, duration) for a 95 % CI
#: half-width of 0.5 % (full; quick: a third of the duration).
BIAS_K = {0.1: 2.1, 0.2: 4.0, 0.4: 10.0, 0.6: 21.0}
DIFFUSION_RUNS = {0.1: (1.2e-3, 256, 2700.0), 0.2: (6e-4, 256, 2200.0),
                  0.4: (2.5e-4, 256, 1280.0), 0.6: (1.2e-4, 256, 920.0)}
#: The fit window of pure diffusion starts at five relaxation times of the slowest cell mode,
#: 5 S^2 / (4 pi^2 D0), at the earliest: MSD/2t falls from D0 to D_eff, and in a third of these
#: runs the plateau test alone accepted windows from 1.6 relaxation times on, 1.2 % high at
#: c = 0.1 and 0.6 (z = 2, measured).
DIFFUSION_RELAXATIONS = 5.0
ORDER_C, ORDER_DTS, ORDER_RUN = 0.6, (4e-3, 2e-3, 1e-3), (256, 400.0)
ORDER_TOL = {"reflection": (1.0, 0.25), "projection": (0.5, 0.15)}
#: Flow cases at lambda/a = 1.2 (Heun drift). Mean velocity runs: the reflection's O(dt) bias
#: at dt = 2.5e-4 is -0.22 % of U (Pe = 10, Theta = 0; -0.51 % at 1e-3, -2.1 % at 4e-3: 512
#: members x 100, measured), below one standard error of these runs. Dispersion runs: the
#: fit window starts at the cell's diffusion time S^2/D0 at the earliest (MIN_START: at
#: Pe = 1, Theta = 0, MSD/2t still rises between 0.1 and 6 a^2/D0, and 128 x 32 runs cannot
#: see it, measured); quick mode steps at 1e-3 (bias of D_yy +2 %, under one standard error
#: of its runs), full at 2.5e-4. (dt, members, duration) per Pe.
MIN_START = FLOW_SPACING**2
DISPERSION_PE_QUICK, DISPERSION_PE_FULL = (1.0, 10.0), (1.0, 10.0, 100.0)
DISPERSION_RUNS = {True: {1.0: (1e-3, 128, 128.0), 10.0: (1e-3, 128, 128.0)},
                   False: {1.0: (2.5e-4, 256, 128.0), 10.0: (2.5e-4, 256, 128.0),
                           100.0: (2.5e-5, 512, 64.0)}}
VELOCITY_PRECISION, DMAX_CI_TOL = 0.01, 0.08
#: Bias bounds of the mean velocity (along, across), relative to |U|, per case (Pe, Theta
#: tag), quick and full mode alike: :mod:`validation.transport_bias` at dt, dt/2, dt/4, dt/8
#: over 8 seeds of the quick run each (``python -m validation.transport_bias``, 2026-12-25, 60
#: min on one core), ``|k dt| + 2 se(k) dt`` with ``k`` the paired slope (each seed's
#: differences against the step at dt: the steps rerun the same seeds, so their common offset
#: cancels; the fit through the origin of the pooled means of 2026-12-24 took it for part of
#: the slope). Measured bias at dt (% of U), along / across: Pe 10, 0: -0.315 +- 0.12 / +0.015
#: +- 0.024; Pe 10, pi/6: -0.065 +- 0.064 / +0.040 +- 0.067; Pe 100, 0: -0.015 +- 0.14 / +0.009
#: +- 0.006; Pe 100, pi/6: -0.052 +- 0.043 / -0.042 +- 0.045. Resolved beyond 2 se: Pe 10, 0
#: along only (2.6 se; the earlier 512 x 100 runs gave -0.22 %), which is also its bias
#: estimate (:data:`VELOCITY_BIAS_ESTIMATE`). Spread of the per-seed z at dt, bias removed:
#: 1.01, 0.62, 0.56, 1.09, 0.65, 0.85, 0.93, 1.14 (each +- 0.27): the standard errors are
#: right. Full mode steps at the same dt and measures the sequence again
#: (:func:`velocity_bias_checks`).
VELOCITY_BIAS = {(10.0, "0"): (0.0055, 0.00063), (10.0, "pi6"): (0.0019, 0.0017),
                 (100.0, "0"): (0.0029, 0.00021), (100.0, "pi6"): (0.0014, 0.0013)}
#: The measured bias where resolved (relative to |U|, signed; 0 elsewhere).
VELOCITY_BIAS_ESTIMATE = {(10.0, "0"): (-0.00315, 0.0)}
VELOCITY_BIAS_SOURCE = ("reflection's O(dt) bias, measured at dt, dt/2, dt/4, dt/8 over 8 seeds "
                        "(validation.transport_bias; paired slope, |k dt| + 2 se)")
#: Bias bound of the dispersion components relative to max D_ii, by dt: +2 % of D_yy at
#: dt = 1e-3 (measured, Pe = 1 and 10, see the run constants above), first order in dt.
DISPERSION_BIAS = {1e-3: 0.02, 2.5e-4: 0.005, 2.5e-5: 0.0005}
DISPERSION_BIAS_SOURCE = ("reflection's O(dt) bias: +2 % of D_yy at dt = 1e-3 (measured), "
                          "scaled linearly in dt")
#: Cell problem: the h of the compared values and the convergence sequence.
CELL_H = {True: 0.07, False: 0.05}
#: Mesh sizes of the order fit, against h = 0.025 (quick) or 0.02 (full); measured 4.41.
CELL_ORDER_HS = (0.1, 0.07, 0.05)
CELL_ORDER, CELL_ORDER_TOL = 4.0, 0.5
SRC_CELL = "Brenner cell problem, periodic P2 FEM on the FEM Stokes flow (transport.cell_problem)"
#: Filament pipeline check: a Brownian filament among pillars without flow (hard contact),
#: COM increments over one step against ``kT`` times the free filament's COM mobility
#: (:func:`fiber.reference.com_mobility_reference`) averaged over the same states.
FILAMENT = {"L_over_a": 0.7, "lp_over_L": 20.0, "nodes": 16, "initial": "equilibrium"}
FILAMENT_RUN = {True: (1e-6, 2048, 400), False: (1e-6, 4096, 400)}  # dt (tau), members, steps
#: Lags (steps) of the fitted short-time slope. Not one step: grid-scale modes that relax
#: within a step are redrawn by the implicit step each time (fiber.integrate) and add a
#: constant to the MSD at every lag; their coupling to the COM made the one-step MSD / 2 dt
#: 1.1-1.6 % high (z = 4.5-6.3, 512 members x 400 steps, three seeds: measured).
FILAMENT_LAGS = (5, 40)
#: The reference averages the mobility over 21 frames of every 8th member (its standard
#: error, from the spread of the member means, enters the tolerance in quadrature): each
#: state costs about 1 ms in NumPy, and all 2048 members took 30 s for a reference whose
#: spread is far below the measured value's (measured, quick).
REF_MEMBER_STRIDE = 8


def _spacing(c: float) -> float:
    return math.sqrt(math.pi / (4 * c))


def _run(d: dict, tmp: Path, name: str) -> tuple[Track, float]:
    scene = scene_from_dict(d)
    t0 = time.perf_counter()
    path = run_to_file(scene, tmp / f"{name}.nc")
    return load_track(path), time.perf_counter() - t0


def _isotropic(fit) -> tuple[float, float]:
    """``(D_xx + D_yy) / 2`` and its bootstrap standard error."""
    return 0.5 * (fit.D[0, 0] + fit.D[1, 1]), fit.half_trace_stderr


def diffusion_checks(quick: bool, tmp: Path, areas: tuple[float, ...] | None = None
                     ) -> tuple[list, list]:
    """The pure-diffusion checks (D_eff and its CI) and their rows, at area fractions
    ``areas`` (default: 0.1 and 0.6 quick, every tabulated one full)."""
    checks, rows = [], []
    for c in areas or ((0.1, 0.6) if quick else tuple(DIFFUSION_RUNS)):
        dt, m, t_end = DIFFUSION_RUNS[c]
        t_end = t_end / 3 if quick else t_end  # quick: a third of the samples
        track, wall = _run(tracer_scene(_spacing(c), dt, m, t_end), tmp, f"diff{c}")
        start = DIFFUSION_RELAXATIONS * _spacing(c) ** 2 / (4 * math.pi**2)
        fit = fit_dispersion(track, min_start=start)
        d, se = _isotropic(fit)
        ref = D_EFF_TABLE[c]
        common = {"c": c, "spacing": _spacing(c), "dt": dt, "members": m, "duration": t_end,
                      "stderr": se, "ci_half_width": 1.96 * se, "fit_window": fit.window,
                      "linearity_z": fit.linearity_z, "D": fit.D}
        checks.append(main := stat_compare(
            f"transport.diffusion.c{c:g}", "D_eff / D_0 of point tracers among reflecting "
            "pillars (no flow)", d, ref, SRC_DEFF, se, wall, relative=True,
            bias_bound=BIAS_K[c] * dt * ref, bias_estimate=BIAS_K[c] * dt * ref,
            bias_source=f"reflection's O(dt) bias K dt, K = "
            f"{BIAS_K[c]:g} (BIAS_K, measured over 256 members; the order check reruns it)",
            **{k: v for k, v in common.items() if k != "stderr"}))
        checks.append(window_check(f"transport.diffusion.c{c:g}.window", fit, wall))
        checks.append(compare(f"transport.diffusion.c{c:g}.ci", "95 % CI half-width of D_eff "
                              "over D_eff (bootstrap over members)", 1.96 * se / ref,
                              DEFF_CI_TOL[quick], "acceptance: CI half-width below 0.5 % "
                              "(quick: 1 %)", 0.0, 0.0, mode="upper",
                              **common))
        rows.append({"c": c, "value": d, "stderr": se, "reference": ref,
                     "tolerance": main.tolerance})
    return checks, rows


def _order_checks(quick: bool, tmp: Path, data: dict) -> list:
    checks, out = [], {}
    ref = D_EFF_TABLE[ORDER_C]
    for scheme in (("reflection",) if quick else ("reflection", "projection")):
        t0 = time.perf_counter()
        bias, err = [], []
        for dt in ORDER_DTS:
            track, _ = _run(tracer_scene(_spacing(ORDER_C), dt, *ORDER_RUN, scheme=scheme), tmp,
                            f"order-{scheme}-{dt}")
            start = DIFFUSION_RELAXATIONS * _spacing(ORDER_C) ** 2 / (4 * math.pi**2)
            d, se = _isotropic(fit_dispersion(track, min_start=start))
            bias.append(d / ref - 1.0)
            err.append(se / ref)
        bias, err = np.array(bias), np.array(err)
        if np.any(bias <= 0):
            order = math.nan
        else:
            order = float(np.polyfit(np.log(ORDER_DTS), np.log(bias), 1)[0])
        expect, tol = ORDER_TOL[scheme]
        out[scheme] = {"dt": list(ORDER_DTS), "bias": bias.tolist(), "stderr": err.tolist(),
                       "order": order}
        checks.append(compare(f"transport.diffusion.order.{scheme}", "observed order of the "
                              f"D_eff bias in dt ({scheme}, c = {ORDER_C})", order, expect,
                              "Bossy, Gobet & Talay 2004 (reflection: 1); Asmussen, Glynn & "
                              "Pitman 1995 (projection: 1/2)", tol, time.perf_counter() - t0,
                              mode="abs", dt=list(ORDER_DTS), bias=bias.tolist(),
                              bias_stderr=err.tolist(), members=ORDER_RUN[0],
                              duration=ORDER_RUN[1]))
    data["order"] = out
    return checks


def _flow_track(runs: dict, tmp: Path, pe: float, th: float, run: tuple) -> tuple:
    """The tracer run ``(dt, members, t_end)`` at ``(Pe, Theta)``, once per validation run
    (``runs``: the memo; the velocity and dispersion checks share a run where they coincide)."""
    key = (pe, th, *run)
    if key not in runs:
        dt, m, t_end = run
        track, wall = _run(tracer_scene(FLOW_SPACING, dt, m, t_end, pe, th, save_dt=0.01), tmp,
                           f"flow-{pe}-{th:.3f}-{dt}-{t_end}")
        runs[key] = (track, wall, dt, m, t_end)
    return runs[key]


def velocity_checks(quick: bool, tmp: Path, runs: dict | None = None,
                    cases: list[tuple[float, float]] | None = None) -> tuple[list, list]:
    """The mean-velocity checks (along, across, precision) and their rows, for ``cases``
    ``(Pe, Theta)`` (default every one of :data:`VELOCITY_PE` x :data:`THETAS`)."""
    eps = Lattice(FLOW_SPACING).porosity
    runs = {} if runs is None else runs
    checks, rows = [], []
    for pe, th in cases or [(pe, th) for pe in VELOCITY_PE for th in THETAS]:
        track, wall, dt, m, t_end = _flow_track(runs, tmp, pe, th, VELOCITY_RUNS[quick][pe])
        U, se = mean_velocity(track)
        e = np.array([math.cos(th), math.sin(th)])
        ref = pe / eps
        par, perp, se_par, se_perp = velocity_components(track, th)
        tag = f"pe{pe:g}.theta{_theta_tag(th)}"
        common = {"peclet": pe, "theta": th, "dt": dt, "members": m, "duration": t_end,
                  "mean_velocity": U, "porosity": eps}
        src = "exact: the uniform density is stationary, U = Pe e_Theta / eps"
        bias = VELOCITY_BIAS[(pe, _theta_tag(th))]
        est = VELOCITY_BIAS_ESTIMATE.get((pe, _theta_tag(th)), (0.0, 0.0))
        checks.append(stat_compare(
            f"transport.velocity.{tag}.along", "mean velocity along e_Theta (D0/a)", par,
            ref, src, se_par, wall, relative=True, bias_bound=bias[0] * ref,
            bias_estimate=est[0] * ref, bias_source=VELOCITY_BIAS_SOURCE, **common))
        checks.append(stat_compare(
            f"transport.velocity.{tag}.across", "mean velocity across e_Theta (D0/a)", perp,
            0.0, src, se_perp, 0.0, scale=ref, bias_bound=bias[1] * ref,
            bias_estimate=est[1] * ref, bias_source=VELOCITY_BIAS_SOURCE, **common))
        checks.append(compare(f"transport.velocity.{tag}.precision", "standard error of "
                              "the mean velocity over |U|", se_par / ref, VELOCITY_PRECISION,
                              "acceptance: a comparison with teeth", 0.0, 0.0, mode="upper",
                              **common))
        rows.append({"peclet": pe, "theta": th, "U": U.tolist(), "stderr": se.tolist(),
                     "reference": (ref * e).tolist()})
    return checks, rows


def velocity_bias_checks(data: dict) -> list:
    """Full mode: the mean velocity's bias sequence (:mod:`validation.transport_bias`, the
    quick runs at dt .. dt/8 over 8 seeds) measured again; the bias at the checks' ``dt``
    must lie within the bound they use, to within the family-wise z of its own error."""
    checks, rows = [], []
    for pe in VELOCITY_PE:
        for th in THETAS:
            dt = VELOCITY_RUNS[True][pe][0]
            t0 = time.perf_counter()
            seq = case_sequence(pe, th)
            rows.append(seq)
            ref = seq["reference"]
            for k, comp in enumerate(("along", "across")):
                c = seq[comp]
                bound = VELOCITY_BIAS[(pe, _theta_tag(th))][k] * ref
                checks.append(compare(
                    f"transport.velocity.pe{pe:g}.theta{_theta_tag(th)}.{comp}.bias",
                    f"measured bias of the mean velocity {comp} e_Theta at dt, minus the "
                    "bound the checks use (D0/a)", abs(c["bias_at_dt"]) - bound, 0.0,
                    "the bias sequence at dt .. dt/8 (validation.transport_bias)",
                    Z * c["slope_stderr"] * dt, time.perf_counter() - t0, mode="upper",
                    bias_at_dt=c["bias_at_dt"], bound=bound, slope=c["slope"],
                    slope_stderr=c["slope_stderr"], z_spread=c["z_spread"]))
    data["velocity_bias"] = rows
    return checks


def _flow_checks(quick: bool, tmp: Path, data: dict) -> list:
    lattice = Lattice(FLOW_SPACING)
    disp_pes = DISPERSION_PE_QUICK if quick else DISPERSION_PE_FULL
    t0 = time.perf_counter()
    h = CELL_H[quick]
    flow = cp.fem.solve(lattice, h, use_symmetry=False)
    cell = {(pe, th): cp.solve_cell_problem(lattice, pe, th, h, flow=flow)
            for pe in disp_pes for th in THETAS}
    cell_wall = time.perf_counter() - t0
    runs: dict = {}
    checks, rows = velocity_checks(quick, tmp, runs)
    data["velocity"] = rows
    table = []
    for pe in disp_pes:
        for th in THETAS:
            track, wall, dt, m, t_end = _flow_track(runs, tmp, pe, th,
                                                    DISPERSION_RUNS[quick][pe])
            fit = fit_dispersion(track, min_start=MIN_START)
            ref = cell[(pe, th)]
            tag = f"pe{pe:g}.theta{_theta_tag(th)}"
            common = {"peclet": pe, "theta": th, "dt": dt, "members": m, "duration": t_end,
                      "fit_window": fit.window, "linearity_z": fit.linearity_z,
                      "min_start": MIN_START, "cell_h": h, "cell_dofs": ref.dofs}
            scale = max(abs(ref.dispersion[0, 0]), abs(ref.dispersion[1, 1]))
            for comp, (i, j) in (("xx", (0, 0)), ("yy", (1, 1)), ("xy", (0, 1))):
                checks.append(stat_compare(
                    f"transport.cell.{tag}.{comp}", f"tracer dispersion D_{comp} / D_0",
                    fit.D[i, j], ref.dispersion[i, j], SRC_CELL, fit.stderr[i, j], wall,
                    scale=scale, bias_bound=DISPERSION_BIAS[dt] * scale,
                    bias_source=DISPERSION_BIAS_SOURCE, **common))
            checks.append(window_check(f"transport.cell.{tag}.window", fit, wall))
            dmax_ref, _ = cp.d_max(ref.dispersion)
            checks.append(compare(f"transport.cell.{tag}.precision", "95 % CI half-width of "
                                  "D_max over D_max", 1.96 * fit.d_max_stderr / fit.d_max,
                                  DMAX_CI_TOL, "acceptance: a comparison with teeth", 0.0, 0.0,
                                  mode="upper", d_max=fit.d_max, d_max_ref=dmax_ref, **common))
            table.append({"peclet": pe, "theta": th, "D": fit.D.tolist(),
                          "stderr": fit.stderr.tolist(), "cell": ref.dispersion.tolist(),
                          "d_max": fit.d_max, "d_max_stderr": fit.d_max_stderr,
                          "d_max_cell": dmax_ref, "lag": fit.lag.tolist(),
                          "msd": fit.msd.tolist(), "msd_lo": fit.msd_lo.tolist(),
                          "msd_hi": fit.msd_hi.tolist(), "window": list(fit.window),
                          "intercept": fit.intercept.tolist()})
    data["dispersion"] = table
    data["cell_wall_s"] = cell_wall
    return checks


def window_check(name: str, fit, wall: float):
    """The fit's window passed the plateau and linearity tests (1), or no candidate did and
    the fit fell back to the last one (0: fails; :class:`transport.observables.DispersionFit`)."""
    return compare(name, "a fit window passed the plateau and linearity tests (1/0)",
                   float(fit.linear), 1.0, "transport.observables: the automatic window (a "
                   "fit on the last candidate, when none passes, is not a measurement)", 0.0,
                   wall, mode="abs", fit_window=fit.window, linearity_z=fit.linearity_z)


def _theta_tag(th: float) -> str:
    return "0" if th == 0 else "pi6" if math.isclose(th, math.pi / 6) else f"{th:.4f}"


def _cell_checks(quick: bool, data: dict) -> list:
    """The cell problem itself: order in h at Pe = 10, Theta = pi/6 (a case without symmetry
    zeros) and its Pe = 0 limit against the references.md table."""
    checks = []
    t0 = time.perf_counter()
    lattice = Lattice(FLOW_SPACING)
    hs = CELL_ORDER_HS
    finest = cp.solve_cell_problem(lattice, 10.0, math.pi / 6, 0.025 if quick else 0.02)
    errs = [float(np.max(np.abs(cp.solve_cell_problem(lattice, 10.0, math.pi / 6, h).dispersion
                                - finest.dispersion))) for h in hs]
    order = float(np.polyfit(np.log(hs), np.log(errs), 1)[0])
    checks.append(compare("transport.cell.order_h", "observed order in h of the cell problem "
                          "(Pe = 10, Theta = pi/6, against the finest mesh)", order, CELL_ORDER,
                          "P2 finite elements: energy error O(h^2), D* (a quadratic functional) "
                          "O(h^4)", CELL_ORDER_TOL, time.perf_counter() - t0, mode="abs", h=hs,
                          errors=errs, h_finest=finest.h))
    data["cell_order"] = {"h": list(hs), "errors": errs}
    for c in ((0.6,) if quick else tuple(D_EFF_TABLE)):
        t0 = time.perf_counter()
        res = cp.solve_cell_problem(Lattice(_spacing(c)), 0.0, 0.0, 0.05)
        checks.append(compare(f"transport.cell.pe0.c{c:g}", "cell problem D*_xx / D_0 at Pe = 0",
                              res.dispersion[0, 0], D_EFF_TABLE[c], SRC_DEFF, 1e-6,
                              time.perf_counter() - t0, h=0.05, dofs=res.dofs))
    return checks


def _filament_check(quick: bool, tmp: Path, data: dict) -> list:
    """Short-time COM diffusivity of a Brownian filament among pillars (no flow) against the
    free filament's, from the mobility: half the slope of the run's time-averaged MSD (trace
    over 2) at lags of :data:`FILAMENT_LAGS` steps against the mean of ``kT tr(M_com(q)) / 2``
    over the saved states."""
    import h5netcdf

    from fiber.reference import com_mobility_reference
    from fiber.scene import Filament

    dt, m, steps = FILAMENT_RUN[quick]
    d = {"filament": FILAMENT, "obstacles": {"spacing": FLOW_SPACING},
         "integrator": {"dt": dt, "t_end": steps * dt, "save_every": 1,
                        "shape_every": steps, "seed": seeds.seed(SEED)},  # node shapes: first, last
         "ensemble": {"size": m}}
    fil = Filament(**{k: v for k, v in FILAMENT.items()})
    track, wall = _run(d, tmp, "filament")
    t0 = time.perf_counter()
    fit = fit_dispersion(track, window=(FILAMENT_LAGS[0] * dt, FILAMENT_LAGS[1] * dt))
    value, se = _isotropic(fit)
    with h5netcdf.File(tmp / "filament.nc") as f:  # every REF_MEMBER_STRIDE-th member
        qs = np.array(f["q"][::REF_MEMBER_STRIDE, ::max(1, steps // 20)])
    mob = np.array([[np.trace(com_mobility_reference(q, fil.L_over_a, fil.c)) / 2
                     for q in member] for member in qs])
    ref = float(fil.kT * mob.mean())
    ref_se = float(fil.kT * mob.mean(axis=1).std(ddof=1) / math.sqrt(len(mob)))
    se_all = math.hypot(se, ref_se)
    return [stat_compare("transport.filament.short_time_com", "short-time COM diffusivity "
                         "(a^2/tau) of a Brownian filament among pillars, no flow", value, ref,
                         "kT x the free filament's COM mobility C J (J^T K J)^-1 J^T C^T "
                         "(local slender-body drag, physics.md s.3), averaged over the states",
                         se_all, wall + time.perf_counter() - t0, relative=True,
                         bias_bound=0.0, bias_source="not yet measured in dt (open: the "
                         "statistical-checks issue)", value_stderr=se, reference_stderr=ref_se,
                         dt=dt, members=m, steps=steps, reference_states=int(mob.size),
                         **FILAMENT, fit_window=fit.window, linearity_z=fit.linearity_z,
                         spacing=FLOW_SPACING)]


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    plt = pyplot()
    figs = []
    d = outcome.data
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    rows = d.get("diffusion", [])
    cs = np.array([r["c"] for r in rows])
    rel = np.array([100 * (r["value"] / r["reference"] - 1) for r in rows])
    tol = np.array([100 * r["tolerance"] for r in rows])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.errorbar(cs, rel, yerr=tol, fmt="o", capsize=3,
                label="tracers; bars: tolerance z se + bias bound")
    ax.set_xlabel("area fraction c")
    ax.set_ylabel(r"$D_{eff}$ / references.md $-$ 1  [%]")
    ax.set_xlim(0.0, 0.7)
    ax.legend(fontsize=8)
    ax.set_title("pure diffusion among pillars: tracers against the table", fontsize=9)
    ax = axes[1]
    for scheme, o in d.get("order", {}).items():
        ax.errorbar(o["dt"], np.abs(o["bias"]), yerr=1.96 * np.array(o["stderr"]), fmt="o-",
                    capsize=3, label=f"{scheme}: order {o['order']:.2f}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$dt$ [$a^2/D_0$]")
    ax.set_ylabel(r"bias of $D_{eff}$ (relative)")
    ax.legend(fontsize=8)
    ax.set_title(f"bias in dt at c = {ORDER_C} (95 % CI)", fontsize=9)
    figs.append(save_figure(fig, outdir / "transport_diffusion.png",
                            "Left: tracer D_eff/D_0 relative to the references.md table; the "
                            "bars are each check's tolerance (family-wise z times the bootstrap "
                            "standard error, plus the bias bound): every bar should cross zero. "
                            "Right: the bias in dt at c = 0.6, slope 1 "
                            "for reflection and 1/2 for projection."))
    table = d.get("dispersion", [])
    if table:
        fig, ax = plt.subplots(figsize=(11, 3.8))
        labels, x = [], 0
        for r in table:
            scale = max(abs(r["cell"][0][0]), abs(r["cell"][1][1]))
            for k, (comp, (i, j)) in enumerate((("xx", (0, 0)), ("yy", (1, 1)),
                                               ("xy", (0, 1)))):
                diff = 100 * (r["D"][i][j] - r["cell"][i][j]) / scale
                err = 100 * Z * r["stderr"][i][j] / scale
                ax.errorbar([x], [diff], yerr=[err], fmt="o", color=f"C{k}", capsize=3,
                            label=f"D_{comp}" if x < 3 else None)
                labels.append(f"Pe {r['peclet']:g}\nθ {r['theta']:.2f}\n{comp}")
                x += 1
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(range(x), labels, fontsize=7)
        ax.set_ylabel("(tracers − cell problem) / max D*_ii  [%]")
        ax.legend(fontsize=8, ncol=3)
        ax.set_title(f"tracer dispersion against Brenner's cell problem; bars: 95 % family-wise "
                     f"tolerance (z = {Z:.2f}, without the bias bound)", fontsize=9)
        figs.append(save_figure(fig, outdir / "transport_dispersion.png",
                                "Tracer dispersion tensor components minus the cell problem's, "
                                "relative to the largest diagonal entry, with the 95 % "
                                "family-wise confidence interval of every comparison: each bar "
                                "should cross zero (agreement within the CI)."))
    return figs


@register("transport", "Transport pipeline on point tracers",
          "Tracer D_eff among pillars against the references.md table and the bias order in "
          "dt; mean velocity with flow against the exact Pe e_Theta/eps; the dispersion tensor "
          "against Brenner's cell problem solved by finite elements.", plot=plot, quick_s=150)
def run(quick: bool) -> Outcome:
    data: dict = {}
    with tempfile.TemporaryDirectory(prefix="postarray-transport-") as tmp:
        tmp = Path(tmp)
        checks, data["diffusion"] = diffusion_checks(quick, tmp)
        checks += _order_checks(quick, tmp, data)
        checks += _flow_checks(quick, tmp, data)
        if not quick:  # the bias sequence the bounds were taken from, measured again
            checks += velocity_bias_checks(data)
        checks += _cell_checks(quick, data)
        checks += _filament_check(quick, tmp, data)
    return Outcome(checks, data)
