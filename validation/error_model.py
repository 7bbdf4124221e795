"""The error model of a statistical check: standard error, bias bound, family-wise z, power.

A statistical check compares a sampled statistic ``X`` (standard error ``s``, from the spread
over independent members) with an exact or independent reference ``r``. Its discretisation
(time step, mesh, table) biases ``X`` by at most ``b``, a **bias bound** measured by a sequence
in that parameter and written where the check is built (full mode reruns the measurement).
The check passes when

    |X - r| <= z s + b,

with one ``z`` for every statistical check the gate's validations hold: the **family**. With
at most :data:`FAMILY_BUDGET` such checks, Sidak's ``z`` for a family-wise false-alarm
probability of :data:`FALSE_ALARM`,

    z = Phi^-1(1 - alpha / 2),   alpha = 1 - (1 - FALSE_ALARM)^(1 / FAMILY_BUDGET),

makes a correct code fail a quick report by chance with probability at most
:data:`FALSE_ALARM` (Sidak is exact for independent checks and conservative for positively
dependent ones).

**Power.** A check flags a true deviation ``delta`` with probability at least :data:`POWER`
once ``delta >= (z + Phi^-1(POWER)) s + 2 b`` (the second ``b``: the bias may oppose the
deviation). That ``delta`` over the check's scale (``|r|`` unless the check names another, e.g.
``|U|`` for a velocity component across the flow) is its **minimum detectable error**, the
param ``min_detectable_error``. The targets: at most 3 % in quick mode and 1 % in full mode
(:data:`MDE_TARGET`) for D_eff, the mean velocity, the dispersion tensor, the restricted-Gibbs
quantities and the equilibrium modes.

Every statistical check carries the params ``statistical`` (True), ``stderr``, ``bias_bound``,
``bias_source``, ``z_family``, ``z`` (its own ``(X - r) / s``) and ``min_detectable_error``;
:func:`family` counts them over a report's records.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from scipy.stats import norm

from .check import Check, compare

#: Family-wise probability that a correct code fails a quick report's statistical checks.
FALSE_ALARM = 1e-3
#: Most statistical checks the family may hold (the gate's validations, quick mode): the
#: report counts them and says when the count exceeds it (measured: see the report's overview).
FAMILY_BUDGET = 200
#: Detection probability of the minimum detectable error.
POWER = 0.9
#: Minimum-detectable-error targets (relative), quick and full mode.
MDE_TARGET = {True: 0.03, False: 0.01}


def family_z(count: int = FAMILY_BUDGET, false_alarm: float = FALSE_ALARM) -> float:
    """Sidak's two-sided ``z`` for ``count`` checks at family-wise ``false_alarm``."""
    if count < 1 or not 0 < false_alarm < 1:
        raise ValueError(f"count must be >= 1 and false_alarm in (0, 1), got {count}, "
                         f"{false_alarm}")
    alpha = -math.expm1(math.log1p(-false_alarm) / count)
    return float(norm.isf(alpha / 2))


def family_false_alarm(count: int, z: float) -> float:
    """Probability that ``count`` independent checks at ``z`` raise at least one false alarm."""
    return float(-math.expm1(count * math.log1p(-2 * norm.sf(z)))) if count else 0.0


#: The ``z`` of every statistical check, and its two-sided per-check false-alarm
#: probability (the least p-value a test-statistic check accepts).
Z = family_z()
ALPHA = float(2 * norm.sf(Z))


def min_detectable(stderr: float, bias_bound: float, scale: float, z: float = Z,
                   power: float = POWER) -> float:
    """The smallest relative deviation flagged with probability ``power`` (module docstring)."""
    if not (scale and math.isfinite(scale)) or not math.isfinite(stderr):
        return math.inf
    return float(((z + norm.ppf(power)) * stderr + 2.0 * bias_bound) / abs(scale))


