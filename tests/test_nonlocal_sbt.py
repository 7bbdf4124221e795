"""fiber.nonlocal_sbt: the non-local slender-body operator's discretisations (the validation
``nonlocal`` checks them against the Legendre identity, the beam and slender-body theory)."""
import math

import numpy as np
import pytest
from numpy.polynomial import legendre as leg

from fiber import nonlocal_sbt as nl


def _arc(n, radius=1.0, angle=math.pi):
    phi = np.linspace(0.0, angle, n)
    return radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)


def test_collocation_is_exact_below_its_node_count():
    x, L = nl.finite_part_collocation(10)
    for n in range(10):
        P = leg.legval(x, [0] * n + [1])
        assert np.abs(L @ P + 2 * nl.harmonic(n) * P).max() < 1e-12
    with pytest.raises(ValueError, match="m must be an integer"):
        nl.finite_part_collocation(1)


def test_the_chain_operator_is_symmetric_and_follows_the_chain():
    """Symmetric; moving or turning the chain moves or turns the operator (it depends on the
    geometry only); on a straight chain it annihilates constants (L[1] = 0) and the normal
    and tangential parts are L and 2 L."""
    x = _arc(12, 0.8, 2.0)
    G = nl.chain_operator(x)
    assert np.abs(G - G.T).max() == 0.0
    a = 0.7
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    G2 = nl.chain_operator(x @ rot.T + [3.0, -1.0])
    big = np.kron(np.eye(len(x)), rot)
    assert np.abs(G2 - big @ G @ big.T).max() < 1e-12 * np.abs(G).max()
    s = np.stack([np.linspace(0, 1, 9), np.zeros(9)], axis=1)
    Gs = nl.chain_operator(s)
    assert np.abs(Gs @ np.tile([1.0, 0.0], 9)).max() < 1e-12
    assert np.abs(Gs[0::2, 0::2] - 2 * Gs[1::2, 1::2]).max() < 1e-12
    assert np.abs(Gs[0::2, 1::2]).max() == 0.0
    with pytest.raises(ValueError, match="x must be"):
        nl.chain_operator(np.zeros((2, 2)))


def test_the_chain_operator_converges_on_a_curved_filament():
    """<u, K u> for a uniform force across a semicircle, as the chain refines: the differences
    fall at second order (the polyline approximates the arc at O(h^2))."""
    vals = []
    for n in (17, 33, 65, 129):
        x = _arc(n)
        t = nl.node_tangents(x)
        u = np.stack([-t[:, 1], t[:, 0]], axis=1).ravel()     # unit normal force density
        vals.append(u @ nl.chain_operator(x) @ u)
    d = np.abs(np.diff(vals))
    order = np.log2(d[:-1] / d[1:])
    assert np.all(order > 1.7), (vals, order)


def test_the_mobility_is_the_local_model_plus_the_nonlocal_part_and_refuses_a_bad_one():
    from fiber.reference import _matrices

    n, ell, c = 9, 0.7, 8.2103
    x = np.stack([np.linspace(0, ell, n), np.zeros(n)], axis=1)
    _, K, _, _, _ = _matrices(np.zeros(n - 1), ell, ell / (n - 1), c)
    local = nl.chain_mobility(x, ell, c, nonlocal_=False)
    assert np.abs(np.linalg.inv(local) - K).max() < 1e-9 * np.abs(K).max()
    full = nl.chain_mobility(x, ell, c)
    assert np.linalg.eigvalsh(full).min() > 0
    with pytest.raises(ValueError, match=r"not positive definite at nodes = 33, c = 1.5"):
        nl.chain_mobility(np.stack([np.linspace(0, 1, 33), np.zeros(33)], axis=1), 1.0, 1.5)
    with pytest.raises(ValueError, match="c must be > 0"):
        nl.chain_mobility(x, ell, -1.0)


def test_spectral_rates_without_the_nonlocal_term_are_the_free_beams():
    c = 4.0
    from fiber.geometry import beam_beta

    rates = nl.spectral_relaxation_rates(c, 2, 24, nonlocal_=False)
    assert rates == pytest.approx([(1 + 2 / c) * beam_beta(k) ** 4 for k in (1, 2)], rel=1e-9)
    slower = nl.spectral_relaxation_rates(c, 2, 24)
    assert np.all(slower < rates)                  # the non-local term slows relaxation
    with pytest.raises(ValueError, match="c must be > 0"):
        nl.spectral_relaxation_rates(0.0)
