"""The bias sequence of a stationary average: one ensemble rerun at several steps over the
same seeds (common random numbers), its bias per step, the paired slope in ``dt`` and the
bound at the check's step.

Per quantity:
- the relative bias ``<X> / X_exact - 1`` at each step is the pooled mean over seeds, with its
  standard error from the members;
- its slope ``k`` in ``dt``: every step reruns the same seeds (the same initial samples and
  noise streams), so what the steps share cancels in each seed's differences ``X(h) - X(dt)``
  against ``h - dt`` (least squares per seed, ``k`` their mean, its error their spread over
  ``sqrt(n)``: :func:`validation.error_model.paired_slope`). A fit through the origin of the
  pooled means, printed beside it, mistakes the seeds' common offset for a slope;
- the observed order from the paired differences at ``2, 4, 8 dt`` where resolved;
- the **bias bound** at the check's ``dt`` is ``|k dt| + 2 se(k) dt`` (relative);
- the standard error is checked: the spread of the per-seed ``z`` at ``dt`` (bias removed) must
  be 1 within ``1/sqrt(2 (n - 1))``.

Used by :mod:`validation.equilibrium_bias`, :mod:`validation.nonlocal_bias` and
:mod:`validation.contact_bias`.
"""
from __future__ import annotations

import math
import time

import numpy as np

from . import seeds
from .error_model import paired_order, paired_slope, slope_through_origin

#: Step factors of the sequence (multiples of the validation's ``dt``).
DT_FACTORS = (1.0, 2.0, 4.0, 8.0)
#: Seeds per step.
SEEDS = 8


def stationary_sequence(sample, dt: float, n_seeds: int = SEEDS, factors=DT_FACTORS) -> dict:
    """The bias sequence of stationary averages (module docstring): ``sample(h)`` runs one
    ensemble at step ``h`` (its draws through :func:`validation.seeds.seed`, called here at
    offsets ``1..n_seeds``, the same at every step) and returns ``{name: (per-frame values
    (M, T), exact value)}``."""
    t0 = time.perf_counter()
    dts = np.array([dt * f for f in factors])
    # paired_order reads steps dt, 2 dt, 4 dt, 8 dt
    doubling = len(dts) == 4 and bool(np.allclose(dts[1:] / dts[:-1], 2.0))
    per = {}        # name -> (steps, seeds, 2): relative deviation and its stderr
    exact = {}
    members = 0
    for j, h in enumerate(dts):
        for s in range(n_seeds):
            with seeds.seed_offset(s + 1):
                got = sample(float(h))
            for name, (vals, ex) in got.items():
                pm = vals.mean(axis=1)
                members = pm.size
                rel = float(pm.mean() / ex - 1.0)
                se = float(pm.std(ddof=1) / math.sqrt(pm.size) / abs(ex))
                per.setdefault(name, np.zeros((len(dts), n_seeds, 2)))[j, s] = rel, se
                exact[name] = ex
    out = {"dt": dts.tolist(), "seeds": n_seeds, "members": members, "quantities": {}}
    for name, a in per.items():
        bias = a[:, :, 0].mean(axis=1)
        err = np.sqrt(np.sum(a[:, :, 1] ** 2, axis=1)) / n_seeds
        k, k_se = paired_slope(dts, a[:, :, 0])
        k_pooled, k_pooled_se = slope_through_origin(dts, bias, err)
        z = (a[0, :, 0] - k * dts[0]) / a[0, :, 1]
        out["quantities"][name] = {
            "exact": exact[name], "bias": bias.tolist(), "stderr": err.tolist(), "slope": k,
            "slope_stderr": k_se, "slope_pooled": k_pooled, "slope_pooled_stderr": k_pooled_se,
            "order": paired_order(a[:, :, 0]) if doubling else math.nan,
            "bias_at_dt": k * dts[0], "bias_bound": abs(k * dts[0]) + 2 * k_se * dts[0],
            "z_spread": float(np.std(z, ddof=1)), "z_mean": float(np.mean(z)),
            "z_spread_error": 1.0 / math.sqrt(2 * (n_seeds - 1))}
    out["wall_s"] = time.perf_counter() - t0
    return out


def print_sequence(title: str, r: dict) -> None:  # pragma: no cover -- a measurement's output
    """The table of one :func:`stationary_sequence`."""
    print(f"{title} ({r['wall_s']:.0f} s; relative biases in %)")
    for name, q in r["quantities"].items():
        seq = "  ".join(f"{100 * b:+.3f}+-{100 * e:.3f}" for b, e in zip(
            q["bias"], q["stderr"], strict=True))
        print(f"  {name:18s} at dt x {{1,2,4,8}}: {seq}")
        print(f"  {'':18s} slope {q['slope']:.4g} +- {q['slope_stderr']:.3g} (pooled "
              f"{q['slope_pooled']:.4g} +- {q['slope_pooled_stderr']:.3g}), order "
              f"{q['order']:.3g}, bias at dt {100 * q['bias_at_dt']:+.4f} %, bound "
              f"{100 * q['bias_bound']:.4f} %; z spread {q['z_spread']:.2f} +- "
              f"{q['z_spread_error']:.2f}, mean {q['z_mean']:+.2f}", flush=True)
