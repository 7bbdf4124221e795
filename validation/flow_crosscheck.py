"""Validation ``flow-crosscheck``: BEM cell solve vs references and FEM; flow table vs BEM.

Checks (``shared/references.md`` section 1; physics.md section 1):

- BEM drag ``F/(mu U)`` against the high-precision values for ``c = 0.05 ... 0.6``, relative
  tolerance 1e-9 (the references carry 10 digits, so ~1e-10 is their own rounding);
- spectral convergence in the number ``N`` of boundary nodes: ``log(err)`` falls linearly in
  ``N`` (fitted rate >= 0.5 per node at ``c = 0.4``);
- BEM against FEM on the same geometry (``lambda/a = 1.2, 1.5, 2.0`` and an ellipse): drag,
  and max / RMS velocity difference at the fluid nodes of a table grid; the difference falls
  at FEM's rate under refinement (P2 velocity: ``O(h^3)``, asserted ``>= 2.5``);
- table against direct BEM: max error of the default interpolation in the bulk, within
  ``0.02 a`` of the pillar and in the narrowest gap, <= 1e-6 ``u_inf`` at the default grid;
- mass conservation: flux through vertical and horizontal lines (Gauss-Legendre on the fluid
  sub-intervals) equals ``S cos Theta`` and ``S sin Theta``;
- no-slip residual of the BEM solution on the curve between the nodes;
- the table's lookup cost is not a check (wall time is no pass/fail quantity on a shared
  machine): ``benchmarks/flow_work_precision.py`` measures it beside the error;
- self-convergence: drag, and the velocity within ``1e-3 a`` and ``1e-4 a`` of the wall (close
  evaluation), against a solve with twice the nodes; plain trapezoid evaluation is reported
  beside it (it loses all digits within ``1e-2 a``).
"""
from __future__ import annotations

import contextlib
import itertools
import logging
import time

import numpy as np
from scipy.optimize import brentq

from flow import Ellipse, Lattice, bem, fem
from flow.solution import signed_distance
from flow.table import DEFAULT_GRID, LatticeFlow, build

from . import references as ref
from .check import compare
from .registry import Outcome, register

# Tolerances a few times the largest error measured over the four geometries (quick and full
# run the same checks at the default sizes), in the comments:
BEM_DRAG_TOL = 1e-9  # 2.7e-10 (c = 0.6); the references carry 10 digits
SPECTRAL_RATE = 0.5
FEM_ORDER, FEM_ORDER_TOL = 3.0, 0.5
TABLE_TOL = 1e-6  # 3.4e-7 (within 0.02 a of the wall, lambda/a = 1.2)
FLUX_TOL_BEM, FLUX_TOL_TABLE = 3e-12, 1e-7  # 2.4e-13 and 1.6e-8
NO_SLIP_TOL = 5e-11  # 6.8e-12 (lambda/a = 1.5)
CLOSE_TOL = 2e-10  # 1.7e-11
SELF_DRAG_TOL = 1e-12  # 1.4e-13 (256 against 512 nodes: both near round-off)
THETA = 0.3


def geometries(quick: bool) -> dict[str, Lattice]:
    """The paper's dense lattice, two other spacings, and an elliptical pillar."""
    g = {"circle_1.2": Lattice(1.2), "circle_1.5": Lattice(1.5), "circle_2.0": Lattice(2.0),
         "ellipse_1.6": Lattice(1.6, Ellipse(0.6, 0.4))}
    return g


def sample_points(lattice: Lattice, n: int = 6000, seed: int = 0) -> dict[str, np.ndarray]:
    """Fluid points: ``bulk`` (uniform), ``near`` (within 0.02 a of the wall, down to 1e-4 a),
    ``gap`` (the narrowest gap, between the pillar and its neighbour along x or y)."""
    rng = np.random.default_rng(seed)
    S, shape = lattice.spacing, lattice.shape
    p = rng.uniform(-S / 2, S / 2, (n, 2))
    g, _ = signed_distance(shape, p)
    bulk = p[g > 0]
    m = n // 3  # direct evaluation within 6e-4 a of the wall is the costly part
    t = rng.uniform(0, 2 * np.pi, m)
    b, d1 = shape.boundary(t).T, shape.boundary(t, 1).T
    nrm = np.column_stack([d1[:, 1], -d1[:, 0]]) / np.hypot(d1[:, 0], d1[:, 1])[:, None]
    near = b + (10 ** rng.uniform(-4, np.log10(0.02), m))[:, None] * nrm
    hx, hy = shape.half_extent()
    axis = 0 if hx >= hy else 1
    half = max(hx, hy)
    gap = np.zeros((n, 2))
    gap[:, axis] = rng.uniform(half, S - half, n)
    gap[:, 1 - axis] = rng.uniform(-0.5, 0.5, n) * lattice.min_gap
    gap = (gap + S / 2) % S - S / 2
    gg, _ = signed_distance(shape, gap)
    return {"bulk": bulk, "near": near, "gap": gap[gg > 0]}


