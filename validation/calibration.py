"""Calibration of the statistical checks over independent seeds.

A statistical check (:mod:`validation.error_model`) must pass for a correct code with a
known, small probability of a false alarm on any machine: its own realisation is one draw of
``z = (X - r) / s``, and another machine's arithmetic draws another. The calibration reruns
validations in quick mode at seed offsets ``1..K`` (:mod:`validation.seeds`: streams
independent of each other and of offset 0) and reports, per statistical check:

- ``failures``: the offsets at which it failed (a correct code: none of 20, since each fails
  with probability at most ``ALPHA``, 5.0e-6);
- the mean and spread of its ``z`` over the offsets (a right standard error: spread 1 within
  ``1/sqrt(2 (K - 1))``; an unresolved bias: mean 0 within ``1/sqrt(K)``);

and, once for all of them, the Kolmogorov-Smirnov test of the pooled ``z`` (the measured bias
taken out: ``z_debiased``) against N(0, 1), which must give ``p > 0.01``. The checks of one
run are not independent of each other (the components of one dispersion tensor share its
runs), so the pooled test is conservative only in the count it is given; the per-check spread
is the sharper test of each standard error.

``postarray calibrate NAME ... --offsets K`` runs it and writes ``calibration.json`` (and a
figure); the slow test ``tests/test_calibration.py`` runs it for every statistical validation
with 20 offsets.
"""
from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import kstest

from .error_model import ALPHA, is_statistical
from .registry import run_validation

#: Offsets of a calibration, and the smallest KS p-value the pooled z may have.
OFFSETS, KS_P_MIN = 20, 0.01


def calibrate(names: Iterable[str], offsets: int = OFFSETS, quick: bool = True,
              progress: Callable[[str], None] = lambda s: None,
              first: int = 1) -> dict[str, Any]:
    """Run validations ``names`` at seed offsets ``first .. first + offsets - 1`` (default
    ``1..offsets``); the table of the module docstring (``{"checks": [...], "ks": {...},
    "offsets", "wall_s"}``). Two calibrations over disjoint offsets can run side by side."""
    if not isinstance(offsets, int) or offsets < 2:
        raise ValueError(f"--offsets must be an integer >= 2, got {offsets!r}")
    if not isinstance(first, int) or first < 1:
        raise ValueError(f"--first must be an integer >= 1, got {first!r}")
    t0 = time.perf_counter()
    runs: dict[str, list[dict[str, Any]]] = {}
    for name in names:
        for k in range(first, first + offsets):
            out = run_validation(name, quick, seed_offset=k)
            for c in out.checks:
                js = c.to_json()
                if is_statistical(js):
                    runs.setdefault(js["name"], []).append({"offset": k, **js})
            progress(f"calibration: {name} offset {k} ({k - first + 1}/{offsets}) in "
                     f"{out.wall_s:.0f} s")
    rows = [_row(name, rs, offsets) for name, rs in sorted(runs.items())]
    pooled = np.array([z for r in rows for z in r["z_debiased"] if math.isfinite(z)])
    ks = kstest(pooled, "norm") if pooled.size else None
    return {"offsets": offsets, "first": first, "quick": quick, "alpha": ALPHA, "checks": rows,
            "false_failures": sum(len(r["failures"]) for r in rows),
            "ks": {"n": int(pooled.size), "statistic": float(ks.statistic) if ks else math.nan,
                   "p": float(ks.pvalue) if ks else math.nan, "p_min": KS_P_MIN},
            "wall_s": time.perf_counter() - t0}


def _row(name: str, rs: list[dict[str, Any]], offsets: int) -> dict[str, Any]:
    z = np.array([r["params"]["z"] for r in rs], dtype=float)
    zd = np.array([r["params"].get("z_debiased", r["params"]["z"]) for r in rs], dtype=float)
    return {"name": name, "runs": len(rs), "failures": [r["offset"] for r in rs
                                                        if not r["passed"]],
            "z": z.tolist(), "z_debiased": zd.tolist(),
            "z_mean": float(np.mean(z)), "z_spread": float(np.std(z, ddof=1)),
            "z_mean_error": 1.0 / math.sqrt(len(z)),
            "z_spread_error": 1.0 / math.sqrt(2 * (len(z) - 1)),
            "min_detectable_error": rs[0]["params"].get("min_detectable_error")}


def passed(table: dict[str, Any]) -> bool:
    """No false failure, and the pooled z consistent with N(0, 1)."""
    return table["false_failures"] == 0 and table["ks"]["p"] > KS_P_MIN


def _folder() -> Path:
    from .gate import code_key, record_dir

    return record_dir() / code_key() / "calibration"


def save(table: dict[str, Any], names: list[str]) -> Path:
    """Keep a quick calibration beside this code version's validation record, one file per
    set of validations calibrated together (so calibrations run side by side all stay)."""
    path = _folder() / f"{'+'.join(sorted(names))}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(_summary(table, names), indent=1) + "\n")
    tmp.replace(path)
    return path


def _summary(table: dict[str, Any], names: list[str]) -> dict[str, Any]:
    return {"validations": list(names), "offsets": table["offsets"],
            "checks": len(table["checks"]), "false_failures": table["false_failures"],
            "ks": table["ks"], "passed": passed(table), "wall_s": table["wall_s"],
            "worst": sorted(({"name": r["name"], "z_mean": r["z_mean"],
                              "z_spread": r["z_spread"], "failures": r["failures"]}
                             for r in table["checks"]),
                            key=lambda r: -abs(r["z_mean"]))[:10]}


def load() -> list[dict[str, Any]]:
    """This code version's quick calibrations (:func:`save`), in name order; [] if none."""
    folder = _folder()
    return [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))] \
        if folder.is_dir() else []


def plot(table: dict[str, Any], path: Path) -> Path:
    """Per check the mean and spread of z over the offsets; beside it the pooled z's
    histogram against N(0, 1)."""
    from .plotting import pyplot

    plt = pyplot()
    rows = table["checks"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, max(3.5, 0.18 * len(rows) + 1)),
                                 gridspec_kw={"width_ratios": [2, 1]})
    y = np.arange(len(rows))
    ax.errorbar([r["z_mean"] for r in rows], y, xerr=[r["z_spread"] for r in rows], fmt="o",
                ms=3, capsize=2)
    ax.axvline(0, color="k", lw=0.8)
    for s in (-1, 1):
        ax.axvline(s, color="0.7", lw=0.8, ls="--")
    ax.set_yticks(y, [r["name"] for r in rows], fontsize=6)
    ax.set_xlabel(f"z over {table['offsets']} seed offsets: mean, bars one spread "
                  "(a right standard error: spread 1)")
    pooled = np.array([z for r in rows for z in r["z_debiased"] if math.isfinite(z)])
    bx.hist(pooled, bins=30, density=True, color="C0", alpha=0.6, label="pooled z (debiased)")
    xs = np.linspace(-4, 4, 200)
    bx.plot(xs, np.exp(-xs**2 / 2) / math.sqrt(2 * math.pi), "k", label="N(0, 1)")
    bx.set_title(f"KS p = {table['ks']['p']:.3g} (n = {table['ks']['n']})", fontsize=9)
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # the long check names on the left
    plt.close(fig)
    return path


__all__ = ["KS_P_MIN", "OFFSETS", "calibrate", "load", "passed", "plot", "save"]
