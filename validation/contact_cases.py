"""Cases of the ``contact`` validation: the shipped scenes ``contact/CASE`` (``studies/contact/``,
:mod:`validation.scenes`), run and measured.

Each case is a scene file (``postarray scenes copy contact/CASE``, then ``postarray run
CASE.toml --out CASE.nc`` runs it alone; ``postarray validate contact --case CASE`` validates
it alone). Quick mode runs the same scene with a quarter of the ensemble. Measured per case: accepted and
rejected steps (and why: penetration caused by the implicit part alone, contact push limit,
non-finite state), every accepted state re-checked by :class:`fiber.contact.audit.StateAudit`
(NumPy signed distance of nodes and segments, independent of the loop's acceptance test), the
accepted-``dt`` statistics, the cost per unit simulated time, the per-step minimum gap
histogram (the loop's own, for the figures), attempts and rejections per ``dt`` bin.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from fiber.contact.stepper import contact_stepper_for
from fiber.integrate import run_states
from fiber.run import initial_states, stepper_for
from fiber.scene import Ensemble, Scene

from .scenes import get as shipped_scene

CASES = ("head_on_1e4", "head_on_1e5", "wrapping", "squeezing", "floppy_noisy",
         "ellipse_squeezing", "vaulting")
#: Seeds (ensemble members) per case: full and quick mode.
MEMBERS_FULL, MEMBERS_QUICK = 64, 8


def case_scene(name: str, quick: bool = False, rule: str | None = None) -> Scene:
    """The scene of case ``name`` with :data:`MEMBERS_FULL` members (quick:
    :data:`MEMBERS_QUICK`); ``rule`` overrides ``[obstacles] rule`` (default: the file's)."""
    if name not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {name!r}")
    scene = Scene.from_dict(shipped_scene(f"contact/{name}").data())
    scene = dataclasses.replace(scene, ensemble=Ensemble(MEMBERS_QUICK if quick
                                                         else MEMBERS_FULL))
    if rule is not None:
        scene = dataclasses.replace(scene, obstacles=dataclasses.replace(scene.obstacles,
                                                                         rule=rule))
    return scene


def frame_gaps(scene: Scene, x: np.ndarray) -> np.ndarray:
    """Gaps of nodes ``x (..., 2)`` from the NumPy signed distance of the shape (independent).

    Lattice positions are folded into the cell around the nearest pillar (the shapes here fit
    in a cell and are mirror symmetric, so that pillar is the nearest).
    """
    ob = scene.obstacles
    pts = np.asarray(x, dtype=float).reshape(-1, 2)
    if math.isfinite(ob.spacing):
        pts = pts - ob.spacing * np.round(pts / ob.spacing)
    g, _ = ob.obstacle.signed_distance(pts)
    return g.reshape(np.shape(x)[:-1])


#: Vaulting (physics.md s.5; paper: Chakrabarti et al., sec. 4): ``R_ee`` stays within 12 % of
#: ``L`` through an interaction with a pillar.
VAULT_REE = 0.88


def interactions(gap: np.ndarray, ends: np.ndarray, ell: float, eps_c: float) -> list[dict]:
    """Pillar interactions of saved frames: runs of frames with the smallest node gap below
    ``eps_c`` (``gap (M, T)``), each widened by one frame on both sides; ``ends (M, T, 2)``
    end-to-end vectors of a filament of length ``ell``. Per interaction: the smallest
    ``R_ee / L``, ``vaulting`` when it is ``>= VAULT_REE`` on every frame, and ``turn``, how far
    the end-to-end vector rotates (radians; a vault hinges on the pillar)."""
    ree = np.linalg.norm(ends, axis=-1) / ell
    phi = np.unwrap(np.arctan2(ends[..., 1], ends[..., 0]), axis=1)
    out = []
    for m, c in enumerate(gap < eps_c):
        edges = np.flatnonzero(np.diff(np.r_[0, c.astype(np.int8), 0]))
        for k0, k1 in zip(edges[::2], edges[1::2]):
            a, b = max(k0 - 1, 0), min(k1 + 1, c.size)
            lo = float(ree[m, a:b].min())
            out.append({"member": m, "start": int(a), "stop": int(b), "min_ree": lo,
                        "vaulting": lo >= VAULT_REE, "turn": float(np.ptp(phi[m, a:b]))})
    return out


def run_case(name: str, quick: bool, rule: str = "hard") -> dict:
    """Run case ``name`` with contact rule ``rule`` (hard: the reference, every accepted state
    re-checked; evans: the paper's, for comparison only); everything the checks and figures
    need (arrays as lists)."""
    return run_scene(name, case_scene(name, quick, rule), audit_states=rule == "hard")


def run_scene(name: str, scene: Scene, audit_states: bool = True) -> dict:
    """Run a case's ``scene`` (possibly changed from the file's) and measure it; with
    ``audit_states`` every accepted state is re-checked (:mod:`fiber.contact.audit`; its time is
    not in ``wall_s``)."""
    rule = scene.obstacles.rule
    stepper = contact_stepper_for(scene)
    q0 = initial_states(scene)
    members = np.arange(scene.ensemble.size)
    i = scene.integrator
    stepper.advance(q0[:, :].copy(), members, 0, 1)  # compile outside the timing
    stepper = contact_stepper_for(scene)
    audit = stepper.attach_audit() if audit_states else None
    t0 = time.perf_counter()
    traj = run_states(stepper, q0, members, i.n_steps, i.save_every)
    wall = time.perf_counter() - t0 - (audit.wall_s if audit else 0.0)
    st = stepper.stats
    fg = frame_gaps(scene, traj.x)
    inter = interactions(fg.min(axis=-1), traj.x[:, :, -1] - traj.x[:, :, 0],
                         scene.filament.L_over_a, stepper.obstacles.eps_c)
    vaults = [v for v in inter if v["vaulting"]]
    acc, rej = st["accepted"].sum(), st["rejected"].sum()
    sim_time = st["time"].sum()
    return {
        "name": name, "scene": f"contact/{name}", "members": len(members),
        "L_over_a": scene.filament.L_over_a, "eps_c_a": stepper.obstacles.eps_c,
        "dt_max": i.dt, "t_end": i.t_end, "wall_s": wall,
        "accepted": int(acc), "rejected": int(rej),
        "rejected_implicit": int(st["rejected_implicit"].sum()),
        "rejected_push": int(st["rejected_push"].sum()),
        "rejected_approach": int(st["rejected_approach"].sum()),
        "rejected_nonfinite": int(st["rejected_nonfinite"].sum()),
        "rejected_lcp": int(st["rejected_lcp"].sum()),
        "rejected_inside": int(st["rejected_inside"].sum()),
        "repairs": int(st["repairs"].sum()), "repaired_steps": int(st["repaired_steps"].sum()),
        "held": int(st["held"].sum()),
        "active_steps": int(st["active_steps"].sum()), "max_rows": int(st["max_rows"].max()),
        "rejection_rate": float(rej / max(acc + rej, 1)),
        "penetrating_accepted": int(st["penetrating"].sum()),
        "audit": audit.summary() if audit else None,
        "min_gap": float(st["min_gap"].min()),
        "in_contact_fraction": float(st["in_contact"].sum() / max(acc, 1)),
        "mean_dt": float(sim_time / max(acc, 1)), "min_dt": float(st["min_dt"].min()),
        "cost_s_per_tau": float(wall / sim_time),
        "us_per_accepted_step": float(1e6 * wall / max(acc, 1)),
        "gap_hist": st["gap_hist"].sum(0).tolist(), "gap_edges": stepper.gap_edges().tolist(),
        "att_hist": st["att_hist"].sum(0).tolist(), "rej_hist": st["rej_hist"].sum(0).tolist(),
        "dt_edges": stepper.dt_edges().tolist(),
        "snap_x": traj.x[:, :, :, :].astype(np.float32), "snap_t": traj.time,
        "frame_min_gap": fg.min(axis=-1),
        "rule": rule,
        "interactions": len(inter), "vaulting_interactions": len(vaults),
        "turning_vault": max(vaults, key=lambda v: v["turn"], default=None),
        "member_in_contact": (st["in_contact"] / np.maximum(st["accepted"], 1)).tolist(),
        "member_time_in_contact": (st["time_in_contact"] / st["time"]).tolist(),
        "member_episodes": st["episodes"].tolist(),
        "member_episode_mean": np.where(st["episodes"] > 0, st["episode_time"]
                                        / np.maximum(st["episodes"], 1), np.nan).tolist(),
        "ep_hist": st["ep_hist"].sum(0).tolist(), "ep_edges": stepper.episode_edges().tolist(),
        "member_com_speed": ((traj.x[:, -1].mean(1) - traj.x[:, 0].mean(1))[:, 0]
                             / traj.time[-1]).tolist(),
    }


#: Statistics of :func:`compare_rules`: time-weighted contact fraction, mean contact-episode
#: duration, COM speed along x (per member). The step-weighted contact fraction
#: (``member_in_contact``) is not one of them: it weights a state by ``1/dt``, so two rules with
#: different step sizes differ in it at equal dynamics.
COMPARED = ("member_time_in_contact", "member_episode_mean", "member_com_speed")


def homogeneity_p(ha: np.ndarray, hb: np.ndarray, min_count: float = 5.0,
                  correction: bool = True) -> float:
    """Chi-square two-sample homogeneity p-value of two rows of (possibly effective) counts,
    adjacent bins merged until both rows have at least ``min_count`` (``correction``: Yates's,
    for a 2 x 2 table)."""
    from scipy.stats import chi2_contingency

    rows, acc = [], np.zeros(2)
    for pair in zip(ha, hb):
        acc += pair
        if acc.min() >= min_count:
            rows.append(acc.copy())
            acc[:] = 0
    if rows and acc.sum() > 0:
        rows[-1] += acc
    if len(rows) < 2:
        return float("nan")
    return float(chi2_contingency(np.array(rows).T, correction=correction)[1])


def _mean(v: np.ndarray) -> float:
    return float(v.mean()) if v.size else float("nan")


def _stderr(v: np.ndarray) -> float:
    """Standard error of the mean (``nan`` below two values: no spread to estimate)."""
    return float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


def compare_rules(a: dict, b: dict) -> dict:
    """Per-member statistics (:data:`COMPARED`) of two runs of one case: mean and standard error
    and the difference in units of the combined error (``z``); and the chi-square homogeneity
    p-value of the pooled contact-episode duration histograms (``episode_p``).
    """
    out = {"episode_p": homogeneity_p(np.asarray(a["ep_hist"]), np.asarray(b["ep_hist"])),
           "episodes": {a["rule"]: int(np.sum(a["member_episodes"])),
                        b["rule"]: int(np.sum(b["member_episodes"]))},
           "mean_dt": {a["rule"]: a["mean_dt"], b["rule"]: b["mean_dt"]},
           "cost_s_per_tau": {a["rule"]: a["cost_s_per_tau"], b["rule"]: b["cost_s_per_tau"]}}
    for key in COMPARED:
        va, vb = np.asarray(a[key]), np.asarray(b[key])
        va, vb = va[np.isfinite(va)], vb[np.isfinite(vb)]  # members without an episode
        ma, mb = _mean(va), _mean(vb)
        ea, eb = _stderr(va), _stderr(vb)
        out[key] = {a["rule"]: [ma, ea], b["rule"]: [mb, eb],
                    "z": float((mb - ma) / max(np.hypot(ea, eb), 1e-300))}
    return out


def tangential_rate(shape: dict, center: tuple[float, float], theta: float) -> dict:
    """A rigid straight filament pressed onto a flat face and sliding along it: uniform flow at
    angle ``theta`` (negative: into a top face), with and without the obstacle (same scene
    otherwise). The filament starts along x just above the face, ``L/a = 0.5``,
    ``l_p = inf``, ``mu_bar = 10`` (stiff: it stays straight); it travels about ``0.2 a``.

    Returns the COM speeds along the face (x) with and without contact, their ratio, the
    fraction of accepted steps with an active contact (the rule must act, or the comparison
    is empty) and the COM's normal drift after the first contact.
    """
    base = {"filament": {"L_over_a": 0.5, "nodes": 16, "angle": 0.0, "center": list(center)},
            "flow": {"kind": "uniform", "mu_bar": 10.0, "theta": float(theta)},
            "integrator": {"dt": 1e-4, "t_end": 0.02, "save_every": 1},
            "ensemble": {"size": 1}}
    free = Scene.from_dict(base)
    walled = Scene.from_dict({**base, "obstacles": {**shape, "spacing": math.inf}})
    out = {}
    for label, scene in (("free", free), ("contact", walled)):
        i = scene.integrator
        stepper = stepper_for(scene)
        traj = run_states(stepper, initial_states(scene), np.arange(1), i.n_steps, i.save_every)
        com = traj.x[0].mean(axis=1)
        out[f"{label}_speed"] = float((com[-1, 0] - com[0, 0]) / traj.time[-1])
        if label == "contact":
            st = stepper.stats
            out["active_fraction"] = float(st["active_steps"].sum() / st["accepted"].sum())
            out["in_contact_fraction"] = float(st["in_contact"].sum() / st["accepted"].sum())
            out["min_gap"] = float(st["min_gap"].min())
            out["rejected"] = int(st["rejected"].sum())
            half = len(com) // 2  # pressed by then: the normal position holds
            out["normal_drift"] = float(np.ptp(com[half:, 1]))
    out["ratio"] = out["contact_speed"] / out["free_speed"]
    return out
