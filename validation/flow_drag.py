"""Validation ``flow-drag``: the FEM cell solve against the drag of square cylinder arrays.

References (``shared/references.md`` section 1):

- high-precision integral-equation drag ``F/(mu U)`` at ``c = 0.05 ... 0.6`` (tolerance 1e-5
  at the default mesh size);
- Sangani & Acrivos (1982) Table 1 is plotted, not checked: at ``c = 0.6`` their 1763 differs
  from the high-precision 1763.573 by more than print rounding (their series converges slowly
  in dense arrays), so it cannot serve as a tight target;
- the observed order of convergence in ``h`` of the drag error, asserted ``4 +- 0.25``
  (absolute). Why 4: the forcing is a unit body force and ``D = S^2 / U`` with ``U`` the mean
  of ``u . e``, i.e. the energy functional ``(f, u) = a(u, u)``, whose error is
  ``a(e_u, e_u) + 2 (div u_h, p - p_h) = O(h^2 h^2)`` for Taylor-Hood P2/P1; the geometry is
  isoparametric (every pillar node, mid-edge ones too, on the exact circle: boundary deviation
  and fluid-area error ``O(h^4)``), so it does not cap the rate (with straight edges the order
  drops to 2). Quadrature (orders 5, 7, 10 agree to 7 digits) and the pressure gauge play no
  part. Meshes ``h >= 0.07`` are pre-asymptotic at ``c = 0.4``: ``e / h^4`` doubles from
  ``h = 0.2`` to ``0.05`` and then levels at about 0.18 (a ``(1 - 3 h)`` correction), which is
  why fits over ``h = 0.2 .. 0.07`` read 3.4-3.6. The fit uses ``h = 0.07 .. 0.025`` (quick)
  and ``0.05 .. 0.018`` (full): measured 3.80-3.92 and 3.84-3.93 over five mesh families
  (all ``h`` scaled by 0.96-1.04); local slopes scatter by +-0.4 because the unstructured
  meshes vary ``e / h^4`` by a few per cent, so only a fit over four meshes is asserted;
- Theta-independence: for a square array the drag does not depend on the direction of the
  pressure gradient; with the x- and y-driven problems solved separately on the same
  (not exactly symmetric) mesh, ``D(Theta)`` must agree with ``D(0)`` within 2e-7;
- the dilute limit, Hasimoto (1959) + Sangani-Acrivos terms, at ``c = 0.01``: the published
  constant 0.738 carries 3 decimals, so the tolerance is its rounding (5e-4) over the
  denominator; the constant implied by the FEM drag is reported with it (a check on it would
  be the same inequality);
- the near-touching limit at ``c = 0.75`` against lubrication theory (stated accuracy 0.1 %).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from flow import Lattice, fem

from . import references as ref
from .check import compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register

DRAG_TOL = 1e-5
ORDER_EXPECTED, ORDER_TOL = 4.0, 0.25  # absolute: [3.75, 4.25]
#: Mesh sizes of the order fit (asymptotic range, see the module docstring).
ORDER_H_QUICK, ORDER_H_FULL = (0.07, 0.05, 0.035, 0.025), (0.05, 0.035, 0.025, 0.018)
THETA_TOL = 2e-7  # measured at most 2.6e-8 (Theta = pi/4)
DILUTE_C = 0.01
LUBRICATION_C, LUBRICATION_TOL = 0.75, 1e-3


def _drag_checks(data: dict) -> list:
    checks = []
    for c, d_ref in ref.DRAG_HIGH_PRECISION.items():
        t0 = time.perf_counter()
        sol = fem.solve(Lattice.from_area_fraction(c), fem.DEFAULT_H)
        wall = time.perf_counter() - t0
        data.setdefault("fem", []).append({"c": c, "drag": sol.drag, "dofs": sol.dofs,
                                           "wall_s": wall, "div": sol.divergence_error})
        checks.append(compare(f"flow_drag.fem.c{c:g}", "dimensionless drag F/(mu U)", sol.drag,
                              d_ref, ref.DRAG_HIGH_PRECISION_SOURCE, DRAG_TOL, wall, c=c,
                              h=fem.DEFAULT_H, dofs=sol.dofs,
                              divergence_error=sol.divergence_error))
    return checks


def _order_check(quick: bool, data: dict):
    c = 0.4
    hs = list(ORDER_H_QUICK if quick else ORDER_H_FULL)
    t0 = time.perf_counter()
    errs, dofs = [], []
    for h in hs:
        sol = fem.solve(Lattice.from_area_fraction(c), h)
        errs.append(abs(sol.drag / ref.DRAG_HIGH_PRECISION[c] - 1))
        dofs.append(sol.dofs)
    order = float(np.polyfit(np.log(hs), np.log(errs), 1)[0])
    data["convergence"] = {"c": c, "h": hs, "rel_error": errs, "dofs": dofs, "order": order}
    return compare("flow_drag.fem.order_h", "observed order of the drag error in h", order,
                   ORDER_EXPECTED, "Taylor-Hood P2/P1 energy functional a(u, u), "
                   "isoparametric geometry: O(h^4)", ORDER_TOL, time.perf_counter() - t0,
                   mode="abs", c=c, h=hs, dofs=dofs)


def _theta_checks(data: dict) -> list:
    c = 0.4
    t0 = time.perf_counter()
    sol = fem.solve(Lattice.from_area_fraction(c), fem.DEFAULT_H, use_symmetry=False)
    wall = time.perf_counter() - t0
    thetas = [np.pi / 8, np.pi / 6, np.pi / 4]
    data["theta"] = {"c": c, "theta": thetas, "drag": [sol.drag_at(t) for t in thetas],
                     "drag0": sol.drag_at(0.0)}
    return [compare(f"flow_drag.theta.{k}", "drag at Theta / drag at 0", sol.drag_at(t),
                    sol.drag_at(0.0), "square-array symmetry (isotropic permeability)",
                    THETA_TOL, wall, c=c, theta=t) for k, t in zip(("pi_8", "pi_6", "pi_4"), thetas)]


def _dilute_checks(data: dict) -> list:
    t0 = time.perf_counter()
    sol = fem.solve(Lattice.from_area_fraction(DILUTE_C), fem.DEFAULT_H)
    wall = time.perf_counter() - t0
    d_h = ref.hasimoto_drag(DILUTE_C)
    denom = 4 * np.pi / d_h
    const = ref.hasimoto_constant_from_drag(DILUTE_C, sol.drag)
    data["dilute"] = {"c": DILUTE_C, "drag": sol.drag, "hasimoto": d_h, "constant": const}
    # one check: the implied constant's error is this one's times 4 pi / d_h exactly, so a
    # second check on it would be the same inequality
    return [
        compare("flow_drag.dilute.hasimoto", "dimensionless drag F/(mu U)", sol.drag, d_h,
                "Hasimoto 1959 + Sangani & Acrivos 1982 terms", 5e-4 / denom, wall, c=DILUTE_C,
                implied_constant=const, published_constant=ref.HASIMOTO_CONSTANT),
    ]


def _lubrication_check(data: dict):
    t0 = time.perf_counter()
    sol = fem.solve(Lattice.from_area_fraction(LUBRICATION_C), fem.DEFAULT_H)
    wall = time.perf_counter() - t0
    data["lubrication"] = {"c": LUBRICATION_C, "drag": sol.drag}
    return compare("flow_drag.lubrication.c0.75", "dimensionless drag F/(mu U)", sol.drag,
                   ref.lubrication_drag(LUBRICATION_C), "lubrication limit, references.md s1",
                   LUBRICATION_TOL, wall, c=LUBRICATION_C, dofs=sol.dofs)


def plot(out: Outcome, outdir: Path) -> list[Figure]:
    plt = pyplot()
    d = out.data
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    cs = np.geomspace(0.004, 0.3, 100)
    ax.loglog(cs, [ref.hasimoto_drag(c) for c in cs], "k:", label="Hasimoto + S&A terms")
    cl = np.linspace(0.55, 0.77, 50)
    ax.loglog(cl, [ref.lubrication_drag(c) for c in cl], "k--", label="lubrication")
    ax.loglog(list(ref.DRAG_HIGH_PRECISION), list(ref.DRAG_HIGH_PRECISION.values()), "ks",
              mfc="none", ms=9, label="high precision")
    ax.loglog(list(ref.DRAG_SANGANI_ACRIVOS) + [0.75],
              list(ref.DRAG_SANGANI_ACRIVOS.values()) + [ref.DRAG_SANGANI_ACRIVOS_075], "b^",
              mfc="none", ms=7, label="Sangani & Acrivos")
    fem_pts = d["fem"] + [d["dilute"], d["lubrication"]]
    ax.loglog([p["c"] for p in fem_pts], [p["drag"] for p in fem_pts], "r.", ms=8,
              label=f"FEM, h = {fem.DEFAULT_H}")
    ax.set(xlabel="area fraction c", ylabel="drag F / (mu U)")
    ax.legend(fontsize=8)
    errs = [abs(p["drag"] / ref.DRAG_HIGH_PRECISION[p["c"]] - 1) for p in d["fem"]]
    ax2.semilogy([p["c"] for p in d["fem"]], errs, "ro-", label="FEM vs high precision")
    ax2.semilogy([p["c"] for p in d["fem"]],
                 [abs(ref.DRAG_SANGANI_ACRIVOS[p["c"]] / ref.DRAG_HIGH_PRECISION[p["c"]] - 1)
                  for p in d["fem"]], "b^--", mfc="none", label="Sangani & Acrivos vs high prec.")
    ax2.axhline(DRAG_TOL, color="gray", lw=0.8, label="tolerance")
    ax2.set(xlabel="area fraction c", ylabel="relative difference")
    ax2.legend(fontsize=8)
    f1 = save_figure(fig, outdir / "flow_drag_vs_c.png", "Drag of the square array versus area "
                     "fraction: FEM against the references (left); relative differences (right). Look "
                     "for the FEM points below the grey tolerance at every c.")
    cv = d["convergence"]
    fig, ax = plt.subplots(figsize=(5, 4))
    h = np.array(cv["h"])
    ax.loglog(h, cv["rel_error"], "o-", label=f"FEM, c = {cv['c']}: order {cv['order']:.2f}")
    ax.loglog(h, cv["rel_error"][0] * (h / h[0]) ** 4, "k--", label="slope 4")
    ax.axhline(DRAG_TOL, color="gray", lw=0.8, label="tolerance 1e-5")
    ax.set(xlabel="mesh size h / a", ylabel="relative drag error")
    ax.legend()
    return [f1, save_figure(fig, outdir / "flow_drag_convergence.png",
                            "Relative drag error versus mesh size in the asymptotic range (self-similar "
                            "meshes; coarser ones are pre-asymptotic at c = 0.4), against slope "
                            "4: the fitted order is the check.")]


@register("flow-drag", "Stokes drag of the square array (FEM)", __doc__.split("\n\n")[0],
          plot=plot, quick_s=15)
def run(quick: bool) -> Outcome:
    data: dict = {}
    checks = _drag_checks(data) + [_order_check(quick, data)]
    checks += _theta_checks(data) + _dilute_checks(data) + [_lubrication_check(data)]
    return Outcome(checks, data)
