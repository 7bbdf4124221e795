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
from .error_model import paired_order, paired_slope, slope_through_origin

#: Step factors of the sequence (multiples of the validation's ``dt``).
DT_FACTORS = (1.0, 2.0, 4.0, 8.0)
#: Seeds per step, and the base of their seeds (apart from the validation's own).
SEEDS, BASE_SEED = 8, 7100


def stationary_sequence(sample, dt: float, n_seeds: int = SEEDS, factors=DT_FACTORS) -> dict:
    """The bias sequence of stationary averages (module docstring): ``sample(h)`` runs one
    ensemble at step ``h`` (its draws through :func:`validation.seeds.seed`, called here at
    offsets ``1..n_seeds``, the same at every step) and returns ``{name: (per-frame values
    (M, T), exact value)}``."""
    t0 = time.perf_counter()
    dts = np.array([dt * f for f in factors])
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
            "order": paired_order(a[:, :, 0]) if len(dts) == 4 else math.nan,
            "bias_at_dt": k * dts[0], "bias_bound": abs(k * dts[0]) + 2 * k_se * dts[0],
            "z_spread": float(np.std(z, ddof=1)), "z_mean": float(np.mean(z)),
            "z_spread_error": 1.0 / math.sqrt(2 * (n_seeds - 1))}
    out["wall_s"] = time.perf_counter() - t0
    return out


def case_sequence(lp_over_L: float, c: float, n_seeds: int = SEEDS,
                  factors=DT_FACTORS) -> dict:
    """The bias sequence of one equilibrium case at the quick settings (module docstring)."""
    from .equilibrium import DT, QUICK_RUN, quantities, sample

    members, t_end = QUICK_RUN

    def run(h):
        q, _ = sample(lp_over_L, c, members, t_end, dt=h, seed=seeds.seed(BASE_SEED))
        return {k: (v, ex) for k, (v, ex, _) in quantities(q, 1.0, lp_over_L).items()}

    return {"lp_over_L": lp_over_L, "c": c, "t_end": t_end,
            **stationary_sequence(run, DT, n_seeds, factors)}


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


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    from .equilibrium import CASES

    for lp, c in CASES:
        print_sequence(f"l_p/L {lp:g}, c {c:g}", case_sequence(lp, c))


if __name__ == "__main__":  # pragma: no cover
    main()
