"""Studies ``fig4`` ... ``fig9b`` (the paper's Figs 4-9) and ``uncertainty`` (the numerical
error of the headline numbers beside their statistical error).

Each study runs its sweeps (:mod:`transport.studies.lattice`), analyses every point (mean
velocity, ``D_max``, transport modes) and writes ``NAME.nc`` (its figure's data, with the runs'
validation stamp), ``NAME.png``, ``NAME_modes.png`` (mode fractions and hold-up times),
``NAME_encounters.nc`` (the encounter log) and returns the summary (``points``: per point
``theta``, ``mu_bar``, ``spacing``, ``d_max``, ``d_max_ci95``, ``mean_velocity``, the mode
fractions and more). Quick: 8 filaments over 240 cells per point; full: the paper's 150 over
700, through the dask sweep.
"""
from __future__ import annotations

import inspect
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..figstyle import readable_log_ticks
from . import Study, register
from . import lattice as lat
from .lattice import Group

FIG9A_SPACINGS = (1.2, 1.5, 2.0)
FIG9A_MU = {True: (2e3, 8e3), False: (120.0, 500.0, 2e3, 8e3)}
FIG5_MU = (500.0, 2e3, 8e3)
FIG7_LENGTHS = (0.4, 0.7, 1.7)
UNCERTAINTY_FILE = "uncertainty.json"


def _root(out: Path, runs) -> Path:
    """The runs root (``runs``, default ``out/runs``); creates ``out``."""
    Path(out).mkdir(parents=True, exist_ok=True)
    return Path(runs) if runs else Path(out) / "runs"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _all_points(group: Group) -> list[tuple[Group, int]]:
    return [(group, i) for i in range(len(group.sweep.scenes))]


def _analyse_points(refs: list[tuple[Group, int]], root: Path, quick: bool) -> list[dict]:
    return [lat.analyse(g.point_paths(root, i), g.sweep.scenes[i], quick) for g, i in refs]


def _analyse(group: Group, root: Path, quick: bool) -> list[dict[str, Any]]:
    return _analyse_points(_all_points(group), root, quick)


def _point(quick: bool, **kw) -> tuple[Group, int]:
    """The scene :func:`lattice.scene_tables` ``(quick, **kw)`` as a ``(group, point)``
    reference: the angle sweep's point where that is the same scene with the same members, else
    a one-point sweep tagged by what differs from the paper's point (``mu_bar2000-spacing1.5``).
    The same scene is so one run directory, whichever study asks for it."""
    alone, theta = lat.sweep(quick, **kw), _theta_group(quick)
    mine = (alone.scenes[0].to_toml(), [(t.start, t.stop) for t in alone.chunks(0)])
    for i, scene in enumerate(theta.sweep.scenes):
        if (scene.to_toml(), [(t.start, t.stop) for t in theta.sweep.chunks(i)]) == mine:
            return theta, i
    defaults = {k: p.default for k, p in inspect.signature(lat.scene_tables).parameters.items()}
    changed = sorted((k, v) for k, v in kw.items() if defaults.get(k) != v)
    tag = "-".join(f"{k}{v:g}" if isinstance(v, (int, float)) else f"{k}{v}" for k, v in changed)
    return Group(tag or "paper", alone), 0


def _groups(refs: list[tuple[Group, int]]) -> list[Group]:
    return list({g.tag: g for g, _ in refs}.values())


def _stamp(groups: list[Group], root: Path) -> dict:
    from transport.sweep import validation_attrs

    return validation_attrs([p for g in groups for i in range(len(g.sweep.scenes))
                             for p in g.point_paths(root, i) if p.exists()])


def _write(ds, path: Path, groups: list[Group], root: Path) -> Path:
    from flow.version import code_version

    ds.attrs.update({"code_version": code_version()} | _stamp(groups, root))
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def _deg(theta: float) -> str:
    return f"{math.degrees(theta):.1f}°"


def _numerical_note(root: Path) -> str:
    """The caption's note from the uncertainty study at this runs root, if it ran: which
    numerical change exceeds the statistical error of the headline numbers."""
    path = Path(root) / UNCERTAINTY_FILE
    if not path.exists():
        return "numerical error not measured at this runs root (run the uncertainty study)"
    u = json.loads(path.read_text())
    over = [r["variant"] for r in u["rows"] if r.get("exceeds")]
    return ("numerical error exceeds the statistical one for: " + ", ".join(over) if over
            else "numerical error within the statistical one (uncertainty study)")