def table_grid_points(lattice: Lattice, n: int = 48) -> np.ndarray:
    """Fluid nodes of a full-cell grid with ``n`` intervals per quadrant side."""
    S = lattice.spacing
    x = np.linspace(-S / 2, S / 2, 2 * n + 1)
    p = np.stack(np.meshgrid(x, x, indexing="ij"), -1).reshape(-1, 2)
    g, _ = signed_distance(lattice.shape, p)
    return p[g > 1e-9]


def line_flux(velocity, lattice: Lattice, axis: int, offset: float, order: int = 20,
              panels: int = 12) -> float:
    """``int u_axis`` over the line ``x_axis = offset`` across the cell, fluid part only.

    The line is cut where it meets the pillar (roots of the signed distance) and each fluid
    sub-interval gets composite Gauss-Legendre quadrature.
    """
    S, shape = lattice.spacing, lattice.shape

    def point(s):
        p = np.zeros((np.size(s), 2))
        p[:, axis], p[:, 1 - axis] = offset, s
        return p

    def dist(s):
        return float(signed_distance(shape, point(s))[0][0])

    s = np.linspace(-S / 2, S / 2, 801)
    g = signed_distance(shape, point(s))[0]
    cuts = [brentq(dist, s[i], s[i + 1], xtol=1e-15) for i in np.nonzero(np.diff(np.sign(g)))[0]]
    edges = np.concatenate([[-S / 2], cuts, [S / 2]])
    x, w = np.polynomial.legendre.leggauss(order)
    total = 0.0
    for a, b in itertools.pairwise(edges):
        if signed_distance(shape, point(0.5 * (a + b)))[0][0] <= 0:
            continue
        e = np.linspace(a, b, panels + 1)
        mid, half = (e[:-1] + e[1:]) / 2, np.diff(e) / 2
        q = (mid[:, None] + half[:, None] * x).ravel()
        total += float((half[:, None] * w).ravel() @ velocity(point(q))[:, axis])
    return total


@contextlib.contextmanager
def deliberately_coarse():
    """Silence the BEM's under-resolution warning in convergence sweeps (coarse on purpose)."""
    logger = logging.getLogger("flow.bem")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _drag_checks(data: dict) -> list:
    checks, rows = [], []
    for c, d_ref in ref.DRAG_HIGH_PRECISION.items():
        sol = bem.solve(Lattice.from_area_fraction(c))
        rows.append({"c": c, "drag": sol.drag, "wall_s": sol.wall_s})
        checks.append(compare(f"flow_crosscheck.bem_drag.c{c:g}", "BEM drag F/(mu U)", sol.drag,
                              d_ref, ref.DRAG_HIGH_PRECISION_SOURCE, BEM_DRAG_TOL, sol.wall_s,
                              c=c, n_boundary=sol.settings.n_boundary, dofs=sol.dofs))
    data["bem_drag"] = rows
    return checks


