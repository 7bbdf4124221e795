"""Pore-scale observables of lattice runs (transport.lattice) on inputs with known answers."""
from __future__ import annotations

import math

import numpy as np
import pytest

from transport.lattice import (axis_angle, conformation_density, folded_density,
                               orientation_psd)


def test_orientation_psd_peaks_at_the_driving_frequency_in_flow_units():
    mu_bar, dt = 8e3, 2.5e-6                     # frames every 0.02 a / u_inf
    t = dt * np.arange(20000)
    f0 = 1.5                                     # u_inf / a
    rng = np.random.default_rng(0)
    phi = 0.3 + 0.1 * np.sin(2 * math.pi * f0 * t * mu_bar + rng.uniform(0, 6, (4, 1)))
    psd = orientation_psd(phi, dt, 0.3, mu_bar)
    assert psd["frequency"][np.argmax(psd["psd"])] == pytest.approx(f0, rel=0.1)
    assert np.all(psd["lo"] <= psd["psd"] + 1e-30) and np.all(psd["psd"] <= psd["hi"] + 1e-30)
    # Parseval: the spectrum integrates to the variance of phi - theta (0.1^2 / 2)
    var = np.trapezoid(psd["psd"], psd["frequency"])
    assert var == pytest.approx(0.005, rel=0.1)


def test_axis_angle_is_continuous_through_the_pi_wrap():
    phi = np.array([1.5, -1.5, 1.45])            # an axis turning through pi/2 = -pi/2
    out = axis_angle(phi, 0.0)
    assert np.all(np.abs(np.diff(out)) < 0.3)
    assert out[1] == pytest.approx(math.pi - 1.5)


def test_folded_density_integrates_to_one_and_folds_cells():
    S = 1.2
    pts = np.array([[0.1, 0.2], [0.1 + 3 * S, 0.2 - 2 * S]])   # the same point, two cells apart
    h = folded_density(pts, S, bins=12)
    assert h.sum() * (S / 12) ** 2 == pytest.approx(1.0)
    assert np.count_nonzero(h) == 1


def test_conformation_density_is_centred():
    x = np.array([[[-0.3, 0.0], [0.0, 0.0], [0.3, 0.0]]]) + 5.0  # a straight rod far away
    h = conformation_density(x, 0.5, bins=10)
    e = np.linspace(-0.5, 0.5, 11)
    iy = np.searchsorted(e, 0.0, side="right") - 1   # the bin [0, 0.1)
    assert h[:, iy].sum() * (1.0 / 10) ** 2 == pytest.approx(1.0)   # all on the line y = 0