# ---------------------------------------------------------------- modes (every study)
def mode_outputs(out: Path, name: str, points: list[dict], labels: list[str]) -> list[str]:
    """``NAME_encounters.nc`` (every point's encounter log) and ``NAME_modes.png`` (fractions
    with 95 % intervals per point; CCDF of hold-up times and of encounter durations)."""
    import xarray as xr

    from transport.modes import MODES, ccdf, criteria_text, log_dataset

    logs = []
    for k, p in enumerate(points):
        ds = log_dataset(p["_log"])
        ds["point"] = (("encounter",), np.full(ds.sizes["encounter"], k))
        logs.append(ds)
    enc = xr.concat(logs, dim="encounter") if logs else xr.Dataset()
    enc.attrs["points"] = json.dumps(labels)
    enc.attrs.update(logs[0].attrs if logs else {})
    enc.to_netcdf(out / f"{name}_encounters.nc", engine="h5netcdf")

    plt = _plt()
    fig, (a, a2, b) = plt.subplots(1, 3, figsize=(15, 3.9),
                                   gridspec_kw={"width_ratios": [1, 1, 1.1]})
    w = 0.8 / len(MODES)
    xs = np.arange(len(points))
    for ax, key, ci in ((a, "fraction", "ci95"), (a2, "time_fraction", "time_ci95")):
        for j, mode in enumerate(MODES):
            f = np.array([p["modes"][mode][key] for p in points])
            lo = np.array([p["modes"][mode][ci][0] for p in points])
            hi = np.array([p["modes"][mode][ci][1] for p in points])
            ax.bar(xs + (j - 1.5) * w, f, w, capsize=2, label=mode, color=f"C{j}",
                   yerr=[np.clip(f - lo, 0, None), np.clip(hi - f, 0, None)])
        ax.set_xticks(xs, labels, fontsize=7, rotation=20 if len(points) > 4 else 0)
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=7, ncol=2)
    counts = ", ".join(str(p["modes"]["encounters"]["count"]) for p in points)
    a.set_ylabel("fraction")
    a.set_title(f"modes by count of encounters, 95 % CI\n({counts} encounters)", fontsize=9)
    a2.set_title("modes by time spent in encounters, 95 % CI", fontsize=9)
    for k, p in enumerate(points):
        log, t_l = p["_log"], p["_frames"].t_adv
        keep = ~log["censored"]
        x, c = ccdf(log["duration"][keep] / t_l)
        if len(x):
            b.step(x, c, where="post", color=f"C{k}", lw=1, label=f"{labels[k]}: all")
        held = log["hold_up"][keep & (log["mode"] == 0)] / t_l
        if len(held):
            x, c = ccdf(held)
            b.step(x, c, where="post", color=f"C{k}", lw=2, ls="--",
                   label=f"{labels[k]}: hold-up ({len(held)})")
    b.set_xscale("log")
    b.set_yscale("log")
    b.set_xlabel("encounter duration, hold-up time [L / u_inf]")
    b.set_ylabel("P(T >= t)")
    b.set_title("CCDF: encounter durations (solid), trapping hold-up (dashed)", fontsize=9)
    b.legend(fontsize=6)
    fig.text(0.01, 0.01, criteria_text(), fontsize=6.5)
    readable_log_ticks(fig)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(out / f"{name}_modes.png", dpi=110)
    plt.close(fig)
    return [f"{name}_modes.png"]


#: What to look for in each study's main figure.
CAPTIONS = {
    "fig4": "Densities folded into the cell centred on a pillar (drawn), arrows along the mean "
            "flow. Paper: at Theta = 0 the chain and its centre of mass are caged between two "
            "rows of pillars (a band along the symmetry plane); at pi/4 they follow the flow's "
            "streamlines in x and y alike; at pi/6 they gather at the pillar (trapping).",
    "fig5": "Centre-of-mass density at Theta = pi/6 for three flow strengths (trapping fraction "
            "with its 95 % CI in each title). Paper: the stronger the flow, the more the density "
            "gathers at the pillar.",
    "fig6": "Nodes relative to the centre of mass (log scale), red circle of diameter L. Paper: "
            "U shapes along the flow at Theta = 0, a sweep over pi/2 at pi/4, a featureless zoo "
            "at pi/6.",
    "fig7": "PSD of phi - Theta with 95 % bands over filaments; dotted: the lattice-passage "
            "frequency |U|/|R|, R the shortest lattice vector along the mean velocity (lambda "
            "at Theta = 0, sqrt(2) lambda at pi/4; none where the motion follows no lattice "
            "direction within 1 degree). Paper: sharp peaks at Theta = 0 and pi/4 (periodic and "
            "quasi-periodic), broad spectra at pi/8 and pi/6 (chaotic).",
    "fig8": "Sigma(t) with 95 % bands; the ensemble slope is fitted on the run's last three "
            "quarters (grey), after the transient. Paper: at Theta = 0 Sigma_xx plateaus (the squeezing "
            "regime) before growing again, Sigma_yy saturates (caged); at pi/6 all three grow "
            "linearly.",
    "fig9a": "D_max versus mu_bar at Theta = pi/6 per porosity, 95 % CI. Paper: dispersion grows "
             "with the flow at every porosity, most in the densest array in strong flow.",
    "fig9b": "D_max and the mean speed versus Theta, 95 % CI. Paper: D_max largest near pi/8, "
             "smallest at 0 and pi/4.",
}
MODES_CAPTION = ("Transport modes per pillar encounter (criteria below the panels): fractions "
                 "by count and by time with 95 % CIs over filaments; CCDF of encounter durations "
                 "and of trapping hold-up times in L/u_inf. Look for the dominant mode per "
                 "point and for trapping, rare by count but long by time (its hold-up tail).")
GALLERY_CAPTION = ("One encounter per mode (of median duration among its mode's), shapes from "
                   "dark to yellow around its pillar; vaulting is looked for in a weak flow "
                   "(mu_bar = 120) as well: the paper sees it below buckling.")


def _captions(name: str, figures: list[str], root: Path | None = None) -> dict[str, str]:
    note = ""
    if root is not None:  # one read of the uncertainty study's summary
        text = _numerical_note(root)
        note = f" {text[0].upper()}{text[1:]}."
    out = {}
    for f in figures:
        out[f] = (MODES_CAPTION if f.endswith("_modes.png") else
                  GALLERY_CAPTION if f.endswith("_gallery.png") else CAPTIONS.get(name, "") + note)
    return out


def _summary(name: str, quick: bool, data: str, figures: list[str], points: list[dict],
             root: Path | None = None, **extra) -> dict[str, Any]:
    return {"study": name, "quick": quick, "data": data, "figures": figures,
            "captions": _captions(name, figures, root),
            "settings": {k: v for k, v in lat.SETTINGS[quick].items()},
            "units": {"length": "a", "time": "tau", "d_max": "a^2/tau (and a u_inf)",
                      "mean_velocity": "u_inf"},
            "points": [lat.public(p) for p in points], **extra}