def _spectral_check(data: dict):
    """Drag error against a 512-node solve (the references' 10 digits would floor it)."""
    c = 0.4
    t0 = time.perf_counter()
    lat = Lattice.from_area_fraction(c)
    top = bem.solve(lat, bem.BEMSettings(n_boundary=512)).drag
    ns = [16, 20, 24, 28, 32, 36, 40]
    rows = []
    for n in ns + [64, 128, 256]:
        with deliberately_coarse():
            sol = bem.solve(lat, bem.BEMSettings(n_boundary=n))
        rows.append({"n": n, "self_error": abs(sol.drag / top - 1),
                     "rel_error": abs(sol.drag / ref.DRAG_HIGH_PRECISION[c] - 1),
                     "wall_s": sol.wall_s})
    errs = np.array([r["self_error"] for r in rows[:len(ns)]])
    rate = -float(np.polyfit(ns, np.log(errs), 1)[0])
    data["spectral"] = {"c": c, "n": ns, "self_error": errs.tolist(), "rate": rate, "rows": rows}
    return compare("flow_crosscheck.bem_spectral_rate", "fitted -d ln(drag error)/dN", rate,
                   SPECTRAL_RATE, "spectral (exponential) convergence of the trapezoid Nystrom "
                   "scheme for an analytic curve", 0.0, time.perf_counter() - t0, mode="lower",
                   c=c, n=ns)


def _flux_checks(name: str, lattice: Lattice, velocity, source: str, tol: float, wall: float):
    """Flux through vertical / horizontal lines over ``S`` vs the superficial velocity."""
    S = lattice.spacing
    # interior lines only: through the cell edge x = -S/2 the flux is the normalisation of the
    # mean velocity, so it would match by definition
    offsets = [-0.3, 0.0, 0.17, 0.4 * S]
    target = (np.cos(THETA), np.sin(THETA))
    checks = []
    for axis, label in ((0, "vertical"), (1, "horizontal")):
        t0 = time.perf_counter()
        fl = [line_flux(velocity, lattice, axis, o) / S for o in offsets]
        err = float(np.max(np.abs(np.array(fl) - target[axis])))  # a nan flux stays nan
        checks.append(compare(f"flow_crosscheck.{name}.{source}.flux_{label}",
                              f"max |flux/S - U_{'xy'[axis]}| over {label} lines", err, 0.0,
                              "mass conservation: flux through any line = S x superficial velocity",
                              tol, wall + time.perf_counter() - t0, mode="abs", offsets=offsets,
                              theta=THETA))
    return checks


def _self_checks(name: str, sol, lattice: Lattice) -> list:
    """Drag, and velocity at 1e-3 a and 1e-4 a from the wall, against a solve with 2N nodes."""
    t0 = time.perf_counter()
    fine = bem.solve(lattice, bem.BEMSettings(n_boundary=2 * sol.settings.n_boundary))
    drag = compare(f"flow_crosscheck.{name}.bem_drag_self", "BEM drag F/(mu U), N nodes",
                   sol.drag, fine.drag, "self-convergence (BEM with 2N nodes)", SELF_DRAG_TOL,
                   sol.wall_s + fine.wall_s, n_boundary=sol.settings.n_boundary)
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False) + 0.1
    b, d1 = lattice.shape.boundary(t).T, lattice.shape.boundary(t, 1).T
    nrm = np.column_stack([d1[:, 1], -d1[:, 0]]) / np.hypot(d1[:, 0], d1[:, 1])[:, None]
    pts = np.vstack([b + d * nrm for d in (1e-3, 1e-4)])
    err = float(np.max(np.abs(sol.velocity(pts, THETA) - fine.velocity(pts, THETA))))
    return [drag, compare(f"flow_crosscheck.{name}.bem_close", "max |u_N - u_2N| / U at 1e-3 a "
                          "and 1e-4 a from the wall", err, 0.0,
                          "self-convergence (BEM with 2N nodes)", CLOSE_TOL,
                          time.perf_counter() - t0, mode="abs")]


PLAIN_DISTANCES = (1e-1, 3e-2, 1e-2, 1e-3)


def plain_trapezoid_error(sol, distances=PLAIN_DISTANCES) -> list[float]:
    """Max relative velocity error of trapezoid evaluation without upsampling, per distance."""
    from flow import bem_quadrature as Q

    f, L = sol.fields[0], sol._levels
    n = sol.boundary.t.size
    t = np.linspace(0, 2 * np.pi, 32, endpoint=False) + 0.05
    b, d1 = sol.lattice.shape.boundary(t).T, sol.lattice.shape.boundary(t, 1).T
    nrm = np.column_stack([d1[:, 1], -d1[:, 0]]) / np.hypot(d1[:, 0], d1[:, 1])[:, None]
    out = []
    for d in distances:
        pts = b + d * nrm
        good = sol.unit_velocity(f, pts)
        plain = np.empty_like(pts)
        Q.evaluate(pts, L["nodes"][:n], L["normals"][:n], L["weights"][:n],
                   f.level_density[:n], L["offsets"][:2], L["spacing_max"][:1], L["shifts"],
                   f.centre, sol.proxies, f.proxy, plain, np.zeros(len(pts), dtype=np.int64))
        out.append(float(np.max(np.abs(plain - good)) / np.linalg.norm(f.mean_velocity)))
    return out


