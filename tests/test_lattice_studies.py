"""The lattice studies (transport.studies.lattice, .figures): scenes, run directories, and two
figure studies end to end on a tiny ensemble."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fiber.run import scene_from_dict
from transport.studies import get, studies
from transport.studies import lattice as lat


def test_every_figure_of_the_issue_is_registered():
    names = set(studies())
    assert {"fig4", "fig5", "fig6", "fig7", "fig8", "fig9a", "fig9b", "uncertainty"} <= names


@pytest.mark.parametrize("mu_bar", [120.0, 8e3])
def test_scene_tables_keep_the_strain_per_step_and_the_run_length(mu_bar):
    t = lat.scene_tables(False, mu_bar=mu_bar)
    scene = scene_from_dict(t)
    i = scene.integrator
    assert i.dt * mu_bar == pytest.approx(lat.DT_MU)
    # the run: 700 spacings at the mean interstitial speed u_inf / eps, whole frames
    assert i.t_end == pytest.approx(700 * lat.cell_time(1.2, mu_bar), rel=1e-3)
    assert i.n_steps % i.save_every == 0 and i.shape_every == lat.SHAPE_EVERY * i.save_every
    assert scene.filament.initial == "equilibrium" and scene.ensemble.size == 150
    assert scene.obstacles.rule == "hard"


def test_variants_change_one_thing_each():
    ref = scene_from_dict(lat.scene_tables(True))
    half = scene_from_dict(lat.scene_tables(True, dt_factor=0.5)).integrator
    assert half.dt == ref.integrator.dt / 2 and half.save_every == 2 * ref.integrator.save_every
    assert half.t_end == pytest.approx(ref.integrator.t_end)   # same frame times
    rule = scene_from_dict(lat.scene_tables(True, rule="evans"))
    assert rule.obstacles.rule == "evans" and rule.obstacles.spacing == 1.2
    assert scene_from_dict(lat.scene_tables(True, table_grid=128)).flow.table_grid == 128


@pytest.mark.parametrize("quick", [True, False])
def test_uncertainty_reference_is_the_angle_sweeps_point(quick, tmp_path):
    """The reference of the uncertainty table is the paper's point of the shared angle sweep
    (not a second run of the same scene); every other variant is a run of its own."""
    from transport.studies import figures

    (ref, point), *others = figures._variants(quick)
    assert ref.dir(tmp_path) == figures._theta_group(quick).dir(tmp_path)
    alone = lat.sweep(quick, theta=lat.PAPER_THETA)
    assert ref.sweep.scenes[point].to_toml() == alone.scenes[0].to_toml()
    assert [(t.start, t.stop) for t in ref.sweep.chunks(point)] == \
        [(t.start, t.stop) for t in alone.chunks(0)]
    dirs = {g.dir(tmp_path) for g, _ in others}
    assert len(dirs) == len(others) and ref.dir(tmp_path) not in dirs


@pytest.mark.parametrize("quick", [True, False])
def test_the_papers_point_is_run_once_for_every_study(quick, tmp_path):
    """Fig 5 (mu_bar = 8e3), Fig 9a (8e3 at lambda/a = 1.2), Fig 7b (L/a = 0.7 at pi/4) and the
    uncertainty reference are points of the angle sweep; every other point has its own sweep."""
    from transport.studies import figures

    theta = figures._theta_group(quick).dir(tmp_path)
    refs = {"fig5": figures._mu_points(quick), "fig9a": figures._fig9a_points(quick),
            "fig7b": figures._length_points(quick), "uncertainty": figures._variants(quick)}
    shared = {name: [(i, g.sweep.scenes[i].flow.theta) for g, i in r if g.dir(tmp_path) == theta]
              for name, r in refs.items()}
    assert shared == {"fig5": [(2, lat.PAPER_THETA)], "fig9a": [(2, lat.PAPER_THETA)],
                      "fig7b": [(3, math.pi / 4)], "uncertainty": [(2, lat.PAPER_THETA)]}
    # the same scene is one directory whichever study names it (fig5 and fig9a share
    # mu_bar = 2e3 at lambda/a = 1.2); different scenes are different directories
    dirs: dict = {}
    for r in refs.values():
        for g, i in r:
            dirs.setdefault(g.dir(tmp_path), set()).add(g.sweep.scenes[i].to_toml())
    assert all(len(scenes) == 1 for d, scenes in dirs.items() if d != theta)
    tomls = [next(iter(v)) for d, v in dirs.items() if d != theta]
    assert len(tomls) == len(set(tomls))
    (fig9a_2e3,) = [g.dir(tmp_path) for g, i in refs["fig9a"]
                    if (g.sweep.scenes[i].flow.mu_bar, g.sweep.scenes[i].flow.spacing) == (2e3, 1.2)]
    assert figures._mu_points(quick)[1][0].dir(tmp_path) == fig9a_2e3
    for g, i in refs["fig9a"]:
        assert g.sweep.scenes[i].flow.spacing in figures.FIG9A_SPACINGS


def test_passage_frequency_follows_the_lattice_direction():
    """Along x the period is the spacing, along the diagonal sqrt(2) spacing (the sharp peak of
    Fig 7a at pi/4 sits there, not at |U|/lambda); between lattice directions there is none."""
    from transport.studies.figures import passage_frequency

    assert passage_frequency((2.4, 0.0), 1.2) == pytest.approx(2.0)
    assert passage_frequency((0.0, -2.4), 1.2) == pytest.approx(2.0)
    assert passage_frequency((2.0, 2.0), 1.2) == pytest.approx(2.0 / 1.2)
    assert passage_frequency((math.cos(0.47), math.sin(0.47)), 1.0) == pytest.approx(
        1 / math.sqrt(5))                           # (2, 1) is 26.6 deg, within 1 of 26.9
    assert passage_frequency((math.cos(0.38), math.sin(0.38)), 1.2) is None  # 21.8 deg
    assert passage_frequency((0.0, 0.0), 1.2) is None


def test_run_directories_are_named_by_content(tmp_path):
    a, b = lat.theta_sweep(True), lat.theta_sweep(True)
    assert lat.sweep_dir(tmp_path, a, "theta") == lat.sweep_dir(tmp_path, b, "theta")
    other = lat.sweep(True, {"flow.theta": (0.0,)})
    assert lat.sweep_dir(tmp_path, other, "theta") != lat.sweep_dir(tmp_path, a, "theta")


def test_porosity_is_the_papers():
    assert lat.porosity(1.2) == pytest.approx(0.4546, abs=1e-4)   # "eps = 0.45"


@pytest.fixture
def tiny(monkeypatch):
    """Two filaments over a few cells at two angles: the studies end to end in seconds."""
    monkeypatch.setitem(lat.SETTINGS, True, {"members": 2, "cells": 6, "members_per_task": 2,
                                             "min_start_cells": 0.2})
    monkeypatch.setattr(lat, "THETAS", (0.0, math.pi / 6))


def test_fig8_and_fig9b_end_to_end(tiny, tmp_path):
    from transport.modes import MODES

    runs = tmp_path / "runs"
    s9 = get("fig9b").run(tmp_path / "fig9b", True, 0, None, False, runs=runs)
    s8 = get("fig8").run(tmp_path / "fig8", True, 0, None, False, runs=runs)
    # fig8 reuses fig9b's angle sweep: one run directory
    assert len([d for d in runs.iterdir() if d.name.startswith("theta-")]) == 1
    for s, d in ((s9, "fig9b"), (s8, "fig8")):
        for f in s["figures"]:
            assert (tmp_path / d / f).stat().st_size > 0
        assert (tmp_path / d / s["data"]).exists()
        json.dumps(s)  # JSON-ready
    assert [p["theta"] for p in s9["points"]] == [0.0, pytest.approx(math.pi / 6)]
    for p in s9["points"]:
        for key in ("theta", "mu_bar", "spacing", "d_max", "d_max_ci95", "mean_velocity"):
            assert key in p
        assert p["members"] == 2 and np.isfinite(p["mean_velocity"]).all()
        assert p["mean_velocity"][0] > 0.5          # carried downstream (units of u_inf)
        fr = [p["modes"][m]["fraction"] for m in MODES]
        if p["modes"]["encounters"]["count"]:
            assert sum(fr) == pytest.approx(1.0)
