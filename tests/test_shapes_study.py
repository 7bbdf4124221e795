"""The shapes study (transport.studies.shapes): equal area and porosity, the triangle's
packing limit, and the study end to end on a tiny ensemble."""
from __future__ import annotations

import json
import math

import pytest
import xarray as xr

from flow.lattice import Lattice
from flow.shapes import RegularPolygon
from transport.studies import get, studies
from transport.studies import lattice as lat
from transport.studies import shapes as sh
from validation.shapes import lattice_of


def test_shapes_study_is_registered_with_its_scenes():
    assert "shapes" in studies()
    scenes = get("shapes").scenes(True)
    assert len(scenes) == len(sh.shape_cases()) * len(sh.RUNS)
    runs = {(s.filament.L_over_a, s.flow.mu_bar) for s in scenes}
    assert runs == {(0.7, 8e3), (0.7, 120.0), (1.7, 4e3)}
    for s in scenes:
        assert s.flow.theta == pytest.approx(math.pi / 6) and s.obstacles.rule == "hard"
        assert s.obstacles.spacing == s.flow.spacing


@pytest.mark.parametrize("name", list(sh.shape_cases()))
def test_every_pillar_has_the_circles_area_and_the_stated_porosity(name):
    case = sh.shape_cases()[name]
    lattice = lattice_of({**case["obstacles"], "spacing": case["spacing"]})
    assert lattice.shape.area() == pytest.approx(math.pi / 4, rel=1e-12)
    assert lattice.porosity == pytest.approx(case["eps"], rel=1e-12)
    assert lattice.porosity == pytest.approx(lat.porosity(case["spacing"]), rel=1e-12)
    assert lattice.min_gap > 0.04


def test_the_triangle_cannot_reach_the_studys_porosity():
    """An equilateral triangle fills at most 0.5387 of the plane in a square lattice (turned
    by 15 degrees): the difference body is a regular hexagon; the best square lattice puts two
    of its points at 15 degrees from edge midpoints, S = s sqrt(3) / (2 cos 15 deg)."""
    side = 1.0
    fill = {}
    for deg in (0, 7.5, 15):  # the fill is 60-periodic and even about 15 degrees
        tri = RegularPolygon(3, 2 * side / math.sqrt(3), math.radians(deg))
        fill[deg] = tri.area() / Lattice(3.0, tri).touching_spacing() ** 2
    best = fill[15]
    assert fill[0] < fill[7.5] < best
    exact = (math.sqrt(3) / 4) / (math.sqrt(3) / (2 * math.cos(math.radians(15)))) ** 2
    assert best == pytest.approx(exact, rel=1e-6) and best == pytest.approx(0.5387, abs=1e-4)
    limits = sh.triangle_limits()  # what the study's summary writes, computed
    assert limits["triangle_touching_area_fraction"] == pytest.approx(exact, rel=1e-9)
    assert 1 - best < 1 - limits["triangle_in_cell_area_fraction"] <= sh.TRIANGLE_EPS
    assert 1 - best > sh.EPS  # so the study runs it at TRIANGLE_EPS, where it fits its cell
    tri = sh.shape_cases()["triangle"]
    lattice_of({**tri["obstacles"], "spacing": tri["spacing"]})
    with pytest.raises(ValueError, match="must hold its pillar"):
        lattice_of({**tri["obstacles"], "spacing": sh.spacing_for(0.65)})


def test_shapes_end_to_end(monkeypatch, tmp_path):
    monkeypatch.setitem(lat.SETTINGS, True, {"members": 2, "cells": 4, "members_per_task": 2,
                                             "min_start_cells": 0.2})
    cases = sh.shape_cases()
    monkeypatch.setattr(sh, "shape_cases", lambda: {k: cases[k] for k in ("circle_tri",)})
    s = get("shapes").run(tmp_path / "out", True, 0, None, False, runs=tmp_path / "runs")
    json.dumps(s)
    assert (tmp_path / "out" / "shapes.png").stat().st_size > 0
    assert [r["shape"] for r in s["rows"]] == ["circle_tri"]
    for r in s["rows"]:
        assert math.isfinite(r["U_along"]) and r["U_along"] > 0
        lo, hi = r["d_at_T_end_ci95"]
        assert lo <= r["d_at_T_end"] <= hi
    ds = xr.open_dataset(tmp_path / "out" / "shapes.nc", engine="h5netcdf")
    assert list(ds["shape"].values) == ["circle_tri"]
    assert ds["separation"].shape[0] == 1 and "code_version" in ds.attrs