def _fem_checks(name: str, lattice: Lattice, sol, hs: list[float], data: dict) -> list:
    """BEM vs FEM: drag, max/RMS velocity on table-grid fluid nodes, and the rate in h."""
    pts = table_grid_points(lattice)
    ub = sol.velocity(pts, THETA)
    rows = []
    for h in hs:
        t0 = time.perf_counter()
        fs = fem.solve(lattice, h)
        data["_fem_finest"] = fs
        d = np.hypot(*(fs.velocity(pts, THETA) - ub).T)
        rows.append({"h": h, "drag": fs.drag, "max": float(d.max()),
                     "rms": float(np.sqrt(np.mean(d**2))), "wall_s": time.perf_counter() - t0,
                     "dofs": fs.dofs})
    data["fem"] = rows
    last = rows[-1]
    src = "BEM (this module), same geometry"
    checks = [
        compare(f"flow_crosscheck.{name}.fem_drag", "FEM drag at finest h", last["drag"],
                sol.drag, src, 1e-5, last["wall_s"], h=last["h"]),
        compare(f"flow_crosscheck.{name}.fem_max_velocity", "max |u_FEM - u_BEM| / U",
                last["max"], 0.0, src, 1e-3, last["wall_s"], mode="abs", h=last["h"],
                points=len(pts)),
    ]
    for key in ("max", "rms"):
        order = float(np.polyfit(np.log(hs), np.log([r[key] for r in rows]), 1)[0])
        checks.append(compare(f"flow_crosscheck.{name}.fem_order_{key}",
                              f"observed order in h of the {key} velocity difference", order,
                              FEM_ORDER, "Taylor-Hood P2 velocity error O(h^3)", FEM_ORDER_TOL,
                              sum(r["wall_s"] for r in rows), mode="abs", h=hs))
    return checks


def _table_checks(name: str, lattice: Lattice, sol, grids: list[int], data: dict) -> list:
    """Table (both interpolations) vs direct BEM per region; checks the default grid."""
    samples = sample_points(lattice)
    direct = {k: sol.velocity(p, THETA) for k, p in samples.items()}
    rows, checks = [], []
    for n in grids:
        t0 = time.perf_counter()
        table = build(lattice, n)
        build_s = time.perf_counter() - t0
        if n == DEFAULT_GRID:
            data["_table_default"] = table
        for interp in ("bicubic-band", "bilinear"):
            flow = LatticeFlow(table, THETA, interp)
            err = {k: float(np.max(np.hypot(*(flow.velocity(p) - direct[k]).T)))
                   for k, p in samples.items()}
            rows.append({"n": n, "interpolation": interp, "build_s": build_s, **err})
        if n == DEFAULT_GRID:
            default = LatticeFlow(table, THETA)
            r = rows[-2]
            for region in ("bulk", "near", "gap"):
                checks.append(compare(f"flow_crosscheck.{name}.table_{region}",
                                      f"max |u_table - u_BEM| / U ({region})", r[region], 0.0,
                                      "direct BEM evaluation", TABLE_TOL, build_s, mode="abs",
                                      n=n, interpolation=r["interpolation"],
                                      points=len(samples[region])))
            checks += _flux_checks(name, lattice, default.velocity, "table", FLUX_TOL_TABLE, 0.0)
    data["table"] = rows
    return checks