def stat_compare(name: str, quantity: str, value: float, reference: float, source: str,
                 stderr: float, wall_s: float, *, bias_bound: float = 0.0,
                 bias_source: str = "", bias_estimate: float = 0.0,
                 scale: float | None = None, relative: bool = False, z: float = Z,
                 **params: Any) -> Check:
    """A statistical :class:`~validation.check.Check`: passes when ``|value - reference| <= z
    stderr + bias_bound`` (``relative``: the same divided by ``|reference|``, as a relative
    error). ``scale`` (default ``|reference|``) is what the minimum detectable error is
    relative to; ``bias_source`` says where the bias bound was measured; ``bias_estimate``
    (signed, the value's units) is the measured bias itself where one is resolved: the
    calibration takes it out of ``z`` (``z_debiased``)."""
    stderr, bias_bound = float(stderr), float(bias_bound)
    if not stderr >= 0 or not bias_bound >= 0:
        raise ValueError(f"{name}: stderr and bias_bound must be >= 0, got {stderr}, "
                         f"{bias_bound}")
    scale = abs(float(reference)) if scale is None else abs(float(scale))
    tol = z * stderr + bias_bound
    mode = "rel" if relative else "abs"
    if relative:
        tol /= abs(reference)
    dev = float(value) - float(reference)
    own_z = dev / stderr if stderr > 0 else math.inf
    z_debiased = (dev - bias_estimate) / stderr if stderr > 0 else math.inf
    return compare(name, quantity, value, reference, source, tol, wall_s, mode=mode,
                   statistical=True, stderr=stderr, bias_bound=bias_bound,
                   bias_source=bias_source or "no discretisation bias (exact sampler)",
                   z_family=z, z=own_z, z_debiased=z_debiased, bias_estimate=bias_estimate,
                   scale=scale,
                   min_detectable_error=min_detectable(stderr, bias_bound, scale, z), **params)


def p_compare(name: str, quantity: str, p: float, source: str, wall_s: float, *,
              bias_source: str = "", **params: Any) -> Check:
    """A statistical test's p-value as a check of the family: passes when ``p > ALPHA``, the
    family's per-check false-alarm probability; ``z`` is the p-value's normal quantile
    ``Phi^-1(1 - p)``, standard normal for a correct code (``p`` uniform), so that the
    calibration pools it with the other checks' z (the two-sided ``Phi^-1(1 - p/2)`` it was
    before is half-normal: pooled, it pulled the KS test of the contact calibration down to
    p = 0.052, against 0.21 with this one, from the same runs); a histogram test has no single
    minimum detectable error (None)."""
    p = float(p)
    z = float(norm.isf(p)) if 0 < p <= 1 else math.inf
    return compare(name, quantity, p, ALPHA, source, 0.0, wall_s, mode="lower",
                   statistical=True, stderr=0.0, bias_bound=0.0,
                   bias_source=bias_source or "no discretisation bias (exact sampler)",
                   z_family=Z, z=z, z_debiased=z, bias_estimate=0.0,
                   min_detectable_error=None, **params)


def is_statistical(check: dict[str, Any]) -> bool:
    """Whether a check's JSON record is a statistical check of the family."""
    return bool((check.get("params") or {}).get("statistical"))


def family(checks: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """The statistical family of ``checks`` (JSON records): ``{"count", "z", "false_alarm",
    "budget", "target"}``; ``false_alarm`` at the count found, ``target`` :data:`FALSE_ALARM`."""
    zs = [float((c.get("params") or {}).get("z_family", Z)) for c in checks if is_statistical(c)]
    z = min(zs) if zs else Z
    return {"count": len(zs), "z": z, "false_alarm": family_false_alarm(len(zs), z),
            "budget": FAMILY_BUDGET, "target": FALSE_ALARM}


def slope_through_origin(dts: np.ndarray, bias: np.ndarray, err: np.ndarray) -> tuple[float,
                                                                                       float]:
    """Weighted least-squares ``k`` of ``bias = k dt`` and its standard error."""
    w = 1.0 / err**2
    k = float(np.sum(w * dts * bias) / np.sum(w * dts**2))
    return k, float(1.0 / math.sqrt(np.sum(w * dts**2)))


def observed_order(dts: np.ndarray, bias: np.ndarray, err: np.ndarray) -> float:
    """Slope of ``log|bias|`` in ``log dt`` over the steps whose bias is resolved (> 3 errors,
    one sign); nan where fewer than three are."""
    ok = (np.abs(bias) > 3 * err) & (np.sign(bias) == np.sign(bias[0]))
    if ok.sum() < 3:
        return math.nan
    return float(np.polyfit(np.log(dts[ok]), np.log(np.abs(bias[ok])), 1)[0])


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


__all__ = [
    "ALPHA",
    "FALSE_ALARM",
    "FAMILY_BUDGET",
    "MDE_TARGET",
    "POWER",
    "Z",
    "family",
    "family_false_alarm",
    "family_z",
    "is_statistical",
    "min_detectable",
    "observed_order",
    "p_compare",
    "paired_order",
    "paired_slope",
    "slope_through_origin",
    "stat_compare",
]
