"""The bias-sequence estimators (validation.error_model) recover
a planted slope, and the paired estimator is not fooled by an offset common to the steps."""
import math

import numpy as np

from validation.error_model import observed_order, paired_order, paired_slope, slope_through_origin

DTS = np.array([1.0, 2.0, 4.0, 8.0]) * 1e-4


def test_slope_through_origin_recovers_a_first_order_bias():
    rng = np.random.default_rng(1)
    err = np.full(4, 1e-4)
    bias = 3.0 * DTS + err * rng.standard_normal(4)
    k, se = slope_through_origin(DTS, bias, err)
    assert abs(k - 3.0) < 4 * se
    assert se < 0.2
    assert math.isclose(observed_order(DTS, 3.0 * DTS, err), 1.0, rel_tol=1e-9)
    assert math.isnan(observed_order(DTS, np.zeros(4), err))


def test_paired_slope_ignores_an_offset_the_steps_share():
    rng = np.random.default_rng(2)
    seeds = 32
    common = 0.01 * rng.standard_normal(seeds)           # each seed's own offset, at every step
    x = common[None] + 3.0 * DTS[:, None] + 1e-5 * rng.standard_normal((4, seeds))
    k, se = paired_slope(DTS, x)
    assert abs(k - 3.0) < 4 * se and se < 0.05
    # the same numbers through the origin, pooled, mistake the seeds' mean offset for a slope
    pooled, _ = slope_through_origin(DTS, x.mean(axis=1), np.full(4, 1e-5 / math.sqrt(seeds)))
    assert abs(pooled - 3.0) > 10 * se


def test_paired_order_reads_the_order_of_a_power_law():
    seeds = 16
    rng = np.random.default_rng(3)
    for p in (1.0, 2.0):
        x = 50.0 * DTS[:, None] ** p * 1e4 ** (p - 1) + 1e-7 * rng.standard_normal((4, seeds))
        assert abs(paired_order(x) - p) < 0.05
    assert math.isnan(paired_order(1e-7 * rng.standard_normal((4, seeds))))


def test_a_p_value_check_has_a_standard_normal_z_for_a_correct_code():
    from scipy.stats import kstest

    from validation.error_model import p_compare

    rng = np.random.default_rng(4)
    z = [p_compare("x", "q", p, "s", 0.0).params["z"] for p in rng.random(2000)]
    assert kstest(z, "norm").pvalue > 0.01
    assert p_compare("x", "q", 1e-7, "s", 0.0).passed is False
