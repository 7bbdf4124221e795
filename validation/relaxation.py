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
- Stability on the hard case ``l_p/L = 0.25``, shear ``mu_bar = 1e5``, ``N = 128`` at the
  advertised largest step ``dt = 0.1 / mu_bar`` (strain 0.1 per step) and at 10x it: no blow-up.
- Largest stable ``dt`` of the default shear scene (``studies/shear_brownian.toml``: ``N = 32``,
  ``l_p/L = 20``, ``mu_bar = 1e3``) from a scan, reported against the advertised value.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from fiber.geometry import bent_state
from fiber.integrate import ADVERTISED_STRAIN_PER_STEP, NonFiniteError, Stepper, advertised_dt
from fiber.relaxation import measured_rate, observed_order, rate_reference
from fiber.scene import Filament
from flow.field import Shear

from .check import compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register

RATE_TOL = 5e-3
ORDER_TOL = 0.3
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


def _survives(fil: Filament, mu_bar: float, dt: float, t_end: float, members: int = 4) -> bool:
    st = Stepper(fil, dt, Shear(1.0), mu_bar, seed=11)
    q = np.repeat(bent_state(fil.nodes, fil.L_over_a, 0.3)[None], members, axis=0)
    try:
        st.advance(q, np.arange(members), 0, max(1, round(t_end / dt)))
    except NonFiniteError:
        return False
    return bool(np.all(np.isfinite(q)))


def _stability_checks(quick: bool, data: dict) -> list:
    checks = []
    hard = Filament(nodes=128, lp_over_L=0.25)
    mu = 1e5
    for factor in (1, 10):
        t0 = time.perf_counter()
        dt = factor * advertised_dt(mu)
        ok = _survives(hard, mu, dt, 2e-3 if quick else 2e-2)
        checks.append(compare(f"relaxation.stability.hard.x{factor}", "finite state (1 = yes)",
                              float(ok), 1.0, "issue 4: no blow-up at the advertised dt", 0.0,
                              time.perf_counter() - t0, mode="abs", dt=dt, mu_bar=mu,
                              nodes=128, lp_over_L=0.25))
    t0 = time.perf_counter()
    fil = Filament(nodes=32, lp_over_L=20.0, L_over_a=0.7)
    scan = [1e-5, 1e-4, 1e-3, 1e-2]
    stable = [dt for dt in scan if _survives(fil, 1e3, dt, 0.05)]
    largest = max(stable) if stable else 0.0
    data["stability_scan"] = {"dt": scan, "stable": [dt in stable for dt in scan]}
    checks.append(compare("relaxation.stability.default_largest_dt", "largest stable dt of the "
                          "default shear scene (tau)", largest, advertised_dt(1e3),
                          f"advertised dt = {ADVERTISED_STRAIN_PER_STEP}/mu_bar", 0.0,
                          time.perf_counter() - t0, mode="lower", scan=scan))
    return checks


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    plt = pyplot()

    d = outcome.data
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for a, key, x, lab in ((ax[0], "order_N", "nodes", "N - 1"),
                           (ax[1], "order_dt", "dt_lambda", "dt lambda_1")):
        xs = np.array(d[key][x], float) - (1 if key == "order_N" else 0)
        a.loglog(xs, d[key]["rel_error"], "o-", label=f"order {d[key]['order']:.2f}")
        a.set_xlabel(lab)
        a.set_ylabel("relative rate error")
        a.legend()
    path = outdir / "relaxation_orders.png"
    return [save_figure(fig, path, "Mode-1 decay-rate error against N (continuum reference) and dt "
                         "(fine-dt reference at the same N).")]


@register("relaxation", "Filament relaxation, convergence, stability",
          "Deterministic decay rates of free-free bending modes against (beta_n L)^4 (1+2/c), "
          "observed orders in N and dt, and stability on stiff shear cases (the length is exact "
          "by construction: tangent angles of fixed-length segments).", plot=plot)
def run(quick: bool) -> Outcome:
    data: dict = {}
    checks = (_rate_checks(quick, data) + _order_checks(quick, data)
              + _stability_checks(quick, data))
    return Outcome(checks, data)
