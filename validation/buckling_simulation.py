"""Checks of the ``buckling`` validation that run the suite's integrator (:mod:`fiber.buckling_sim`).

- Extension: growth rates of the mode-1 amplitude at ``eta / eta_c`` in ``RATE_FACTORS`` against
  the Legendre-Galerkin rates (relative error <= 2 % at the points at least 15 % from threshold;
  the two points at +-5 % enter only the interpolation); the threshold where a cubic spline of
  the simulated rates in ``log eta`` crosses zero against the linear threshold (1 %). At the
  default ``c`` and at ``c`` of ``alpha = 0.05``.
- Shear, deterministic, start at 171 degrees (9 degrees into the compressional quadrant): at
  ``0.5 eta_c`` the bending energy never exceeds its initial value; at ``5 eta_c`` it grows by
  >= 1e3 (the amplitude by ~68: the quasi-static linear theory allows at most ~90 for any start,
  so "1e3 in amplitude" cannot be met), the log-amplification of the mode-1 amplitude matches
  the quasi-static linear prediction (:func:`fiber.buckling.shear_quasi_static_gain`, 2 %), and
  the shape at maximum energy is a C (curvature of one sign over the inner 80 %).
- Shear with thermal noise (``l_p/L = 20``): fraction of flips whose C reaches an end deflection
  of 0.2 L, versus ``eta`` (figure; bounds at the ends of the range, :func:`noise_checks`).
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from fiber.buckling import (
    DEFAULT_C,
    SHEAR,
    ExtensionStability,
    frozen_threshold,
    shear_quasi_static_gain,
)
from fiber.buckling_sim import (
    BUCKLED_AMPLITUDE,
    SimSettings,
    extension_growth_rate,
    noisy_shear_flips,
    shear_flip,
)

from .check import compare

RATE_FACTORS = (0.5, 0.7, 0.85, 0.95, 1.05, 1.2, 1.5, 2.0, 2.5, 3.0)
NEAR_THRESHOLD = 0.1
RATE_TOL, THRESHOLD_TOL = 0.02, 0.01
SECOND_ALPHA = 0.05
SECOND_C = -math.log(SECOND_ALPHA**2 * math.e)
SHEAR_START = 0.95 * math.pi
SHEAR_FACTORS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0)
GAIN_TOL = 0.02
LINEAR_SOURCE = "Legendre-Galerkin linear stability (fiber.buckling)"


def settings(quick: bool) -> SimSettings:
    """Quick: 64 nodes, ``rate dt = 1e-3``; full: 128 nodes, ``2.5e-4``."""
    return SimSettings(nodes=64, dt_strain=1e-3) if quick else SimSettings()


def _spline_threshold(eta: np.ndarray, rate: np.ndarray) -> float:
    spline = CubicSpline(np.log(eta), rate)
    i = int(np.flatnonzero(np.diff(np.sign(rate)) > 0)[0])
    return math.exp(brentq(spline, math.log(eta[i]), math.log(eta[i + 1]), xtol=1e-12))


def extension_checks(c: float, label: str, quick: bool, data: dict) -> list:
    t0 = time.perf_counter()
    solver = ExtensionStability(c)
    eta_c = solver.threshold(1)
    cfg = settings(quick)
    runs = [extension_growth_rate(c, f * eta_c, cfg) for f in RATE_FACTORS]
    eta = np.array([r.eta for r in runs])
    sim = np.array([r.rate for r in runs])
    lin = np.array([solver.growth_rate(e) for e in eta])
    far = np.abs(np.array(RATE_FACTORS) - 1) > NEAR_THRESHOLD
    err = np.abs(sim / lin - 1)
    threshold = _spline_threshold(eta, sim)
    wall = time.perf_counter() - t0
    data.setdefault("simulation", {}).setdefault("extension", []).extend(
        {"c": c, "eta": float(e), "rate_sim": float(s), "rate_lin": float(l)}
        for e, s, l in zip(eta, sim, lin))
    data["simulation"].setdefault("extension_threshold", {})[label] = {
        "c": c, "sim": threshold, "linear": eta_c,
        "spline_of_linear": _spline_threshold(eta, lin), "max_rate_error": float(err[far].max())}
    data["simulation"].setdefault("extension_history", {})[label] = {
        "strain": runs[-1].strain.tolist(), "amplitude": runs[-1].amplitude.tolist(),
        "eta": runs[-1].eta}
    common = {"c": c, "nodes": cfg.nodes, "dt_strain": cfg.dt_strain, "eta": eta.tolist()}
    return [
        compare(f"buckling.extension.simulation.mode1.{label}",
                "threshold eta_c from a spline of simulated growth rates", threshold, eta_c,
                LINEAR_SOURCE, THRESHOLD_TOL, wall, **common),
        compare(f"buckling.extension.simulation.rates.{label}",
                "max relative error of simulated growth rates (points >= 15 % from eta_c)",
                float(err[far].max()), RATE_TOL, LINEAR_SOURCE + ", 2 % bound", 0.0, wall,
                mode="upper", **common),
    ]


def _curvature_sign_changes(x: np.ndarray) -> int:
    d = np.diff(x, axis=0)
    kappa = np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0])))
    n = kappa.size
    inner = kappa[n // 10: n - n // 10]
    return int(np.count_nonzero(np.diff(np.sign(inner))))


def shear_checks(quick: bool, data: dict) -> list:
    t0 = time.perf_counter()
    solver = ExtensionStability(DEFAULT_C)
    eta_c = frozen_threshold(SHEAR, solver)
    cfg = SimSettings(nodes=64, dt_strain=5e-4 if quick else 2.5e-4)
    factors = (0.5, 2.0, 5.0) if quick else SHEAR_FACTORS
    flips = {f: shear_flip(DEFAULT_C, f * eta_c, SHEAR_START, settings=cfg) for f in factors}
    table = []
    for f, run in flips.items():
        gain_qs, orient_qs = shear_quasi_static_gain(solver, f * eta_c, SHEAR_START)
        amp = np.abs(run.amplitude)
        table.append({"factor": f, "eta": f * eta_c, "energy_gain": float(run.energy.max() /
                                                                         run.energy[0]),
                      "log_amp_gain": float(math.log(amp.max() / amp[0])),
                      "log_amp_gain_qs": gain_qs, "orientation_qs": orient_qs,
                      "orientation_max": float(run.orientation[np.argmax(run.energy)])})
    wall = time.perf_counter() - t0
    big = flips[5.0]
    i_max = int(np.argmax(big.energy))
    qs_eta = eta_c * np.geomspace(0.9, 12.0, 12 if quick else 30)
    data.setdefault("simulation", {})["shear"] = {
        "eta_c": eta_c, "start": SHEAR_START, "table": table,
        "qs_curve": {"eta": qs_eta.tolist(), "log_amp_gain": [
            shear_quasi_static_gain(solver, e, SHEAR_START)[0] for e in qs_eta]},
        "snapshots": {"strain": big.strain[::8].tolist(), "x": big.x[::8].tolist(),
                      "orientation": big.orientation[::8].tolist(), "i_max": i_max // 8}}
    row = {r["factor"]: r for r in table}
    common = {"c": DEFAULT_C, "nodes": cfg.nodes, "dt_strain": cfg.dt_strain, "start_angle": SHEAR_START}
    return [
        compare("buckling.shear.simulation.below.c_default",
                "max bending energy over the flip / initial, eta = 0.5 eta_c",
                row[0.5]["energy_gain"], 1.0, "no growth below threshold", 1e-9, wall,
                mode="upper", eta=0.5 * eta_c, **common),
        compare("buckling.shear.simulation.above.c_default",
                "max bending energy over the flip / initial, eta = 5 eta_c",
                row[5.0]["energy_gain"], 1e3, "issue 5: growth >= 1e3", 0.0, wall,
                mode="lower", eta=5 * eta_c, amplitude_gain=math.exp(row[5.0]["log_amp_gain"]),
                **common),
        compare("buckling.shear.simulation.gain.c_default",
                "log amplification of the mode-1 amplitude over the flip, eta = 5 eta_c",
                row[5.0]["log_amp_gain"], row[5.0]["log_amp_gain_qs"],
                "quasi-static linear theory on the Jeffery passage", GAIN_TOL, wall,
                eta=5 * eta_c, **common),
        compare("buckling.shear.simulation.cshape.c_default",
                "curvature sign changes (inner 80 %) at maximum energy, eta = 5 eta_c",
                _curvature_sign_changes(big.x[i_max]), 0, "C shape", 0.0, wall, mode="abs",
                eta=5 * eta_c, **common),
    ]


NOISE_LP = 20.0
NOISE_FACTORS = (1.0, 2.0, 3.0, 4.0, 6.0, 10.0, 20.0)


def noise_checks(quick: bool, data: dict) -> list:
    """Thermal shear (``l_p/L = 20``): fraction of flips with a C of end deflection >= 0.2 L.

    Bounds, not targets: at ``eta_c`` the quasi-static gain is zero, so only thermal maxima
    (about 3 rms, 0.03) occur and at most 10 % may count as buckled; at ``20 eta_c`` (gain
    ``e^9`` from the best start) at least 80 % must.
    """
    t0 = time.perf_counter()
    eta_c = frozen_threshold(SHEAR, ExtensionStability(DEFAULT_C))
    factors = (1.0, 4.0, 20.0) if quick else NOISE_FACTORS
    members, t_strain = (2, 150.0) if quick else (8, 300.0)
    runs = {f: noisy_shear_flips(DEFAULT_C, f * eta_c, NOISE_LP, members, t_strain, seed=11)
            for f in factors}
    wall = time.perf_counter() - t0
    data.setdefault("simulation", {})["noise"] = {
        "eta_c": eta_c, "lp_over_L": NOISE_LP, "buckled_amplitude": BUCKLED_AMPLITUDE,
        "rows": [{"factor": f, "n_flips": r.n_flips, "fraction": r.fraction_buckled,
                  "peaks": r.peak_amplitude.tolist()} for f, r in runs.items()]}
    common = {"c": DEFAULT_C, "lp_over_L": NOISE_LP, "members": members, "t_strain": t_strain}
    low, high = runs[factors[0]], runs[factors[-1]]
    return [
        compare("buckling.shear.noise.fraction_low", "fraction of flips buckled, eta = eta_c",
                low.fraction_buckled, 0.1, "zero quasi-static gain: thermal maxima only",
                0.0, wall, mode="upper", eta=eta_c, n_flips=low.n_flips, **common),
        compare("buckling.shear.noise.fraction_high", "fraction of flips buckled, eta = 20 eta_c",
                high.fraction_buckled, 0.8, "quasi-static gain e^9 >> 0.1 / thermal rms",
                0.0, wall, mode="lower", eta=20 * eta_c, n_flips=high.n_flips, **common),
    ]
