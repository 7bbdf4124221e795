"""Study ``shapes`` (beyond the paper): does the pillar's shape change transport and sorting?

At equal porosity ``eps = EPS`` (the paper's lattice has 0.455) every pillar has the circle's
area ``pi a^2 / 4``, so all share the spacing ``lambda = sqrt(pi / (4 (1 - eps))) a`` and the
studies' porosity and cell-crossing time hold unchanged (:mod:`transport.studies.lattice`).
Shapes (:func:`shape_cases`): the circle; an ellipse of aspect ratio ``ASPECT`` with its major
axis along the mean flow and across it; a rounded square (corner radius ``0.1 a``); the
equilateral triangle, with sharp tips and with its tips rounded by ``TIP_ROUNDING``.

**The triangle cannot reach ``eps = 0.45``**, for two reasons. Geometry: an equilateral
triangle's translates by a square (or rectangular) lattice fill at most ``c = 0.5387`` of the
plane, touching (turned by 15 degrees; the lattice's points must stay out of the triangle's
difference body, a regular hexagon; :meth:`flow.lattice.Lattice.touching_spacing`), so
``eps >= 0.461``. The suite: its cell solvers, flow tables and contact search take one pillar
inside each cell ``[-S/2, S/2]^2``, which a centred triangle of area ``pi/4`` fits only from
``eps = 0.652`` (turned by 15 degrees, its best). It runs at ``TRIANGLE_EPS = 0.66`` (gap
0.30 a) beside a circle at the same porosity, which is its reference.

**Sharp tips and the discrete filament.** The hard contact keeps every node outside and, at a
polygon's corners, every segment off the corner (:mod:`fiber.contact.hard`; before the segment
rows a tip passed between two nodes and hooked the segment). A sharp tip still holds a
filament the flow wraps around it: the chain then kinks at the node on the tip, and the tip's
normal cone lets the contact force lean anywhere within the kink, a friction that a smooth
filament does not have. Measured with a stiff filament pressed broadside onto a
triangle's tip in uniform flow, 0.05 a off its centre (``L/a = 1``, two members): it slides
off at ``mu_bar = 100`` (17 and 33 nodes); at ``1e3`` it stays wrapped at 17, 33 and 129 nodes
and slides off at 65; at ``1e4`` it stays at 17, 33 and 65. A circle of diameter ``0.2 a``
sheds it at once. The sharp tip's outcome does not converge in the node count. With the tips
rounded by ``0.05 a`` (an exact round, :attr:`flow.shapes.RegularPolygon.rounding`) it slides
off at ``1e3`` and ``1e4`` whenever the segments are shorter than the radius (33 and 65 nodes;
at 17, ``ds = 0.0625 > 0.05``, one member of two stays at ``1e3``). The study's filaments have
32 nodes: ``ds = 0.023 a`` (``L/a = 0.7``) and ``0.055 a`` (``1.7``). The paper's filament
(``mu_bar = 8e3``) is in the wrapped range, so the study runs the triangle both ways:
``triangle`` (sharp: what the discrete model gives) and ``triangle_rounded`` (tips of radius ``TIP_ROUNDING``, the same area; fabricated posts are
round at some radius, and this is the physically meaningful row).

Per shape, at the flow angle ``Theta = pi/6`` and the studies' settings (quick: 8 filaments
over 240 cells; full: 150 over 700):

- the paper's filament (``L/a = 0.7``, ``mu_bar = 8e3``, ``l_p/L = 20``): mean velocity along
  and across the flow, ``D_max`` (95 % intervals), the mode fractions by count and by time and
  the contact-time fraction (:func:`transport.studies.lattice.analyse`);
- the sorting pair of ``fig10`` (``L/a = 0.7`` at ``mu_bar = 120``, ``1.7`` at ``4e3``): the
  separation ``<d>(T)`` of the ensemble means (:func:`transport.sorting.separation`), at the
  paper's ``T = 8 a/u_inf`` and at the end of the run, with 95 % bootstrap intervals.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from . import Study, register
from . import lattice as lat
from .figures import _deg, _plt, _root, _write
from .lattice import Group
from .sorting import PAIR, T_PAPER, _at

EPS = 0.45
TRIANGLE_EPS = 0.66


def triangle_limits() -> dict[str, float]:
    """The largest area fractions of an equilateral triangle turned by 15 degrees (its best) in
    a square lattice: touching its translates (:meth:`flow.lattice.Lattice.touching_spacing`),
    and centred inside its cell (the suite's one pillar per cell), computed, not quoted."""
    from flow.lattice import Lattice
    from flow.shapes import RegularPolygon

    tri = RegularPolygon(3, 1.0, math.radians(15.0))
    touching = tri.area() / Lattice(3.0, tri).touching_spacing() ** 2
    in_cell = tri.area() / (2 * max(tri.half_extent())) ** 2
    return {"triangle_touching_area_fraction": float(touching),
            "triangle_in_cell_area_fraction": float(in_cell)}
#: Tip radius of the rounded triangle (units of ``a``).
TIP_ROUNDING = 0.05
ASPECT = 1.5
THETA = math.pi / 6
AREA = math.pi / 4


def spacing_for(eps: float) -> float:
    """The spacing at which a pillar of area ``pi/4`` leaves the porosity ``eps``."""
    return math.sqrt(AREA / (1.0 - eps))


def shape_cases() -> dict[str, dict[str, Any]]:
    """``name -> {"obstacles": shape table, "spacing", "eps", "label"}`` (module docstring)."""
    semi_y = math.sqrt(AREA / math.pi / ASPECT)
    semi_x = ASPECT * semi_y
    r = 0.1
    half = 0.5 * math.sqrt(AREA + (4 - math.pi) * r * r)
    side = math.sqrt(4 * AREA / math.sqrt(3))
    # rounded by rho (Steiner: area + perimeter rho + pi rho^2), the same area
    rho = TIP_ROUNDING
    side_r = (-3 * rho + math.sqrt(9 * rho**2 - math.sqrt(3) * (math.pi * rho**2 - AREA))) \
        / (math.sqrt(3) / 2)
    s45, s_tri = spacing_for(EPS), spacing_for(TRIANGLE_EPS)
    return {
        "circle": {"obstacles": {"shape": "circle", "diameter": 1.0}, "spacing": s45,
                   "eps": EPS, "label": "circle"},
        "ellipse_along": {"obstacles": {"shape": "ellipse", "semi_x": semi_x, "semi_y": semi_y,
                                        "angle": THETA},
                          "spacing": s45, "eps": EPS, "label": f"ellipse {ASPECT:g}:1 along"},
        "ellipse_across": {"obstacles": {"shape": "ellipse", "semi_x": semi_x,
                                         "semi_y": semi_y, "angle": THETA + math.pi / 2},
                           "spacing": s45, "eps": EPS, "label": f"ellipse {ASPECT:g}:1 across"},
        "rounded_square": {"obstacles": {"shape": "rounded_square", "half_side": half,
                                         "corner_radius": r},
                           "spacing": s45, "eps": EPS, "label": "rounded square"},
        "triangle": {"obstacles": {"shape": "regular_polygon", "sides": 3,
                                   "diameter": 2 * side / math.sqrt(3),
                                   "angle": math.radians(15.0)},
                     "spacing": s_tri, "eps": TRIANGLE_EPS,
                     "label": f"triangle (ε = {TRIANGLE_EPS:g})"},
        "triangle_rounded": {"obstacles": {"shape": "regular_polygon", "sides": 3,
                                           "diameter": 2 * side_r / math.sqrt(3),
                                           "angle": math.radians(15.0),
                                           "rounding": TIP_ROUNDING},
                             "spacing": s_tri, "eps": TRIANGLE_EPS,
                             "label": f"triangle, tips r = {TIP_ROUNDING:g} (ε = "
                                      f"{TRIANGLE_EPS:g})"},
        "circle_tri": {"obstacles": {"shape": "circle", "diameter": 1.0}, "spacing": s_tri,
                       "eps": TRIANGLE_EPS, "label": f"circle (ε = {TRIANGLE_EPS:g})"},
    }


#: The runs per shape: the paper's filament, and the sorting pair's two lengths.
RUNS = {"paper": (lat.ELL, lat.MU_BAR), "short": PAIR[0], "long": PAIR[1]}


def _groups(quick: bool) -> list[Group]:
    groups = []
    for name, case in shape_cases().items():
        for run, (ell, mu) in RUNS.items():
            sw = lat.sweep(quick, {}, theta=THETA, mu_bar=mu, ell=ell,
                           spacing=case["spacing"], obstacles=case["obstacles"])
            groups.append(Group(f"shapes-{name}-{run}", sw))
    return groups


def _scenes(quick: bool) -> list:
    return [s for g in _groups(quick) for s in g.sweep.scenes]


def run_shapes(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    from transport.modes import MODES
    from transport.sorting import separation

    root = _root(out, runs)
    groups = _groups(quick)
    lat.run_groups(groups, root, workers, attrs, progress)
    by = {g.tag: g for g in groups}
    names = list(shape_cases())
    cases = shape_cases()
    points, seps, rows = {}, {}, []
    e = np.array([math.cos(THETA), math.sin(THETA)])
    n_perp = np.array([-math.sin(THETA), math.cos(THETA)])
    for name in names:
        g = by[f"shapes-{name}-paper"]
        p = lat.analyse(g.point_paths(root, 0), g.sweep.scenes[0], quick)
        pair = []
        for run in ("short", "long"):
            gg = by[f"shapes-{name}-{run}"]
            pair.append(lat.analyse(gg.point_paths(root, 0), gg.sweep.scenes[0], quick))
        sep = separation(pair[0]["_track"], pair[1]["_track"], PAIR[0][1], PAIR[1][1])
        points[name], seps[name] = p, sep
        u, uci = np.asarray(p["mean_velocity"]), np.asarray(p["mean_velocity_ci95"])
        d8 = _at(sep.T, sep.mean_distance, T_PAPER)
        d8_ci = [_at(sep.T, sep.ci95[:, k], T_PAPER) for k in range(2)]
        rows.append({
            "shape": name, "label": cases[name]["label"], "eps": cases[name]["eps"],
            "spacing": cases[name]["spacing"], "U_along": float(u @ e),
            "U_along_ci95": float(np.hypot(*(uci * e))), "U_across": float(u @ n_perp),
            "U_across_ci95": float(np.hypot(*(uci * n_perp))),
            "D_max": p["d_max_a_uinf"], "D_max_ci95": p["d_max_a_uinf_ci95"],
            "fit_linear": p["fit_linear"], "contact_time": p["contact_time_fraction"],
            **{f"{m}_by_count": p["modes"][m]["fraction"] for m in MODES},
            **{f"{m}_by_time": p["modes"][m]["time_fraction"] for m in MODES},
            "d_at_T_paper": d8, "d_at_T_paper_ci95": d8_ci,
            "d_at_T_end": float(sep.mean_distance[-1]),
            "d_at_T_end_ci95": sep.ci95[-1].tolist(), "T_end": float(sep.T[-1]),
            "cells_traversed": p["cells_traversed"]})
    n = min(len(s.T) for s in seps.values())
    ds = xr.Dataset(
        {"mean_velocity": (("shape", "xy"), np.array([points[k]["mean_velocity"] for k in names]),
                           {"units": "u_inf"}),
         "mean_velocity_ci95": (("shape", "xy"),
                                np.array([points[k]["mean_velocity_ci95"] for k in names])),
         "d_max": (("shape",), np.array([points[k]["d_max_a_uinf"] for k in names]),
                   {"units": "a u_inf"}),
         "d_max_ci95": (("shape",), np.array([points[k]["d_max_a_uinf_ci95"] for k in names])),
         "mode_fraction": (("shape", "mode"), np.array(
             [[points[k]["modes"][m]["fraction"] for m in MODES] for k in names])),
         "mode_time_fraction": (("shape", "mode"), np.array(
             [[points[k]["modes"][m]["time_fraction"] for m in MODES] for k in names])),
         "contact_time": (("shape",), np.array([points[k]["contact_time_fraction"]
                                                for k in names])),
         "porosity": (("shape",), np.array([cases[k]["eps"] for k in names])),
         "spacing": (("shape",), np.array([cases[k]["spacing"] for k in names]), {"units": "a"}),
         "separation": (("shape", "T"), np.array([seps[k].mean_distance[:n] for k in names]),
                        {"units": "a"}),
         "separation_lo": (("shape", "T"), np.array([seps[k].ci95[:n, 0] for k in names])),
         "separation_hi": (("shape", "T"), np.array([seps[k].ci95[:n, 1] for k in names]))},
        {"shape": names, "mode": list(MODES), "xy": ["x", "y"],
         "T": (("T",), seps[names[0]].T[:n], {"units": "a/u_inf"})},
        {"theta": THETA, "eps": EPS, "triangle_eps": TRIANGLE_EPS, "pair": str(PAIR),
         "T_paper": T_PAPER})
    _write(ds, out / "shapes.nc", groups, root)
    _plot(out / "shapes.png", names, cases, rows, seps, groups, quick)
    return {"study": "shapes", "quick": quick, "data": "shapes.nc", "figures": ["shapes.png"],
            "captions": {"shapes.png": CAPTION},
            "settings": dict(lat.SETTINGS[quick]), "theta": THETA, "eps": EPS,
            "triangle_eps": TRIANGLE_EPS, **triangle_limits(),
            "caveats": [("triangle (sharp tips): a filament the flow wraps around a tip kinks "
                         "at the node on it, and the tip's normal cone holds it there (a "
                         "friction of the discrete chain, not converged in the node count); "
                         "triangle_rounded (tips of radius "
                         f"{TIP_ROUNDING:g} a) is the physically meaningful row")],
            "units": {"length": "a", "time": "a/u_inf", "D_max": "a u_inf",
                      "U": "u_inf"},
            "table": [{k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()
                       if not k.endswith("ci95") or k.startswith(("U_", "D_", "d_at_T_paper"))}
                      for r in rows],
            "rows": rows, "points": {k: lat.public(p) for k, p in points.items()}}


def _plot(path: Path, names, cases, rows, seps, groups, quick) -> None:
    from transport.modes import MODES

    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5))
    ax = axes[0, 0]  # (a) the pillars, one cell of each lattice
    pitch = 1.25 * max(cases[n]["spacing"] for n in names)  # cells side by side, apart
    for i, name in enumerate(names):
        sc = next(g for g in groups if g.tag == f"shapes-{name}-paper").sweep.scenes[0]
        S = cases[name]["spacing"]
        off = np.array([i % 3, -(i // 3)]) * pitch
        _cell(ax, sc.obstacles.obstacle, off, S, f"C{i}")
        ax.text(off[0], off[1] - 0.5 * S - 0.08, cases[name]["label"].replace(" (", "\n("),
                ha="center", va="top", fontsize=6)
    row, col = divmod(len(names), 3)  # the first free place after the cells
    x0, y0 = (col - 0.3) * pitch, -row * pitch
    ax.annotate("", xy=(x0 + 0.5 * math.cos(THETA), y0 + 0.5 * math.sin(THETA)), xytext=(x0, y0),
                arrowprops={"arrowstyle": "->"})
    ax.text(x0 + 0.6, y0, f"flow, Θ = {_deg(THETA)}", fontsize=7, va="center")
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("(a) the pillars: equal area πa²/4, one cell each", fontsize=8)
    x = np.arange(len(names))
    labels = [cases[n]["label"] for n in names]
    ax = axes[0, 1]  # (b) velocity
    ax.errorbar(x, [r["U_along"] for r in rows], [r["U_along_ci95"] for r in rows], fmt="o",
                capsize=3, label="along the flow")
    ax.errorbar(x + 0.1, [r["U_across"] for r in rows], [r["U_across_ci95"] for r in rows],
                fmt="s", capsize=3, label="across")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xticks(x, labels, rotation=25, ha="right", fontsize=7)
    ax.set_ylabel("U [u_inf]")
    ax.legend(fontsize=7)
    ax.set_title("(b) mean velocity of the paper's filament (L/a = 0.7, μ̄ = 8e3), 95 % CI",
                 fontsize=8)
    ax = axes[0, 2]  # (c) D_max
    ax.errorbar(x, [r["D_max"] for r in rows], [r["D_max_ci95"] for r in rows], fmt="o",
                capsize=3, color="C2")
    for xi, r in zip(x, rows):
        if not r["fit_linear"]:
            ax.annotate("not linear", (xi, r["D_max"]), fontsize=6, xytext=(3, 3),
                        textcoords="offset points")
    ax.set_xticks(x, labels, rotation=25, ha="right", fontsize=7)
    ax.set_ylabel("D_max [a u_inf]")
    ax.set_title("(c) largest dispersion coefficient, 95 % CI", fontsize=8)
    ax = axes[1, 0]  # (d) modes by time
    bottom = np.zeros(len(names))
    for k, m in enumerate(MODES):
        v = np.nan_to_num([r[f"{m}_by_time"] for r in rows])
        ax.bar(x, v, bottom=bottom, color=f"C{k}", alpha=0.7, label=m)
        bottom += v
    ax.plot(x, [r["contact_time"] for r in rows], "k_", ms=14, mew=2,
            label="time in contact (gap < 0.05 a)")
    ax.set_xticks(x, labels, rotation=25, ha="right", fontsize=7)
    ax.set_ylabel("share of the encounter time")
    ax.legend(fontsize=6, ncol=2)
    ax.set_title("(d) encounter modes by time spent in them", fontsize=8)
    ax = axes[1, 1]  # (e) <d>(T)
    for i, name in enumerate(names):
        s = seps[name]
        ax.plot(s.T, s.mean_distance, color=f"C{i}", label=cases[name]["label"])
        ax.fill_between(s.T, s.ci95[:, 0], s.ci95[:, 1], color=f"C{i}", alpha=0.15, lw=0)
    ax.axvline(T_PAPER, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("T [a / u_inf]")
    ax.set_ylabel("<d>(T) [a]")
    ax.legend(fontsize=7)
    ax.set_title(f"(e) separation of the pair L/a = {PAIR[0][0]:g} (μ̄ = {PAIR[0][1]:g}) and "
                 f"{PAIR[1][0]:g} (μ̄ = {PAIR[1][1]:g}), 95 % bands", fontsize=8)
    ax = axes[1, 2]  # (f) <d>(T_paper)
    d8 = np.array([r["d_at_T_paper"] for r in rows])
    lo = np.array([r["d_at_T_paper_ci95"][0] for r in rows])
    hi = np.array([r["d_at_T_paper_ci95"][1] for r in rows])
    ax.errorbar(x, d8, [np.clip(d8 - lo, 0, None), np.clip(hi - d8, 0, None)], fmt="o",
                capsize=3, color="C4")
    ax.set_xticks(x, labels, rotation=25, ha="right", fontsize=7)
    ax.set_ylabel(f"<d>(T = {T_PAPER:g}) [a]")
    ax.set_title("(f) separation at the paper's T, 95 % CI", fontsize=8)
    s = lat.SETTINGS[quick]
    fig.suptitle(f"Pillar shape at equal porosity ε = {EPS:g} (the triangle at "
                 f"{TRIANGLE_EPS:g}: it cannot reach {EPS:g}), Θ = {_deg(THETA)}; "
                 f"{s['members']} filaments over {s['cells']} cells", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _cell(ax, shape, centre, S, color) -> None:
    """One cell (square of side ``S``) with its pillar, centred at ``centre``."""
    from matplotlib.patches import Rectangle

    t = np.linspace(0, 2 * math.pi, 400)
    b = shape.boundary(t)
    ax.fill(centre[0] + b[0], centre[1] + b[1], color=color, alpha=0.6, lw=0)
    ax.add_patch(Rectangle(centre - S / 2, S, S, fill=False, lw=0.6, color="0.5"))


CAPTION = (
    "Pillars of equal area at equal porosity (the triangle, which cannot reach ε = 0.45 in a "
    "square lattice with one pillar per cell, at 0.66 beside a circle at 0.66): (b) the mean velocity of the paper's "
    "filament along and across the flow; (c) D_max; (d) the encounter modes by time and the "
    "time in contact; (e) the separation <d>(T) of the sorting pair; (f) <d> at the paper's "
    "T = 8 a/u_inf. 95 % bootstrap intervals over filaments.")

register(Study("shapes", "Pillar shape: transport and sorting at equal porosity",
               "The circle, an ellipse along and across the flow, a rounded square and the "
               "triangle at equal porosity: mean velocity, D_max, mode fractions and the "
               "sorting pair's separation <d>(T), with CIs.", _scenes, run_shapes))
