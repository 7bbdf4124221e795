"""Toy: a point particle advected by explicit Euler with the contact rule and step rejection.

The point is the controller loop the filament integrator will run (explicit velocity -> contact
rule -> step -> penetration check -> accept/reject), on the smallest possible system.
"""
import math

import numpy as np
import pytest

from fiber.contact import evans as ck
from fiber.contact.params import AdaptiveStep, ObstacleLattice, ObstacleParams

R = 0.5  # pillar radius (units of a)


def _run(velocity, x0, steps=None, T=None, dt_max=1e-3, contact=True, push_limit=None):
    """Explicit Euler of ``dx/dt = velocity(x)`` (with the contact rule) for points ``x0``
    ``(M, 2)`` around one pillar, each with its own step size.

    A trial step is rejected if it penetrates, or (``push_limit``) if the contact correction at
    the trial point exceeds ``push_limit * eps_c / dt``. Runs until every member has ``steps``
    accepted steps or has reached time ``T``. Returns the gaps of all accepted states ``(K, M)``
    (exact circle formula, independent of the kernels), the unwrapped polar angle travelled
    ``(M,)`` and the controller.
    """
    lat = ObstacleLattice(ObstacleParams(spacing=math.inf, eps_c=0.005), 1.0)
    args, eps = lat.kernel_args, lat.eps_c
    x = np.array(x0, dtype=float).reshape(-1, 2)
    M = x.shape[0]
    ctl = AdaptiveStep(dt_max, members=M)
    g, n, pen, push = np.empty(M), np.empty((M, 2)), np.empty(M, dtype=bool), np.empty(M)

    def corrected(x):
        F, out = velocity(x), np.empty_like(x)
        if contact:
            ck.contact_velocity(*args, x, F, eps, 4.0, out, g[:len(x)], n[:len(x)])
        else:
            out[:] = F
        return F, out

    v = corrected(x)[1]
    gaps, angle = [], np.zeros(M)
    def running():
        return (steps is not None and ctl.accepted.min() < steps) or (
            T is not None and ctl.time.min() < T)

    while running():
        trial = x + ctl.dt[:, None] * v
        ck.penetrates(*args, trial[:, None, :], pen)
        v_trial, fine = v.copy(), ~pen  # the rule needs g > 0: evaluate non-penetrating ones
        F, v_trial[fine] = corrected(trial[fine])
        if push_limit is not None:
            ck.member_max_push(F[:, None, :], v_trial[fine][:, None, :], push[:fine.sum()])
            pen[fine] |= ctl.dt[fine] * push[:fine.sum()] > push_limit * eps
        acc = ctl.update(pen)
        cross = x[:, 0] * trial[:, 1] - x[:, 1] * trial[:, 0]
        angle[acc] += np.arctan2(cross, np.sum(x * trial, axis=1))[acc]
        x[acc], v[acc] = trial[acc], v_trial[acc]
        gaps.append(np.where(acc, np.hypot(x[:, 0], x[:, 1]) - R, np.nan))
    return np.array(gaps), angle, ctl


def UNIFORM(x):
    return np.tile([1.0, 0.0], (x.shape[0], 1))


EPS = 0.005  # eps_c in units of a (0.005 L, L = a)
STABLE_DT = 2 * EPS / 4  # explicit stability of the rule at g = eps_c: dt m |F_n| / eps_c < 2


def _starts(M, seed=0):
    """Points on the negative x axis at random gaps in (0.05, 0.15), flow along +x."""
    return np.column_stack([-R - np.random.default_rng(seed).uniform(0.05, 0.15, M), np.zeros(M)])


def _after_arrival(gaps, level):
    """Accepted gaps of each member from its first state below ``level`` on (NaN elsewhere)."""
    arrived = np.cumsum(np.nan_to_num(gaps, nan=np.inf) < level, axis=0) > 0
    return np.where(arrived, gaps, np.nan)


def test_head_on_below_stability_limit():
    """Below the explicit stability limit no trial step penetrates; the normal velocity of the
    rule jumps from ``F_n`` (``g >= eps_c``) to ``0+`` (``g -> eps_c-``), so each point ends in
    a cycle within ``dt_max`` of ``g = eps_c``. 1e5 accepted steps over 20 members."""
    gaps, _, ctl = _run(UNIFORM, _starts(20), steps=5000, dt_max=0.4 * STABLE_DT)
    assert ctl.accepted.sum() >= 100_000 and ctl.rejected.sum() == 0
    assert np.nanmin(gaps) > 0
    held = _after_arrival(gaps, EPS)
    assert np.nanmax(np.abs(held - EPS)) <= 0.4 * STABLE_DT * (1 + 1e-9)


@pytest.mark.parametrize("push_limit", [None, 0.5])
def test_head_on_unstable_dt_never_penetrates(push_limit):
    """At ``dt_max = 4 eps_c`` (8x the stability limit) penetrating trial steps occur and every
    one is rejected: over 1e5 accepted steps no accepted state has ``g <= 0``. The reference
    rule alone then throws points that land deep in the layer far out (``dt (eps_c/g)^m``);
    with the push limit ``(2/m) eps_c`` they stay in the layer, ``0 < g < 2 eps_c``."""
    gaps, _, ctl = _run(UNIFORM, _starts(100), steps=1000, dt_max=4 * EPS, push_limit=push_limit)
    assert ctl.accepted.sum() >= 100_000 and ctl.rejected.sum() > 100
    assert np.nanmin(gaps) > 0 and np.sum(gaps <= 0) == 0
    held = _after_arrival(gaps, 2 * EPS)
    if push_limit is None:
        assert np.nanmax(held) > 10 * EPS
    else:
        assert np.nanmax(held) < 2 * EPS


def _swirl(inflow):
    """Rigid rotation (angular rate 1, tangent to every circle about the pillar) plus an
    inward radial drift ``inflow`` that presses the points onto the pillar."""
    def velocity(x):
        r = np.hypot(x[:, 0], x[:, 1])[:, None]
        return np.column_stack([-x[:, 1], x[:, 0]]) - inflow * x / r
    return velocity


def test_tangential_motion_untouched():
    """Pressed onto the pillar, points still turn at the rotation rate of the flow: the angular
    rate over ``T = 12`` matches the no-contact run (same rotation, no drift, no pillar in the
    way) within 1 %."""
    angles = np.linspace(0, 2 * math.pi, 8, endpoint=False)
    x0 = 0.56 * np.column_stack([np.cos(angles), np.sin(angles)])
    gaps, angle, ctl = _run(_swirl(inflow=2.0), x0, T=12.0)
    _, free_angle, free = _run(_swirl(inflow=0.0), x0, T=12.0, contact=False)
    assert np.allclose(free_angle / free.time, 1.0, rtol=1e-3)
    pressed = gaps[len(gaps) // 2:]
    assert np.nanmin(gaps) > 0 and np.nanmean(pressed < EPS) > 0.25
    assert np.allclose(angle / ctl.time, free_angle / free.time, rtol=0.01)
