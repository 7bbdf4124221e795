"""Validation ``shapes``: pillars of any shape, from the flow table to contact and equilibrium.

The flow table of a pillar without a smooth boundary is built from the finite-element solve
(:func:`flow.table.table_method`). Per shape (:data:`CASES`: circle, an ellipse two ways, a
rounded square two ways, the triangle sharp and with tips rounded by ``0.05 a``, an irregular
quadrilateral, a polyline outline and a gmsh outline) the checks are:

- ``<case>.table.bulk`` / ``.wall`` / ``.corner``: the largest velocity error of the FEM table
  (the lookup, ``u_inf`` units, at ``Theta = THETA``) at random fluid points, split into the
  bulk (more than ``0.02 a`` from the wall), the wall layer (``0.002 a`` to ``0.02 a``) and,
  for shapes with corners, the points within ``CORNER_ZONE`` of a corner (excluded from the
  other two). The reference is independent of the table: for the smooth shapes the
  boundary-integral solve (spectrally accurate, flow-crosscheck), for the others the FEM
  solve on the mesh of half the size -- whose own error the order check below bounds.
- ``<case>.fem.order``: the observed order of the FEM velocity, ``log2(d1 / d2)`` with ``d1``,
  ``d2`` the RMS differences (over the sample points away from the corners) between the solves
  at ``h``, ``h/2`` and ``h/4`` (P2: 3 on a smooth boundary; the grading of
  :class:`flow.mesh.MeshSizes` toward corners and curvature jumps is what keeps it near 3
  there). The max-norm order is in ``params``: an outline's many small kinks (a polyline's
  vertices turning by a few degrees, not graded) cap it.
- ``<case>.flux``: the table's flux through the cell's side ``x = S/2`` (Gauss-Legendre on its
  fluid part) against ``S cos Theta`` (mass conservation of the lookup).
- smooth shapes, ``<case>.drag``: the FEM drag against the BEM one.

Full mode adds, per shape, the hard contact's robustness sweep
(:mod:`validation.contact_robustness`, ``<case>.contact.*``: every scene completes, no accepted
state has a node inside, the step never falls below 1 % of ``dt``, and among polygons
``<case>.contact.segment_cut``: no accepted state has a segment across a pillar) and, for the
triangle, the
equilibrium among pillars against the exact restricted Gibbs sampler
(:func:`validation.contact_equilibrium.restricted_gibbs`, ``triangle.equilibrium.*``).

Quick mode: the triangle and the turned ellipse (the one case with an independent reference
in quick mode: its FEM table and drag against the boundary-integral solve; the triangle's
table is checked against the FEM at half the mesh size, which its order check bounds), at
coarser meshes (ladder ``h = 0.1, 0.05,
0.025``, table at ``h = 0.05``, grid 128); full mode: every case at the production settings
(:func:`flow.table.fem_table_sizes`, ladder ``0.08, 0.04, 0.02``, grid 256).
"""
from __future__ import annotations

import dataclasses
import math
import time
from importlib.resources import as_file, files

import numpy as np

from flow import bem, fem
from flow.lattice import Lattice
from flow.shapes import make_shape
from flow.table import DEFAULT_GRID, LatticeFlow, build, fem_table_sizes

from .check import compare
from .registry import Figure, Outcome, register

THETA = 0.3
CORNER_ZONE = 0.05
#: Tolerances, a few times the largest error measured over the cases (in the comments: full
#: mode, every case; quick mode, its two cases).
TOL = {"bulk": 2e-3,     # 7.6e-4 (triangle: FEM error 0.1 a from a neighbour's corner)
       "wall": 1e-3,     # 1.8e-4 (rounded square)
       "corner": 5e-2,   # 1.8e-2 (triangle, within 0.05 a of a tip)
       "flux": 1e-5,     # 1.7e-6 (rounded square)
       "drag": 2e-6}     # 3.8e-7 (circle; the turned ellipse 1.5e-6 at quick's h)
TOL_QUICK = {"bulk": 5e-3,    # 1.9e-3 (triangle)
             "wall": 2e-3,    # 2.1e-4 (turned ellipse)
             "corner": 0.2,   # 6.9e-2 (triangle)
             "flux": 3e-5,    # 5.4e-6
             "drag": 6e-6}    # 1.5e-6
#: Smallest observed RMS order of the FEM velocity: P2 Taylor-Hood gives 3 on a smooth
#: boundary, and the grading toward corners keeps it near 3 at polygons. Measured 2026-12-25
#: over every case: quick ladder 2.86-3.20, full ladder 2.82-3.18 (rounded square lowest,
#: sharp triangle highest). Half an order below 3 leaves room for a ladder not yet asymptotic,
#: while a first-order outline (a polyline sampled too coarsely, README: 96 points) fails.
ORDER_MIN = 2.5
POINTS = 4000