def _finish(fig, out: Path, name: str, quick: bool, root: Path, points: list[dict],
            labels: list[str], extra=()) -> dict[str, Any]:
    """Save and close a study's main figure ``NAME.png``, write its mode outputs
    (:func:`mode_outputs`) and return its summary; ``extra``: further figures' names."""
    readable_log_ticks(fig)
    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=100)
    _plt().close(fig)
    figs = [f"{name}.png", *mode_outputs(out, name, points, labels), *extra]
    return _summary(name, quick, f"{name}.nc", figs, points, root)


# ---------------------------------------------------------------- fig4: densities
def _theta_group(quick: bool) -> Group:
    return Group("theta", lat.theta_sweep(quick))


def _densities(group: Group, root: Path, bins: int = 48):
    from transport.lattice import folded_density, load_shapes
    from transport.modes import load_frames

    chain, com = [], []
    for p, scene in enumerate(group.sweep.scenes):
        paths = group.point_paths(root, p)
        x, _ = load_shapes(paths)
        frames = load_frames(paths)
        chain.append(folded_density(x, scene.flow.spacing, bins))
        com.append(folded_density(frames.com, scene.flow.spacing, bins))
    return np.array(chain), np.array(com)


def _cell_axes(ax, spacing: float, shape) -> None:
    from transport.lattice import draw_pillar

    draw_pillar(ax, shape)
    ax.set_xlim(-spacing / 2, spacing / 2)
    ax.set_ylim(-spacing / 2, spacing / 2)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def run_fig4(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    root = _root(out, runs)
    g = _theta_group(quick)
    lat.run_groups([g], root, workers, attrs, progress)
    points = _analyse(g, root, quick)
    chain, com = _densities(g, root)
    S = lat.SPACING
    centres = 0.5 * (np.linspace(-S / 2, S / 2, chain.shape[1] + 1)[1:]
                     + np.linspace(-S / 2, S / 2, chain.shape[1] + 1)[:-1])
    ds = xr.Dataset({"chain_density": (("theta", "x", "y"), chain, {"units": "1/a^2"}),
                     "com_density": (("theta", "x", "y"), com, {"units": "1/a^2"})},
                    {"theta": np.array(lat.THETAS), "x": centres, "y": centres})
    _write(ds, out / "fig4.nc", [g], root)
    shape = g.sweep.scenes[0].obstacles.obstacle
    plt = _plt()
    n = len(lat.THETAS)
    fig, axes = plt.subplots(2, n, figsize=(3.1 * n, 6.4))
    for k, th in enumerate(lat.THETAS):
        for row, (dens, what) in enumerate(((chain, "chain"), (com, "centre of mass"))):
            ax = axes[row, k]
            im = ax.imshow(dens[k].T, origin="lower", extent=(-S / 2, S / 2, -S / 2, S / 2),
                           cmap="viridis", interpolation="nearest")
            _cell_axes(ax, S, shape)
            ax.annotate("", xy=(0.42 * S * math.cos(th), 0.42 * S * math.sin(th)), xytext=(0, 0),
                        arrowprops={"arrowstyle": "->", "color": "w", "lw": 1})
            ax.set_title(f"{what}, Θ = {_deg(th)}", fontsize=9)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="pdf [1/a²]")
    m = lat.SETTINGS[quick]
    fig.suptitle(f"Fig 4: probability densities folded into one cell (pillar drawn; arrow: mean "
                 f"flow). L/a = {lat.ELL}, λ/a = {S}, μ̄ = {lat.MU_BAR:g}, l_p/L = "
                 f"{lat.LP_OVER_L:g}; {m['members']} filaments × {m['cells']} cells per angle",
                 fontsize=9)
    labels = [_deg(t) for t in lat.THETAS]
    return _finish(fig, out, "fig4", quick, root, points, labels,
                   extra=gallery(out, "fig4", quick, root, workers, attrs, progress))


# ---------------------------------------------------------------- gallery of modes
def _gallery_groups(quick: bool) -> list[Group]:
    """Few short runs with every frame's shape (a conformation sequence per encounter): the
    paper's point at the angles of :data:`THETAS`, and a weak flow (``mu_bar = 120``, below
    buckling: where the paper sees vaulting)."""
    from transport.sweep import Sweep

    out = []
    for tag, mu, grid in (("gallery", lat.MU_BAR, {"flow.theta": lat.THETAS}),
                          ("gallery-weak", 120.0, {"flow.theta": (0.0, lat.PAPER_THETA)})):
        t = lat.scene_tables(quick, theta=0.0, mu_bar=mu, members=4, cells=15)
        t["integrator"]["shape_every"] = t["integrator"]["save_every"]
        out.append(Group(tag, Sweep(t, grid, members_per_task=4)))
    return out


