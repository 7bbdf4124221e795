"""Buckling with the suite's integrator: the driver's measures and short runs against theory."""
import math

import numpy as np
import pytest

from fiber import bent_state
from fiber.buckling import (
    DEFAULT_C,
    SHEAR,
    ExtensionStability,
    frozen_threshold,
    shear_quasi_static_gain,
)
from fiber.buckling_sim import (
    SimSettings,
    bending_energy,
    extension_growth_rate,
    flow_scene,
    mode1_amplitude,
    noisy_shear_flips,
    shear_flip,
)

COARSE = SimSettings(nodes=32, dt_strain=1e-3, t_strain=2.5)


@pytest.fixture(scope="module")
def solver():
    return ExtensionStability(DEFAULT_C)


def test_bending_energy_of_a_circular_arc():
    """Angles kappa s_j: E = sum (kappa ds)^2 / (2 ds) = kappa^2 (L - ds) / 2 exactly."""
    ns, kappa = 40, 0.3
    q = np.concatenate([[0.0, 0.0], kappa * (np.arange(ns) + 0.5) / ns])
    assert bending_energy(q[None])[0] == pytest.approx(kappa**2 * (1 - 1 / ns) / 2, rel=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1.0, math.pi / 2])
def test_mode1_amplitude_ignores_rigid_motion_and_is_linear(angle):
    q = np.stack([bent_state(33, 1.0, angle, 1, a, (0.3, -2.0)) for a in (1e-6, 2e-6, 0.0)])
    amp = mode1_amplitude(q)
    assert amp[1] == pytest.approx(2 * amp[0], rel=1e-9)
    assert abs(amp[2]) < 1e-14
    # bent_state puts theta = angle + amplitude W'/2, and the projection is on W' (mean-free)
    assert amp[0] == pytest.approx(0.5e-6, rel=1e-6)


# measured relative errors at COARSE: -1.9 % at 0.6 eta_c (a slow decay), +0.14 % at 2 eta_c
@pytest.mark.parametrize("factor,rel", [(0.6, 0.03), (2.0, 0.005)])
def test_extension_growth_rate_matches_linear_theory(solver, factor, rel):
    eta = factor * solver.threshold(1)
    run = extension_growth_rate(DEFAULT_C, eta, COARSE)
    assert run.rate == pytest.approx(solver.growth_rate(eta), rel=rel)


def test_shear_flip_below_threshold_does_not_grow_and_turns_like_a_rod(solver):
    eta = 0.5 * frozen_threshold(SHEAR, solver)
    run = shear_flip(DEFAULT_C, eta, 0.95 * math.pi, 0.25 * math.pi, COARSE)
    assert run.energy.max() <= run.energy[0] * (1 + 1e-12)
    assert run.orientation[-1] == pytest.approx(0.25 * math.pi, abs=1e-3)


def test_shear_flip_above_threshold_follows_quasi_static_gain(solver):
    eta = 5 * frozen_threshold(SHEAR, solver)
    run = shear_flip(DEFAULT_C, eta, 0.95 * math.pi, 0.25 * math.pi, COARSE)
    gain = math.log(np.abs(run.amplitude).max() / abs(run.amplitude[0]))
    expected, _ = shear_quasi_static_gain(solver, eta, 0.95 * math.pi, points=200)
    assert gain == pytest.approx(expected, rel=0.005)  # measured -0.16 % at COARSE


@pytest.mark.parametrize("factor,positive", [(0.5, False), (0.99, False), (3.0, True)])
def test_quasi_static_gain_sign(solver, factor, positive):
    gain, _ = shear_quasi_static_gain(solver, factor * frozen_threshold(SHEAR, solver),
                                      0.95 * math.pi, points=100)
    assert (gain > 0) == positive


@pytest.mark.parametrize("kwargs,match", [
    ({"nodes": 4}, "nodes"), ({"dt_strain": 0.1}, "dt_strain"),
    ({"fit_from": 5.0}, "fit_from"), ({"amplitude": 0.1}, "amplitude"),
    ({"frames_per_strain": 1}, "frames_per_strain"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimSettings(**kwargs)


@pytest.mark.parametrize("call,match", [
    (lambda: flow_scene("extension", DEFAULT_C, 0.0, 0.0, COARSE), "eta"),
    (lambda: shear_flip(DEFAULT_C, 100.0, 0.3), "angle"),
    (lambda: shear_flip(DEFAULT_C, 100.0, 2.5, 2.0), "end_angle"),
    (lambda: shear_quasi_static_gain(ExtensionStability(), 100.0, 0.3), "angle"),
])
def test_bad_arguments(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_passage_peaks_segments_compressional_quarters():
    from fiber.buckling_sim import _passage_peaks
    turned = np.linspace(0.0, 2.6 * math.pi, 2601)
    amp = np.sin(turned) + 0.1 * turned        # peak inside each compressional quarter
    peaks = _passage_peaks(-turned, amp)
    assert peaks.size == 3                      # third quarter [2 pi, 2.5 pi) completed
    for k, p in enumerate(peaks):
        inside = (turned >= k * math.pi) & (turned < (k + 0.5) * math.pi)
        assert p == pytest.approx(np.abs(amp[inside]).max())


@pytest.mark.parametrize("factor,buckled", [(0.83, False), (8.3, True)])
def test_noisy_flips_happen_and_buckle_only_above_threshold(solver, factor, buckled):
    """Thermal filaments (l_p/L = 20) in shear over 200 strain units flip (measured: 13 and 8
    flips in 2 members); below eta_c no flip buckles, above it every one does (measured
    peak mode-1 amplitudes 0.02-0.04 below, 0.15-0.19 above)."""
    eta = factor * frozen_threshold(SHEAR, solver)
    out = noisy_shear_flips(DEFAULT_C, eta, members=2, t_strain=200.0, nodes=16)
    assert out.n_flips >= 4
    assert np.all(out.peak_amplitude > 0)       # thermal bending is never exactly zero
    assert out.fraction_buckled == (1.0 if buckled else 0.0)


@pytest.mark.parametrize("kwargs,match", [({"lp_over_L": math.inf}, "lp_over_L"),
                                          ({"members": 0}, "members")])
def test_noisy_flips_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        noisy_shear_flips(DEFAULT_C, 100.0, **kwargs)
