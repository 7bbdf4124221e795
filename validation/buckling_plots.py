"""Figures of the ``buckling`` validation (only run when the report asks for them)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .plotting import pyplot, save_figure
from .registry import Figure

_MODE_NAMES = {1: "mode 1 (C)", 2: "mode 2 (S)", 3: "mode 3 (W)"}


def _rates_extension(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for key, style in (("c_default", "-"), ("c_inf", ":")):
        cur = data["curves"][key]
        for m, color in zip((1, 2, 3), ("C0", "C1", "C2")):
            label = f"{_MODE_NAMES[m]}, c = {data['c_default']:.4g}" if key == "c_default" \
                else (f"{_MODE_NAMES[m]}, c = inf" if m == 1 else None)
            ax.semilogx(cur["eta"], cur["rate"][m], style, color=color, label=label)
    second = data["curves"]["c_second"]
    ax.semilogx(second["eta"], second["rate"][1], "--", color="C0", lw=0.8,
                label=f"mode 1 (C), c = {data['c_second']:.4g}")
    runs = data.get("simulation", {}).get("extension", [])
    for c, marker, name in ((data["c_default"], "o", "default c"),
                            (data["c_second"], "^", f"c = {data['c_second']:.4g}")):
        pts = [r for r in runs if r["c"] == c]
        ax.semilogx([r["eta"] for r in pts], [r["rate_sim"] for r in pts], "k" + marker,
                    mfc="none", label=f"simulation, {name}")
    ax.axhline(0, color="gray", lw=0.7)
    ax.set(xlabel="eta = 8 pi mu rate L^4 / (B c)", ylabel="growth rate / strain rate",
           ylim=(-6, 4))
    ax.legend(fontsize=7)
    path = outdir / "buckling_rate_extension.png"
    return save_figure(fig, path,
                       "Planar extension, filament on the compressional axis: growth rate of the "
                       "first three bending modes (Legendre-Galerkin) versus eta; symbols are "
                       "rates measured with the suite's integrator. Look for the symbols on the mode-1 curves "
                       "and its zero crossing at the threshold eta_c.")


def _shapes(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.5))
    s = np.linspace(-0.5, 0.5, len(data["shapes"][1]))
    for m in (1, 2, 3):
        ax.plot(s, data["shapes"][m], label=f"{_MODE_NAMES[m]}, eta_c = "
                                            f"{data['threshold_c_default'][m]:.1f}")
    ax.set(xlabel="s / L", ylabel="h (max 1)", title=f"c = {data['c_default']:.4g}")
    ax.legend(fontsize=8)
    path = outdir / "buckling_linear_shapes.png"
    return save_figure(fig, path,
                       "Eigenfunctions of the linear problem at their thresholds (default c): the C, S and "
                       "W shapes that name the modes.")


def _convergence(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    cv = data["convergence"]
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    ax.semilogy(cv["n_modes"], cv["rel_error"], "o-")
    ax.set(xlabel="Legendre polynomials per parity", ylabel="relative error of growth rate",
           title=f"{cv['gain']:.2f} decades per mode")
    path = outdir / "buckling_convergence.png"
    return save_figure(fig, path,
                       "Spectral convergence of the mode-1 growth rate at eta = 500 in the number "
                       "of Legendre modes: look for a straight fall on this log axis (spectral) to round-off.")


def _rates_shear(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    sh = data["simulation"]["shear"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.8))
    cur = data["curves"]["shear_c_default"]
    for m, color in zip((1, 2, 3), ("C0", "C1", "C2")):
        ax1.semilogx(cur["eta"], cur["rate"][m], color=color, label=_MODE_NAMES[m])
    ax1.axhline(0, color="gray", lw=0.7)
    ax1.axvline(sh["eta_c"], color="gray", ls=":", lw=0.8)
    ax1.set(xlabel="eta = 8 pi mu gamma L^4 / (B c)", ylabel="frozen growth rate / gamma",
            ylim=(-3, 2), title="filament frozen on the compressional axis")
    ax1.legend(fontsize=7)
    colors = {"c_default": "C3", "c_second": "C0"}
    for label, curve in sh["qs_curve"].items():
        c = sh["c"][label]
        ax2.plot(curve["eta_over_eta_c"], curve["log_amp_gain"], "-", color=colors[label],
                 lw=1, label=f"quasi-static bound, c = {c:.3g}")
        rows = [r for r in sh["table"] if r["label"] == label]
        ax2.plot([r["factor"] for r in rows], [r["log_amp_gain"] for r in rows], "o",
                 color=colors[label], mfc="none", ms=7, label=f"simulation, c = {c:.3g}")
    g = sh["gain_1e3"]
    ax2.axhline(np.log(1e3), color="gray", ls="--", lw=0.8, label="amplitude x 1e3")
    ax2.plot([g["simulation"]], [np.log(1e3)], "kx", ms=8,
             label=f"1e3 reached at {g['simulation']:.3f} eta_c (sim.), "
                   f"{g['quasi_static']:.3f} (bound)")
    ax2.set(xscale="log", xlabel="eta / eta_c (shear)", ylabel="ln(max |A| / |A0|) over a flip",
            title="one flip from the best start angle")
    ax2.legend(fontsize=6)
    path = outdir / "buckling_rate_shear.png"
    return save_figure(fig, path,
                       "Shear: (left) growth rate of a filament frozen on the compressional axis; "
                       "(right) log gain of the mode-1 amplitude over one flip started where the "
                       "felt strain first exceeds the threshold (the start that maximises the "
                       "quasi-static bound): simulated points should sit on the bound's curve, "
                       "for both c; the cross marks where the flip first gains 1e3.")


def _flip_energy(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    sh = data["simulation"]["shear"]
    fig, ax = plt.subplots(figsize=(5, 3.8))
    curve = sh["qs_curve"]["c_default"]
    ax.loglog(curve["eta_over_eta_c"], np.exp(2 * np.array(curve["log_amp_gain"])), "k-",
              label="quasi-static bound, exp(2 G)")
    rows = [r for r in sh["table"] if r["label"] == "c_default"]
    ax.loglog([r["factor"] for r in rows], [r["energy_gain"] for r in rows], "ro", mfc="none",
              label="simulation (best start)")
    b = sh["below"]
    ax.loglog([b["factor"]], [b["energy_gain"]], "bs", mfc="none",
              label=f"simulation, start {np.degrees(b['start']):.0f} deg")
    ax.axhline(1.0, color="gray", ls="--", lw=0.8, label="rigid rod (no growth)")
    ax.set(xlabel="eta / eta_c (shear)", ylabel="max bending energy per flip / initial")
    ax.legend(fontsize=7)
    path = outdir / "buckling_flip_energy.png"
    return save_figure(fig, path,
                       "Maximum bending energy over one flip in shear (deterministic, initial "
                       "mode-1 end deflection 1e-6 L), reported beside the amplitude checks: "
                       "it follows the square of the amplitude gain; below eta_c it never "
                       "exceeds the initial value.")


def _chord_frame(xk: np.ndarray):
    """Centred positions, unit chord normal and the deflection along it."""
    xk = xk - xk.mean(axis=0)
    chord = (xk[-1] - xk[0]) / np.linalg.norm(xk[-1] - xk[0])
    normal = np.array([-chord[1], chord[0]])
    return xk, normal, xk @ normal


def _snapshots(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    snap = data["simulation"]["shear"]["snapshots"]
    x = np.array(snap["x"])
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(12, 3.8))
    s = np.linspace(0, 1, x.shape[1])
    for k in np.linspace(0, snap["i_max"], 5).astype(int):
        xk, normal, dev = _chord_frame(x[k])
        peak = max(np.abs(dev).max(), 1e-300)
        shown = xk + np.outer(dev * (0.15 / peak - 1), normal)
        label = f"gamma t = {snap['strain'][k]:.2f}, max dev {peak:.1e} L"
        ax1.plot(shown[:, 0], shown[:, 1], label=label)
        ax2.plot(s, dev / peak)
    ax1.set(aspect="equal", title=f"shear, 5 eta_c, start {np.degrees(snap['start']):.0f} deg\n"
            "(deflection drawn as 0.15 L)",
            xlabel="x / L", ylabel="y / L")
    ax1.title.set_fontsize(10)
    ax1.legend(fontsize=6, loc="lower left")
    ax2.set(xlabel="s / L", ylabel="deflection from chord / max", title="C shape")
    hist = data["simulation"]["extension_history"]["c_default"]
    ax3.semilogy(hist["strain"], np.abs(hist["amplitude"]), "b-")
    ax3.set(xlabel="rate t", ylabel="|mode-1 amplitude|",
            title=f"extension, eta = {hist['eta']:.0f} (3 eta_c)")
    path = outdir / "buckling_snapshots.png"
    return save_figure(fig, path,
                       "Left, middle: shapes during a shear flip at 5 eta_c from the start to "
                       "maximum bending energy (deflection from the chord rescaled): a C while the "
                       "filament turns through the compressional quadrant. Right: exponential "
                       "growth of the mode-1 amplitude in extension.")


def _factor_ticks(ax, factors) -> None:
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xticks(list(factors))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _noise(data: dict, outdir: Path) -> Figure:
    plt = pyplot()
    nz = data["simulation"]["noise"]
    rows = nz["rows"]
    f = np.array([r["factor"] for r in rows])
    n = np.array([r["n_flips"] for r in rows], dtype=float)
    p = np.array([r["fraction"] for r in rows])
    from scipy.stats import binomtest

    ci = np.array([binomtest(round(k), round(m)).proportion_ci(0.95, "wilson")[:]
                   if m > 0 else (np.nan, np.nan) for k, m in zip(p * n, n)])
    err = np.array([p - ci[:, 0], ci[:, 1] - p])  # Wilson 95 %: right at 0 and 1 as well
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.8))
    ax1.errorbar(f, p, yerr=err, fmt="o-", capsize=3)
    ax1.axvline(1.0, color="gray", ls=":", lw=0.8, label="quasi-static threshold")
    ax1.set(xscale="log", xlabel="eta / eta_c (shear)", ylabel="fraction of flips buckled",
            ylim=(-0.05, 1.05), title=f"l_p/L = {nz['lp_over_L']:g}, c = {data['c_default']:.4g}")
    ax1.legend(fontsize=7)
    for r in rows:
        ax2.semilogy(np.full(len(r["peaks"]), r["factor"]), r["peaks"], "k.", alpha=0.5)
    ax2.axhline(nz["buckled_amplitude"], color="r", lw=0.8, label="buckled: end deflection 0.2 L")
    ax2.set(xscale="log", xlabel="eta / eta_c (shear)", ylabel="max |mode-1 amplitude| per flip")
    ax2.legend(fontsize=7)
    for ax in (ax1, ax2):
        _factor_ticks(ax, f)
    path = outdir / "buckling_noise_fraction.png"
    return save_figure(fig, path,
                       "Thermal filaments (l_p/L = 20) in shear: fraction of flips that buckle "
                       "(95 % Wilson intervals) and the peak C amplitude of every flip, versus eta. "
                       "The transition is smoothed and lies above the quasi-static threshold: a "
                       "flip starts near alignment, where bending decays.")


def plot_all(data: dict, outdir: Path) -> list[Figure]:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return [_rates_extension(data, outdir), _rates_shear(data, outdir),
            _flip_energy(data, outdir), _snapshots(data, outdir), _noise(data, outdir),
            _shapes(data, outdir),
            _convergence(data, outdir)]
