"""Studies ``fig10`` (the paper's Fig 10: sorting two lengths) and ``bandpass`` (beyond the
paper: transport against length in one device, and the resolution a device of a given length
reaches).

**fig10.** The paper's pair (its section 4): ``L/a = 0.7`` at ``mu_bar = 120`` and ``L/a = 1.7``
at ``mu_bar = 4e3``, both at ``l_p/L = 20``, in the lattice ``lambda/a = 1.2``, over the flow
angles (quick: the studies' four, full: ``0 ... pi/4`` every ``pi/24``). Per angle:

- (a) one filament of each length (the member of median distance travelled), both moved by a
  lattice vector into the same starting cell, over ``T_PAPER``;
- (c) the ensemble-mean centre-of-mass displacement of each length, ``x`` and ``y`` against
  time, 95 % bands over filaments;
- (d) the separation ``<d>(T)`` (:func:`transport.sorting.separation`) at ``T = T_PAPER`` and at
  the end of the run against the angle, 95 % bootstrap intervals;
- (b) the dominant mode (:func:`transport.modes.dominant`, each filament's first 100
  encounters), by count of encounters and by time spent in them, per length and angle, with
  the bootstrap probability that it leads; quick: the
  pair's two lengths, full: :data:`PHASE_LENGTHS`, whose ``mu_bar`` follows the pair's own
  power law (:func:`phase_mu_bar`).

Time is in ``a / u_inf``: one clock for both lengths at one flow (``tau`` grows as ``L^4/c``).
The paper's ``T = 8`` is read in these units: in them the mean interstitial flow crosses about
15 cells, where the paper sees the pair part "after interacting only with 6-7 pillars"; in the
long filament's ``tau`` it would be ``3.2e4 a/u_inf``, 40 times the paper's runs.

**bandpass.** One device, physical units (:mod:`fiber.physical`): the flow, ``B``, the
filament's diameter and the viscosity fixed (:data:`DEVICE`, set so that ``L/a = 0.7`` is the
pair's short filament: ``mu_bar = 120``, ``l_p/L = 20``), lengths :data:`BANDPASS_LENGTHS` at
:data:`BEST_THETA`. Each length sets ``mu_bar`` (about ``L^4/c``), ``c`` and ``l_p/L`` (``1/L``).
The paper's pair is not one such device: its long filament would have ``mu_bar = 3.6e3`` and
``l_p/L = 8.2`` here. The figure: the mean velocity along and across the flow, ``D`` along the
flow and ``D_max``, and the mode fractions against ``L/a`` (the band-pass curve); and the
resolution (:func:`transport.sorting.resolution`) of the paper's pair and of the device's
``0.7``/``1.7`` pair against the device length, measured within the run and extrapolated from
``dU`` and ``D`` beyond it. In the weakest flows of the sweep the step is held at the pair's
(``DT_MU / 120``, 1/38 of the first bending mode's relaxation time): ``dt_mu_floor``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..figstyle import readable_log_ticks
from . import Study, register
from . import lattice as lat
from .figures import MODES_CAPTION, _deg, _numerical_note, _plt, _root, _write, mode_outputs
from .lattice import Group

#: The paper's pair: ``(L/a, mu_bar)``; ``l_p/L = 20`` for both (:data:`lattice.LP_OVER_L`).
PAIR = ((0.7, 120.0), (1.7, 4e3))
#: The paper's separation time (``a / u_inf``; module docstring).
T_PAPER = 8.0
#: Flow angles: quick, the studies' four; full, every pi/24 from 0 to pi/4.
FIG10_THETAS = {True: lat.THETAS, False: tuple(k * math.pi / 24 for k in range(7))}
#: Lengths of the phase chart (Fig 10b).
PHASE_LENGTHS = {True: tuple(ell for ell, _ in PAIR), False: (0.4, 0.7, 1.0, 1.3, 1.7)}
#: Each filament's first encounters that decide its length's dominant mode (the paper's 100).
DOMINANT_FIRST = 100
#: The dominant mode by count of encounters and by time spent in them.
BY = ("count", "time")
#: The band-pass sweep's angle: the paper's best for sorting (its Fig 10d), and ours
#: (``fig10``'s ``best_theta``; closing note of the sorting issue).
BEST_THETA = math.pi / 6
BANDPASS_LENGTHS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.7, 2.0, 2.4)
#: The step floor of the band-pass sweep (module docstring).
DT_MU_FLOOR = PAIR[0][1]
#: The band-pass device's pillar diameter (um), filament diameter (nm), viscosity (mPa s) and
#: temperature (K); ``B`` and ``u_inf`` follow from the short filament (:func:`device`).
PILLAR_UM, FILAMENT_NM, VISCOSITY, TEMPERATURE = 10.0, 25.0, 1.0, 298.15
#: Device lengths (a) at which the band-pass figure reads the resolution of neighbours.
READ_AT = 1e3


def phase_mu_bar(ell: float) -> float:
    """``mu_bar`` of a filament of length ``ell`` at the pair's flow: the pair's own values for
    its lengths, else the power law through them, ``120 (ell / 0.7)^p`` with
    ``p = ln(4e3 / 120) / ln(1.7 / 0.7) = 3.95`` (``L^4`` with ``c`` growing slowly)."""
    for e, mu in PAIR:
        if math.isclose(ell, e):
            return mu
    (l1, m1), (l2, m2) = PAIR
    return m1 * (ell / l1) ** (math.log(m2 / m1) / math.log(l2 / l1))


def _length_group(quick: bool, ell: float) -> Group:
    """The angle sweep of the length ``ell`` at :func:`phase_mu_bar`."""
    return Group(f"sort-ell{ell:g}", lat.sweep(quick, {"flow.theta": FIG10_THETAS[quick]},
                                              theta=0.0, ell=ell, mu_bar=phase_mu_bar(ell)))


def _fig10_groups(quick: bool) -> list[Group]:
    lengths = sorted({*PHASE_LENGTHS[quick], *(e for e, _ in PAIR)})
    return [_length_group(quick, ell) for ell in lengths]


def _pair(groups: list[Group]) -> tuple[Group, Group]:
    by = {g.sweep.scenes[0].filament.L_over_a: g for g in groups}
    return by[PAIR[0][0]], by[PAIR[1][0]]


def _mean_path(track, scale: float):
    """Ensemble-mean displacement from the start ``(G, 2)`` and its 95 % half-width, times in
    the common unit."""
    d = track.com - track.com[:, :1]
    m = d.shape[0]
    return (scale * (track.time - track.time[0]), d.mean(axis=0),
            1.96 * d.std(axis=0, ddof=1) / math.sqrt(m))


def _typical(track, spacing: float) -> np.ndarray:
    """The member of median distance travelled, moved by a lattice vector so that it starts
    in the cell of pillar (0, 0)."""
    dist = np.hypot(*(track.com[:, -1] - track.com[:, 0]).T)
    k = int(np.argsort(dist)[len(dist) // 2])
    com = track.com[k]
    return com - spacing * np.round(com[0] / spacing)


def _at(T: np.ndarray, y: np.ndarray, t: float) -> float:
    return float(np.interp(t, T, y)) if T[-1] >= t else math.nan


def run_fig10(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    from transport.lattice import draw_pillar
    from transport.modes import MODES, dominant
    from transport.observables import load_track
    from transport.sorting import separation

    root = _root(out, runs)
    groups = _fig10_groups(quick)
    lat.run_groups(groups, root, workers, attrs, progress)
    thetas = FIG10_THETAS[quick]
    lengths = [g.sweep.scenes[0].filament.L_over_a for g in groups]
    points, labels = [], []
    phase = np.full((len(BY), len(groups), len(thetas)), -1)
    prob = np.full(phase.shape, np.nan)
    table = []
    for i, g in enumerate(groups):
        for j, th in enumerate(thetas):
            p = lat.analyse(g.point_paths(root, j), g.sweep.scenes[j], quick)
            p["dominant"] = {by: dominant(p["_log"], p["_frames"].members, DOMINANT_FIRST, by)
                             for by in BY}
            row = {"L/a": lengths[i], "mu_bar": p["mu_bar"], "theta": _deg(th)}
            for b, by in enumerate(BY):
                dom = p["dominant"][by]
                if dom["mode"] is not None:
                    phase[b, i, j], prob[b, i, j] = MODES.index(dom["mode"]), dom["probability"]
                row |= {f"dominant by {by}": dom["mode"], f"share by {by}":
                        round(dom["fraction"], 3), f"P(leads) by {by}": round(dom["probability"], 3)}
            points.append(p)
            labels.append(f"L/a={lengths[i]:g},{_deg(th)}")
            table.append(row | {"encounters": p["dominant"]["count"]["encounters"]})
    short, long_ = _pair(groups)
    (l_s, mu_s), (l_l, mu_l) = PAIR
    seps, tracks = [], []
    for j in range(len(thetas)):
        ts = load_track(short.point_paths(root, j))
        tl = load_track(long_.point_paths(root, j))
        tracks.append((ts, tl))
        seps.append(separation(ts, tl, mu_s, mu_l))
    n = min(len(s.T) for s in seps)
    d8 = np.array([_at(s.T, s.mean_distance, T_PAPER) for s in seps])
    d8_ci = np.array([[_at(s.T, s.ci95[:, k], T_PAPER) for k in range(2)] for s in seps])
    best = int(np.nanargmax(d8)) if np.isfinite(d8).any() else 0
    ds = xr.Dataset(
        {"dominant_mode": (("by", "length", "theta"), phase,
                           {"flag_values": list(range(len(MODES))), "flag_meanings": " ".join(MODES),
                            "missing": -1}),
         "dominant_probability": (("by", "length", "theta"), prob),
         "mu_bar": (("length",), np.array([phase_mu_bar(e) for e in lengths])),
         "mean_velocity": (("length", "theta", "xy"),
                           np.array([p["mean_velocity"] for p in points]).reshape(
                               len(groups), len(thetas), 2), {"units": "u_inf"}),
         "d_max": (("length", "theta"), np.array([p["d_max_a_uinf"] for p in points]).reshape(
             len(groups), len(thetas)), {"units": "a u_inf"}),
         "separation": (("theta", "T"), np.array([s.mean_distance[:n] for s in seps]),
                        {"units": "a"}),
         "separation_lo": (("theta", "T"), np.array([s.ci95[:n, 0] for s in seps])),
         "separation_hi": (("theta", "T"), np.array([s.ci95[:n, 1] for s in seps])),
         "separation_at_T_paper": (("theta",), d8, {"units": "a", "T": T_PAPER})},
        {"by": list(BY), "length": np.array(lengths), "theta": np.array(thetas),
         "T": (("T",), seps[0].T[:n], {"units": "a/u_inf"})},
        {"pair": str(PAIR), "lp_over_L": lat.LP_OVER_L, "T_paper": T_PAPER,
         "dominant_first": DOMINANT_FIRST})
    _write(ds, out / "fig10.nc", groups, root)

    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5))
    near = [j for j, t in enumerate(thetas) if math.isclose(t, BEST_THETA)]
    jb = near[0] if near else best          # panels (a), (c): at the band-pass angle
    colours = {l_s: "C0", l_l: "C3"}
    # (a) one filament of each length from the same cell
    ax = axes[0, 0]
    S = lat.SPACING
    shape = short.sweep.scenes[jb].obstacles.obstacle
    paths = []
    for tr, mu, ell in ((tracks[jb][0], mu_s, l_s), (tracks[jb][1], mu_l, l_l)):
        com = _typical(tr, S)
        keep = mu * (tr.time - tr.time[0]) <= T_PAPER
        paths.append(com[keep])
        ax.plot(*com[keep].T, color=colours[ell], lw=1.2, label=f"L/a = {ell:g}, μ̄ = {mu:g}")
    allp = np.concatenate(paths)
    lo, hi = allp.min(axis=0) - S, allp.max(axis=0) + S
    for ix in range(int(np.floor(lo[0] / S)), int(np.ceil(hi[0] / S)) + 1):
        for iy in range(int(np.floor(lo[1] / S)), int(np.ceil(hi[1] / S)) + 1):
            draw_pillar(ax, shape, (ix * S, iy * S), lw=0.8, color="0.4")
    ax.plot(*paths[0][0], "k*", ms=10, label="start cell (0, 0)")
    ax.plot(*paths[1][0], "k*", ms=10)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [a]")
    ax.set_ylabel("y [a]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"(a) one filament of each length over T = {T_PAPER:g} a/u_inf, "
                 f"Θ = {_deg(thetas[jb])}\n(the median distance travelled; "
                 "moved into one starting cell)", fontsize=8)
    # (b) phase chart: each cell split, dominant by count (left) and by time (right)
    ax = axes[0, 1]
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([f"C{k}" for k in range(len(MODES))])
    split = np.stack([phase[0], phase[1]], axis=-1).reshape(len(groups), 2 * len(thetas))
    ax.imshow(np.ma.masked_less(split, 0), cmap=cmap, vmin=-0.5, vmax=len(MODES) - 0.5,
              aspect="auto", origin="lower", alpha=0.55)
    for i in range(len(groups)):
        for j in range(len(thetas)):
            for b, by in enumerate(BY):
                d = points[i * len(thetas) + j]["dominant"][by]
                txt = ("none" if d["mode"] is None else
                       f"{d['mode']}\n{d['fraction']:.2f}\nP={d['probability']:.2f}")
                ax.text(2 * j + b, i, txt, ha="center", va="center", fontsize=6.5)
    for j in range(1, len(thetas)):
        ax.axvline(2 * j - 0.5, color="k", lw=1)
    ax.set_xticks([2 * j + 0.5 for j in range(len(thetas))], [_deg(t) for t in thetas],
                  fontsize=7)
    ax.set_yticks(range(len(groups)),
                  [f"{e:g} (μ̄={phase_mu_bar(e):.3g})" for e in lengths], fontsize=7)
    ax.set_xlabel("Θ (each: by count | by time)")
    ax.set_ylabel("L/a")
    ax.set_title(f"(b) dominant mode over each filament's first {DOMINANT_FIRST} encounters, "
                 "by count | by time:\nits share, and P = how often it leads when the "
                 "filaments are resampled", fontsize=8)
    # (c) ensemble-mean paths at the best angle
    ax = axes[0, 2]
    for tr, mu, ell in ((tracks[jb][0], mu_s, l_s), (tracks[jb][1], mu_l, l_l)):
        t, m, h = _mean_path(tr, mu)
        for k, ls in ((0, "-"), (1, "--")):
            ax.plot(t, m[:, k], ls, color=colours[ell],
                    label=f"L/a = {ell:g}: {'xy'[k]}̄")
            ax.fill_between(t, m[:, k] - h[:, k], m[:, k] + h[:, k], color=colours[ell],
                            alpha=0.2, lw=0)
    ax.set_xlim(0, min(s.T[-1] for s in seps))
    ax.set_xlabel("time [a / u_inf]")
    ax.set_ylabel("mean COM displacement [a]")
    ax.legend(fontsize=7)
    ax.set_title(f"(c) ensemble-mean centre of mass, Θ = {_deg(thetas[jb])}, 95 % bands",
                 fontsize=8)
    # (d) <d>(T_paper) and at the run's end against Theta
    ax = axes[1, 0]
    deg = [math.degrees(t) for t in thetas]
    ax.errorbar(deg, d8, [np.clip(d8 - d8_ci[:, 0], 0, None), np.clip(d8_ci[:, 1] - d8, 0, None)],
                marker="o", capsize=3, label=f"T = {T_PAPER:g} a/u_inf (the paper's)")
    dend = np.array([s.mean_distance[-1] for s in seps])
    ax.errorbar(deg, dend, [np.clip(dend - [s.ci95[-1, 0] for s in seps], 0, None),
                            np.clip([s.ci95[-1, 1] for s in seps] - dend, 0, None)],
                marker="s", capsize=3, label=f"T = {seps[0].T[-1]:.3g} a/u_inf (run's end)")
    ax.set_xlabel("Θ [deg]")
    ax.set_ylabel("<d>(T) [a]")
    ax.legend(fontsize=7)
    ax.set_title("(d) separation of the ensemble means <d>(T), 95 % CI", fontsize=8)
    # (e) <d>(T) per angle
    ax = axes[1, 1]
    for j, s in enumerate(seps):
        ax.plot(s.T, s.mean_distance, color=f"C{j}", label=_deg(thetas[j]))
        ax.fill_between(s.T, s.ci95[:, 0], s.ci95[:, 1], color=f"C{j}", alpha=0.2, lw=0)
    ax.axvline(T_PAPER, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("T [a / u_inf]")
    ax.set_ylabel("<d>(T) [a]")
    ax.legend(fontsize=7, title="Θ", title_fontsize=7)
    ax.set_title("(e) <d>(T) for each angle, 95 % bands (dotted: the paper's T)", fontsize=8)
    # (f) mean speed along the flow per length against Theta
    ax = axes[1, 2]
    for i, ell in enumerate(lengths):
        ps = points[i * len(thetas):(i + 1) * len(thetas)]
        along = [np.dot(p["mean_velocity"], (math.cos(t), math.sin(t)))
                 for p, t in zip(ps, thetas)]
        err = [float(np.hypot(*p["mean_velocity_ci95"])) for p in ps]
        ax.errorbar(deg, along, err, marker="o", capsize=3, color=colours.get(ell, f"C{i + 4}"),
                    label=f"L/a = {ell:g}, μ̄ = {phase_mu_bar(ell):.3g}")
    ax.axhline(1 / lat.porosity(lat.SPACING), color="0.5", ls="--", lw=0.8,
               label="fluid: u_inf / ε")
    ax.set_xlabel("Θ [deg]")
    ax.set_ylabel("U · e_Θ [u_inf]")
    ax.legend(fontsize=7)
    ax.set_title("(f) mean speed along the flow, 95 % CI", fontsize=8)
    fig.suptitle(f"Fig 10: sorting L/a = {l_s:g} (μ̄ = {mu_s:g}) from L/a = {l_l:g} "
                 f"(μ̄ = {mu_l:g}), l_p/L = {lat.LP_OVER_L:g}, λ/a = {S:g}; "
                 f"{_numerical_note(root)}", fontsize=9)
    readable_log_ticks(fig)
    fig.tight_layout()
    fig.savefig(out / "fig10.png", dpi=100)
    plt.close(fig)
    figs = ["fig10.png", *mode_outputs(out, "fig10", points, labels)]
    separation_rows = [
        {"theta": float(t), "theta_deg": math.degrees(t), "d_at_T_paper": float(d8[j]),
         "d_at_T_paper_ci95": d8_ci[j].tolist(), "T_end": float(seps[j].T[-1]),
         "d_at_T_end": float(seps[j].mean_distance[-1]), "d_at_T_end_ci95":
         seps[j].ci95[-1].tolist()} for j, t in enumerate(thetas)]
    return {"study": "fig10", "quick": quick, "data": "fig10.nc", "figures": figs,
            "captions": {"fig10.png": CAPTION_FIG10, "fig10_modes.png": MODES_CAPTION},
            "settings": dict(lat.SETTINGS[quick]),
            "units": {"length": "a", "time": "a/u_inf", "d_max": "a u_inf",
                      "mean_velocity": "u_inf"},
            "pair": [{"L_over_a": e, "mu_bar": m} for e, m in PAIR], "T_paper": T_PAPER,
            "best_theta": float(thetas[best]), "best_theta_deg": math.degrees(thetas[best]),
            "separation": separation_rows, "phase": table,
            "table": [{"Θ": r["theta"], **{k: v for k, v in r.items() if k != "theta"}}
                      for r in table],
            "points": [lat.public(p) | {"dominant": p["dominant"]} for p in points]}


CAPTION_FIG10 = (
    "(a) one filament of each length; (b) the dominant mode per length and angle; (c) the "
    "ensemble-mean centre of mass of each length; (d) <d>(T) against the angle, at the paper's "
    "T = 8 a/u_inf and at the end of the run, 95 % bootstrap CIs; (e) <d>(T) per angle; (f) "
    "mean speed along the flow. Paper: the pair parts after 6-7 pillars, the short one mostly "
    "vaulting past the pillars, the long one trapped and folded; <d>(8) largest near "
    "Theta = pi/6, poor at 0 and pi/4.")


register(Study("fig10", "Fig 10: sorting two lengths (L/a = 0.7 and 1.7) over Θ",
               "The paper's pair: one trajectory each, ensemble-mean paths, the separation "
               "<d>(T) against the flow angle with CIs, and the dominant mode per length and "
               "angle.",
               lambda q: [s for g in _fig10_groups(q) for s in g.sweep.scenes], run_fig10))


__all__ = ["BANDPASS_LENGTHS", "BEST_THETA", "FIG10_THETAS", "PAIR", "PHASE_LENGTHS", "T_PAPER",
           "phase_mu_bar", "run_fig10"]
