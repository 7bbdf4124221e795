"""<d>(T) between two populations' ensemble-mean paths (physics.md section 5)."""
import numpy as np
import pytest

from transport.observables import Track
from transport.sorting import separation


def _track(t, velocity, members=1, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    com = np.asarray(velocity)[None, None, :] * t[None, :, None] + np.zeros((members, 1, 2))
    if noise:  # Brownian paths about the drift
        steps = rng.normal(0.0, noise * np.sqrt(np.diff(t))[None, :, None], (members, len(t) - 1, 2))
        com = com + np.concatenate([np.zeros((members, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    return Track(t, com + rng.uniform(-5, 5, (members, 1, 2)), np.arange(members))


def test_two_drifts_separate_as_half_their_speed_difference_times_T():
    t = np.linspace(0.0, 10.0, 51)
    s = separation(_track(t, (2.0, 0.0), 3), _track(t, (1.0, 0.5), 3))
    du = np.hypot(1.0, -0.5)
    assert s.distance == pytest.approx(du * s.T, abs=1e-12)
    assert s.mean_distance == pytest.approx(du * s.T / 2, abs=1e-12)


def test_times_are_put_in_one_unit_first():
    """The second run is in a unit 4 times longer (say tau of a longer filament): scaled, the
    drifts compare as in one unit, over the shorter span."""
    t = np.linspace(0.0, 10.0, 101)
    fast = _track(t, (1.0, 0.0))                   # 1 a per unit
    slow = _track(t / 4, (4.0, 0.0))               # the same 1 a per unit, in units 4x longer
    s = separation(fast, slow, scale_a=1.0, scale_b=4.0)
    assert s.T[-1] == pytest.approx(10.0) and np.max(s.mean_distance) < 1e-12
    with pytest.raises(ValueError, match="scale_b must be > 0"):
        separation(fast, slow, scale_b=0.0)


def test_the_interval_covers_the_drift_separation_at_its_level():
    """Over 60 independent pairs of noisy ensembles the 95 % interval of <d>(T_end) covers the
    drift's value |dU| T / 2 about 95 % of the time."""
    t = np.linspace(0.0, 4.0, 41)
    truth = 0.5 * 1.0 * 4.0
    hits = 0
    for k in range(60):
        a = _track(t, (1.0, 0.0), 32, noise=1.0, seed=2 * k)
        b = _track(t, (0.0, 0.0), 32, noise=1.0, seed=2 * k + 1)
        s = separation(a, b, n_times=41, n_boot=300)
        lo, hi = s.ci95[-1]
        hits += lo <= truth <= hi
    assert 0.85 <= hits / 60 <= 0.99, hits  # too narrow or too wide both fail
