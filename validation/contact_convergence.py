"""Convergence of the contact dynamics: hard contact as ``dt -> 0``, the paper's rule as ``eps_c -> 0``.

Cases (scenes of :mod:`validation.contact_cases`): ``head_on`` -- ``head_on_1e4`` without noise
(``l_p = inf``: deterministic, one member) started ``HEAD_ON_OFFSET`` off the pillar's axis (on
the axis the filament balances on the pillar and the slide-off time is set by round-off: the
COM speed then changed by 25 % per halving of ``dt`` for both rules), ``vaulting`` -- the noisy vaulting case. The hard
contact runs at ``dt / r``, ``r`` in :data:`REFINE`; the paper's rule at the scene's ``dt`` with
``eps_c`` in :data:`EVANS_EPS` (units of ``L``, where it completes). Frames are saved at the
same times in every run (``save_every`` scaled with ``r``), and every statistic is taken from
the frames with one contact threshold ``CONTACT_GAP * L`` (so the rules and their ``eps_c``
are compared on one definition):

- ``time_in_contact``: fraction of frames whose smallest node gap is below the threshold;
- ``com_speed``: COM displacement along x over the run time (units of ``a / tau``);
- ``episode``: mean duration of the pillar interactions (runs of contact frames, units of
  ``tau``; :func:`validation.contact_cases.interactions`);
- ``vault_fraction``: interactions in which ``R_ee`` stays within 12 % of ``L``.

Per quantity: the value and standard error over members at each ``dt``, the observed order
``p = log2(|Q_2 - Q_4| / |Q_4 - Q_8|)`` of the last three refinements and the Richardson value
``Q_8 + (Q_8 - Q_4) / (2^p - 1)`` (``nan`` where the differences are not resolved: below two
standard errors, as for most noisy statistics). A measurement for the report, not a check.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .contact_cases import case_scene, interactions, run_scene

#: Step refinements ``dt / r`` of the hard contact.
REFINE = (1, 2, 4, 8)
#: The paper's layer widths ``eps_c / L``.
EVANS_EPS = (0.005, 0.0025, 0.00125)
#: Offset (units of ``a``) of the deterministic head-on start from the pillar's axis.
HEAD_ON_OFFSET = 0.15
#: Steps between frames of the deterministic case at the scene's ``dt`` (its contact time and
#: episode come from the frames, so they are resolved to this cadence).
DETERMINISTIC_SAVE_EVERY = 5
#: Contact threshold of the frame statistics, units of ``L``.
CONTACT_GAP = 0.005
#: Cases: the case scene, whether noise is switched off, members (full, quick).
CASES = {"head_on": ("head_on_1e4", True, (1, 1)), "vaulting": ("vaulting", False, (64, 8))}
QUANTITIES = ("time_in_contact", "com_speed", "episode", "vault_fraction")


def _scene(case: str, quick: bool, rule: str, refine: int = 1, eps_c: float | None = None,
           scheme: str | None = None):
    name, deterministic, members = CASES[case]
    scene = case_scene(name, quick, rule)
    fil, integ, ob = scene.filament, scene.integrator, scene.obstacles
    if deterministic:  # off the symmetry line: a broadside hit on the axis is an unstable
        # balance whose slide-off time is set by round-off, not by dt
        fil = dataclasses.replace(fil, lp_over_L=math.inf,
                                  center=(fil.center[0], fil.center[1] + HEAD_ON_OFFSET))
    every = DETERMINISTIC_SAVE_EVERY if deterministic else integ.save_every
    integ = dataclasses.replace(integ, dt=integ.dt / refine, save_every=every * refine)
    if eps_c is not None:
        ob = dataclasses.replace(ob, eps_c=eps_c)
    if scheme is not None:
        ob = dataclasses.replace(ob, scheme=scheme)
    ens = dataclasses.replace(scene.ensemble, size=members[bool(quick)])
    return name, dataclasses.replace(scene, filament=fil, integrator=integ, obstacles=ob,
                                     ensemble=ens)


def _frame_stats(r: dict, ell: float) -> dict:
    """The quantities per member (lists) from a run of :func:`run_scene`."""
    gap, x, t = r["frame_min_gap"], r["snap_x"], r["snap_t"]
    thr = CONTACT_GAP * ell
    inter = interactions(gap, x[:, :, -1] - x[:, :, 0], ell, thr)
    frame_dt = t[1] - t[0]
    per = {q: [] for q in QUANTITIES}
    for m in range(gap.shape[0]):
        mine = [v for v in inter if v["member"] == m]
        per["time_in_contact"].append(float(np.mean(gap[m] < thr)))
        com = x[m].mean(axis=1)
        per["com_speed"].append(float((com[-1, 0] - com[0, 0]) / t[-1]))
        per["episode"].append(float(np.mean([v["stop"] - v["start"] for v in mine]) * frame_dt)
                              if mine else math.nan)
        per["vault_fraction"].append(float(np.mean([v["vaulting"] for v in mine]))
                                     if mine else math.nan)
    return per


def _mean_se(v) -> tuple[float, float]:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    se = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0
    return float(v.mean()), se


def observed_order(values, errors) -> tuple[float, float]:
    """``(p, extrapolated)`` from the last three of values at ``dt, dt/2, dt/4, dt/8``; ``nan``
    where a difference is not resolved (below two combined standard errors)."""
    q2, q4, q8 = values[-3:]
    e2, e4, e8 = errors[-3:]
    d1, d2 = q2 - q4, q4 - q8
    if not (abs(d1) > 2 * math.hypot(e2, e4) and abs(d2) > 2 * math.hypot(e4, e8)) \
            or d1 * d2 <= 0:
        return math.nan, math.nan
    p = math.log2(abs(d1) / abs(d2))
    return p, q8 + (q8 - q4) / (2.0 ** p - 1.0) if p > 0 else math.nan


def run_convergence(quick: bool) -> dict:
    """The table and figure data (see the module docstring)."""
    out = {"refine": list(REFINE), "evans_eps": list(EVANS_EPS), "cases": {}}
    for case in CASES:
        t0 = time.perf_counter()
        rows = {"hard": [], "evans": []}
        for r in REFINE:
            name, scene = _scene(case, quick, "hard", refine=r)
            res = run_scene(name, scene, audit_states=False)
            per = _frame_stats(res, scene.filament.L_over_a)
            rows["hard"].append({"dt": scene.integrator.dt, "wall_s": res["wall_s"],
                                 "held": res["held"], "rejected": res["rejected"],
                                 **{q: _mean_se(per[q]) for q in QUANTITIES}})
        for eps in EVANS_EPS:
            name, scene = _scene(case, quick, "evans", eps_c=eps)
            try:
                res = run_scene(name, scene, audit_states=False)
            except RuntimeError as exc:  # its dt collapsed: recorded, not a crash
                rows["evans"].append({"eps_c": eps, "failure": str(exc)})
                continue
            per = _frame_stats(res, scene.filament.L_over_a)
            rows["evans"].append({"eps_c": eps, "dt": scene.integrator.dt,
                                  "wall_s": res["wall_s"], "mean_dt": res["mean_dt"],
                                  **{q: _mean_se(per[q]) for q in QUANTITIES}})
        order = {}
        for q in QUANTITIES:
            vals = [row[q][0] for row in rows["hard"]]
            errs = [row[q][1] for row in rows["hard"]]
            p, ext = observed_order(vals, errs)
            order[q] = {"order": p, "extrapolated": ext}
        out["cases"][case] = {**rows, "order": order, "wall_s": time.perf_counter() - t0}
    return out


def convergence_table(conv: dict) -> list[dict]:
    """One row per case, run and quantity: value, standard error; order and extrapolation."""
    rows = []
    for case, c in conv["cases"].items():
        for q in QUANTITIES:
            for h in c["hard"]:
                rows.append({"case": case, "quantity": q, "run": f"hard dt={h['dt']:.3g}",
                             "value": h[q][0], "stderr": h[q][1], "order": math.nan})
            o = c["order"][q]
            rows.append({"case": case, "quantity": q, "run": "hard, dt -> 0 (Richardson)",
                         "value": o["extrapolated"], "stderr": math.nan,
                         "order": o["order"]})
            for e in c["evans"]:
                run = f"paper eps_c={e['eps_c']:g} L"
                rows.append({"case": case, "quantity": q, "run": run,
                             "value": e[q][0] if "failure" not in e else math.nan,
                             "stderr": e[q][1] if "failure" not in e else math.nan,
                             "order": math.nan})
    return rows


__all__ = ["convergence_table", "observed_order", "run_convergence"]
