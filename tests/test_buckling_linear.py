"""Linear buckling of a free filament in planar strain: Legendre-Galerkin vs literature and BVP."""
import math

import numpy as np
import pytest

from fiber.buckling import (
    DEFAULT_C,
    SHEAR,
    ExtensionStability,
    coefficients,
    compressional_strain,
    frozen_threshold,
    shear_gain_bound,
    shear_quasi_static_gain,
)
from fiber.buckling_bvp import bvp_growth_rate, bvp_threshold

#: Leading-order thresholds, Young & Shelley 2007 / Guglielmini et al. 2012 (references.md 5).
LITERATURE = {1: 153.2, 2: 774.4, 3: 1930.7}
#: Free-free beam roots beta_n L (references.md 4).
BEAM = {1: 4.730041, 2: 7.853205, 3: 10.995608}


@pytest.fixture(scope="module")
def leading():
    return ExtensionStability(math.inf)


@pytest.mark.parametrize("mode", [1, 2, 3])
def test_leading_order_thresholds_match_literature(leading, mode):
    assert round(leading.threshold(mode), 1) == LITERATURE[mode]


@pytest.mark.parametrize("c", [math.inf, DEFAULT_C, 3.0])
@pytest.mark.parametrize("parity", [0, 1])
def test_rigid_modes_are_exact_and_excluded(c, parity):
    """h = 1 (rate 1) and h = s (rate 2) are found and removed; bending rates do not depend on it.
    One case per parity block (modes 1 and 3 share the even block)."""
    solver = ExtensionStability(c, 12)
    vals, vecs = solver.spectrum(300.0, parity)
    assert np.max(np.abs(vecs[0])) < 1 - 1e-6       # no remaining eigenvector along P_0 / P_1
    assert np.min(np.abs(vals - (1 + parity))) > 1e-6


def _decay_per_mode(errors, ns):
    """Observed -log10(error) gained per added Legendre polynomial (slope of a fit)."""
    return -np.polyfit(ns, np.log10(errors), 1)[0]


@pytest.mark.parametrize("c", [math.inf, DEFAULT_C])
@pytest.mark.parametrize("mode", [1, 2])
def test_spectral_convergence_in_number_of_modes(c, mode):
    eta = 500.0
    ref = ExtensionStability(c, 16).growth_rate(eta, mode)
    ns = np.arange(4, 8)
    err = [abs(ExtensionStability(c, int(n)).growth_rate(eta, mode) - ref) / abs(ref) for n in ns]
    assert err[-1] < 1e-8
    assert _decay_per_mode(err, ns) > 1.0      # at least a decade per added mode (exponential)


@pytest.mark.parametrize("c", [math.inf, DEFAULT_C, 3.0])
@pytest.mark.parametrize("mode", [1, 2, 3])
def test_weak_flow_limit_is_free_beam_relaxation(c, mode):
    """eta -> 0: rate * eta -> -(1 + 2/c) beta_n^4, the decay rate in units of tau (physics.md 3)."""
    eta = 1e-3
    rate_tau = ExtensionStability(c, 16).growth_rate(eta, mode) * eta
    expected = -coefficients(c)[2] * BEAM[mode] ** 4
    assert rate_tau == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize("c", [DEFAULT_C, 3.0, 50.0])
@pytest.mark.parametrize("mode", [1, 2, 3])
def test_threshold_agrees_with_bvp(c, mode):
    assert ExtensionStability(c).threshold(mode) == pytest.approx(bvp_threshold(c, mode), rel=1e-8)


@pytest.mark.parametrize("factor", [0.5, 2.0, 4.0])
@pytest.mark.parametrize("mode", [1, 2])
def test_growth_rate_agrees_with_bvp(factor, mode):
    solver = ExtensionStability(DEFAULT_C)
    eta = factor * solver.threshold(1)
    assert solver.growth_rate(eta, mode) == pytest.approx(
        bvp_growth_rate(DEFAULT_C, eta, mode), rel=1e-7, abs=1e-8)


def test_finite_c_approaches_leading_order_as_one_over_c(leading):
    cs = np.array([1e2, 1e3, 1e4])
    gap = [ExtensionStability(c).threshold(1) - leading.threshold(1) for c in cs]
    order = -np.polyfit(np.log(cs), np.log(np.abs(gap)), 1)[0]
    assert order == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("mode,sign_changes", [(1, 0), (2, 1), (3, 2)])
def test_mode_shapes_are_c_s_w(leading, mode, sign_changes):
    """Curvature h'' of mode 1 keeps one sign (C), mode 2 changes once (S), mode 3 twice (W)."""
    eta = leading.threshold(mode)
    s = np.linspace(-0.45, 0.45, 400)
    _, h = leading.shape(eta, mode, s)
    _, curv = leading.shape(eta, mode, s, derivative=2)
    assert np.count_nonzero(np.diff(np.sign(curv))) == sign_changes
    assert np.allclose(h, (-1) ** (mode + 1) * h[::-1], atol=1e-10)


def test_shear_compressional_axis():
    rate, axis = compressional_strain(SHEAR)
    assert rate == pytest.approx(0.5)
    assert abs(axis @ np.array([1.0, -1.0])) / math.sqrt(2) == pytest.approx(1.0)


def test_shear_leading_order_threshold_matches_literature(leading):
    """Becker & Shelley 2001 (references.md s.5): the quasi-static shear threshold of the C
    mode at leading order. (Modes 2, 3 would only repeat the extension values times 2: the
    frozen threshold is the extension one over the axis strain rate 1/2 by definition.)"""
    assert round(frozen_threshold(SHEAR, leading), 1) == 306.4


@pytest.mark.parametrize("kwargs,match", [
    ({"c": 0.0}, "c must be"), ({"c": -2.0}, "c must be"),
    ({"n_modes": 2}, "n_modes"), ({"n_modes": 200}, "n_modes"),
])
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ExtensionStability(**kwargs)


@pytest.mark.parametrize("call,match", [
    (lambda s: s.growth_rate(-1.0), "eta"),
    (lambda s: s.growth_rate(100.0, 0), "mode"),
    (lambda s: s.spectrum(100.0, 2), "parity"),
    (lambda s: s.threshold(1, eta_hi=20.0), "no threshold"),
])
def test_bad_arguments(leading, call, match):
    with pytest.raises(ValueError, match=match):
        call(leading)


def test_rotation_has_no_compressional_axis():
    with pytest.raises(ValueError, match="compressional"):
        compressional_strain(np.array([[0.0, 1.0], [-1.0, 0.0]]))


def test_shear_gain_bound_is_the_maximum_over_start_angles():
    """At 2 eta_c the growth starts where u / (1 + u^2) = 1/4, u = 2 + sqrt(3) = cot 15 deg; no
    start angle on a fine scan gains more than the bound's; below threshold nothing grows."""
    solver = ExtensionStability(DEFAULT_C)
    eta_c = frozen_threshold(SHEAR, solver)
    gain, angle = shear_gain_bound(solver, 2 * eta_c)
    assert angle == pytest.approx(math.radians(165.0), abs=1e-12)
    for f in (2.0, 5.0):
        gain, angle = shear_gain_bound(solver, f * eta_c)
        scan = [shear_quasi_static_gain(solver, f * eta_c, a)[0]
                for a in np.linspace(0.55 * math.pi, 0.995 * math.pi, 60)]
        assert gain > 0 and max(scan) <= gain + 1e-6
    assert shear_gain_bound(solver, 0.99 * eta_c)[0] == 0.0
