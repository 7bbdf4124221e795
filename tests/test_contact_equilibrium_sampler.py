"""The exact rejection sampler of :mod:`validation.contact_equilibrium` (fast; no simulation)."""
from __future__ import annotations

import math

import numpy as np

from flow.shapes import make_shape
from validation.contact_equilibrium import _free_chain, _node_gaps, _restricted_draws

CIRCLE = make_shape("circle", diameter=1.0)
SPACING = 1.2


def _brute_gaps(x: np.ndarray) -> np.ndarray:
    """Gaps of nodes ``x (..., 2)`` to the nearest of the pillars of the 7 x 7 block of lattice
    sites around each node (no folding; closed form of the unit-diameter circle)."""
    site = np.round(x / SPACING)
    best = np.full(x.shape[:-1], np.inf)
    for i in range(-3, 4):
        for j in range(-3, 4):
            c = (site + np.array([i, j])) * SPACING
            best = np.minimum(best, np.linalg.norm(x - c, axis=-1) - 0.5)
    return best


def _angles(x: np.ndarray) -> np.ndarray:
    d = np.diff(x, axis=1)
    return np.arctan2(d[..., 1], d[..., 0])


def test_free_chain_increments_match_gibbs_variance():
    """Without pillars: angle increments ``N(0, ds / l_p)``, independent, ``theta_0`` uniform.
    (Segment lengths and the centre of mass are set by construction, so not asserted.)"""
    nodes, ell, lp, n = 16, 0.7, 0.7, 40_000
    ds = ell / (nodes - 1)
    x = _free_chain(np.random.default_rng(3), n, nodes, ell, lp, None)
    th = _angles(x)
    dth = np.angle(np.exp(1j * np.diff(th, axis=1)))  # (n, N - 2)
    var = dth.var(axis=0, ddof=1)
    se = (ds / lp) * math.sqrt(2.0 / (n - 1))  # standard error of a Gaussian variance
    assert np.all(np.abs(var - ds / lp) < 5 * se), (var, ds / lp)
    assert np.all(np.abs(dth.mean(axis=0)) < 5 * math.sqrt(ds / lp / n))
    r = np.mean(dth[:, 1:] * dth[:, :-1], axis=0) / (ds / lp)  # lag-1 correlation ~ 0
    assert np.all(np.abs(r) < 5 / math.sqrt(n))
    z0 = np.exp(1j * th[:, 0])  # uniform theta_0: first circular moments vanish
    assert abs(z0.mean()) < 5 / math.sqrt(n) and abs((z0 ** 2).mean()) < 5 / math.sqrt(n)


def test_accepted_draws_are_exactly_the_outside_ones():
    """Every accepted draw has every node outside every pillar (checked against the 49 nearest
    pillar centres, no folding), and no outside draw is discarded."""
    nodes, ell, lp, count = 24, 1.7, 8.5, 50_000
    free = _free_chain(np.random.default_rng(11), count, nodes, ell, lp, SPACING)
    kept = _restricted_draws(np.random.default_rng(11), count, nodes, ell, lp, CIRCLE, SPACING)
    outside = _brute_gaps(free).min(axis=1) > 0.0
    assert kept.shape == (outside.sum(), nodes, 2) and len(kept) > 100
    assert np.array_equal(kept, free[outside])
    assert np.allclose(_node_gaps(free, CIRCLE, SPACING), _brute_gaps(free), atol=1e-12)


def test_acceptance_fraction_long_filament():
    """``L/a = 1.7``, ``l_p/L = 5`` among pillars at ``lambda/a = 1.2``: about 2 % kept
    (physics.md s.4a).

    Range argued, not fitted: the rod is longer than the spacing, so it crosses a throat of
    width ``0.2 a`` between two pillars. A straight rod lying along one of the four channel
    directions, at offset ``y0`` from the channel's centre line and angle ``phi``, clears the
    throats for ``|y0| + (L/2) |phi| < 0.1 a``; with the centre of mass uniform over a cell and
    the angle uniform, that is ``4 * 1.2 * 0.0235 / (1.44 * 2 pi) = 1.2 %``. The channel widens
    between throats and the chain bends, which lets in more (the full free space of a cell is
    45 %, but the rod must also fit in a 0.2 a throat), so the fraction lies between 0.5 % and
    5 % (measured when written: 2.3 % over 9e5 draws).
    """
    count = 200_000
    kept = _restricted_draws(np.random.default_rng(7), count, 24, 1.7, 8.5, CIRCLE, SPACING)
    frac = len(kept) / count
    assert 0.005 < frac < 0.05, frac
