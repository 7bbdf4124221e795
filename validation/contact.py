"""Validation ``contact``: hard contact never lets a filament in, never stalls, keeps equilibrium.

Cases (scenes in ``studies/contact/``; :mod:`validation.contact_cases`), all with the hard,
frictionless contact of physics.md s.4a (:mod:`fiber.contact.hard`): head-on onto one pillar in
uniform flow at ``mu_bar = 1e4`` and ``1e5``; the paper's wrapping case (``L/a = 1.7``,
``lambda/a = 1.2`` lattice flow, ``Theta = pi/6``, ``mu_bar = 4e3``, ``l_p/L = 20``);
squeezing (``L/a = 0.7``, ``Theta = 0``, ``mu_bar = 8e3``); floppy and noisy (``l_p/L = 0.5``,
``L/a = 1`` onto one pillar); squeezing in a lattice of elliptical pillars; vaulting (``L/a =
0.7``, ``mu_bar = 120``, ``Theta = pi/6``). 64 seeds per case (quick: 8).

Checks per case:

- ``contact.<case>.completed``: every member reached ``t_end`` (1/0);
- ``contact.<case>.penetrations``: accepted states with a node at ``g <= 0`` plus accepted
  states that could not be re-checked; reference 0, tolerance 0. Every accepted state (every
  adaptive sub-step, not only saved frames) is re-checked by
  :class:`fiber.contact.audit.StateAudit`: node positions rebuilt from the angles and the NumPy
  signed distance of :mod:`flow.shapes`, independent of the loop's acceptance test (which
  accepts only ``g > 0`` by its own kernel, so its counts could not fail);
- ``contact.<case>.min_gap``: the smallest node gap of that re-check, ``> 0``. Reported with
  it: how deep the straight segments between nodes cut a pillar (the contact constrains nodes
  only), against the sagitta bound ``rho - sqrt(rho^2 - ds^2 / 4)`` that outside nodes allow;
- ``contact.<case>.min_dt``: the smallest accepted step over ``dt``, at least 1/100 (the step
  may shrink rarely, never collapse).

``contact.vaulting.vaults``: pillar interactions of the vaulting case in which ``R_ee`` stays
within 12 % of ``L`` (physics.md s.5); at least one.

``contact.tangential.theta{0.3,1}.rate``: a rigid straight filament pressed onto a rounded
square's flat face by uniform flow at 0.3 and 1 rad into the face slides along it at the speed
of the same scene without the obstacle, to round-off (frictionless: the contact impulse is
normal to the face, so tangential motion is untouched); ``.pressed``: the contact is active on
at least 90 % of the steps (without that the comparison would be empty). Curved walls: the
toy test ``tests/test_contact_toy.py::test_tangential_motion_untouched`` (a swirl on a
circle). A filament pressed on a circle's top is not such a case: off-centre contact turns it.

``contact.complementarity.residual``: one step of a filament pressed onto a circle; at active
contacts the linearised gap after the step equals its target, elsewhere it is at least the
target, and every multiplier is non-negative, to round-off (``1e-9 delta``).

``contact.equilibrium.<case>.<quantity>``: no flow, ``lambda/a = 1.2``, the stationary law of
the hard contact with noise against an exact rejection sampler of the restricted Gibbs measure
(:mod:`validation.contact_equilibrium`).

Quick mode runs every check; the measurements that are no check -- the paper's rule on the
cases, the convergence study (:mod:`validation.contact_convergence`), the equilibrium cases'
scheme and step variants and the paper's rule there -- run in full mode only (they were 195 s
of this validation's 276 s in quick mode, 2 cores, warm cache; measured).

Data (report): per case the retry rate and its causes (LCP failure, still inside after the
repairs, non-finite), the repair passes, the steps with an active contact, mean and smallest
accepted ``dt``, cost per unit simulated time; and the paper's rule on the same cases (its
completion, retry rate, cost, contact time and contact-episode durations against the hard
contact's: a measurement, not a check).
"""
from __future__ import annotations

import time

from .check import compare
from .contact_cases import CASES, compare_rules, run_case, tangential_rate
from .contact_convergence import convergence_table, run_convergence
from .contact_equilibrium import run_equilibrium
from .contact_plots import plot
from .registry import Outcome, register

SRC_PEN = "physics.md s.4a: no node ever inside a pillar (count must be 0)"
SRC_GAP = "g > 0 outside the pillars (signed distance of the shape)"
SRC_TAN = "same scene without the obstacle (frictionless: the impulse is normal to the face)"
#: Frictionless: along a flat face the speed is the free one to round-off (measured: equal to
#: the last bit at both angles).
TANGENTIAL_TOL = 1e-9
PRESSED_MIN = 0.9
#: Smallest accepted step over the scene's dt that a case may reach.
MIN_DT_FRACTION = 0.01
SRC_DONE = "hard contact (physics.md s.4a): every member completes (dt never collapses)"
SRC_MIN_DT = "issue 10: the step may shrink only rarely and never below dt / 100"
SRC_VAULT = "physics.md s.5: vaulting if R_ee stays within 12 % of L (paper Fig. 10a regime)"


