"""Scenes: TOML round trip, validation of keys and ranges, NetCDF output and resume, CLI."""
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from fiber.output import run_to_file
from fiber.scene import Ensemble, Filament, Flow, Integrator, Scene
from validation.cli import main

STUDIES = sorted((Path(__file__).resolve().parent.parent / "studies").glob("*.toml"))


def test_toml_round_trip(tmp_path):
    s = Scene(Filament(lp_over_L=math.inf, nodes=16, center=(1.0, 2.0)),
              Flow("shear", 100.0), Integrator(dt=2e-5, seed=3), Ensemble(4))
    s.save(tmp_path / "s.toml")
    assert Scene.load(tmp_path / "s.toml") == s
    assert "lp_over_L = inf" in s.to_toml()


@pytest.mark.parametrize("section, key, value, message", [
    ("filament", "nodes", 4, "filament.nodes"),
    ("filament", "lp_over_L", -1.0, "filament.lp_over_L"),
    ("filament", "c", 0.0, "filament.c"),
    ("flow", "kind", "vortex", "flow.kind"),
    ("flow", "mu_bar", -3.0, "flow.mu_bar"),
    ("integrator", "dt", 0.0, "integrator.dt"),
    ("integrator", "implicitness", 0.2, "integrator.implicitness"),
    ("ensemble", "size", 0, "ensemble.size"),
    ("filament", "nodez", 3, "filament.nodez"),
    ("filament", "nodes", "many", "filament.nodes"),
])
def test_bad_values_name_the_key(section, key, value, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        Scene.from_dict({section: {key: value}})


def test_unknown_section_and_string_inf():
    with pytest.raises(ValueError, match="unknown section"):
        Scene.from_dict({"obstacle": {}})
    assert math.isinf(Scene.from_dict({"filament": {"lp_over_L": "inf"}}).filament.lp_over_L)


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_example_scenes_load(path):
    from fiber.run import load_scene
    from transport.sweep import load_sweep

    if path.name.endswith("_sweep.toml"):
        assert load_sweep(path).tasks()
        return
    scene = load_scene(path)
    assert scene.integrator.n_steps >= 1


def _scene():
    return Scene(Filament(nodes=12, lp_over_L=2.0), Flow("shear", 50.0),
                 Integrator(dt=1e-4, t_end=3e-3, save_every=5, seed=2), Ensemble(3))


def test_netcdf_output_and_resume_equal_uninterrupted(tmp_path):
    scene = _scene()
    full = run_to_file(scene, tmp_path / "full.nc")
    with pytest.raises(ValueError, match="exists"):
        run_to_file(scene, full)
    half = Scene(scene.filament, scene.flow, Integrator(dt=1e-4, t_end=1.5e-3, save_every=5,
                                                        seed=2), scene.ensemble)
    part = run_to_file(half, tmp_path / "part.nc")
    # pretend the run was interrupted: rewrite its scene attribute to the full scene, resume
    import h5netcdf

    with h5netcdf.File(part, "a") as f:
        f.attrs["scene_toml"] = scene.to_toml()
    run_to_file(scene, part, resume=True)
    a = xr.open_dataset(full, engine="h5netcdf")
    b = xr.open_dataset(part, engine="h5netcdf")
    assert a.x.dims == ("member", "shape_time", "node", "xy") and a.x.shape == (3, 7, 12, 2)
    assert a.com.dims == ("member", "time", "xy") and a.com.shape == (3, 7, 2)
    assert np.array_equal(a.x.values, b.x.values)
    assert np.allclose(a.time.values, np.arange(7) * 5e-4)
    assert a.attrs["flow.kind"] == "shear" and "code_version" in a.attrs
    with pytest.raises(ValueError, match="different scene"):
        run_to_file(half, part, resume=True)


def test_cli_run(tmp_path, capsys):
    _scene().save(tmp_path / "s.toml")
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r.nc"),
                 "--no-progress"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r.nc")]) == 2


def test_blow_up_keeps_saved_frames_and_names_member(tmp_path, monkeypatch):
    from fiber import output
    from fiber.integrate import NonFiniteError

    real = output.stepper_for

    class Exploding:
        def __init__(self, scene):
            self.inner, self.calls = real(scene), 0

        def advance(self, q, members, step0, n):
            self.calls += 1
            if self.calls == 3:
                raise NonFiniteError(2, step0 + 1, (step0 + 1) * 1e-4)
            self.inner.advance(q, members, step0, n)

    monkeypatch.setattr(output, "stepper_for", Exploding)
    with pytest.raises(NonFiniteError, match="member 2, step 11"):
        run_to_file(_scene(), tmp_path / "b.nc")
    ds = xr.open_dataset(tmp_path / "b.nc", engine="h5netcdf")
    assert ds.sizes["time"] == 3 and np.all(np.isfinite(ds.x.values))
