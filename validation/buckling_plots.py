"""Figures of the ``buckling`` validation (only run when the report asks for them)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .registry import Figure

_MODE_NAMES = {1: "mode 1 (C)", 2: "mode 2 (S)", 3: "mode 3 (W)"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _rates_extension(data: dict, outdir: Path) -> Figure:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for key, style in (("c_default", "-"), ("c_inf", ":")):
        cur = data["curves"][key]
        for m, color in zip((1, 2, 3), ("C0", "C1", "C2")):
            label = f"{_MODE_NAMES[m]}, c = {data['c_default']:.4g}" if key == "c_default" \
                else (f"{_MODE_NAMES[m]}, c = inf" if m == 1 else None)
            ax.semilogx(cur["eta"], cur["rate"][m], style, color=color, label=label)
    for run in data.get("simulation", {}).get("extension", []):
        ax.semilogx(run["eta"], run["rate_sim"], "k^" if run["c"] != data["c_default"] else "ko",
                    mfc="none", label=None)
    if data.get("simulation", {}).get("extension"):
        ax.plot([], [], "ko", mfc="none", label="simulation (circles: default c)")
    ax.axhline(0, color="gray", lw=0.7)
    ax.set(xlabel="eta = 8 pi mu rate L^4 / (B c)", ylabel="growth rate / strain rate",
           ylim=(-6, 4))
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = outdir / "buckling_rate_extension.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Figure(path, "Planar extension, filament on the compressional axis: growth rate of "
                        "the first three bending modes (Legendre-Galerkin) versus eta; symbols "
                        "are rates measured with the suite's integrator.")


def _shapes(data: dict, outdir: Path) -> Figure:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.5))
    s = np.linspace(-0.5, 0.5, len(data["shapes"][1]))
    for m in (1, 2, 3):
        ax.plot(s, data["shapes"][m], label=f"{_MODE_NAMES[m]}, eta_c = "
                                            f"{data['threshold_c_default'][m]:.1f}")
    ax.set(xlabel="s / L", ylabel="h (max 1)", title=f"c = {data['c_default']:.4g}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = outdir / "buckling_linear_shapes.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Figure(path, "Eigenfunctions of the linear problem at their thresholds (default c).")


def _convergence(data: dict, outdir: Path) -> Figure:
    plt = _pyplot()
    cv = data["convergence"]
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    ax.semilogy(cv["n_modes"], cv["rel_error"], "o-")
    ax.set(xlabel="Legendre polynomials per parity", ylabel="relative error of growth rate",
           title=f"{cv['gain']:.2f} decades per mode")
    fig.tight_layout()
    path = outdir / "buckling_convergence.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Figure(path, "Spectral convergence of the mode-1 growth rate at eta = 500 in the "
                        "number of Legendre modes.")


def plot_all(data: dict, outdir: Path) -> list[Figure]:
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return [_rates_extension(data, outdir), _shapes(data, outdir), _convergence(data, outdir)]