def _case_checks(r: dict) -> list:
    common = {"scene": r["scene"], "members": r["members"], "accepted": r["accepted"],
              "rule": r["rule"],
              "rejected": r["rejected"], "rejection_rate": r["rejection_rate"],
              "rejected_implicit": r["rejected_implicit"], "rejected_push": r["rejected_push"],
              "rejected_approach": r["rejected_approach"],
              "in_contact_fraction": r["in_contact_fraction"], "mean_dt": r["mean_dt"],
              "min_dt": r["min_dt"], "cost_s_per_tau": r["cost_s_per_tau"]}
    checks = []
    au = r["audit"]
    if au is not None:  # the hard rule; the paper's rule (data only) is not audited
        audit = {"audited_states": au["states"], "unchecked_states": au["unchecked"],
                 "kernel_count": r["penetrating_accepted"], "kernel_min_gap": r["min_gap"],
                 "segment_depth": au["segment_depth"], "sagitta_bound": au["sagitta_bound"],
                 "states_with_cutting_segment": au["cutting"], "audit_wall_s": au["wall_s"]}
        checks += [
            compare(f"contact.{r['name']}.penetrations",
                    "accepted states with a node inside or not re-checked (count)",
                    au["penetrating"] + au["unchecked"], 0.0, SRC_PEN, 0.0, r["wall_s"],
                    mode="abs", **audit, **common),
            compare(f"contact.{r['name']}.min_gap",
                    "minimum node gap over every accepted state, NumPy re-check (a)",
                    au["min_gap"], 0.0, SRC_GAP, 0.0, r["wall_s"], mode="lower",
                    eps_c_a=r["eps_c_a"], **audit, **common)]
    return checks + [
        compare(f"contact.{r['name']}.min_dt", "smallest accepted dt / scene dt",
                r["min_dt"] / r["dt_max"], MIN_DT_FRACTION, SRC_MIN_DT, 0.0, r["wall_s"],
                mode="lower", repairs=r["repairs"], repaired_steps=r["repaired_steps"],
                active_steps=r["active_steps"], held=r["held"], rejected_lcp=r["rejected_lcp"],
                rejected_inside=r["rejected_inside"],
                max_rows=r["max_rows"], **common),
    ]


def _vault_check(r: dict):
    return compare("contact.vaulting.vaults", "vaulting pillar interactions (count)",
                   r["vaulting_interactions"], 1.0, SRC_VAULT, 0.0, r["wall_s"], mode="lower",
                   interactions=r["interactions"], scene=r["scene"], members=r["members"])


def _tangential(data: dict) -> list:
    checks = []
    face = {"shape": "rounded_square", "half_side": 0.5, "corner_radius": 0.1}
    for label, theta in (("theta0.3", -0.3), ("theta1", -1.0)):
        t0 = time.perf_counter()
        r = tangential_rate(face, (-0.1, 0.5 + 0.5 * 0.005 * 0.5), theta)
        wall = time.perf_counter() - t0
        data[f"tangential_{label}"] = r
        common = {"shape": "rounded_square flat face", "flow_angle": theta,
                  "in_contact_fraction": r["in_contact_fraction"], "min_gap": r["min_gap"],
                  "normal_drift": r["normal_drift"]}
        checks += [
            compare(f"contact.tangential.{label}.rate", "COM speed along the face, with contact "
                    "/ without", r["ratio"], 1.0, SRC_TAN, TANGENTIAL_TOL, wall,
                    free_speed=r["free_speed"], contact_speed=r["contact_speed"], **common),
            compare(f"contact.tangential.{label}.pressed",
                    "fraction of accepted steps with an active contact", r["active_fraction"],
                    PRESSED_MIN, "the contact must act for the comparison to mean anything", 0.0,
                    wall, mode="lower", **common)]
    return checks


def _run_cases(quick: bool, rule: str, data: dict, cases=CASES) -> list:
    """Every case with ``rule``: checks (hard) or data only (evans); results into ``data``."""
    checks = []
    for name in cases:
        t_case = time.perf_counter()
        try:
            r = run_case(name, quick, rule)
            done, detail = 1.0, {"min_dt": r["min_dt"]}
        except RuntimeError as exc:  # a member's dt collapsed: a failed check, not a crash
            r, done, detail = None, 0.0, {"failure": str(exc)}
            data["failures" if rule == "hard" else "evans_failures"][name] = str(exc)
        checks.append(compare(f"contact.{name}.completed", "every member reached t_end (1/0)",
                              done, 1.0, SRC_DONE, 0.0, time.perf_counter() - t_case,
                              mode="abs", rule=rule, **detail))
        if r is not None:
            data["cases" if rule == "hard" else "evans"][name] = r
            checks += _case_checks(r)
    return checks