def gallery(out: Path, name: str, quick: bool, root: Path, workers, attrs, progress) -> list[str]:
    """``NAME_gallery.png``: for each mode, the conformations of one encounter (the one of
    median duration among that mode's, over the gallery runs), coloured by time, around the
    pillar."""
    from transport.lattice import draw_pillar, load_shapes
    from transport.modes import MODES

    groups = _gallery_groups(quick)
    lat.run_groups(groups, root, workers, attrs, progress)
    cands: dict[int, list] = {m: [] for m in range(len(MODES))}
    for g, p in [(grp, i) for grp in groups for i in range(len(grp.sweep.scenes))]:
        scene = g.sweep.scenes[p]
        paths = g.point_paths(root, p)
        pt = lat.analyse(paths, scene, quick)
        log = pt["_log"]
        x, _ = load_shapes(paths)
        for k in np.flatnonzero(~log["censored"]):
            cands[int(log["mode"][k])].append((log["duration"][k], log, k, x, pt["_frames"],
                                               scene))
    picks = {m: sorted(c, key=lambda v: v[0])[len(c) // 2][1:] for m, c in cands.items() if c}
    plt = _plt()
    fig, axes = plt.subplots(1, len(MODES), figsize=(3.2 * len(MODES), 3.4))
    for mode, ax in enumerate(axes):
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        if mode not in picks:
            ax.set_title(f"{MODES[mode]}: none in the gallery runs", fontsize=8)
            continue
        log, k, x, frames, scene = picks[mode]
        m = int(np.flatnonzero(frames.members == log["member"][k])[0])
        t = frames.time
        a = int(np.searchsorted(t, log["start"][k]))
        b = int(np.searchsorted(t, log["start"][k] + log["duration"][k]))
        idx = np.unique(np.linspace(a, max(a, b - 1), 7).round().astype(int))
        c = log["pillar"][k] * scene.flow.spacing
        for j, i in enumerate(idx):
            ax.plot(x[m, i, :, 0] - c[0], x[m, i, :, 1] - c[1], color=plt.cm.plasma(j / 7),
                    lw=1.4)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                draw_pillar(ax, scene.obstacles.obstacle,
                            (di * scene.flow.spacing, dj * scene.flow.spacing), lw=0.8)
        r = 0.5 + scene.filament.L_over_a
        ax.set_xlim(-r, r)
        ax.set_ylim(-r, r)
        ax.set_title(f"{MODES[mode]} (Θ = {_deg(scene.flow.theta)}, μ̄ = {scene.flow.mu_bar:g}), "
                     f"{log['duration'][k] / frames.t_adv:.2f} L/u_inf", fontsize=8)
    fig.suptitle("one encounter per mode: shapes from start (dark) to end (yellow), around its "
                 "pillar", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / f"{name}_gallery.png", dpi=100)
    plt.close(fig)
    return [f"{name}_gallery.png"]


# ---------------------------------------------------------------- fig5: COM density vs mu_bar
def _mu_points(quick: bool) -> list[tuple[Group, int]]:
    return [_point(quick, mu_bar=mu) for mu in FIG5_MU]


def run_fig5(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    from transport.lattice import folded_density

    root = _root(out, runs)
    refs = _mu_points(quick)
    groups = _groups(refs)
    lat.run_groups(refs, root, workers, attrs, progress)
    points = _analyse_points(refs, root, quick)
    S, bins = lat.SPACING, 48
    com = np.array([folded_density(p["_frames"].com, S, bins) for p in points])
    e = np.linspace(-S / 2, S / 2, bins + 1)
    ds = xr.Dataset({"com_density": (("mu_bar", "x", "y"), com, {"units": "1/a^2"})},
                    {"mu_bar": np.array(FIG5_MU), "x": 0.5 * (e[1:] + e[:-1]),
                     "y": 0.5 * (e[1:] + e[:-1])})
    _write(ds, out / "fig5.nc", groups, root)
    shape = refs[0][0].sweep.scenes[refs[0][1]].obstacles.obstacle
    plt = _plt()
    fig, axes = plt.subplots(1, len(FIG5_MU), figsize=(3.3 * len(FIG5_MU), 3.4))
    for ax, mu, d, p in zip(axes, FIG5_MU, com, points):
        im = ax.imshow(d.T, origin="lower", extent=(-S / 2, S / 2, -S / 2, S / 2),
                       cmap="viridis", interpolation="nearest")
        _cell_axes(ax, S, shape)
        tr = p["modes"]["trapping"]
        ax.set_title(f"μ̄ = {mu:g}: trapping {tr['fraction']:.2f} "
                     f"[{tr['ci95'][0]:.2f}, {tr['ci95'][1]:.2f}]", fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="pdf [1/a²]")
    fig.suptitle(f"Fig 5: centre-of-mass density at Θ = 30°, L/a = {lat.ELL}, λ/a = {S}",
                 fontsize=9)
    return _finish(fig, out, "fig5", quick, root, points, [f"μ̄={m:g}" for m in FIG5_MU])


# ---------------------------------------------------------------- fig6: conformations
def run_fig6(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    from transport.lattice import conformation_density, load_shapes

    root = _root(out, runs)
    g = _theta_group(quick)
    lat.run_groups([g], root, workers, attrs, progress)
    points = _analyse(g, root, quick)
    R, bins = lat.ELL * 0.6, 60
    dens = np.array([conformation_density(load_shapes(g.point_paths(root, p))[0], R, bins)
                     for p in range(len(lat.THETAS))])
    e = np.linspace(-R, R, bins + 1)
    ds = xr.Dataset({"conformation_density": (("theta", "x", "y"), dens, {"units": "1/a^2"})},
                    {"theta": np.array(lat.THETAS), "x": 0.5 * (e[1:] + e[:-1]),
                     "y": 0.5 * (e[1:] + e[:-1])})
    _write(ds, out / "fig6.nc", [g], root)
    plt = _plt()
    n = len(lat.THETAS)
    fig, axes = plt.subplots(1, n, figsize=(3.1 * n, 3.3))
    t = np.linspace(0, 2 * math.pi, 200)
    for ax, th, d in zip(axes, lat.THETAS, dens):
        im = ax.imshow(np.log10(np.where(d > 0, d, np.nan).T), origin="lower",
                       extent=(-R, R, -R, R), cmap="magma", interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="log10 pdf [1/a²]")
        ax.plot(0.5 * lat.ELL * np.cos(t), 0.5 * lat.ELL * np.sin(t), "r-", lw=0.8)
        ax.annotate("", xy=(0.5 * R * math.cos(th), 0.5 * R * math.sin(th)), xytext=(0, 0),
                    arrowprops={"arrowstyle": "->", "color": "c", "lw": 1})
        ax.set_aspect("equal")
        ax.set_title(f"Θ = {_deg(th)}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("Fig 6: node density with the centre of mass subtracted (log10 pdf; red: "
                 "circle of diameter L, the allowed spread; arrow: flow)", fontsize=9)
    return _finish(fig, out, "fig6", quick, root, points, [_deg(t) for t in lat.THETAS])


# ---------------------------------------------------------------- fig7: orientation PSD
def _length_points(quick: bool) -> list[tuple[Group, int]]:
    return [_point(quick, theta=math.pi / 4, ell=ell) for ell in FIG7_LENGTHS]


def _psds(refs: list[tuple[Group, int]], root: Path) -> list[dict]:
    from transport.lattice import load_orientation, orientation_psd

    res = []
    for group, p in refs:
        scene = group.sweep.scenes[p]
        phi, t = load_orientation(group.point_paths(root, p))
        res.append(orientation_psd(phi, float(np.median(np.diff(t))), scene.flow.array_theta,
                                   scene.flow.mu_bar))
    return res


def passage_frequency(velocity, spacing: float, max_index: int = 2,
                      tolerance_deg: float = 1.0) -> float | None:
    """The frequency ``|U| / |R|`` at which a filament moving at ``velocity`` passes lattice
    period after lattice period: ``R = (i, j) spacing`` the shortest lattice vector (``|i|,
    |j| <= max_index``) within ``tolerance_deg`` of the velocity's direction; ``None`` where
    there is none (the motion follows no low-order lattice direction: no period)."""
    u = np.asarray(velocity, float)
    speed = float(np.hypot(*u))
    if speed == 0.0:
        return None
    best = None
    for i in range(-max_index, max_index + 1):
        for j in range(-max_index, max_index + 1):
            if math.gcd(i, j) != 1:
                continue
            cos = (i * u[0] + j * u[1]) / (speed * math.hypot(i, j))
            if cos >= math.cos(math.radians(tolerance_deg)):
                length = spacing * math.hypot(i, j)
                best = length if best is None else min(best, length)
    return None if best is None else speed / best


def run_fig7(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    root = _root(out, runs)
    ga, rb = _theta_group(quick), _length_points(quick)
    ra = _all_points(ga)
    lat.run_groups([ga, *rb], root, workers, attrs, progress)
    pa, pb = _analyse_points(ra, root, quick), _analyse_points(rb, root, quick)
    sa, sb = _psds(ra, root), _psds(rb, root)
    data = {}
    for tag, series, coord in (("theta", sa, lat.THETAS), ("length", sb, FIG7_LENGTHS)):
        f = series[0]["frequency"]
        for key in ("psd", "lo", "hi"):
            data[f"{key}_{tag}"] = ((tag, f"frequency_{tag}"), np.array([s[key] for s in series]),
                                    {"units": "rad^2 a/u_inf"})
        data[f"frequency_{tag}"] = ((f"frequency_{tag}",), f, {"units": "u_inf/a"})
    ds = xr.Dataset(data, {"theta": np.array(lat.THETAS), "length": np.array(FIG7_LENGTHS)})
    _write(ds, out / "fig7.nc", _groups([*ra, *rb]), root)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, series, pts, labels, title in (
            (axes[0], sa, pa, [f"Θ = {_deg(t)}" for t in lat.THETAS],
             f"(a) over Θ, L/a = {lat.ELL}"),
            (axes[1], sb, pb, [f"L/a = {v:g}" for v in FIG7_LENGTHS], "(b) over L/a, Θ = 45°")):
        for k, (s, p, lab) in enumerate(zip(series, pts, labels)):
            ax.loglog(s["frequency"], s["psd"], color=f"C{k}", lw=1.2, label=lab)
            ax.fill_between(s["frequency"], s["lo"], s["hi"], color=f"C{k}", alpha=0.2, lw=0)
            f_pass = passage_frequency(p["mean_velocity"], lat.SPACING)
            if f_pass is not None:
                ax.axvline(f_pass, color=f"C{k}", lw=0.6, ls=":")
        ax.set_xlabel("frequency [u_inf / a]")
        ax.set_ylabel("PSD of φ − Θ [rad² a / u_inf]")
        ax.set_title(f"{title}; band: 95 % CI over filaments; dotted: |U| / |R|", fontsize=9)
        ax.legend(fontsize=8)
    fig.suptitle("Fig 7: power spectral density of the orientation (Welch, per filament, "
                 "averaged)", fontsize=9)
    labels = [_deg(t) for t in lat.THETAS] + [f"L/a={v:g}" for v in FIG7_LENGTHS]
    return _finish(fig, out, "fig7", quick, root, pa + pb, labels)


# ---------------------------------------------------------------- fig8: MSD tensor
FIG8_THETAS = (0.0, math.pi / 6)


def run_fig8(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    import xarray as xr

    from transport.observables import fit_dispersion, load_track

    root = _root(out, runs)
    g = _theta_group(quick)
    lat.run_groups([g], root, workers, attrs, progress)
    idx = [lat.THETAS.index(t) for t in FIG8_THETAS]
    points = _analyse_points([(g, i) for i in idx], root, quick)
    fits = []
    for i in idx:
        track = load_track(g.point_paths(root, i))
        span = float(track.time[-1] - track.time[0])
        # The run's last three quarters: at Theta = 0 the transient lasts ~35 a/u_inf (60
        # cells), which the automatic window cannot see through the ensemble's wide errors.
        fits.append(fit_dispersion(track, "ensemble", window=(span / 4, span)))
    n = min(len(f.lag) for f in fits)
    comp = ["xx", "yy", "xy"]
    ds = xr.Dataset({k: (("theta", "time", "component"), np.array([getattr(f, k)[:n]
                                                                   for f in fits]),
                         {"units": "a^2"}) for k in ("msd", "msd_lo", "msd_hi")},
                    {"theta": np.array(FIG8_THETAS), "component": comp,
                     "time": fits[0].lag[:n]})
    _write(ds, out / "fig8.nc", [g], root)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    mu = lat.MU_BAR
    for ax, th, f, p in zip(axes, FIG8_THETAS, fits, points):
        t = f.lag * mu                                    # units a / u_inf
        for c, name in enumerate(comp):
            ax.plot(t, f.msd[:, c], color=f"C{c}", lw=1.3, label=f"Σ_{name}")
            ax.fill_between(t, f.msd_lo[:, c], f.msd_hi[:, c], color=f"C{c}", alpha=0.25, lw=0)
        ax.axhline(0, color="0.5", lw=0.6)
        ax.axvspan(f.window[0] * mu, f.window[1] * mu, color="0.92", zorder=-1)
        ax.set_xlabel("time [a / u_inf]")
        ax.set_ylabel("Σ [a²]")
        ax.set_title(f"Θ = {_deg(th)}: ensemble D_max = {f.d_max / mu:.3g} ± "
                     f"{1.96 * f.d_max_stderr / mu:.2g} a u_inf (grey: last 3/4 of the run);\n"
                     f"time-averaged (the headline): {p['d_max_a_uinf']:.3g} ± "
                     f"{p['d_max_a_uinf_ci95']:.2g}", fontsize=8)
        ax.legend(fontsize=8)
    fig.suptitle(f"Fig 8: ensemble MSD tensor of the centre of mass, 95 % bootstrap bands over "
                 f"filaments; {_numerical_note(root)}", fontsize=8)
    return _finish(fig, out, "fig8", quick, root, points, [_deg(t) for t in FIG8_THETAS])


# ---------------------------------------------------------------- fig9: D_max
def _fig9a_points(quick: bool) -> list[tuple[Group, int]]:
    """One point per flow strength and spacing (``dt`` follows ``mu_bar``, the run length the
    spacing: a grid over either key would share the other's)."""
    return [_point(quick, mu_bar=mu, spacing=s)
            for mu in FIG9A_MU[quick] for s in FIG9A_SPACINGS]


def _points_dataset(points: list[dict]):
    import xarray as xr

    from transport.modes import MODES

    keys = ("theta", "mu_bar", "spacing", "porosity", "L_over_a", "d_max", "d_max_ci95",
            "d_max_a_uinf", "d_max_a_uinf_ci95", "cells_traversed")
    data = {k: (("point",), np.array([p[k] for p in points], dtype=float)) for k in keys}
    data["mean_velocity"] = (("point", "xy"), np.array([p["mean_velocity"] for p in points]))
    for m in MODES:
        data[f"fraction_{m}"] = (("point",), np.array([p["modes"][m]["fraction"]
                                                       for p in points]))
    return xr.Dataset(data)


def run_fig9a(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    root = _root(out, runs)
    refs = _fig9a_points(quick)
    lat.run_groups(refs, root, workers, attrs, progress)
    points = _analyse_points(refs, root, quick)
    _write(_points_dataset(points), out / "fig9a.nc", _groups(refs), root)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, s in enumerate(FIG9A_SPACINGS):
        ps = [p for p in points if p["spacing"] == s]
        ax.errorbar([p["mu_bar"] for p in ps], [p["d_max_a_uinf"] for p in ps],
                    [p["d_max_a_uinf_ci95"] for p in ps], marker="o", capsize=3, color=f"C{k}",
                    label=f"λ/a = {s:g} (ε = {lat.porosity(s):.2f})")
    ax.set_xscale("log")
    ax.set_xlabel("μ̄")
    ax.set_ylabel("D_max [a u_inf]")
    ax.legend(fontsize=8)
    ax.set_title(f"Fig 9a: D_max versus μ̄ at Θ = 30°, 95 % CI\n{_numerical_note(root)}",
                 fontsize=8)
    labels = [f"μ̄={p['mu_bar']:g},λ={p['spacing']:g}" for p in points]
    return _finish(fig, out, "fig9a", quick, root, points, labels)


def run_fig9b(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    root = _root(out, runs)
    g = _theta_group(quick)
    lat.run_groups([g], root, workers, attrs, progress)
    points = _analyse(g, root, quick)
    _write(_points_dataset(points), out / "fig9b.nc", [g], root)
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    deg = [math.degrees(p["theta"]) for p in points]
    a.errorbar(deg, [p["d_max_a_uinf"] for p in points],
               [p["d_max_a_uinf_ci95"] for p in points], marker="o", capsize=3)
    a.set_xlabel("Θ [deg]")
    a.set_ylabel("D_max [a u_inf]")
    a.set_title(f"Fig 9b: D_max versus Θ, 95 % CI\n{_numerical_note(root)}", fontsize=8)
    u = np.array([p["mean_velocity"] for p in points])
    ue = np.array([p["mean_velocity_ci95"] for p in points])
    b.errorbar(deg, np.hypot(u[:, 0], u[:, 1]), np.hypot(ue[:, 0], ue[:, 1]), marker="o",
               capsize=3, label="|U| filaments")
    b.axhline(1 / lat.porosity(lat.SPACING), color="0.5", ls="--", lw=0.8,
              label="fluid: u_inf / ε")
    b.set_xlabel("Θ [deg]")
    b.set_ylabel("mean speed [u_inf]")
    b.legend(fontsize=8)
    b.set_title("mean transport speed, 95 % CI", fontsize=9)
    return _finish(fig, out, "fig9b", quick, root, points, [_deg(t) for t in lat.THETAS])


# ---------------------------------------------------------------- numerical uncertainty
#: Variants of the paper's point (Theta = pi/6): name -> scene_tables keywords.
VARIANTS = {
    "reference (N = 32)": {},
    "N = 16": {"nodes": 16},
    "N = 64": {"nodes": 64},
    "dt / 2": {"dt_factor": 0.5},
    "flow table at half resolution": {"table_grid": 128},
    "paper's contact rule": {"rule": "evans"},
}


#: Wall-clock budget per chunk of the paper's-rule variant (it may stall: physics.md s.4b),
#: about 25x what a chunk of the hard rule takes.
PAPER_RULE_BUDGET_S = {True: 60.0, False: 3600.0}


def _variants(quick: bool) -> list[tuple[Group, int]]:
    """Each variant's ``(group, point)``: the reference is the angle sweep's point at the
    paper's angle (:func:`_point`)."""
    return [_point(quick, **kw) for kw in VARIANTS.values()]


def _progress_of(paths: list[Path], t_end: float) -> str:
    """How far the (partial) chunk files got: the smallest time reached over ``t_end``."""
    import h5netcdf

    reached = []
    for p in paths:
        for q in (p, p.with_suffix(".partial.nc")):
            if q.exists():
                try:
                    with h5netcdf.File(q, "r") as f:
                        t = np.array(f["time"][...])
                    reached.append(float(t[-1]) if len(t) else 0.0)
                except (OSError, KeyError) as exc:  # locked, or killed while created
                    return f"progress unknown ({type(exc).__name__}: {exc})"
                break
        else:
            reached.append(0.0)
    return f"reached {min(reached) / t_end:.1%} of t_end in the slowest chunk"


def run_uncertainty(out: Path, quick: bool, workers=None, attrs=None, progress=True, runs=None):
    """The headline numbers at the paper's point (``D_max``, mode fractions, mean speed) under
    each numerical change of :data:`VARIANTS`, each difference against its statistical error
    (the two ensembles' CIs in quadrature). The paper's rule counts where it completes."""
    from transport.modes import MODES
    from transport.sweep import unfinished

    root = _root(out, runs)
    variants = _variants(quick)
    groups = _groups(variants)
    rule_tag = variants[list(VARIANTS).index("paper's contact rule")][0].tag
    failures: list[str] = []
    lat.run_groups(variants, root, workers, attrs, progress, allow_failed=True,
                   budgets={rule_tag: PAPER_RULE_BUDGET_S[quick]}, failures=failures)
    rows, ref = [], None
    for k, (name, (g, point)) in enumerate(zip(VARIANTS, variants)):
        missing = [t for t in unfinished(g.sweep, g.dir(root)) if t.point == point]
        budget = PAPER_RULE_BUDGET_S[quick] if g.tag == rule_tag else None
        mine = sorted({f.split(": ", 2)[-1] for f in failures if f.startswith(g.dir(root).name)})
        p = None
        if not missing:
            try:
                p = _analyse_points([(g, point)], root, quick)[0]
            except (ValueError, OSError, KeyError) as exc:
                mine.append(f"analysis: {type(exc).__name__}: {exc}")
        if p is None:
            note = (f"{len(missing)} of {len(g.sweep.chunks(point))} chunks did not complete"
                    + (f" within {budget:g} s each" if budget else "") if missing
                    else "its analysis failed")
            t_end = g.sweep.scenes[point].integrator.t_end
            rows.append({"variant": name, "completed": False, "failures": mine,
                         "note": note + "; " + _progress_of(g.point_paths(root, point), t_end)})
            continue
        row = {"variant": name, "completed": True, **lat.public(p)}
        if k == 0:
            ref = p
        elif ref is None:
            row["differences"], row["exceeds"] = None, None
            row["note"] = "no reference to compare with (the reference did not complete)"
        else:
            row["differences"] = _differences(p, ref)
            row["exceeds"] = any(v["exceeds"] for v in row["differences"].values())
        rows.append(row)
    result = {"rows": rows, "headline": ["d_max", "speed", *[f"fraction_{m}" for m in MODES]]}
    (root / UNCERTAINTY_FILE).parent.mkdir(parents=True, exist_ok=True)
    (root / UNCERTAINTY_FILE).write_text(json.dumps(result, indent=1, default=_json_value))
    _write(_uncertainty_dataset(rows), out / "uncertainty.nc", groups, root)
    fig = _plot_uncertainty(out / "uncertainty.png", rows)
    caption = ("D_max, mean speed and mode fractions at the paper's point under each numerical "
               "change, 95 % CIs; a change counts as exceeding the statistical error where it is "
               "larger than the two CIs in quadrature (summary.json: rows[].differences). A "
               "variant that did not complete is named in the title.")
    return {"study": "uncertainty", "quick": quick, "data": "uncertainty.nc",
            "figures": [fig.name], "captions": {fig.name: caption}, "rows": rows,
            "table": [_uncertainty_row(r) for r in rows], "settings": lat.SETTINGS[quick]}


def _uncertainty_row(r: dict) -> dict[str, Any]:
    if not r["completed"]:
        return {"variant": r["variant"], "completed": False,
                "note": r["note"] + ("; " + r["failures"][0] if r.get("failures") else "")}
    row = {"variant": r["variant"], "completed": True,
           "D_max [a u_inf]": f"{r['d_max_a_uinf']:.3g} ± {r['d_max_a_uinf_ci95']:.2g}",
           "|U| [u_inf]": f"{float(np.hypot(*r['mean_velocity'])):.3f}"}
    for k, v in (r.get("differences") or {}).items():
        scale = 1.0 / lat.MU_BAR if k == "d_max" else 1.0
        row[f"Δ {k}"] = (f"{v['change'] * scale:+.3g} ± {v['ci95'] * scale:.2g}"
                         + (" EXCEEDS" if v["exceeds"] else ""))
    return row


def _differences(p: dict, ref: dict) -> dict[str, dict]:
    """Each headline number's change from the reference and the 95 % half-width of the
    difference (the two CIs in quadrature); ``exceeds``: the change is the larger (``None``
    where either is not finite)."""
    from transport.modes import MODES

    def half(c):
        return 0.5 * (c["ci95"][1] - c["ci95"][0])

    diffs = {"d_max": (p["d_max"] - ref["d_max"], math.hypot(p["d_max_ci95"], ref["d_max_ci95"]))}
    sp, sr = float(np.hypot(*p["mean_velocity"])), float(np.hypot(*ref["mean_velocity"]))
    diffs["speed"] = (sp - sr, math.hypot(float(np.hypot(*p["mean_velocity_ci95"])),
                                          float(np.hypot(*ref["mean_velocity_ci95"]))))
    for m in MODES:
        a, b = p["modes"][m], ref["modes"][m]
        diffs[f"fraction_{m}"] = (a["fraction"] - b["fraction"], math.hypot(half(a), half(b)))
    return {k: {"change": d, "ci95": e,
                "exceeds": bool(abs(d) > e) if math.isfinite(d) and math.isfinite(e) else None}
            for k, (d, e) in diffs.items()}


def _json_value(v):
    """JSON of the numpy values in a summary (``json.dumps(default=...)``)."""
    return v.tolist() if isinstance(v, np.ndarray) else v.item()


def _uncertainty_dataset(rows: list[dict]):
    import xarray as xr

    done = [r for r in rows if r["completed"]]
    return xr.Dataset({"d_max": (("variant",), [r["d_max"] for r in done]),
                       "d_max_ci95": (("variant",), [r["d_max_ci95"] for r in done]),
                       "speed": (("variant",), [float(np.hypot(*r["mean_velocity"]))
                                                for r in done])},
                      {"variant": [r["variant"] for r in done]},
                      {"not_completed": json.dumps([r["variant"] for r in rows
                                                    if not r["completed"]])})


def _plot_uncertainty(path: Path, rows: list[dict]) -> Path:
    from transport.modes import MODES

    plt = _plt()
    done = [r for r in rows if r["completed"]]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    y = np.arange(len(done))
    names = [r["variant"] for r in done]
    dm = [r["d_max_a_uinf"] for r in done]
    dme = [r["d_max_a_uinf_ci95"] for r in done]
    axes[0].errorbar(dm, y, xerr=dme, fmt="o", capsize=3)
    axes[0].set_xlabel("D_max [a u_inf], 95 % CI")
    sp = [float(np.hypot(*r["mean_velocity"])) for r in done]
    spe = [float(np.hypot(*r["mean_velocity_ci95"])) for r in done]
    axes[1].errorbar(sp, y, xerr=spe, fmt="o", capsize=3)
    axes[1].set_xlabel("|U| [u_inf], 95 % CI")
    if done:  # the reference (first row): its value as a line, its CI as a band
        for ax, v, e in ((axes[0], dm[0], dme[0]), (axes[1], sp[0], spe[0])):
            ax.axvline(v, color="0.3", lw=0.8)
            ax.axvspan(v - e, v + e, color="0.9", zorder=0)
    for j, m in enumerate(MODES):
        f = np.array([r["modes"][m]["fraction"] for r in done])
        lo = np.array([r["modes"][m]["ci95"][0] for r in done])
        hi = np.array([r["modes"][m]["ci95"][1] for r in done])
        axes[2].errorbar(f, y + (j - 1.5) * 0.15, fmt="o", capsize=2, color=f"C{j}", label=m,
                         xerr=[np.clip(f - lo, 0, None), np.clip(hi - f, 0, None)])
    axes[2].set_xlabel("mode fraction, 95 % CI")
    axes[2].legend(fontsize=7)
    for ax in axes:
        ax.set_yticks(y, names if ax is axes[0] else [], fontsize=8)
        ax.invert_yaxis()
    failed = [r["variant"] for r in rows if not r["completed"]]
    fig.suptitle("Numerical uncertainty at the paper's point (Θ = 30°): each change against the "
                 "reference's value (line) and 95 % CI (band)" + (f"; did not complete: {', '.join(failed)}"
                                        if failed else ""), fontsize=9)
    readable_log_ticks(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# ---------------------------------------------------------------- registry
def _scenes(groups_fn):
    return lambda quick: [s for g in groups_fn(quick) for s in g.sweep.scenes]


def _point_scenes(refs_fn):
    return lambda quick: [g.sweep.scenes[i] for g, i in refs_fn(quick)]


register(Study("fig4", "Fig 4: chain and centre-of-mass densities in one cell, over Θ",
               "Probability densities of the chain and of its centre of mass folded into one "
               "cell at the paper's point, for four flow angles; modes per encounter and a "
               "gallery of one encounter per mode.",
               _scenes(lambda q: [_theta_group(q), *_gallery_groups(q)]), run_fig4))
register(Study("fig5", "Fig 5: centre-of-mass density at Θ = 30° for several μ̄",
               "Centre-of-mass density at Theta = pi/6 for three flow strengths.",
               _point_scenes(_mu_points), run_fig5))
register(Study("fig6", "Fig 6: overlaid conformations with the centre of mass subtracted",
               "Node density relative to the centre of mass, per flow angle.",
               _scenes(lambda q: [_theta_group(q)]), run_fig6))
register(Study("fig7", "Fig 7: power spectrum of the orientation φ(t)",
               "Welch PSD of the orientation over flow angles (a) and lengths (b).",
               _point_scenes(lambda q: _all_points(_theta_group(q)) + _length_points(q)),
               run_fig7))
register(Study("fig8", "Fig 8: MSD tensor components versus time",
               "Ensemble Sigma_xx, Sigma_yy, Sigma_xy with bootstrap bands, Theta = 0, pi/6.",
               _scenes(lambda q: [_theta_group(q)]), run_fig8))
register(Study("fig9a", "Fig 9a: D_max versus μ̄ for three porosities",
               "Largest dispersion coefficient versus flow strength at Theta = pi/6.",
               _point_scenes(_fig9a_points), run_fig9a))
register(Study("fig9b", "Fig 9b: D_max versus Θ",
               "Largest dispersion coefficient and mean speed versus the flow angle.",
               _scenes(lambda q: [_theta_group(q)]), run_fig9b))
register(Study("uncertainty", "Numerical uncertainty of the headline numbers at Θ = 30°",
               "D_max, mean speed and mode fractions under N 16/32/64, dt/2, the flow table "
               "at half resolution and the paper's contact rule, against the CI.",
               _point_scenes(_variants), run_uncertainty))
