"""<d>(T) between two populations' ensemble-mean paths (physics.md section 5)."""
import numpy as np
import pytest

from transport.observables import Track
from transport.sorting import asymptotic_resolution, resolution, separation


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


def test_resolution_of_two_drifting_bands_follows_dU_T_over_the_widths():
    """Two populations drifting 1 a apart per unit time, each spreading with D = 1/2 (noise
    amplitude 1): R(T) = T / (2 sqrt(T)) = sqrt(T) / 2, measured within its interval, and the
    asymptotic formula gives exactly that."""
    t = np.linspace(0.0, 16.0, 81)
    a = _track(t, (1.0, 0.0), 400, noise=1.0, seed=3)
    b = _track(t, (0.0, 0.0), 400, noise=1.0, seed=4)
    r = resolution(a, b, n_times=81, n_boot=300)
    assert r.direction == pytest.approx([-1.0, 0.0], abs=0.05)
    truth = np.sqrt(r.T) / 2
    late = r.T > 4
    # 3 standard errors of the separation of the means, sqrt(2 T / M) over dU T (the spread's
    # own error, sqrt(1 / 2M) relative, is smaller)
    tol = 3 * np.sqrt(2 / (400 * r.T[late]))
    assert np.all(np.abs(r.R[late] / truth[late] - 1) < tol)
    lo, hi = r.ci95[-1]
    assert lo <= truth[-1] <= hi and hi - lo < 0.3 * truth[-1]
    R, half = asymptotic_resolution(1.0, 0.0, 0.5, 0.0, 0.5, 0.0, r.T)
    assert R == pytest.approx(truth, rel=1e-12) and np.all(half == 0)
    # read along a given direction at 60 degrees from the drift: half the separation
    tilted = resolution(a, b, n_times=81, n_boot=0, direction=(0.5, np.sqrt(3) / 2))
    assert tilted.direction == pytest.approx([0.5, np.sqrt(3) / 2])
    assert np.all(np.abs(tilted.R[late] / (truth[late] / 2) - 1) < 2 * tol)  # dU T halved


def test_resolution_of_unequal_bands_and_its_error():
    """R = dU T / (sqrt(2 D_a T) + sqrt(2 D_b T)); the half-width propagates the standard
    errors (checked against a sampled spread of R)."""
    T = np.array([100.0])
    R, half = asymptotic_resolution(0.3, 0.01, 0.5, 0.05, 2.0, 0.1, T)
    assert R[0] == pytest.approx(0.3 * 100 / (np.sqrt(100.0) + np.sqrt(400.0)))
    rng = np.random.default_rng(5)
    du, da, db = rng.normal(0.3, 0.01, 200_000), rng.normal(0.5, 0.05, 200_000), \
        rng.normal(2.0, 0.1, 200_000)
    sampled = du * 100 / (np.sqrt(200 * da) + np.sqrt(200 * db))
    assert half[0] == pytest.approx(1.96 * sampled.std(), rel=0.03)
    with pytest.raises(ValueError, match="d_b must be > 0"):
        asymptotic_resolution(0.3, 0.01, 0.5, 0.05, 0.0, 0.1, T)


def test_resolution_needs_a_spread_and_a_direction():
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ValueError, match="population a needs >= 2 members"):
        resolution(_track(t, (1.0, 0.0), 1), _track(t, (0.0, 0.0), 3))
    with pytest.raises(ValueError, match="same mean position"):
        resolution(_track(t, (1.0, 0.0), 3), _track(t, (1.0, 0.0), 3))
    with pytest.raises(ValueError, match="direction must be a non-zero"):
        resolution(_track(t, (1.0, 0.0), 3), _track(t, (0.0, 0.0), 3), direction=(0, 0))
