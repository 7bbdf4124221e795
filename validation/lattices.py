"""Validation ``lattices``: rectangular cells (``spacing_y``).

Independent references: Brenner's cell problem (tracer diffusion), the exact ``Pe e/eps``
(mean velocity) and the audit's NumPy distance (contact). The flow and table checks are not
independent: they compare the FEM solve with itself (the cell turned by 90 degrees on a mesh
of its own, the solve at half ``h``, the table against the solve it tabulates), because the
one second solver, the BEM, sums square cells only. They are consistency and convergence
checks of the rectangular code path (the y period in the mesh, the periodic map, the table's
grid and wrap), which a square cell would not exercise; the flow itself has no second opinion
here. ``segment_depth <= sagitta`` is a theorem once no node is inside (a chord of a disc
cuts it by at most its sagitta): it checks the audit's bookkeeping, not the contact.

- **Flow, the cell turned by 90 degrees.** The y-driven FEM solve of a circle in a 1.2 x 1.8
  cell (``h = 0.04``, that of the FEM flow tables) is the x-driven solve of the 1.8 x 1.2 cell
  turned by 90 degrees (a mesh of its own):
  drags within 1e-6; velocities within twice the tall cell's own discretisation error (against
  its solve at half ``h``).
- **Flow table.** The table of the tall cell (FEM route: the BEM refuses a rectangular cell)
  against its solve: median lookup error in the bulk below 1e-5, and at most half as much again
  as the solve's own error anywhere 0.002 a from the wall (as tests/test_table_fem.py asks of a
  square cell).
- **Contact.** A filament carried by that flow through a 1.3 x 1.9 lattice (``mu_bar = 8e3``,
  ``Theta = 1.2``, climbing across rows) with every accepted state re-checked by the audit's
  NumPy distance: no node inside a pillar, no segment deeper than the sagitta of a chord.
- **Tracers, pure diffusion.** Brownian tracers among reflecting pillars in a 1.2 x 2.0 cell:
  ``D_xx`` (along the open channels) and ``D_yy`` (through the 0.2 gaps) against Brenner's cell
  problem on the rectangular mesh (:mod:`transport.cell_problem`, no trajectory and no flow in
  it), each within the family-wise tolerance (:mod:`validation.error_model`); the cell problem converged in ``h`` (full mode: change at
  half ``h`` below 1e-5; measured 2.5e-8).
- **Tracers, mean velocity** with the rectangular flow table at ``Pe = 10``, ``Theta = pi/6``:
  the uniform start is stationary, so ``U = Pe e_Theta / eps`` exactly (the table's superficial
  velocity over the whole ``S_x S_y`` cell), along and across within the family-wise
  tolerance.

A tilted array needs no validation of its own: it is the untilted one at ``theta - tilt``, bit
for bit (tests/test_tilt.py).
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from fiber.integrate import run_states
from fiber.output import run_to_file
from fiber.run import initial_states, scene_from_dict, stepper_for
from flow import Lattice, fem
from flow import table as T
from flow.mesh import MeshSizes
from flow.shapes import Circle
from transport import cell_problem as cp
from transport.observables import fit_dispersion, load_track, mean_velocity, velocity_components

from . import seeds
from .check import compare
from .error_model import Z, stat_compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register
from .transport import VELOCITY_BIAS, window_check

TALL, WIDE = (1.2, 1.8), (1.8, 1.2)
#: FEM mesh sizes of the flow checks: the solve (the h of every FEM flow table,
#: flow.table.fem_table_sizes), and the solve at half h. Quick and full alike: at h = 0.05 the
#: table's bulk error is the solve's own (1.1e-5 against 8e-6, measured), not the lookup's.
SIZES, FINE = MeshSizes(0.04), MeshSizes(0.02)
DRAG_TOL, TURNED_FACTOR = 1e-6, 2.0
BULK_TOL, ADDED_FACTOR = 1e-5, 1.5
#: The contact scene's cell and the tracers' cell.
CONTACT_CELL, TRACER_CELL = (1.3, 1.9), (1.2, 2.0)
#: Bias of the tracers' D at the validation's dt (5e-4), per component: (bound relative to
#: max D_ii, the bias in D/D_0 taken out of z where resolved), from the calibration over seed
#: offsets 1..40 (``postarray calibrate lattices``, 2026-12-24, two runs of 20): z mean
#: -0.12, +0.87, +0.34 (each +- 0.16) for D_xx, D_yy, D_xy at standard errors 0.0090,
#: 0.0060, 0.0046; bound |bias| + 2 se. D_yy runs +0.9 % (5 se): the reflection's O(dt) bias
#: at the cell's 0.2 a gaps (a step's sqrt(2 dt) = 0.032 a is a sixth of them), which the
#: square cell's K at c = 0.4 (0.5 %, borrowed before) did not bound: offsets 1..20 gave a
#: pooled KS p of 7e-4 with it; offsets 21..40, debiased by the estimate of 1..20 alone
#: (+1.14), 5.6e-4 (over-corrected), raw 0.76. Not separated into dt and fit-window parts: a
#: dt sequence would, and offsets beyond 40 would check the estimate independently.
DIFFUSION_BIAS = {"D_xx": (0.0045, 0.0), "D_yy": (0.0084, 0.0052), "D_xy": (0.0035, 0.0)}
DIFFUSION_BIAS_SOURCE = ("measured: mean z over 40 independent seed offsets at the "
                         "validation's dt (postarray calibrate lattices), |bias| + 2 se")
VELOCITY_BIAS_CASE = (10.0, "pi6")
#: (dt, members, t_end) of the tracer runs, quick and full.
DIFFUSION_RUN = {True: (5e-4, 512, 100.0), False: (5e-4, 2048, 200.0)}
VELOCITY_RUN = {True: (2.5e-4, 512, 16.0), False: (2.5e-4, 2048, 32.0)}
SRC_TURNED = "the same cell turned by 90 degrees (FEM, its own mesh)"
SRC_CELL = "Brenner's cell problem on the rectangular mesh (transport.cell_problem, P2, h = 0.05)"


def _turn(v: np.ndarray) -> np.ndarray:
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _fluid(lat: Lattice, n: int, seed: int, gap: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.5, 0.5, (8 * n, 2)) * np.array(lat.periods)
    g, _ = lat.shape.signed_distance(pts)
    return pts[g > gap][:n]


def _flow_checks(data: dict) -> list:
    t0 = time.perf_counter()
    tall, wide = Lattice(TALL[0], Circle(), TALL[1]), Lattice(WIDE[0], Circle(), WIDE[1])
    sol, fine, turned = (fem.solve(tall, sizes=SIZES), fem.solve(tall, sizes=FINE),
                         fem.solve(wide, sizes=SIZES))
    pts = _fluid(tall, 2000, 0, 0.002)
    u_tall = sol.velocity(pts, math.pi / 2)
    u_turned = _turn(turned.velocity(-_turn(pts), 0.0))   # R u(R^T x)
    own = float(np.abs(u_tall - fine.velocity(pts, math.pi / 2)).max())
    diff = float(np.abs(u_tall - u_turned).max())
    wall = time.perf_counter() - t0
    cell = {"cell": list(TALL), "h": SIZES.h}
    checks = [
        compare("lattices.flow.turned.drag_y", "y drag of the 1.2 x 1.8 cell", sol.drag_at(
            math.pi / 2), turned.drag, SRC_TURNED, DRAG_TOL, wall, **cell),
        compare("lattices.flow.turned.drag_x", "x drag of the 1.2 x 1.8 cell", sol.drag,
                turned.drag_at(math.pi / 2), SRC_TURNED, DRAG_TOL, wall, **cell),
        compare("lattices.flow.turned.velocity", "max |u - R u_turned(R^T x)| (y-driven)", diff,
                TURNED_FACTOR * own, f"{TURNED_FACTOR:g} x the solve's own error (h/2)", 0.0,
                wall, mode="upper", own_error=own, **cell)]
    t0 = time.perf_counter()
    table = T.build(tall, 128, fem_sizes=SIZES, solution=sol)  # the grid of test_table_fem
    pts = _fluid(tall, 3000, 1, 0.002)
    bulk, added = [], []
    for theta in (0.0, math.pi / 6, 2.0):
        u_t = T.LatticeFlow(table, theta).velocity(pts)
        u_f, u_r = sol.velocity(pts, theta), fine.velocity(pts, theta)
        bulk.append(float(np.median(np.abs(u_t - u_f).max(axis=1))))
        added.append(float(np.abs(u_t - u_r).max() / np.abs(u_f - u_r).max()))
    wall = time.perf_counter() - t0
    checks += [
        compare("lattices.table.bulk", "median |table - its solve| (3 flow angles)",
                max(bulk), BULK_TOL, "the FEM solve it tabulates", 0.0, wall, mode="upper",
                grid=[table.n, table.n_y], **cell),
        compare("lattices.table.added", "max |table - solve(h/2)| / max |solve - solve(h/2)|",
                max(added), ADDED_FACTOR, "the solve's own error", 0.0, wall, mode="upper",
                **cell)]
    data["flow"] = {"drag": [sol.drag, sol.drag_at(math.pi / 2)],
                    "turned": [turned.drag, turned.drag_at(math.pi / 2)],
                    "velocity": [diff, own], "bulk": bulk, "added": added}
    return checks


def _contact_checks(quick: bool, data: dict) -> list:
    sx, sy = CONTACT_CELL
    scene = scene_from_dict({
        "filament": {"L_over_a": 0.7, "lp_over_L": 20.0, "nodes": 16, "angle": 0.2,
                     "center": [0.0, 0.5 * sy]},
        "flow": {"kind": "lattice", "mu_bar": 8e3, "theta": 1.2, "spacing": sx,
                 "spacing_y": sy, "table_grid": 64},
        "integrator": {"dt": 1e-6, "t_end": 2e-3 if quick else 8e-3, "save_every": 20,
                       "seed": 4},
        "ensemble": {"size": 3 if quick else 8},
        "obstacles": {"shape": "circle", "spacing": sx, "spacing_y": sy}})
    t0 = time.perf_counter()
    st = stepper_for(scene)
    audit = st.attach_audit()
    members = np.arange(scene.ensemble.size)
    traj = run_states(st, initial_states(scene), members, scene.integrator.n_steps, 20)
    s = audit.summary()
    wall = time.perf_counter() - t0
    data["contact"] = {"summary": s, "cell": [sx, sy], "q": traj.q, "ds": scene.filament.ds}
    params = {"cell": [sx, sy], "states": s["states"],
              "active_steps": int(st.stats["active_steps"].sum())}
    return [compare("lattices.contact.penetrating", "audited states with a node inside",
                    s["penetrating"], 0, "hard contact: none (physics.md 4a)", 0.0, wall,
                    mode="abs", **params),
            compare("lattices.contact.segment_depth", "deepest segment cut (a)",
                    s["segment_depth"], s["sagitta_bound"], "the sagitta of a chord (a "
                    "theorem once no node is inside: the audit's bookkeeping)", 0.0,
                    wall, mode="upper", **params)]


def _tracer_track(out: Path, peclet: float, run: tuple, **flow):
    dt, members, t_end = run
    sx, sy = TRACER_CELL
    scene = scene_from_dict({
        "tracer": {"peclet": peclet}, "flow": flow or {"kind": "none"},
        "obstacles": {"shape": "circle", "spacing": sx, "spacing_y": sy},
        "integrator": {"dt": dt, "t_end": t_end, "save_every": 200, "seed": seeds.seed(7)},
        "ensemble": {"size": members}})
    return load_track(run_to_file(scene, out))


def _tracer_checks(quick: bool, data: dict) -> list:
    sx, sy = TRACER_CELL
    lat = Lattice(sx, Circle(), sy)
    t0 = time.perf_counter()
    ref = cp.solve_cell_problem(lat, 0.0, h=0.05).dispersion
    checks = []
    if not quick:  # measured: 2.5e-8
        finer = cp.solve_cell_problem(lat, 0.0, h=0.025).dispersion
        checks.append(compare("lattices.cell_problem.h", "max |D(h) - D(h/2)|",
                              float(np.abs(ref - finer).max()), 1e-5,
                              "the same cell problem at h/2", 0.0, time.perf_counter() - t0,
                              mode="upper", cell=[sx, sy]))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        track = _tracer_track(Path(tmp) / "d.nc", 0.0, DIFFUSION_RUN[quick])
        fit = fit_dispersion(track, min_start=5 * sy**2 / (4 * math.pi**2))
        wall = time.perf_counter() - t0
        dt, members, t_end = DIFFUSION_RUN[quick]
        for (i, j), name in (((0, 0), "D_xx"), ((1, 1), "D_yy"), ((0, 1), "D_xy")):
            scale = max(ref[0, 0], ref[1, 1])
            checks.append(stat_compare(
                f"lattices.tracer.diffusion.{name}", f"{name} / D_0, Pe = 0", fit.D[i, j],
                ref[i, j], SRC_CELL, fit.stderr[i, j], wall, scale=scale,
                bias_bound=DIFFUSION_BIAS[name][0] * scale,
                bias_estimate=DIFFUSION_BIAS[name][1], bias_source=DIFFUSION_BIAS_SOURCE,
                cell=[sx, sy], dt=dt, members=members, t_end=t_end, fit_window=fit.window))
        checks.append(window_check("lattices.tracer.diffusion.window", fit, wall))
        data["diffusion"] = {"D": fit.D, "stderr": fit.stderr, "cell": ref}
        t0 = time.perf_counter()
        pe, theta = 10.0, math.pi / 6
        track = _tracer_track(Path(tmp) / "u.nc", pe, VELOCITY_RUN[quick], kind="lattice",
                              spacing=sx, spacing_y=sy, theta=theta, table_grid=64)
        U, se = mean_velocity(track)
        wall = time.perf_counter() - t0
    e = np.array([math.cos(theta), math.sin(theta)])
    exact = pe / lat.porosity * e
    along, across, se_along, se_across = velocity_components(track, theta)
    common = {"peclet": pe, "theta": theta, "cell": [sx, sy], "porosity": lat.porosity}
    u_ref = float(exact @ e)
    b_along, b_across = VELOCITY_BIAS[VELOCITY_BIAS_CASE]
    src = "the square cell's bound at the same dt, Pe, Theta (validation.transport)"
    checks += [
        stat_compare("lattices.tracer.velocity.along", "U . e_Theta (D_0 / a)", along, u_ref,
                     "Pe / eps (uniform density, stationary)", se_along, wall,
                     bias_bound=b_along * u_ref, bias_source=src, **common),
        stat_compare("lattices.tracer.velocity.across", "U . e_Theta^perp (D_0 / a)", across,
                     0.0, "0 (uniform density, stationary)", se_across, wall, scale=u_ref,
                     bias_bound=b_across * u_ref, bias_source=src, **common)]
    data["velocity"] = {"U": U, "stderr": se, "exact": exact}
    return checks


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    """(a) the filament's nodes over the 1.3 x 1.9 lattice, every saved frame; (b) the tracers'
    dispersion tensor against the cell problem, with 3-standard-error bars."""
    from fiber.geometry import positions
    from transport.lattice import draw_pillar

    plt = pyplot()
    c, d = outcome.data["contact"], outcome.data["diffusion"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 6.5),
                                 gridspec_kw={"width_ratios": [1.0, 1.2]})
    q = c["q"]
    x = positions(q.reshape(-1, q.shape[-1]), c["ds"]).reshape(*q.shape[:2], -1, 2)
    sx, sy = c["cell"]
    lo, hi = x.reshape(-1, 2).min(axis=0) - 0.6, x.reshape(-1, 2).max(axis=0) + 0.6
    for i in range(math.floor(lo[0] / sx), math.ceil(hi[0] / sx) + 1):
        for j in range(math.floor(lo[1] / sy), math.ceil(hi[1] / sy) + 1):
            draw_pillar(ax, Circle(), (i * sx, j * sy), color="0.45", lw=0.9)
    for m in range(x.shape[0]):
        com = x[m].mean(axis=1)
        ax.plot(com[:, 0], com[:, 1], color=f"C{m}", lw=1.0, alpha=0.8)
        for frame in x[m, ::20]:
            ax.plot(frame[:, 0], frame[:, 1], color=f"C{m}", lw=1.6)
    ax.set_aspect("equal")
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), xlabel="x / a", ylabel="y / a",
           title=f"(a) {sx:g} x {sy:g} lattice, Theta = 1.2: centre-of-mass\npaths and shapes "
                 "(every 4e-4 tau)")
    names = ["D_xx", "D_yy", "D_xy"]
    idx = [(0, 0), (1, 1), (0, 1)]
    sim = [d["D"][i, j] for i, j in idx]
    err = [Z * d["stderr"][i, j] for i, j in idx]  # the statistical part of the tolerance
    ref = [d["cell"][i, j] for i, j in idx]
    pos = np.arange(3)
    bx.errorbar(pos - 0.08, sim, yerr=err, fmt="o", color="C0", capsize=4,
                label=f"tracers ({Z:.2f} standard errors, family-wise)")
    bx.plot(pos + 0.08, ref, "s", color="C3", label="cell problem")
    bx.axhline(0.0, color="0.7", lw=0.8)
    bx.set_xticks(pos, names)
    bx.set(ylabel="D / D_0", title=f"(b) Pe = 0 in a {TRACER_CELL[0]:g} x {TRACER_CELL[1]:g} "
           "cell")
    bx.legend(loc="upper right")
    s = c["summary"]
    return [save_figure(fig, outdir / "lattices.png",
                        "(a) Filaments (one colour per member: centre-of-mass path, shapes every "
                        "4e-4 tau) carried at Theta = 1.2 through a rectangular lattice; "
                        f"{s['penetrating']} of {s['states']} audited states have a node inside "
                        "a pillar. (b) The tracers' dispersion tensor against Brenner's cell "
                        "problem on the same rectangular cell.")]


@register("lattices", "Rectangular cells: flow, table, contact and transport",
          "A rectangular cell (spacing_y) against independent answers: the FEM solve against "
          "the same cell turned by 90 degrees, its flow table against the solve, a filament "
          "climbing across rows with every state audited, tracers' anisotropic diffusion "
          "against Brenner's cell problem and their mean velocity against the exact Pe e/eps. "
          "A tilted array is the untilted one at theta - tilt, bit for bit (a unit test).",
          plot=plot, quick_s=45)
def run(quick: bool) -> Outcome:
    data: dict = {}
    checks = _flow_checks(data) + _contact_checks(quick, data) + _tracer_checks(quick, data)
    return Outcome(checks, data)
