"""Robustness sweep of the hard contact (validation.contact_robustness): random lattice scenes
complete and never let a node in; the quick subset here, all 200 scenes marked slow."""
from __future__ import annotations

import pytest

from validation.contact_robustness import QUICK_GEOMETRIES, random_scene, run_sweep


def _assert_all_hold(rows):
    bad = [r for r in rows if not r["completed"] or r["penetrating"] or r["unchecked"]
           or not r["min_gap"] > 0]
    assert not bad, bad
    assert min(r["min_dt_ratio"] for r in rows) >= 0.01
    # among polygons (corners) no accepted state has a segment across a pillar
    polygons = [r for r in rows if r["shape"] in ("regular_polygon", "polygon")]
    assert all(r["segment_depth"] == 0.0 for r in polygons), polygons


def test_random_scenes_are_reproducible_and_in_range():
    a, b = random_scene(3), random_scene(3)
    assert a == b and random_scene(4) != a
    for k in range(50):
        s = random_scene(k)
        assert 0.5 <= s.filament.L_over_a <= 3 and 1e2 <= s.flow.mu_bar <= 1e5
        assert 0.5 <= s.filament.lp_over_L <= 50 and 1.15 <= s.flow.spacing <= 2


def test_quick_subset_completes_without_penetration():
    rows = run_sweep(12, QUICK_GEOMETRIES)
    assert {r["shape"] for r in rows} == {g[0]["shape"] for g in QUICK_GEOMETRIES}
    assert any(r["shape"] == "regular_polygon" and r["active_steps"] for r in rows)
    _assert_all_hold(rows)


@pytest.mark.slow
def test_full_sweep_completes_without_penetration():
    _assert_all_hold(run_sweep(200))
