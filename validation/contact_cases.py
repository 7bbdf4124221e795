"""Cases of the ``contact`` validation: scenes in ``studies/contact/``, run and measured.

Each case is a scene file (so ``postarray run studies/contact/CASE.toml`` runs it alone). Quick
mode runs the same scene with a quarter of the ensemble. Measured per case: accepted and
rejected steps (and why: penetration caused by the implicit part alone, contact push limit,
non-finite state), the minimum gap over all nodes and accepted steps, the accepted-``dt``
statistics, the cost per unit simulated time, the per-step minimum gap histogram, attempts
and rejections per ``dt`` bin, and an independent re-check of every saved frame with the
NumPy signed distance of :mod:`flow.shapes` (no numba kernel involved).
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from fiber.contact_stepper import contact_stepper_for
from fiber.integrate import initial_states, run_states, stepper_for
from fiber.scene import Ensemble, Scene

STUDIES = Path(__file__).resolve().parent.parent / "studies" / "contact"
CASES = ("head_on_1e4", "head_on_1e5", "wrapping", "squeezing", "floppy_noisy",
         "rounded_square", "vaulting")
#: Ensemble fraction in quick mode.
QUICK_FRACTION = 0.25


def case_scene(name: str, quick: bool = False) -> Scene:
    """The scene of case ``name`` (quick: a quarter of the ensemble, at least 2 members)."""
    if name not in CASES:
        raise ValueError(f"case must be one of {CASES}, got {name!r}")
    scene = Scene.load(STUDIES / f"{name}.toml")
    if quick:
        size = max(2, round(scene.ensemble.size * QUICK_FRACTION))
        scene = dataclasses.replace(scene, ensemble=Ensemble(size))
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


def run_case(name: str, quick: bool, rule: str | None = None) -> dict:
    """Run case ``name`` (optionally with another contact ``rule``); everything the checks and
    figures need (arrays as lists)."""
    scene = case_scene(name, quick)
    if rule is not None:
        scene = dataclasses.replace(scene, obstacles=dataclasses.replace(scene.obstacles,
                                                                         rule=rule))
    stepper = contact_stepper_for(scene)
    q0 = initial_states(scene)
    members = np.arange(scene.ensemble.size)
    i = scene.integrator
    stepper.advance(q0[:, :].copy(), members, 0, 1)  # compile outside the timing
    stepper = contact_stepper_for(scene)
    t0 = time.perf_counter()
    traj = run_states(stepper, q0, members, i.n_steps, i.save_every)
    wall = time.perf_counter() - t0
    st = stepper.stats
    fg = frame_gaps(scene, traj.x)
    acc, rej = st["accepted"].sum(), st["rejected"].sum()
    sim_time = st["time"].sum()
    return {
        "name": name, "scene": f"studies/contact/{name}.toml", "members": len(members),
        "L_over_a": scene.filament.L_over_a, "eps_c_a": stepper.obstacles.eps_c,
        "dt_max": i.dt, "t_end": i.t_end, "wall_s": wall,
        "accepted": int(acc), "rejected": int(rej),
        "rejected_implicit": int(st["rejected_implicit"].sum()),
        "rejected_push": int(st["rejected_push"].sum()),
        "rejected_approach": int(st["rejected_approach"].sum()),
        "rejected_nonfinite": int(st["rejected_nonfinite"].sum()),
        "rejection_rate": float(rej / max(acc + rej, 1)),
        "penetrating_accepted": int(st["penetrating"].sum()),
        "frames_penetrating": int(np.sum(fg <= 0.0)),
        "frames_min_gap": float(fg[:, 1:].min()),
        "min_gap": float(st["min_gap"].min()),
        "in_contact_fraction": float(st["in_contact"].sum() / max(acc, 1)),
        "mean_dt": float(sim_time / max(acc, 1)), "min_dt": float(st["min_dt"].min()),
        "cost_s_per_tau": float(wall / sim_time),
        "us_per_accepted_step": float(1e6 * wall / max(acc, 1)),
        "gap_hist": st["gap_hist"].sum(0).tolist(), "gap_edges": stepper.gap_edges().tolist(),
        "att_hist": st["att_hist"].sum(0).tolist(), "rej_hist": st["rej_hist"].sum(0).tolist(),
        "dt_edges": stepper.dt_edges().tolist(),
        "snap_x": traj.x[:, :, :, :].astype(np.float32), "snap_t": traj.time,
        "rule": scene.obstacles.rule,
        "member_in_contact": (st["in_contact"] / np.maximum(st["accepted"], 1)).tolist(),
        "member_com_speed": ((traj.x[:, -1].mean(1) - traj.x[:, 0].mean(1))[:, 0]
                             / traj.time[-1]).tolist(),
    }


def compare_rules(a: dict, b: dict) -> dict:
    """Per-member statistics of two runs of one case: mean and standard error of the contact
    fraction and of the COM speed along x, and their differences in units of the combined error.
    """
    out = {}
    for key in ("member_in_contact", "member_com_speed"):
        va, vb = np.asarray(a[key]), np.asarray(b[key])
        ma, mb = va.mean(), vb.mean()
        ea, eb = va.std(ddof=1) / np.sqrt(len(va)), vb.std(ddof=1) / np.sqrt(len(vb))
        out[key] = {a["rule"]: [ma, ea], b["rule"]: [mb, eb],
                    "z": float((mb - ma) / max(np.hypot(ea, eb), 1e-300))}
    return out


def tangential_rate(shape: dict, center: tuple[float, float]) -> dict:
    """COM speed of a rigid filament sliding along a pillar in tangent uniform flow, with and
    without the obstacle (same scene otherwise); the filament starts inside the contact layer.

    ``L/a = 0.5``, ``l_p = inf``, ``mu_bar = 10`` (stiff: the filament stays straight), flow
    along x, filament along x; it travels ``0.2 a``.
    """
    base = {"filament": {"L_over_a": 0.5, "nodes": 16, "angle": 0.0, "center": list(center)},
            "flow": {"kind": "uniform", "mu_bar": 10.0},
            "integrator": {"dt": 1e-4, "t_end": 0.02, "save_every": 50},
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
            out["in_contact_fraction"] = float(st["in_contact"].sum() / st["accepted"].sum())
            out["min_gap"] = float(st["min_gap"].min())
            out["rejected"] = int(st["rejected"].sum())
    out["ratio"] = out["contact_speed"] / out["free_speed"]
    return out