SRC_LCP = ("physics.md s.4a: lam >= 0, g + dt p . v >= delta, equality where lam > 0 "
           "(linearised complementarity; round-off)")
#: Complementarity residual over delta that round-off allows.
LCP_TOL = 1e-9


def _complementarity() -> object:
    """One hard-contact step of a filament pressed onto a circle (mu_bar = 1e4, no noise):
    the largest violation of the linearised complementarity over the rows, over delta."""
    import math

    import numpy as np

    from fiber.contact.params import ObstacleParams
    from fiber.contact.stepper import ContactStepper
    from fiber.run import initial_states
    from fiber.scene import Filament, Scene
    from flow.field import Uniform

    t0 = time.perf_counter()
    fil = Filament(L_over_a=1.0, nodes=12, angle=math.pi / 2, center=(-0.502, 0.013))
    ob = ObstacleParams(spacing=math.inf)
    st = ContactStepper(fil, 1e-6, ob, Uniform(1.0, 0.3), mu_bar=1e4)
    q = initial_states(Scene(filament=fil))[0]
    q[2:] += 0.01 * np.sin(np.arange(fil.nodes - 1))
    out = st.hard_step_once(q, np.zeros(3 * fil.nodes - 1))
    act = out["lam"] > 0
    res = np.max([np.abs(out["h_lin"][act] - out["target"][act]).max(initial=0.0),
                  np.maximum(out["target"][~act] - out["h_lin"][~act], 0.0).max(initial=0.0),
                  np.maximum(-out["lam"], 0.0).max(initial=0.0)]) / ob.delta  # nan stays nan
    return compare("contact.complementarity.residual",
                   "largest linearised complementarity violation / delta", res, 0.0, SRC_LCP,
                   LCP_TOL, time.perf_counter() - t0, mode="abs", rows=out["rows"],
                   active=int(act.sum()), repairs=out["repairs"], delta=ob.delta)


@register("contact", "Pillars as obstacles: hard contact never lets a filament in",
          description=__doc__.split("\n\n")[0], plot=plot, cases=CASES, quick_s=110)
def run(quick: bool, cases: list[str] | None = None) -> Outcome:
    """Every case, the paper's rule beside them, the tangential, complementarity, equilibrium
    and convergence checks; with ``cases``, the hard-contact checks of those cases alone."""
    t0 = time.perf_counter()
    data = {"cases": {}, "evans": {}, "rule_comparison": {}, "failures": {},
            "evans_failures": {}}
    checks = _run_cases(quick, "hard", data, cases or CASES)
    if "vaulting" in data["cases"]:
        checks.append(_vault_check(data["cases"]["vaulting"]))
    if cases:
        data["table"] = [_table_row(r) for r in data["cases"].values()]
        return Outcome(checks, data, time.perf_counter() - t0)
    if not quick:  # the paper's rule: a measurement beside the reference (full report)
        _run_cases(quick, "evans", data)
        for name, other in data["evans"].items():
            if name in data["cases"]:
                data["rule_comparison"][name] = compare_rules(data["cases"][name], other)
    checks += _tangential(data)
    checks.append(_complementarity())
    eq_checks, data["equilibrium"] = run_equilibrium(quick)
    checks += eq_checks
    if not quick:  # a measurement, not a check: the full report's
        data["convergence"] = run_convergence(quick)
        data["report_table"] = convergence_table(data["convergence"])
    data["table"] = [_table_row(r) for r in data["cases"].values()]
    data["evans_table"] = [_table_row(r) for r in data["evans"].values()]
    return Outcome(checks, data, time.perf_counter() - t0)


#: Columns of the per-case table in the report.
TABLE_KEYS = ("name", "rule", "members", "accepted", "rejected", "rejection_rate", "repairs",
              "repaired_steps", "active_steps", "held", "rejected_lcp", "rejected_inside",
              "rejected_implicit", "rejected_push", "rejected_approach", "interactions",
              "vaulting_interactions", "min_gap", "audited_min_gap", "segment_depth",
              "in_contact_fraction", "mean_dt", "min_dt", "cost_s_per_tau",
              "us_per_accepted_step", "wall_s")


def _table_row(r: dict) -> dict:
    """Report-table row of a case (the audit's columns empty where none ran)."""
    au = r["audit"] or {}
    row = {"audited_min_gap": au.get("min_gap"), "segment_depth": au.get("segment_depth")}
    return {k: row[k] if k in row else r[k] for k in TABLE_KEYS}


__all__ = ["run"]