def _shipped(name: str) -> str:
    with as_file(files("validation.studies").joinpath("shapes", name)) as p:
        return str(p)


def cases() -> dict[str, dict]:
    """Scene ``[obstacles]`` tables of the shapes (``spacing`` included)."""
    return {
        "circle": {"shape": "circle", "diameter": 1.0, "spacing": 1.2},
        "ellipse": {"shape": "ellipse", "semi_x": 0.5, "semi_y": 0.35, "spacing": 1.2},
        "ellipse_turned": {"shape": "ellipse", "semi_x": 0.5, "semi_y": 0.35,
                           "angle": math.pi / 4, "spacing": 1.2},
        "rounded_square": {"shape": "rounded_square", "half_side": 0.45, "corner_radius": 0.1,
                           "spacing": 1.2},
        "rounded_square_turned": {"shape": "rounded_square", "half_side": 0.4,
                                  "corner_radius": 0.1, "angle": math.pi / 8, "spacing": 1.3},
        "triangle": {"shape": "regular_polygon", "sides": 3, "diameter": 1.0, "spacing": 1.2},
        "triangle_rounded": {"shape": "regular_polygon", "sides": 3, "diameter": 1.0,
                             "rounding": 0.05, "spacing": 1.3},
        "quadrilateral": {"shape": "polygon", "vertices": [[0.45, -0.3], [0.2, 0.45],
                                                           [-0.4, 0.2], [-0.3, -0.35]],
                          "spacing": 1.3},
        "teardrop": {"shape": "polyline", "file": _shipped("teardrop.txt"), "scale": 0.05,
                     "spacing": 1.6},
        "dshape": {"shape": "geo", "file": _shipped("dshape.geo"), "spacing": 1.6},
    }


QUICK_CASES = ("triangle", "ellipse_turned")
CASE_NAMES = ("circle", "ellipse", "ellipse_turned", "rounded_square", "rounded_square_turned",
              "triangle", "triangle_rounded", "quadrilateral", "teardrop", "dshape")


#: The case that runs a pillar kind's code path (turned and rounded variants by their flag).
_CASE_OF_KIND = {"circle": "circle", "ellipse": "ellipse", "rounded_square": "rounded_square",
                 "regular_polygon": "triangle", "polygon": "quadrilateral",
                 "polyline": "teardrop", "geo": "dshape"}


def case_for(obstacle) -> str | None:
    """The case of this validation that runs ``obstacle``'s code path (its kind; a turned
    ellipse or square and a rounded polygon their own case); None for a kind it has no case
    of (a shape registered by a user: its FEM table is checked by the shapes study's own
    tables only)."""
    case = _CASE_OF_KIND.get(obstacle.kind)
    if case in ("ellipse", "rounded_square") and getattr(obstacle, "angle", 0.0):
        return f"{case}_turned"
    if case == "triangle" and getattr(obstacle, "rounding", 0.0):
        return "triangle_rounded"
    return case


def lattice_of(ob: dict) -> Lattice:
    p = {k: v for k, v in ob.items() if k not in ("shape", "spacing")}
    return Lattice(float(ob["spacing"]), make_shape(ob["shape"], **p))


