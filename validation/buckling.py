"""Validation ``buckling``: threshold of a free filament in planar extension and simple shear.

References (``shared/references.md`` section 5):

- leading order in ``1/c``: thresholds ``eta_c = 153.2, 774.4, 1930.7`` (C, S, W shapes) on the
  compressional axis of planar extension, Young & Shelley 2007 / Guglielmini et al. 2012;
  the Legendre-Galerkin solver (:mod:`fiber.buckling`, ``c = inf``) must match them to the
  printed digits (absolute tolerance 0.05, half a unit in the last digit);
- finite ``c`` (the suite's ``2/c`` mobility terms): reference is an independent second
  discretisation of the same equation, ``scipy.integrate.solve_bvp`` collocation
  (:mod:`fiber.buckling_bvp`), tolerance 1e-7 relative;
- spectral convergence of the Galerkin solver: the observed gain in ``-log10`` relative error
  of the growth rate per added Legendre polynomial (fit over 4..7 per parity) must exceed 1;
- shear ``u = (gamma y, 0)``, filament frozen on the compressional axis: strain rate
  ``gamma/2`` (eigenvalue of the symmetric gradient), so ``eta_c = 2 eta_c,ext``:
  306.4 at leading order (Becker & Shelley 2001). At finite ``c`` that factor 2 is the
  definition of the frozen threshold, so no check repeats the extension one there.

Direct simulation with the suite's integrator (:mod:`validation.buckling_simulation`): growth
rates and threshold in extension at two ``c``; in shear the log gain of one flip from the best
start angle against the quasi-static bound at 2, 5, 10 ``eta_c`` (two ``c``), the smallest
``eta`` whose flip gains 1e3 in amplitude, no growth below threshold and a C above it.

``eta = 8 pi mu rate L^4 / (B c) = rate tau`` with the suite's ``tau = 8 pi mu L^4/(B c)``;
growth rates are plotted in units of the strain rate (shear: of ``gamma``).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from fiber.buckling import (
    DEFAULT_C,
    SHEAR,
    ExtensionStability,
    compressional_strain,
    frozen_threshold,
)
from fiber.buckling_bvp import bvp_threshold

from . import buckling_simulation as sim
from .check import compare
from .registry import Figure, Outcome, register

#: Leading-order thresholds (references.md section 5).
LEADING_ORDER = {1: 153.2, 2: 774.4, 3: 1930.7}
LEADING_ORDER_SOURCE = "Young & Shelley 2007; Guglielmini et al. 2012 (references.md s5)"
SHEAR_LEADING_ORDER = {1: 306.4, 2: 1548.8, 3: 3861.4}
SHEAR_SOURCE = "Becker & Shelley 2001; Liu et al. 2018 (references.md s5)"
#: Half a unit in the last printed digit.
PRINTED_TOL = 0.05
BVP_TOL = 1e-7
BVP_SOURCE = "scipy solve_bvp collocation of the same linear equation (fiber.buckling_bvp)"
CONVERGENCE_ETA = 500.0


def _linear_extension_checks(data: dict) -> list:
    checks = []
    t0 = time.perf_counter()
    leading = ExtensionStability(math.inf)
    for mode, ref in LEADING_ORDER.items():
        value = leading.threshold(mode)
        checks.append(compare(f"buckling.extension.linear.mode{mode}.c_inf",
                              "threshold eta_c (leading order in 1/c)", value, ref,
                              LEADING_ORDER_SOURCE, PRINTED_TOL, time.perf_counter() - t0,
                              mode="abs", c="inf", n_modes=leading.n_modes))
        t0 = time.perf_counter()
    for mode in (1, 2, 3):
        t0 = time.perf_counter()
        value = ExtensionStability(DEFAULT_C).threshold(mode)
        ref = bvp_threshold(DEFAULT_C, mode)
        data.setdefault("threshold_c_default", {})[mode] = value
        name = f"buckling.extension.linear.mode{mode}.c_default"
        checks.append(compare(name, "threshold eta_c at finite c", value, ref, BVP_SOURCE,
                              BVP_TOL, time.perf_counter() - t0, c=DEFAULT_C))
    return checks


def _convergence_check(data: dict):
    t0 = time.perf_counter()
    ref = ExtensionStability(DEFAULT_C, 16).growth_rate(CONVERGENCE_ETA)
    ns = np.arange(3, 9)
    err = [abs(ExtensionStability(DEFAULT_C, int(n)).growth_rate(CONVERGENCE_ETA) / ref - 1)
           for n in ns]
    fit = slice(1, 5)
    gain = float(-np.polyfit(ns[fit], np.log10(err[fit]), 1)[0])
    data["convergence"] = {"n_modes": ns.tolist(), "rel_error": err, "gain": gain}
    return compare("buckling.extension.linear.convergence.c_default",
                   "decades of growth-rate error gained per Legendre mode (fit 4..7)", gain,
                   1.0, "spectral (exponential) convergence", 0.0, time.perf_counter() - t0,
                   mode="lower", c=DEFAULT_C, eta=CONVERGENCE_ETA)


def _linear_shear_checks() -> list:
    t0 = time.perf_counter()
    value = frozen_threshold(SHEAR, ExtensionStability(math.inf))
    checks = [compare("buckling.shear.linear.mode1.c_inf",
                      "quasi-static threshold eta_c = 8 pi mu gamma L^4/(B c), frozen filament",
                      value, SHEAR_LEADING_ORDER[1], SHEAR_SOURCE, PRINTED_TOL,
                      time.perf_counter() - t0, mode="abs", c="inf")]
    # no finite-c shear check: the frozen threshold is the extension threshold over the axis
    # strain rate 1/2 by definition, so against 2 x the BVP threshold it would repeat
    # buckling.extension.linear.mode1.c_default
    return checks


def _curves(data: dict) -> None:
    """Linear growth-rate curves and threshold shapes for the figures."""
    eta = np.geomspace(40.0, 4000.0, 120)
    for key, c in (("c_inf", math.inf), ("c_default", DEFAULT_C), ("c_second", sim.SECOND_C)):
        solver = ExtensionStability(c)
        data.setdefault("curves", {})[key] = {
            "eta": eta.tolist(),
            "rate": {m: [solver.growth_rate(e, m) for e in eta] for m in (1, 2, 3)}}
    solver = ExtensionStability(DEFAULT_C)
    rate, _ = compressional_strain(SHEAR)
    data["curves"]["shear_c_default"] = {
        "eta": (eta / rate).tolist(),
        "rate": {m: [rate * r for r in data["curves"]["c_default"]["rate"][m]] for m in (1, 2, 3)}}
    data["shapes"] = {m: solver.shape(solver.threshold(m), m)[1].tolist() for m in (1, 2, 3)}


def plot(out: Outcome, outdir: Path) -> list[Figure]:
    from .buckling_plots import plot_all

    return plot_all(out.data, outdir)


@register("buckling", "Buckling threshold of a free filament in extension and shear",
          __doc__.split("\n\n")[0], plot=plot, quick_s=25)
def run(quick: bool) -> Outcome:
    data: dict = {"c_default": DEFAULT_C, "c_second": sim.SECOND_C}
    checks = _linear_extension_checks(data) + [_convergence_check(data)]
    checks += _linear_shear_checks()
    checks += sim.extension_checks(DEFAULT_C, "c_default", quick, data)
    checks += sim.extension_checks(sim.SECOND_C, "c_second", quick, data)
    checks += sim.shear_checks(quick, data)
    checks += sim.noise_checks(quick, data)
    _curves(data)
    return Outcome(checks, data)
