"""Bias sequences of the transport validation's mean-velocity checks.

The tracers' mean velocity in the lattice flow has the exact value ``U = Pe e_Theta / eps``
(the uniform density is stationary). The reflection scheme biases it by ``O(dt)``. The
sequence: the validation's run (``dt``, members, duration) at ``dt, dt/2, dt/4, dt/8``, each
over ``seeds`` independent seeds (:mod:`validation.seeds` offsets of a base of its own), so
that

- the bias along and across ``e_Theta`` at each step is the pooled mean minus the exact value,
  with its standard error; its slope ``k`` in ``dt`` (first order, Bossy, Gobet & Talay 2004)
  from each seed's differences against the step at ``dt`` (the steps rerun the same seeds:
  :func:`validation.error_model.paired_slope`; the fit through the origin of the pooled means,
  which an offset common to the steps moves, is printed beside it), and the observed order
  where resolved;
- the **bias bound** at the validation's ``dt`` is ``|k dt| + 2 se(k dt)``;
- the standard error is checked: the spread of the per-seed ``z`` at the validation's ``dt``,
  bias removed, must be 1 within its sampling error ``1/sqrt(2 (n - 1))``.

``python -m validation.transport_bias`` measures it for the quick runs and prints the table
the bias bounds of :mod:`validation.transport` were taken from. The tracer runs' settings
live here, so that the measurement and the checks share them.
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from fiber.output import run_to_file
from fiber.run import scene_from_dict
from transport.observables import load_track, velocity_components

from . import seeds
from .error_model import observed_order, paired_slope, slope_through_origin

#: The tracer runs of :mod:`validation.transport`'s mean-velocity checks: the lattice spacing,
#: the Peclet numbers and flow angles, and (dt, members, duration) per Pe, quick and full.
FLOW_SPACING = 1.2
VELOCITY_PE = (10.0, 100.0)
THETAS = (0.0, math.pi / 6)
VELOCITY_RUNS = {True: {10.0: (2.5e-4, 128, 32.0), 100.0: (2.5e-5, 128, 4.0)},
                 False: {10.0: (2.5e-4, 256, 128.0), 100.0: (2.5e-5, 512, 64.0)}}
#: The transport validation's seed.
SEED = 2026
#: The step factors of the sequence.
DT_FACTORS = (1.0, 0.5, 0.25, 0.125)
#: Seeds per step, and the base of their seeds (apart from the validation's own).
SEEDS, BASE_SEED = 8, 7000


def tracer_scene(spacing, dt, members, t_end, peclet=0.0, theta=0.0, scheme="auto",
                 save_dt=0.02, seed=SEED) -> dict:
    """The scene dict of a tracer run among circular pillars (in the lattice flow when
    ``peclet > 0``); ``seed`` is taken through :func:`validation.seeds.seed`."""
    every = max(1, round(save_dt / dt))
    d = {"tracer": {"peclet": peclet},
         "integrator": {"dt": float(dt), "t_end": float(t_end), "save_every": every,
                        "seed": seeds.seed(seed)},
         "ensemble": {"size": members}}
    if peclet > 0:
        d["flow"] = {"kind": "lattice", "spacing": spacing, "theta": theta}
        d["obstacles"] = {"spacing": spacing, "scheme": scheme}
    else:
        d["obstacles"] = {"spacing": spacing, "scheme": scheme}
    return d


def _velocity(scene: dict, tmp: Path, name: str, theta: float) -> tuple[float, ...]:
    """(along, across, se_along, se_across) of one run (:func:`velocity_components`)."""
    path = run_to_file(scene_from_dict(scene), tmp / f"{name}.nc")
    out = velocity_components(load_track(path), theta)
    path.unlink()
    return out


def velocity_sequence(make_scene, pe: float, theta: float, dt: float, porosity: float,
                      seeds: int = SEEDS, factors=DT_FACTORS) -> dict:
    """The bias sequence of one velocity case (module docstring). ``make_scene(dt, seed)``
    gives the validation's scene at step ``dt`` and seed ``seed``."""
    t0 = time.perf_counter()
    ref = pe / porosity
    dts = np.array([dt * f for f in factors])
    rows = {"along": [], "across": []}
    per_seed = {"along": [], "across": []}
    paired = {"along": [], "across": []}     # per step, every seed's deviation
    with tempfile.TemporaryDirectory(prefix="postarray-bias-") as tmp:
        for j, h in enumerate(dts):
            vals = [_velocity(make_scene(h, BASE_SEED + s), Path(tmp), f"b{s}", theta)
                    for s in range(seeds)]
            v = np.array(vals)  # (seeds, 4)
            for comp, col, exact in (("along", 0, ref), ("across", 1, 0.0)):
                mean = float(v[:, col].mean())
                err = float(math.sqrt(np.sum(v[:, col + 2] ** 2)) / seeds)
                rows[comp].append((mean - exact, err))
                paired[comp].append(v[:, col] - exact)
                if j == 0:
                    per_seed[comp] = [((x - exact), s) for x, s in zip(v[:, col], v[:, col + 2],
                                                                        strict=True)]
    out = {"peclet": pe, "theta": theta, "dt": dts.tolist(), "seeds": seeds,
           "reference": ref, "wall_s": time.perf_counter() - t0}
    for comp in ("along", "across"):
        bias = np.array([b for b, _ in rows[comp]])
        err = np.array([e for _, e in rows[comp]])
        k_pooled, k_pooled_se = slope_through_origin(dts, bias, err)
        # the steps rerun the same seeds: the paired per-seed slope, which an offset common
        # to the steps does not move (validation.error_model.paired_slope)
        k, k_se = paired_slope(dts, np.array(paired[comp]))
        dev = np.array([d for d, _ in per_seed[comp]])
        se = np.array([s for _, s in per_seed[comp]])
        z = (dev - k * dt) / se
        out[comp] = {"bias": bias.tolist(), "stderr": err.tolist(), "slope": k,
                     "slope_stderr": k_se, "slope_pooled": k_pooled,
                     "slope_pooled_stderr": k_pooled_se,
                     "order": observed_order(dts, bias, err),
                     "bias_at_dt": k * dt, "bias_bound": abs(k * dt) + 2 * k_se * dt,
                     "z_spread": float(np.std(z, ddof=1)), "z_mean": float(np.mean(z)),
                     "z_spread_error": 1.0 / math.sqrt(2 * (seeds - 1))}
    return out


