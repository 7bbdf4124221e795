"""The contact rule of physics.md section 4 and the penetration test, kernels vs references."""
import math

import numpy as np
import pytest

from fiber.contact import evans as ck
from fiber.contact.params import ObstacleLattice, ObstacleParams
from flow import obstacle_kernels as ok

EPS = 0.005


def _case(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    F = rng.normal(0, 1, (n, 2))
    angle = rng.uniform(0, 2 * math.pi, n)
    p = np.column_stack([np.cos(angle), np.sin(angle)])
    g = np.concatenate([rng.uniform(1e-6, 2 * EPS, n - 3), [EPS, 1e-12, 0.5]])
    return F, g, p


def _parts(F, p):
    fn = np.sum(F * p, axis=1)
    return fn, F - fn[:, None] * p


@pytest.mark.parametrize("m", [4.0, 2.0, 1.5])
def test_kernel_agrees_with_reference(m):
    F, g, p = _case()
    out, ref = np.empty_like(F), np.empty_like(F)
    ck.apply_contact(F, g, p, EPS, m, out)
    ck.apply_contact_reference(F, g, p, EPS, m, ref)
    assert np.allclose(out, ref, rtol=1e-14, atol=1e-14 * np.abs(ref).max())


def test_properties():
    """Tangential part kept; outward F_n kept; inward F_n reversed, magnified by
    ``(eps/g)^m - 1``; nothing changes at ``g >= eps_c``."""
    F, g, p = _case(seed=1)
    out = np.empty_like(F)
    ck.apply_contact(F, g, p, EPS, 4.0, out)
    fn, ft = _parts(F, p)
    gn, gt = _parts(out, p)
    # the rounding of a huge reversed normal part (g -> 0) is the only tangential change
    assert np.all(np.hypot(*(gt - ft).T) <= 1e-14 + 1e-15 * np.abs(gn))
    near = g < EPS
    outward = fn >= 0
    assert np.array_equal(gn[outward], fn[outward])
    assert np.array_equal(out[~near], F[~near])
    inward = near & ~outward
    assert np.all(gn[inward] >= 0)
    assert np.allclose(gn[inward], ((EPS / g[inward]) ** 4 - 1) * -fn[inward], rtol=1e-12)


def test_reversal_grows_without_bound():
    F = np.array([[0.3, -1.0]])  # inward against the normal (0, 1), tangential part 0.3
    p = np.array([[0.0, 1.0]])
    out = np.empty_like(F)
    normal = []
    for g in np.geomspace(0.99 * EPS, 1e-6 * EPS, 13):
        ck.apply_contact(F, np.array([g]), p, EPS, 4.0, out)
        assert out[0, 0] == 0.3
        normal.append(out[0, 1])
    assert np.all(np.diff(normal) > 0) and normal[-1] > 1e20


def test_in_place_and_inside_pillar_raises():
    F, g, p = _case(seed=2)
    expect = np.empty_like(F)
    ck.apply_contact(F, g, p, EPS, 4.0, expect)
    ck.apply_contact(F, g, p, EPS, 4.0, F)  # out may alias F
    assert np.array_equal(F, expect)
    for bad in (0.0, -1e-3):
        with pytest.raises(ValueError, match="g <= 0"):
            ck.apply_contact(F[:1], np.array([bad]), p[:1], EPS, 4.0, np.empty((1, 2)))
        with pytest.raises(ValueError, match="g <= 0"):
            ck.apply_contact_reference(F[:1], np.array([bad]), p[:1], EPS, 4.0, np.empty((1, 2)))


@pytest.mark.parametrize("shape, params", [("circle", {}), ("ellipse", {}),
                                           ("rounded_square", {}), ("polygon", {})])
def test_penetrates_and_min_gap_agree_with_reference(shape, params):
    """Per member: the smallest gap over its nodes and whether any node has ``g <= 0``."""
    lat = ObstacleLattice(ObstacleParams(shape=shape, shape_params=params, spacing=1.5), 1.0)
    kind, data, spacing, reach = lat.kernel_args
    ref_fn = ok.SHAPE_REFERENCES[kind]
    rng = np.random.default_rng(5)
    x = rng.uniform(-4, 4, (64, 30, 2))
    x[0] = rng.uniform(0.8, 0.9, (30, 2))  # all nodes between pillars: never inside
    got, ref = np.empty(64), np.empty(64)
    ck.member_min_gap(kind, data, spacing, reach, x, got)
    ck.member_min_gap_reference(ref_fn, data, spacing, reach, x, ref)
    assert np.allclose(got, ref, atol=1e-13)
    pen, pen_ref = np.empty(64, dtype=bool), np.empty(64, dtype=bool)
    ck.penetrates(kind, data, spacing, reach, x, pen)
    ck.penetrates_reference(ref_fn, data, spacing, reach, x, pen_ref)
    assert np.array_equal(pen, pen_ref) and np.array_equal(pen, lat.penetrates(x))
    assert not pen[0] and pen.sum() > 10


def test_node_on_surface_counts_as_penetrating():
    lat = ObstacleLattice(ObstacleParams(spacing=math.inf), 1.0)
    x = np.array([[[0.5, 0.0], [2.0, 0.0]], [[0.5 + 1e-12, 0.0], [2.0, 0.0]]])
    assert lat.penetrates(x).tolist() == [True, False]


def test_contact_velocity_is_gap_then_rule():
    lat = ObstacleLattice(ObstacleParams(spacing=1.2, eps_c=0.005), 1.7)
    rng = np.random.default_rng(6)
    angle = rng.uniform(0, 2 * math.pi, 500)
    r = 0.5 + rng.uniform(1e-5, 2 * lat.eps_c, 500)
    x = np.column_stack([r * np.cos(angle), r * np.sin(angle)])
    x += 1.2 * rng.integers(-3, 4, (500, 2))
    F = rng.normal(0, 1, (500, 2))
    g, n = lat.gaps(x)
    expect = np.empty_like(F)
    ck.apply_contact_reference(F, g, n, lat.eps_c, 4.0, expect)
    assert np.allclose(lat.contact(x, F), expect, rtol=1e-13, atol=1e-13)
    assert np.allclose(g, r - 0.5, atol=1e-13)


def test_max_push_agrees_with_reference():
    rng = np.random.default_rng(7)
    F, Fc = rng.normal(size=(9, 13, 2)), rng.normal(size=(9, 13, 2))
    got, ref = np.empty(9), np.empty(9)
    ck.member_max_push(F, Fc, got)
    ck.member_max_push_reference(F, Fc, ref)
    assert np.allclose(got, ref, rtol=1e-15)
    assert np.allclose(got, np.linalg.norm(Fc - F, axis=2).max(axis=1), rtol=1e-15)


def test_next_dt_rule():
    assert ck.next_dt(1e-3, True, 1e-3, 0.5, 1.25) == 5e-4
    assert ck.next_dt(5e-4, False, 1e-3, 0.5, 1.25) == 6.25e-4
    assert ck.next_dt(9e-4, False, 1e-3, 0.5, 1.25) == 1e-3
