"""Robustness sweep of the hard contact: random lattice scenes, each a short run.

Each scene draws (one seeded generator, scene ``k`` from its own stream): ``L/a`` uniform in
``[0.5, 3]``, ``l_p/L`` log-uniform in ``[0.5, 50]``, ``mu_bar`` log-uniform in ``[1e2, 1e5]``,
``Theta`` uniform in ``[0, pi/4]``, ``N`` in ``{16, 24, 32}``, and a pillar lattice from
:data:`GEOMETRIES` (circle; ellipse of semi-axes ``0.5 a, 0.35 a``, along the axes and turned
by 45 degrees; rounded square; triangle; ``lambda/a`` from four values spanning
``[1.15, 2]`` -- one flow table per geometry, BEM or FEM, built once and cached). The
filament starts straight along x in the channel between two pillar rows (``y = lambda / 2``),
at ``dt = 1e-3 / mu_bar`` (a node moves at most about ``0.01 a`` per step in the gap flow),
for :data:`STEPS` steps, two members. A scene passes when every member completes (no ``dt``
collapse) and no accepted state has a node inside a pillar: every accepted state is re-checked
by :class:`fiber.contact.audit.StateAudit` (NumPy signed distance of the shape, independent of
the kernels and of the loop's acceptance test); among polygons (sharp corners) the audit's
deepest segment cut must be 0 too, since the contact constrains segments there.
"""
from __future__ import annotations

import math
import time

import numpy as np

from fiber.integrate import run_states
from fiber.run import initial_states, stepper_for
from fiber.scene import Scene

#: Pillar lattices of the sweep: (shape table, spacing).
CIRCLE = {"shape": "circle", "diameter": 1.0}
ELLIPSE = {"shape": "ellipse", "semi_x": 0.5, "semi_y": 0.35}
ELLIPSE_TURNED = {**ELLIPSE, "angle": 0.7853981633974483}
ROUNDED_SQUARE = {"shape": "rounded_square", "half_side": 0.45, "corner_radius": 0.1}
TRIANGLE = {"shape": "regular_polygon", "sides": 3, "diameter": 1.0}
GEOMETRIES = tuple((shape, spacing) for spacing in (1.15, 1.2, 1.5, 2.0)
                   for shape in (CIRCLE, ELLIPSE, ELLIPSE_TURNED, ROUNDED_SQUARE, TRIANGLE))
#: The geometries of the quick subset (the flow tables the rest of the suite builds anyway:
#: the triangle's is the shipped triangle scene's).
QUICK_GEOMETRIES = ((CIRCLE, 1.2), (ELLIPSE, 1.2), (TRIANGLE, 1.2))
STEPS, SAVE_EVERY, MEMBERS = 2000, 100, 2
SEED = 2026


def random_scene(k: int, geometries=GEOMETRIES) -> Scene:
    """Scene ``k`` of the sweep (its own stream of :data:`SEED`)."""
    rng = np.random.default_rng([SEED, k])
    shape, spacing = geometries[int(rng.integers(len(geometries)))]
    ell = float(rng.uniform(0.5, 3.0))
    mu_bar = float(10 ** rng.uniform(2.0, 5.0))
    dt = 1e-3 / mu_bar
    return Scene.from_dict({
        "filament": {"L_over_a": ell, "lp_over_L": float(10 ** rng.uniform(math.log10(0.5),
                                                                          math.log10(50.0))),
                     "nodes": int(rng.choice([16, 24, 32])), "angle": 0.0,
                     "center": [0.0, spacing / 2]},
        "flow": {"kind": "lattice", "mu_bar": mu_bar,
                 "theta": float(rng.uniform(0.0, math.pi / 4)), "spacing": spacing},
        "integrator": {"dt": dt, "t_end": STEPS * dt, "save_every": SAVE_EVERY,
                       "seed": int(rng.integers(2**31))},
        "ensemble": {"size": MEMBERS},
        "obstacles": {**shape, "spacing": spacing},
    })


def run_sweep(count: int, geometries=GEOMETRIES) -> list[dict]:
    """Run scenes ``0 .. count - 1``; one row per scene (its draws and outcome)."""
    rows = []
    for k in range(count):
        scene = random_scene(k, geometries)
        f, fl, i = scene.filament, scene.flow, scene.integrator
        row = {"k": k, "L_over_a": f.L_over_a, "lp_over_L": f.lp_over_L, "nodes": f.nodes,
               "mu_bar": fl.mu_bar, "theta": fl.theta, "spacing": fl.spacing,
               "shape": scene.obstacles.shape}
        t0 = time.perf_counter()
        stepper = stepper_for(scene)
        audit = stepper.attach_audit()
        try:
            run_states(stepper, initial_states(scene), np.arange(MEMBERS), i.n_steps,
                       i.save_every)
        except RuntimeError as exc:
            rows.append({**row, "completed": False, "failure": str(exc),
                         "wall_s": time.perf_counter() - t0})
            continue
        st = stepper.stats
        acc, rej = st["accepted"].sum(), st["rejected"].sum()
        rows.append({**row, "completed": True, "wall_s": time.perf_counter() - t0,
                     "audited": audit.states, "unchecked": audit.unchecked,
                     "penetrating": audit.penetrating, "min_gap": audit.min_gap,
                     "segment_depth": audit.segment_depth,
                     "retry_rate": float(rej / max(acc + rej, 1)),
                     "min_dt_ratio": float(st["min_dt"].min() / i.dt),
                     "held": int(st["held"].sum()), "active_steps": int(st["active_steps"].sum())})
    return rows


__all__ = ["random_scene", "run_sweep"]
