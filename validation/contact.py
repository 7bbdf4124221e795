"""Validation ``contact``: pillars as obstacles, no node ever ends an accepted step inside.

Cases (scenes in ``studies/contact/``; :mod:`validation.contact_cases`): head-on onto one pillar
in uniform flow at ``mu_bar = 1e4`` and ``1e5``; the paper's wrapping case (``L/a = 1.7``,
``lambda/a = 1.2`` lattice flow, ``Theta = pi/6``, ``mu_bar = 4e3``, ``l_p/L = 20``);
squeezing (``L/a = 0.7``, ``Theta = 0``, ``mu_bar = 8e3``); floppy and noisy (``l_p/L = 0.5``,
``L/a = 1`` onto one pillar); a non-circular obstacle (one rounded square, head-on,
``mu_bar = 1e4``); vaulting (the ``L/a = 0.7``, ``l_p/L = 20`` filament at the gentle
``mu_bar = 120``, ``Theta = pi/8``). Full mode: >= 1e5 accepted steps per case summed over the ensemble; quick
mode: a quarter of the ensemble.

Checks per case:

- ``contact.<case>.penetrations``: accepted steps with a node at ``g <= 0`` (counted in the
  kernel at every accepted step) plus saved-frame nodes at ``g <= 0`` by the independent NumPy
  signed distance of :mod:`flow.shapes`; reference 0, mode ``abs``, tolerance 0.
- ``contact.<case>.min_gap``: the smallest gap over all nodes and accepted steps (units of
  ``a``); mode ``lower`` with reference 0: passes when the gap is >= 0 (penetration is g <= 0,
  so together with the count above the gap is strictly positive).

And ``contact.tangential.flat.rate`` / ``.circle.rate``: a rigid straight filament
(``l_p = inf``, ``mu_bar = 10``, ``L/a = 0.5``) starting inside the contact layer (gap
``eps_c / 2``) of a rounded square's flat face / over a circle's top, in uniform flow along the
surface, moves at the speed of the same scene without the obstacle, within 1 % (the rule keeps
the tangential part; over the circle the off-tangent nodes see an inward flow component and get
pushed, so the ratio there is not exactly 1).

Data (report): per case the rejection rate and its causes (penetration attributed to the
implicit part alone -- bending, tension, Ito drift -- when the explicit-only displacement stays
outside; the contact push limit; the approach limit; non-finite), mean accepted ``dt``, cost
per unit simulated time; for the lattice cases also the reference (explicit-only) rule, whose ``dt`` collapses;
for head-on ``1e4``, rounded square and floppy-noisy (where the reference rule works) the
constrained rule's
contact fraction and COM speed against the reference rule's (means, standard errors over the
ensemble, difference in combined standard errors).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from fiber.contact_stepper import contact_stepper_for
from fiber.integrate import initial_states, run_states

from .check import compare
from .contact_cases import CASES, case_scene, compare_rules, run_case, tangential_rate
from .contact_plots import plot
from .registry import Outcome, register

SRC_PEN = "physics.md s.4: a step leaving a node at g <= 0 is rejected (count must be 0)"
SRC_GAP = "g > 0 outside the pillars (signed distance of the shape)"
SRC_TAN = "same scene without the obstacle (rule keeps the tangential part)"
TANGENTIAL_TOL = 0.01
#: Cases whose scenes use ``rule = "constrained"``; the explicit-only rule is run as data.
LATTICE_CASES = ("wrapping", "squeezing", "vaulting")
#: Cases rerun with ``rule = "constrained"`` to compare its statistics with the reference rule.
RULE_COMPARISON_CASES = ("head_on_1e4", "rounded_square", "floppy_noisy")


def _case_checks(r: dict) -> list:
    common = {"scene": r["scene"], "members": r["members"], "accepted": r["accepted"],
              "rejected": r["rejected"], "rejection_rate": r["rejection_rate"],
              "rejected_implicit": r["rejected_implicit"], "rejected_push": r["rejected_push"],
              "rejected_approach": r["rejected_approach"],
              "in_contact_fraction": r["in_contact_fraction"], "mean_dt": r["mean_dt"],
              "min_dt": r["min_dt"], "cost_s_per_tau": r["cost_s_per_tau"]}
    pen = r["penetrating_accepted"] + r["frames_penetrating"]
    return [
        compare(f"contact.{r['name']}.penetrations", "penetrating accepted steps (count)", pen,
                0.0, SRC_PEN, 0.0, r["wall_s"], mode="abs",
                kernel_count=r["penetrating_accepted"],
                frames_recheck_count=r["frames_penetrating"], **common),
        compare(f"contact.{r['name']}.min_gap", "minimum gap over nodes and accepted steps (a)",
                r["min_gap"], 0.0, SRC_GAP, 0.0, r["wall_s"], mode="lower",
                eps_c_a=r["eps_c_a"], frames_min_gap=r["frames_min_gap"], **common),
    ]


def _explicit_rule_run(name: str, quick: bool) -> dict:
    """The lattice case with the reference rule only: does ``dt`` collapse, and when."""
    scene = case_scene(name, quick)
    scene = dataclasses.replace(scene, obstacles=dataclasses.replace(scene.obstacles,
                                                                     rule="explicit"))
    stepper = contact_stepper_for(scene)
    i = scene.integrator
    t0 = time.perf_counter()
    try:
        run_states(stepper, initial_states(scene), np.arange(scene.ensemble.size), i.n_steps,
                   i.save_every)
        failure = ""
    except RuntimeError as exc:
        failure = str(exc)
    st = stepper.stats
    return {"name": name, "failure": failure, "accepted": int(st["accepted"].sum()),
            "rejected": int(st["rejected"].sum()),
            "rejected_implicit": int(st["rejected_implicit"].sum()),
            "min_dt": float(st["min_dt"].min()), "min_gap": float(st["min_gap"].min()),
            "time_reached": st["time"].tolist(), "wall_s": time.perf_counter() - t0}


def _tangential(data: dict) -> list:
    t0 = time.perf_counter()
    flat = tangential_rate({"shape": "rounded_square", "half_side": 0.5, "corner_radius": 0.1},
                           (-0.1, 0.5 + 0.5 * 0.005 * 0.5))
    wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    round_ = tangential_rate({"shape": "circle", "diameter": 1.0},
                             (-0.1, 0.5 + 0.5 * 0.005 * 0.5))
    wall_c = time.perf_counter() - t0
    data["tangential_flat"], data["tangential_circle"] = flat, round_
    return [compare(f"contact.tangential.{label}.rate", "COM speed with contact / without",
                    r["ratio"], 1.0, SRC_TAN, TANGENTIAL_TOL, w, shape=shape,
                    in_contact_fraction=r["in_contact_fraction"], min_gap=r["min_gap"],
                    free_speed=r["free_speed"], contact_speed=r["contact_speed"])
            for label, r, w, shape in (("flat", flat, wall, "rounded_square flat face"),
                                       ("circle", round_, wall_c, "circle, over its top"))]


@register("contact", "Pillars as obstacles: contact never lets a filament in",
          description=__doc__.split("\n\n")[0], plot=plot)
def run(quick: bool) -> Outcome:
    t0 = time.perf_counter()
    checks, data = [], {"cases": {}, "explicit_rule": {}}
    for name in CASES:
        r = run_case(name, quick)
        data["cases"][name] = r
        checks += _case_checks(r)
    for name in LATTICE_CASES:
        data["explicit_rule"][name] = _explicit_rule_run(name, quick)
    data["rule_comparison"] = {}
    for name in RULE_COMPARISON_CASES:  # where the reference rule works: same statistics?
        try:
            other = run_case(name, quick, rule="constrained")
        except RuntimeError as exc:  # dt collapse of the constrained rule: data, not a crash
            data["rule_comparison"][name] = {"failure": str(exc)}
            continue
        data["rule_comparison"][name] = compare_rules(data["cases"][name], other)
    checks += _tangential(data)
    data["table"] = [{k: r[k] for k in ("name", "members", "accepted", "rejected",
                                        "rejection_rate", "rejected_implicit", "rejected_push",
                                        "rejected_approach",
                                        "min_gap", "in_contact_fraction", "mean_dt", "min_dt",
                                        "cost_s_per_tau", "us_per_accepted_step", "wall_s")}
                     for r in data["cases"].values()]
    return Outcome(checks, data, time.perf_counter() - t0)


__all__ = ["run"]