def _geometry(name: str, lattice: Lattice, quick: bool, data: dict) -> list:
    d = data.setdefault("geometries", {}).setdefault(name, {"spacing": lattice.spacing,
                                                            "shape": lattice.shape.params()})
    sol = bem.solve(lattice)
    d.update(drag=sol.drag, bem_wall_s=sol.wall_s, no_slip=sol.no_slip,
             plain_trapezoid=plain_trapezoid_error(sol))
    checks = [compare(f"flow_crosscheck.{name}.no_slip", "max |u| / U on the pillar between "
                      "nodes", d["no_slip"], 0.0, "no-slip boundary condition", NO_SLIP_TOL,
                      sol.wall_s, mode="abs")] + _self_checks(name, sol, lattice)
    checks += _flux_checks(name, lattice, lambda p: sol.velocity(p, THETA), "bem",
                           FLUX_TOL_BEM, sol.wall_s)
    hs = [0.1, 0.05] if quick else [0.1, 0.05, 0.025]
    checks += _fem_checks(name, lattice, sol, hs, d)
    grids = [64, DEFAULT_GRID] if quick else [64, 128, DEFAULT_GRID, 512]
    if quick and name != "circle_1.2":
        grids = [DEFAULT_GRID]
    checks += _table_checks(name, lattice, sol, grids, d)
    fs, table = d.pop("_fem_finest"), d.pop("_table_default")
    if name == "circle_1.2":
        d["fields"] = _field_maps(lattice, sol, fs, table)
    return checks


def _field_maps(lattice: Lattice, sol, fs, table) -> dict:
    """|u_BEM - u_FEM| and |u_table - u_BEM| on a full-cell grid, for the difference maps."""
    S = lattice.spacing
    x = np.linspace(-S / 2, S / 2, 121)
    p = np.stack(np.meshgrid(x, x, indexing="xy"), -1).reshape(-1, 2)
    g, _ = signed_distance(lattice.shape, p)
    fl = g > 1e-9
    ub = np.full(p.shape, np.nan)
    ub[fl] = sol.velocity(p[fl], THETA)
    uf = np.full(p.shape, np.nan)
    uf[fl] = fs.velocity(p[fl], THETA)
    ut = np.full(p.shape, np.nan)
    ut[fl] = LatticeFlow(table, THETA).velocity(p[fl])
    shape = (x.size, x.size)
    return {"x": x, "speed": np.hypot(*ub.T).reshape(shape), "h": fs.h,
            "fem_diff": np.hypot(*(uf - ub).T).reshape(shape),
            "table_diff": np.hypot(*(ut - ub).T).reshape(shape)}


def _work_precision(lattice: Lattice, quick: bool, data: dict) -> None:
    """BEM drag/velocity error vs boundary nodes and wall time (reference: 512 nodes)."""
    top = bem.solve(lattice, bem.BEMSettings(n_boundary=512))
    pts = sample_points(lattice, 3000, seed=3)["bulk"]
    ur = top.velocity(pts, THETA)
    rows = []
    ns = (24, 32, 48, 64, 128, 256) if quick else (24, 32, 48, 64, 96, 128, 192, 256)
    for n in ns:
        with deliberately_coarse():
            sols = [bem.solve(lattice, bem.BEMSettings(n_boundary=n))
                    for _ in range(1 if quick else 3)]
        sol = sols[-1]  # best of repeats: the wall time of a shared machine is noisy
        rows.append({"n": n, "wall_s": min(s.wall_s for s in sols),
                     "drag_error": abs(sol.drag / top.drag - 1),
                     "max": float(np.max(np.hypot(*(sol.velocity(pts, THETA) - ur).T)))})
    data["bem_work_precision"] = rows


def run(quick: bool) -> Outcome:
    data: dict = {}
    checks = _drag_checks(data) + [_spectral_check(data)]
    for name, lattice in geometries(quick).items():
        checks += _geometry(name, lattice, quick, data)
    _work_precision(Lattice(1.2), quick, data)
    # what the figures draw beside the data (so the plot module needs nothing from this one)
    data["plain_distances"] = list(PLAIN_DISTANCES)
    data["tolerances"] = {"table": TABLE_TOL, "close": CLOSE_TOL}
    return Outcome(checks, data)


def _plot(out: Outcome, outdir):
    from .flow_crosscheck_plots import plot

    return plot(out, outdir)


register("flow-crosscheck", "Flow: BEM vs references and FEM; flow table vs BEM",
         "Boundary-integral cell solve (periodised completed double layer, proxy points) "
         "against the high-precision drag table and against the Taylor-Hood FEM solve on the "
         "same geometries (lambda/a = 1.2, 1.5, 2.0 and an ellipse); the tabulated flow "
         "against direct BEM evaluation in the bulk, near the wall and in the narrowest gap; "
         "flux through lines and the no-slip residual.", plot=_plot, quick_s=47)(run)