def _points(lattice: Lattice, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random fluid points of the cell, their gap and their distance to the nearest corner."""
    rng = np.random.default_rng(seed)
    S = lattice.spacing
    pts = rng.uniform(-S / 2, S / 2, (6 * n, 2))
    corners = lattice.shape.corners()
    if len(corners):  # more points near the corners and the wall than uniform would give
        near = corners[rng.integers(len(corners), size=n)] + rng.normal(0, CORNER_ZONE, (n, 2))
        pts = np.concatenate([pts, near])
    t = rng.uniform(0, 2 * math.pi, n)
    b = lattice.shape.boundary(t).T
    nrm = lattice.shape.signed_distance(b)[1]
    pts = np.concatenate([pts, b + nrm * rng.uniform(0.002, 0.02, (n, 1))])
    pts = (pts + S / 2) % S - S / 2
    g, _ = lattice.shape.signed_distance(pts)
    keep = g > 0.002
    pts, g = pts[keep], g[keep]
    if len(corners):  # the corners of the home pillar and of its eight neighbours
        shifts = S * np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])
        every = (corners[None] + shifts[:, None]).reshape(-1, 2)
        dc = np.hypot(*(pts[:, None, :] - every[None]).transpose(2, 0, 1)).min(axis=1)
    else:
        dc = np.full(len(pts), np.inf)
    return pts, g, dc


def _flux(flow: LatticeFlow, lattice: Lattice, theta: float) -> float:
    """Flux through ``x = S/2`` (its fluid part; :func:`validation.flow_crosscheck.line_flux`)
    over ``S cos theta``."""
    from .flow_crosscheck import line_flux

    S = lattice.spacing
    return line_flux(flow.velocity, lattice, 0, S / 2) / (S * math.cos(theta))


def _ladder(quick: bool) -> tuple[float, float, float]:
    return (0.1, 0.05, 0.025) if quick else (0.08, 0.04, 0.02)


def table_checks(name: str, ob: dict, quick: bool) -> tuple[list, dict]:
    """The table checks of one shape (module docstring) and their data."""
    t0 = time.perf_counter()
    lattice = lattice_of(ob)
    tol = TOL_QUICK if quick else TOL
    base = fem_table_sizes()
    hs = _ladder(quick)
    solves = [fem.solve(lattice, sizes=dataclasses.replace(base, h=h)) for h in hs]
    table_h = hs[1] if quick else base.h
    sol_t = solves[hs.index(table_h)]
    n = 128 if quick else DEFAULT_GRID
    table = build(lattice, n, method="fem", fem_sizes=dataclasses.replace(base, h=table_h),
                  solution=sol_t)
    smooth = lattice.shape.smooth
    ref = bem.solve(lattice) if smooth else solves[hs.index(table_h) + 1]
    pts, g, dc = _points(lattice, POINTS, seed=sum(map(ord, name)))
    flow = LatticeFlow(table, THETA)
    err = np.abs(flow.velocity(pts) - ref.velocity(pts, THETA)).max(axis=1)
    far = dc > CORNER_ZONE
    zones = {"bulk": far & (g > 0.02), "wall": far & (g <= 0.02), "corner": ~far}
    u = [s.velocity(pts[far], THETA) for s in solves]
    rms = [float(np.sqrt(np.mean((a - b) ** 2))) for a, b in ((u[0], u[1]), (u[1], u[2]))]
    mx = [float(np.abs(a - b).max()) for a, b in ((u[0], u[1]), (u[1], u[2]))]
    d1, d2 = rms
    order = math.log2(d1 / d2)
    flux = _flux(flow, lattice, THETA)
    wall = time.perf_counter() - t0
    common = {"case": name, "obstacles": {k: v for k, v in ob.items() if k != "file"},
              "table_h": table_h, "grid": n, "theta": THETA, "ladder": list(hs),
              "reference_solve": "bem" if smooth else f"fem h={hs[hs.index(table_h) + 1]}"}
    src = ("boundary-integral solve (flow.bem)" if smooth else
           "FEM solve at half the table's mesh size (flow.fem)")
    checks = []
    for zone, mask in zones.items():
        if not mask.any():
            continue
        checks.append(compare(f"{name}.table.{zone}", f"max |u_table - u_ref| ({zone}) / u_inf",
                              float(err[mask].max()), 0.0, src, tol[zone], wall, mode="abs",
                              points=int(mask.sum()), median=float(np.median(err[mask])),
                              **common))
    checks.append(compare(f"{name}.fem.order", "observed order of the FEM velocity (RMS over "
                          "the sample points)", order, ORDER_MIN,
                          "P2 Taylor-Hood: 3 (smooth boundary)", 0.0, wall, mode="lower",
                          d_rms=rms, d_max=mx, order_max=math.log2(mx[0] / mx[1]), **common))
    checks.append(compare(f"{name}.flux", "table flux through x = S/2 over S cos Theta", flux,
                          1.0, "mass conservation", tol["flux"], wall, **common))
    if smooth:
        checks.append(compare(f"{name}.drag", "FEM drag F/(mu U)", sol_t.drag, ref.drag,
                              "boundary-integral solve (flow.bem)", tol["drag"], wall, **common))
    data = {"errors": {z: err[m].tolist() for z, m in zones.items()},
            "gaps": {z: g[m].tolist() for z, m in zones.items()},
            "order": order, "d_rms": rms, "d_max": mx, "flux": flux,
            "build_s": table.metadata["build_s"], "dofs": sol_t.dofs, "wall_s": wall}
    return checks, data


def contact_checks(name: str, ob: dict, scenes: int) -> tuple[list, dict]:
    """The robustness sweep's scenes ``0 .. scenes - 1`` among this shape's pillars."""
    from .contact_robustness import run_sweep

    t0 = time.perf_counter()
    shape = {k: v for k, v in ob.items() if k != "spacing"}
    rows = run_sweep(scenes, ((shape, float(ob["spacing"])),))
    wall = time.perf_counter() - t0
    done = [r for r in rows if r["completed"]]
    common = {"case": name, "scenes": scenes}
    src = "hard contact (physics.md s.4a): complete, no node inside, no step collapse"
    checks = [
        compare(f"{name}.contact.completed", "scenes that did not complete", len(rows) - len(done),
                0, src, 0, wall, mode="abs", **common),
        compare(f"{name}.contact.penetrating", "accepted states with a node inside (audit)",
                sum(r["penetrating"] + r["unchecked"] for r in done), 0, src, 0, wall,
                mode="abs", **common),
        compare(f"{name}.contact.min_dt", "smallest step over dt", min(
            (r["min_dt_ratio"] for r in done), default=0.0), 0.01, src, 0.0, wall,
            mode="lower", **common)]
    if make_shape(shape["shape"], **{k: v for k, v in shape.items()
                                     if k != "shape"}).min_curvature_radius() == 0.0:
        # corners: segments are constrained too, so no accepted state has one across a pillar
        checks.append(compare(
            f"{name}.contact.segment_cut", "deepest cut of a segment into a pillar (audit) / a",
            max((r["segment_depth"] for r in done), default=math.inf), 0.0,
            "hard contact at corners (fiber.contact.hard): no segment across a corner", 0.0,
            wall, mode="abs", **common))
    return checks, {"rows": rows}


#: The equilibrium case among triangles: the contact validation's short case.
EQUILIBRIUM = {"L_over_a": 0.7, "lp_over_L": 1.0, "nodes": 16, "seed": 52, "ref_seed": 5252,
               "obstacles": {"shape": "regular_polygon", "sides": 3, "diameter": 1.0,
                             "spacing": 1.2}}
EQ_RUN = (64, 50_000)


def run_shapes(quick: bool, case_names=None) -> Outcome:
    names = list(case_names or (QUICK_CASES if quick else CASE_NAMES))
    table = cases()
    checks, data = [], {"cases": {}}
    for name in names:
        c, d = table_checks(name, table[name], quick)
        checks += c
        data["cases"][name] = d
        if not quick:
            c, d = contact_checks(name, table[name], 4)
            checks += c
            data["cases"][name]["contact"] = d
    if not quick and "triangle" in names:
        from .contact_equilibrium import DT, T_END, restricted_gibbs

        c, d, _ = restricted_gibbs("triangle", EQUILIBRIUM, *EQ_RUN, DT, T_END, "shapes")
        checks += [dataclasses.replace(x, name=x.name.replace("shapes.triangle",
                                                              "triangle.equilibrium"))
                   for x in c]
        data["equilibrium"] = d
    return Outcome(checks, data)


def plot(outcome: Outcome, outdir) -> list[Figure]:
    """Error distribution per shape and zone (the report's figure)."""
    from pathlib import Path

    import matplotlib.pyplot as plt

    from .plotting import save_figure

    cs = outcome.data.get("cases", {})
    if not cs:
        return []
    fig, ax = plt.subplots(figsize=(8, 3.6))
    colors = {"bulk": "C0", "wall": "C1", "corner": "C3"}
    for i, (name, d) in enumerate(cs.items()):
        for j, zone in enumerate(("bulk", "wall", "corner")):
            e = np.asarray(d["errors"].get(zone, []))
            if e.size:
                x = i + (j - 1) * 0.25
                ax.boxplot(np.maximum(e, 1e-12), positions=[x], widths=0.2, whis=(0, 100),
                           showfliers=False, patch_artist=True,
                           boxprops={"facecolor": colors[zone], "alpha": 0.5},
                           medianprops={"color": "k"})
    ax.set_yscale("log")
    ax.set_xticks(range(len(cs)), list(cs), rotation=25, ha="right")
    ax.set_ylabel("|u_table - u_ref| / u_inf")
    for zone, c in colors.items():
        ax.plot([], [], color=c, lw=6, alpha=0.5, label=zone)
    ax.legend(frameon=False, ncol=3, fontsize=8)
    ax.set_title("FEM flow tables: velocity error by zone (whiskers: min to max)")
    return [save_figure(fig, Path(outdir) / "shapes_table_errors.png", "Velocity error of each shape's FEM flow table against an independent "
                         "reference (BEM for smooth shapes, FEM at half the mesh size otherwise), "
                "in the bulk, the wall layer (< 0.02 a) and within 0.05 a of a corner.")]


register("shapes", "Pillars of any shape: FEM flow tables, contact, equilibrium",
         description=("Every pillar shape's flow table (built by FEM where the BEM does not "
                      "apply) against an independent solve, with the observed order and mass "
                      "conservation; in full mode the hard contact's robustness sweep per shape "
                      "and the equilibrium among triangular pillars against the exact sampler."),
         plot=plot, cases=CASE_NAMES, quick_s=25.0)(
    lambda quick, cases=None: run_shapes(quick, cases))

__all__ = ["CASE_NAMES", "QUICK_CASES", "case_for", "cases", "contact_checks", "lattice_of", "run_shapes", "table_checks"]
