"""The dt-accuracy criterion of the lattice_step benchmark, on synthetic series."""
import math

import numpy as np
import pytest

from validation.benchmarks import lattice_step as ls


def _rows(bias_per_dt, scheme="euler", dts=(1e-8, 3e-8, 1e-7, 3e-7, 1e-6), ci=0.01):
    """Rows whose every statistic is ``1 + bias_per_dt * dt`` with a 95 % half-width ``ci``."""
    rows = []
    for dt in dts:
        r = {"scheme": scheme, "dt_max_tau": dt, "mean_dt_tau": dt, "setting": dt}
        for s in ls.STATS:
            r[s], r[s + "_ci95"] = 1.0 + bias_per_dt * dt, ci
        rows.append(r)
    return rows


def test_reference_is_the_intercept_of_the_fixed_step_line():
    rows = _rows(1e5) + _rows(-5e4, scheme="trapezoid")
    v, h = ls.reference(rows, "speed", 3e-7)
    assert v == pytest.approx(1.0, abs=1e-9) and 0 < h < 0.01


def test_largest_agreeing_step_is_where_the_bias_leaves_the_band():
    rows = _rows(1e5)  # bias 0.03 at 3e-7, 0.1 at 1e-6; bands about 0.01 x 1.31
    ls.agreement(rows, 1e-7)
    best = ls.largest_agreeing(rows, "euler")
    assert best["dt_max_tau"] == pytest.approx(1e-7)
    assert [r["agrees"] for r in rows] == [True, True, True, False, False]


def test_a_statistic_no_run_resolves_is_not_judged():
    rows = _rows(0.0)
    for r in rows:
        r["trapping"], r["trapping_ci95"] = 0.0, 0.0
    refs = ls.agreement(rows, 1e-7)
    assert refs["trapping"] == (0.0, 0.0) and all(r["agrees"] for r in rows)


def test_window_d_max_recovers_a_known_diffusivity():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 61)
    steps = rng.normal(size=(4000, 60, 2)) * np.sqrt(2 * np.diff(t))[None, :, None]
    steps[..., 0] *= math.sqrt(3.0)   # D = 3 along x, 1 along y
    com = np.concatenate([np.zeros((4000, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    d, h = ls.window_d_max(com, t, boot=200)
    assert abs(d - 3.0) < 2 * h and h < 0.3
