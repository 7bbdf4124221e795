"""Checks of the ``buckling`` validation that run the suite's integrator (:mod:`fiber.buckling_sim`).

- Extension: growth rates of the mode-1 amplitude at ``eta / eta_c`` in ``RATE_FACTORS`` against
  the Legendre-Galerkin rates (relative error <= 2 % at the points at least 15 % from threshold;
  the two points at +-5 % enter only the interpolation); the threshold where a cubic spline of
  the simulated rates in ``log eta`` crosses zero against the linear threshold (1 %). At the
  default ``c`` and at ``c`` of ``alpha = 0.05``.
- Shear, deterministic, one flip (Jeffery passage) from the start angle that maximises the
  quasi-static linear bound (:func:`fiber.buckling.shear_gain_bound`: the flip starts where the
  felt strain first exceeds the extension threshold): the simulated log gain
  ``ln(max |A| / |A0|)`` of the mode-1 amplitude against the bound at 2, 5 and 10 ``eta_c``
  (2 %), at the default ``c`` and at ``c`` of ``alpha = 0.05``; the smallest ``eta / eta_c``
  whose flip gains 1e3 in amplitude, located by a bracketed root search in the simulation,
  against the same root of the bound (5 %); at ``0.5 eta_c`` (start 171 degrees) the bending
  energy never exceeds its initial value; at ``5 eta_c`` the shape at maximum energy is a C
  (curvature of one sign over the inner 80 %). The bending-energy gain is reported, not
  checked (the amplitude gain is what the linear theory predicts; the energy grows as its
  square, with the higher modes' share).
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
    shear_gain_bound,
)
from fiber.buckling_sim import (
    BUCKLED_AMPLITUDE,
    SimSettings,
    extension_growth_rate,
    noisy_shear_flips,
    shear_flip,
)

from . import seeds
from .check import compare

RATE_FACTORS = (0.5, 0.7, 0.85, 0.95, 1.05, 1.2, 1.5, 2.0, 2.5, 3.0)
NEAR_THRESHOLD = 0.1
RATE_TOL, THRESHOLD_TOL = 0.02, 0.01
SECOND_ALPHA = 0.05
SECOND_C = -math.log(SECOND_ALPHA**2 * math.e)
SHEAR_START = 0.95 * math.pi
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


#: Shear factors ``eta / eta_c`` of the log-gain checks, and the amplitude gain whose smallest
#: ``eta`` is located (in the simulation and in the quasi-static bound).
GAIN_FACTORS = (2.0, 5.0, 10.0)
TARGET_GAIN, TARGET_TOL = 1e3, 0.05
#: Bracket of ``eta / eta_c`` for the 1e3 search, and its relative tolerance.
TARGET_BRACKET, TARGET_XTOL = (5.0, 20.0), 1e-3


def shear_settings(quick: bool) -> SimSettings:
    """64 nodes; ``gamma dt = 5e-4`` (quick) or ``2.5e-4``."""
    return SimSettings(nodes=64, dt_strain=5e-4 if quick else 2.5e-4)


def _flip_gain(c: float, eta: float, angle: float, cfg: SimSettings):
    run = shear_flip(c, eta, angle, settings=cfg)
    amp = np.abs(run.amplitude)
    return float(math.log(amp.max() / amp[0])), run


def _gain_target(eta_c: float, gain_of) -> tuple[float, int]:
    """Smallest ``eta / eta_c`` in :data:`TARGET_BRACKET` at which ``gain_of(eta)`` (a log gain,
    increasing in ``eta``) reaches ``ln`` :data:`TARGET_GAIN`: Brent's bracketed root (bisection
    safeguarded by secant steps), and the number of evaluations."""
    calls = []

    def f(log_factor):
        calls.append(log_factor)
        return gain_of(math.exp(log_factor) * eta_c) - math.log(TARGET_GAIN)

    lo, hi = (math.log(b) for b in TARGET_BRACKET)
    root = brentq(f, lo, hi, xtol=TARGET_XTOL / 2, rtol=1e-12)
    return math.exp(root), len(calls)


def shear_checks(quick: bool, data: dict) -> list:
    """One flip in shear: the simulated log gain of the mode-1 amplitude from the start angle
    that maximises the quasi-static bound (:func:`fiber.buckling.shear_gain_bound`) against
    that bound at 2, 5, 10 ``eta_c``, for two ``c``; the smallest ``eta`` whose flip gains
    1e3 in amplitude, simulated against the bound's; below threshold no growth (start 171 deg);
    above it a C shape at maximum energy."""
    checks, table, qs_curve = [], [], {}
    cfg = shear_settings(quick)
    common_cfg = {"nodes": cfg.nodes, "dt_strain": cfg.dt_strain}
    runs5 = None
    factors_qs = np.geomspace(1.02, 15.0, 16 if quick else 40)
    for c, label in ((DEFAULT_C, "c_default"), (SECOND_C, "c_second")):
        solver = ExtensionStability(c)
        eta_c = frozen_threshold(SHEAR, solver)
        qs_curve[label] = {"eta_over_eta_c": factors_qs.tolist(), "log_amp_gain": [
            shear_gain_bound(solver, f * eta_c)[0] for f in factors_qs]}
        for f in GAIN_FACTORS:
            t0 = time.perf_counter()
            bound, angle = shear_gain_bound(solver, f * eta_c)
            gain, run = _flip_gain(c, f * eta_c, angle, cfg)
            wall = time.perf_counter() - t0
            table.append({"c": c, "label": label, "factor": f, "eta": f * eta_c,
                          "start": angle, "log_amp_gain": gain, "log_amp_gain_qs": bound,
                          "energy_gain": float(run.energy.max() / run.energy[0])})
            if label == "c_default" and f == 5.0:
                runs5 = run
            suffix = "" if label == "c_default" else ".c_second"
            checks.append(compare(
                f"buckling.shear.simulation.log_gain.eta{f:g}{suffix}",
                f"log gain ln(max |A| / |A0|) of the mode-1 amplitude over one flip, "
                f"eta = {f:g} eta_c", gain, bound,
                "quasi-static linear bound on the Jeffery passage, maximised over the start "
                "angle (fiber.buckling.shear_gain_bound)", GAIN_TOL, wall, eta=f * eta_c,
                eta_over_eta_c=f, c=c, start_angle=angle,
                start_angle_deg=math.degrees(angle), amplitude_gain=math.exp(gain),
                energy_gain=table[-1]["energy_gain"], **common_cfg))
    solver = ExtensionStability(DEFAULT_C)
    eta_c = frozen_threshold(SHEAR, solver)
    t0 = time.perf_counter()
    sim_target, n_sims = _gain_target(
        eta_c, lambda eta: _flip_gain(DEFAULT_C, eta, shear_gain_bound(solver, eta)[1], cfg)[0])
    wall = time.perf_counter() - t0
    qs_target, _ = _gain_target(eta_c, lambda eta: shear_gain_bound(solver, eta)[0])
    checks.append(compare(
        "buckling.shear.simulation.gain_1e3",
        "smallest eta / eta_c at which one flip multiplies the amplitude by 1e3 (simulation)",
        sim_target, qs_target, "the same root of the quasi-static bound", TARGET_TOL, wall,
        c=DEFAULT_C, simulations=n_sims, bracket=list(TARGET_BRACKET), xtol=TARGET_XTOL,
        **common_cfg))
    t0 = time.perf_counter()
    below = shear_flip(DEFAULT_C, 0.5 * eta_c, SHEAR_START, settings=cfg)
    wall_below = time.perf_counter() - t0
    i_max = int(np.argmax(runs5.energy))
    data.setdefault("simulation", {})["shear"] = {
        "eta_c": eta_c, "table": table, "gain_1e3": {"simulation": sim_target,
                                                     "quasi_static": qs_target,
                                                     "simulations": n_sims},
        "qs_curve": qs_curve,
        "c": {"c_default": DEFAULT_C, "c_second": SECOND_C},
        "below": {"factor": 0.5, "start": SHEAR_START,
                  "energy_gain": float(below.energy.max() / below.energy[0])},
        "snapshots": {"strain": runs5.strain[::8].tolist(), "x": runs5.x[::8].tolist(),
                      "orientation": runs5.orientation[::8].tolist(), "i_max": i_max // 8,
                      "start": table[1]["start"]}}
    checks += [
        compare("buckling.shear.simulation.below.c_default",
                "max bending energy over the flip / initial, eta = 0.5 eta_c",
                below.energy.max() / below.energy[0], 1.0, "no growth below threshold", 1e-9,
                wall_below, mode="upper", eta=0.5 * eta_c, c=DEFAULT_C,
                start_angle=SHEAR_START, **common_cfg),
        compare("buckling.shear.simulation.cshape.c_default",
                "curvature sign changes (inner 80 %) at maximum energy, eta = 5 eta_c",
                _curvature_sign_changes(runs5.x[i_max]), 0, "C shape", 0.0, 0.0, mode="abs",
                eta=5 * eta_c, c=DEFAULT_C, start_angle=table[1]["start"], **common_cfg),
    ]
    return checks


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
    runs = {f: noisy_shear_flips(DEFAULT_C, f * eta_c, NOISE_LP, members, t_strain,
                                  seed=seeds.seed(11))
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