def case_sequence(pe: float, theta: float) -> dict:
    """:func:`velocity_sequence` of the quick velocity run at ``(Pe, Theta)``."""
    from flow.lattice import Lattice

    dt, m, t_end = VELOCITY_RUNS[True][pe]

    def scene(h, s):
        return tracer_scene(FLOW_SPACING, h, m, t_end, pe, theta, save_dt=0.01, seed=s)

    return velocity_sequence(scene, pe, theta, dt, Lattice(FLOW_SPACING).porosity)


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    for pe in VELOCITY_PE:
        for th in THETAS:
            r = case_sequence(pe, th)
            print(f"Pe {pe:g} theta {th:.4f} ({r['wall_s']:.0f} s), U = {r['reference']:.5f}")
            for comp in ("along", "across"):
                c = r[comp]
                seq = "  ".join(f"{b:+.5f}+-{e:.5f}" for b, e in zip(c["bias"], c["stderr"],
                                                                    strict=True))
                print(f"  {comp:6s} bias at dt/{{1,2,4,8}}: {seq}")
                print(f"         slope {c['slope']:.4g} +- {c['slope_stderr']:.3g} (pooled "
                      f"{c['slope_pooled']:.4g} +- {c['slope_pooled_stderr']:.3g}), order "
                      f"{c['order']:.3g}, bias at dt {c['bias_at_dt']:+.5f} "
                      f"({100 * c['bias_at_dt'] / r['reference']:+.3f} % of U), bound "
                      f"{c['bias_bound']:.5f}; z spread {c['z_spread']:.3f} +- "
                      f"{c['z_spread_error']:.3f}, mean {c['z_mean']:+.3f}", flush=True)


if __name__ == "__main__":  # pragma: no cover
    main()
