"""Validation ``relaxation``: deterministic dynamics of the discrete filament.

- Decay rates of free-free bending modes 1 and 2 against ``(beta_n L)^4 (1 + 2/c) / tau``
  (``references.md`` section 4; ``beta_1 L = 4.730041``, ``beta_2 L = 7.853205``), at
  ``c = 4`` and ``8.2103``, ``N = 128``, ``dt lambda_n = 0.01``: within 0.5 %.
- Observed order of the rate error in ``N`` (continuum reference, ``dt lambda = 1e-3``) and in
  ``dt`` (reference: the same ``N`` at ``dt lambda = 2.5e-3``, Richardson-style): both 2 for the
  second-order Crank-Nicolson/centred scheme; asserted within 0.3.
- Inextensibility is not checked: the state is the position of node 0 and the tangent angles of
  ``N - 1`` segments of fixed length ``ds`` (:mod:`fiber.kernels`), so every node position rebuilt
  from it spans length ``L`` exactly, by construction; a check of it could not fail.
- Accuracy at the advertised largest step ``dt = 0.1 / mu_bar`` (strain 0.1 per step): without
  noise the run at ``dt`` and one at ``dt / 64`` from the same bent filament (mode 1, end
  deflection 0.2 L) in shear stay within ``1e-2 L`` of each other after 2 strain units, on the
  hard case (``N = 128``, ``mu_bar = 1e5``) and the default shear scene (``N = 32``, ``L/a = 0.7``, ``mu_bar = 1e3``);
  the error at 0.1x to 10x the advertised ``dt`` is reported. Stability alone is not checked:
  bending and tension are implicit and the state is angles, so the state stays finite at any
  ``dt`` (measured: up to 1e4x the advertised ``dt`` at ``l_p/L = 0.25``, ``mu_bar = 1e5``);
  a check of it could not fail.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from fiber.geometry import bent_state, positions
from fiber.integrate import ADVERTISED_STRAIN_PER_STEP, Stepper, advertised_dt
from fiber.relaxation import measured_rate, observed_order, rate_reference
from fiber.scene import Filament
from flow.field import Shear

from .check import compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register

RATE_TOL = 5e-3
ORDER_TOL = 0.3
#: Shape accuracy at the advertised dt: max node error over L after ACC_STRAIN strain units of
#: shear from a mode-1 bend (end deflection 0.2 L), against dt / 64. Measured: 5.8e-3 (hard
#: case) and 4.7e-3 (default scene), first order in dt (the explicit flow term): 1.6e-2 and
#: 2.0e-2 at 3x the advertised dt.
ACC_STRAIN, ACC_TOL = 2.0, 1e-2
SRC_RATE = "references.md s.4: (beta_n L)^4 (1 + 2/c) / tau, free-free beam modes"


def _rate_checks(quick: bool, data: dict) -> list:
    checks = []
    for c in (4.0, 8.2103):
        for n in (1, 2):
            t0 = time.perf_counter()
            lam = measured_rate(n, 128, 0.01, c)
            ref = rate_reference(n, c)
            checks.append(compare(f"relaxation.rate.mode{n}.c{c:g}", f"decay rate of mode {n}"
                                  " (1/tau)", lam, ref, SRC_RATE, RATE_TOL,
                                  time.perf_counter() - t0, nodes=128, dt_lambda=0.01, c=c))
    return checks


def _order_checks(quick: bool, data: dict) -> list:
    checks = []
    nodes = np.array([16, 24, 32, 48] if quick else [16, 24, 32, 48, 64, 96])
    t0 = time.perf_counter()
    err_n = np.array([abs(measured_rate(1, int(n), 1e-3) / rate_reference(1, 8.2103) - 1)
                      for n in nodes])
    p = observed_order(nodes - 1.0, err_n)
    data["order_N"] = {"nodes": nodes.tolist(), "rel_error": err_n.tolist(), "order": -p}
    checks.append(compare("relaxation.order_N", "observed order of the mode-1 rate error in N",
                          -p, 2.0, "second-order discretisation (centred differences)",
                          ORDER_TOL, time.perf_counter() - t0, mode="abs", nodes=nodes.tolist()))
    t0 = time.perf_counter()
    dts = np.array([0.4, 0.28, 0.2, 0.14] if quick else [0.4, 0.28, 0.2, 0.14, 0.1])
    base = measured_rate(1, 32, 2.5e-3)
    err_t = np.array([abs(measured_rate(1, 32, d) / base - 1) for d in dts])
    p = observed_order(dts, err_t)
    data["order_dt"] = {"dt_lambda": dts.tolist(), "rel_error": err_t.tolist(), "order": p}
    checks.append(compare("relaxation.order_dt", "observed order of the mode-1 rate error in dt",
                          p, 2.0, "Crank-Nicolson bending (second order)", ORDER_TOL,
                          time.perf_counter() - t0, mode="abs", dt_lambda=dts.tolist()))
    return checks


def shape_error(fil: Filament, mu_bar: float, dt: float, strain: float = ACC_STRAIN) -> float:
    """Max node distance / L after ``strain`` shear strain units between a run at ``dt`` and one
    at ``dt / 64`` (no noise: the same trajectory), from a mode-1 bent filament (end deflection
    0.2 L) at 0.3 rad to the flow."""
    out = []
    for step in (dt, dt / 64):
        st = Stepper(fil, step, Shear(1.0), mu_bar, seed=11)
        q = bent_state(fil.nodes, fil.L_over_a, 0.3, 1, 0.2)[None].copy()
        st.advance(q, np.arange(1), 0, max(1, round(strain / (mu_bar * step))))
        out.append(positions(q, fil.ds)[0])
    return float(np.abs(out[0] - out[1]).max() / fil.L_over_a)


def _accuracy_checks(quick: bool, data: dict) -> list:
    checks = []
    cases = {"hard": (Filament(nodes=128, lp_over_L=math.inf), 1e5),
             "default": (Filament(nodes=32, lp_over_L=math.inf, L_over_a=0.7), 1e3)}
    # the default scene's scan over dt / advertised dt (reported); its 1.0 entry is the check
    factors = [0.1, 0.3, 1.0, 3.0, 10.0]
    fil, mu = cases["default"]
    t0 = time.perf_counter()
    errs = [shape_error(fil, mu, f * advertised_dt(mu)) for f in factors]
    scan_wall = time.perf_counter() - t0
    for name, (fil, mu) in cases.items():
        t0 = time.perf_counter()
        dt = advertised_dt(mu)
        err = errs[factors.index(1.0)] if name == "default" else shape_error(fil, mu, dt)
        wall = scan_wall if name == "default" else time.perf_counter() - t0
        checks.append(compare(f"relaxation.accuracy.{name}", "max node error / L after "
                              f"{ACC_STRAIN:g} strain units at the advertised dt (vs dt/64)",
                              err, ACC_TOL, f"advertised dt = {ADVERTISED_STRAIN_PER_STEP}/mu_bar "
                              f"keeps the shape within {ACC_TOL:g} L", 0.0, wall, mode="upper",
                              dt=dt, mu_bar=mu, nodes=fil.nodes, L_over_a=fil.L_over_a))
    ok = [f for f, e in zip(factors, errs) if e <= ACC_TOL]
    data["accuracy_scan"] = {"dt_over_advertised": factors, "shape_error": errs,
                             "largest_accurate": max(ok) if ok else 0.0, "tolerance": ACC_TOL}
    return checks


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    plt = pyplot()

    d = outcome.data
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for a, key, x, lab in ((ax[0], "order_N", "nodes", "N - 1"),
                           (ax[1], "order_dt", "dt_lambda", "dt lambda_1")):
        xs = np.array(d[key][x], float) - (1 if key == "order_N" else 0)
        a.loglog(xs, d[key]["rel_error"], "o-", label=f"order {d[key]['order']:.2f}")
        a.set_xlabel(lab)
        a.set_ylabel("relative rate error")
        a.legend()
    acc = d["accuracy_scan"]
    ax[2].loglog(acc["dt_over_advertised"], acc["shape_error"], "o-", label="default shear scene")
    ax[2].axhline(acc["tolerance"], color="gray", lw=0.8, label="tolerance")
    ax[2].axvline(1.0, color="k", ls=":", lw=0.8, label="advertised dt")
    ax[2].set_xlabel("dt / advertised dt")
    ax[2].set_ylabel("max node error / L (vs dt/64)")
    ax[2].legend(fontsize=8)
    path = outdir / "relaxation_orders.png"
    return [save_figure(fig, path, "Mode-1 decay-rate error against N (continuum reference) and dt "
                         "(fine-dt reference at the same N); right: shape error after 2 shear "
                         "strain units against dt / 64, first order in dt (the explicit flow "
                         "term), below the tolerance up to the advertised dt.")]


@register("relaxation", "Filament relaxation, convergence, accuracy at the advertised dt",
          "Deterministic decay rates of free-free bending modes against (beta_n L)^4 (1+2/c), "
          "observed orders in N and dt, and the shape error in shear at the advertised dt "
          "against dt/64 (the length is exact by construction: tangent angles of "
          "fixed-length segments).", plot=plot, quick_s=1)
def run(quick: bool) -> Outcome:
    data: dict = {}
    checks = (_rate_checks(quick, data) + _order_checks(quick, data)
              + _accuracy_checks(quick, data))
    return Outcome(checks, data)
