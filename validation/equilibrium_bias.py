"""Bias sequences of the equilibrium validation's statistical checks.

Each ``.z`` check of :mod:`validation.equilibrium` compares a time average of the plain dynamic
step with the exact Gibbs value of the discrete chain, so the only bias left is the step's: a
first-order weak scheme (backward-Euler bending with its compensating noise and the exact Ito
drift) biases the stationary averages by ``O(dt)``. The sequence reruns the validation's quick
case at ``dt, 2 dt, 4 dt, 8 dt`` (larger steps: the bias grows and is resolved where at ``dt``
it hides under the noise; every step stays stable, the bending is implicit), each over
``seeds`` independent seeds (:mod:`validation.seeds` offsets of a base of its own), so that per
quantity

- the relative bias ``<X> / X_exact - 1`` at each step is the pooled mean over seeds, with its
  standard error from the members;
- its slope ``k`` in ``dt`` from common random numbers: every step reruns the same seeds (the
  same initial Gibbs samples and noise streams), so the seed-to-seed noise, common to the
  steps, cancels in each seed's differences ``X(h) - X(dt)`` against ``h - dt`` (least squares
  per seed, ``k`` their mean, its error their spread over ``sqrt(n)``). Measured: the error of
  ``k`` is no smaller than that of a fit through the origin of the pooled means (the
  trajectories decorrelate within a run, so the steps share little beyond their initial
  samples), but unlike that fit it does not mistake the seeds' common offset, the same at
  every step, for a slope (the pooled fit's slopes were up to 5x the paired ones, printed
  beside them);
- the observed order from the paired differences ``X(8 dt) - X(4 dt)`` and ``X(4 dt) -
  X(2 dt)`` (their ratio is ``2^p``), where both are resolved;
- the **bias bound** at the validation's ``dt`` is ``|k dt| + 2 se(k) dt`` (relative), the
  bias estimate ``k dt``;
- the standard error is checked: the spread of the per-seed ``z`` at ``dt`` (bias removed) must
  be 1 within ``1/sqrt(2 (n - 1))``.

``python -m validation.equilibrium_bias`` measures it and prints the table that
:data:`validation.equilibrium.BIAS` was written from.
"""
from __future__ import annotations

import math
import time

import numpy as np

from . import seeds
from .error_model import slope_through_origin

#: Step factors of the sequence (multiples of the validation's ``dt``).
DT_FACTORS = (1.0, 2.0, 4.0, 8.0)
#: Seeds per step, and the base of their seeds (apart from the validation's own).
SEEDS, BASE_SEED = 8, 7100


def paired_slope(dts: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """``k`` of ``x(h) - x(dt) = k (h - dt)`` fitted per seed (``x``: steps x seeds, row 0 at
    ``dt``), the mean over seeds and its standard error."""
    dh = dts[1:] - dts[0]
    ks = (dh @ (x[1:] - x[0])) / (dh @ dh)
    return float(ks.mean()), float(ks.std(ddof=1) / math.sqrt(ks.size))


def paired_order(x: np.ndarray) -> float:
    """``log2`` of ``(x(8 dt) - x(4 dt)) / (x(4 dt) - x(2 dt))`` over the seeds (rows at ``dt,
    2 dt, 4 dt, 8 dt``), where both differences are resolved (> 3 errors, one sign); else nan."""
    d1, d2 = x[2] - x[1], x[3] - x[2]
    n = d1.size
    m1, m2 = d1.mean(), d2.mean()
    e1, e2 = d1.std(ddof=1) / math.sqrt(n), d2.std(ddof=1) / math.sqrt(n)
    if abs(m1) > 3 * e1 and abs(m2) > 3 * e2 and m1 * m2 > 0:
        return float(math.log2(m2 / m1))
    return math.nan


def case_sequence(lp_over_L: float, c: float, n_seeds: int = SEEDS,
                  factors=DT_FACTORS) -> dict:
    """The bias sequence of one equilibrium case at the quick settings (module docstring)."""
    from .equilibrium import DT, QUICK_RUN, quantities, sample

    members, t_end = QUICK_RUN
    t0 = time.perf_counter()
    dts = np.array([DT * f for f in factors])
    per = {}        # name -> (steps, seeds, 2): relative deviation and its stderr
    exact = {}
    for j, h in enumerate(dts):
        for s in range(n_seeds):
            with seeds.seed_offset(s + 1):
                q, _ = sample(lp_over_L, c, members, t_end, dt=float(h),
                              seed=seeds.seed(BASE_SEED))
            for name, (vals, ex, _) in quantities(q, 1.0, lp_over_L).items():
                pm = vals.mean(axis=1)
                rel = float(pm.mean() / ex - 1.0)
                se = float(pm.std(ddof=1) / math.sqrt(members) / abs(ex))
                per.setdefault(name, np.zeros((len(dts), n_seeds, 2)))[j, s] = rel, se
                exact[name] = ex
    out = {"lp_over_L": lp_over_L, "c": c, "dt": dts.tolist(), "seeds": n_seeds,
           "members": members, "t_end": t_end, "wall_s": None, "quantities": {}}
    for name, a in per.items():
        bias = a[:, :, 0].mean(axis=1)
        err = np.sqrt(np.sum(a[:, :, 1] ** 2, axis=1)) / n_seeds
        k, k_se = paired_slope(dts, a[:, :, 0])
        k_pooled, k_pooled_se = slope_through_origin(dts, bias, err)
        z = (a[0, :, 0] - k * dts[0]) / a[0, :, 1]
        out["quantities"][name] = {
            "exact": exact[name], "bias": bias.tolist(), "stderr": err.tolist(), "slope": k,
            "slope_stderr": k_se, "slope_pooled": k_pooled, "slope_pooled_stderr": k_pooled_se,
            "order": paired_order(a[:, :, 0]),
            "bias_at_dt": k * dts[0], "bias_bound": abs(k * dts[0]) + 2 * k_se * dts[0],
            "z_spread": float(np.std(z, ddof=1)), "z_mean": float(np.mean(z)),
            "z_spread_error": 1.0 / math.sqrt(2 * (n_seeds - 1))}
    out["wall_s"] = time.perf_counter() - t0
    return out


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    from .equilibrium import CASES

    for lp, c in CASES:
        r = case_sequence(lp, c)
        print(f"l_p/L {lp:g}, c {c:g} ({r['wall_s']:.0f} s; relative biases in %)")
        for name, q in r["quantities"].items():
            seq = "  ".join(f"{100 * b:+.3f}+-{100 * e:.3f}" for b, e in zip(
                q["bias"], q["stderr"], strict=True))
            print(f"  {name:18s} at dt x {{1,2,4,8}}: {seq}")
            print(f"  {'':18s} slope {q['slope']:.4g} +- {q['slope_stderr']:.3g} (pooled "
                  f"{q['slope_pooled']:.4g} +- {q['slope_pooled_stderr']:.3g}), order "
                  f"{q['order']:.3g}, bias at dt {100 * q['bias_at_dt']:+.4f} %, bound "
                  f"{100 * q['bias_bound']:.4f} %; z spread {q['z_spread']:.2f} +- "
                  f"{q['z_spread_error']:.2f}, mean {q['z_mean']:+.2f}", flush=True)


if __name__ == "__main__":  # pragma: no cover
    main()
