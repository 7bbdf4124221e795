"""The validation gate (validation.gate): lattice runs and sweeps rest on passed validations.

The validations the gate asks for are replaced by cheap fakes under the same names (the real
ones take minutes and have their own tests); everything else is the real code path: the CLI,
the record in a fresh cache, the stamp in the output files, ``postarray provenance``.
"""
import json
import math

import h5netcdf
import pytest

from flow import stamps
from validation import compare, gate
from validation import registry as reg
from validation.cli import main

TRACERS = """\
[tracer]
peclet = 1.0
[flow]
kind = "lattice"
spacing = 1.2
theta = 0.3
[integrator]
dt = 1e-3
t_end = 0.02
save_every = 2
seed = 2
[ensemble]
size = 4
"""


@pytest.fixture
def fakes(monkeypatch, tmp_path):
    """Fake validations under the gate's names, counting their runs; a fresh record dir.
    ``fakes.fail`` names the ones that fail."""
    monkeypatch.setattr(reg, "_REGISTRY", dict(reg.validations()))
    monkeypatch.setattr(gate, "record_dir", lambda: tmp_path / "records")

    class Fakes:
        def __init__(self):
            self.runs, self.fail = {}, set()

    fakes = Fakes()

    def make(name):
        def run(quick, cases=None):
            fakes.runs[name] = fakes.runs.get(name, 0) + 1
            bad = name in fakes.fail
            return reg.Outcome([compare(f"{name}.fake", "a quantity", 1.5 if bad else 1.0, 1.0,
                                        "ref", 0.1, 0.0)])
        return run

    for name in (gate.FLOW_TABLE, gate.FILAMENT, gate.CONTACT, gate.TRANSPORT):
        reg._REGISTRY[name] = reg.Validation(name, name, make(name))
    return fakes


def _stamp(path):
    with h5netcdf.File(path, "r") as f:
        return stamps.from_attrs(dict(f.attrs))


def test_required_validations_follow_the_scene():
    from fiber.run import scene_from_dict
    from fiber.scene import Scene

    tracer = scene_from_dict(__import__("tomllib").loads(TRACERS))
    assert gate.required_for(tracer) == ["flow-crosscheck", "transport"]
    lattice = {"filament": {"L_over_a": 0.7}, "flow": {"kind": "lattice", "mu_bar": 100.0,
                                                       "spacing": 1.2}}
    assert gate.required_for(Scene.from_dict(lattice)) == [
        "flow-crosscheck", "equilibrium", "contact"]
    assert gate.required_for(Scene.from_dict(lattice), transport=True)[-1] == "transport"
    free = Scene.from_dict({**lattice, "obstacles": {"spacing": 1.2, "rule": "none"}})
    assert gate.required_for(free) == ["flow-crosscheck", "equilibrium"]
    rect = {**lattice, "flow": {**lattice["flow"], "spacing_y": 1.5}}
    assert gate.required_for(Scene.from_dict(rect)) == [
        "flow-crosscheck", "equilibrium", "contact", "lattices"]
    triangle = Scene.from_dict({**lattice, "obstacles": {"shape": "regular_polygon",
                                                         "spacing": 1.2}})
    assert gate.required_for(triangle) == ["flow-crosscheck", "equilibrium", "contact",
                                           "shapes"]  # its FEM flow table
    shear = Scene.from_dict({"filament": {}, "flow": {"kind": "shear", "mu_bar": 1.0}})
    assert gate.required_for(shear) == []
    nonlocal_ = Scene.from_dict({"filament": {"hydrodynamics": "nonlocal"},
                                 "flow": {"kind": "shear", "mu_bar": 1.0}})
    assert gate.required_for(nonlocal_) == ["nonlocal"]


def test_the_gate_asks_for_the_case_that_runs_the_scenes_code_path():
    """Quick ``shapes`` runs the triangle and the turned ellipse only, and quick ``nonlocal`` no
    pillars: a scene among other shapes, or a non-local filament among pillars, needs that
    case's own record; one among turned ellipses is covered by quick ``shapes``."""
    from fiber.scene import Scene

    lattice = {"filament": {"L_over_a": 0.7}, "flow": {"kind": "lattice", "mu_bar": 100.0,
                                                       "spacing": 1.6}}
    for ob, case in (({"shape": "ellipse", "semi_x": 0.6, "semi_y": 0.4}, "ellipse"),
                     ({"shape": "ellipse", "semi_x": 0.6, "semi_y": 0.4, "angle": 0.3},
                      "ellipse_turned"),
                     ({"shape": "rounded_square", "half_side": 0.4, "corner_radius": 0.1},
                      "rounded_square")):
        names = gate.required_for(Scene.from_dict({**lattice, "obstacles": {**ob,
                                                                           "spacing": 1.6}}))
        if case == "ellipse_turned":        # quick shapes runs it
            assert names[-1] == "shapes" and not any("[" in n for n in names), names
        else:
            assert names[-2:] == ["shapes", f"shapes[{case}]"], names
    nonlocal_ = Scene.from_dict({"filament": {"hydrodynamics": "nonlocal", "L_over_a": 0.7},
                                 "flow": {"kind": "lattice", "mu_bar": 100.0, "spacing": 1.2}})
    assert gate.required_for(nonlocal_)[-2:] == ["nonlocal", "nonlocal[pillars]"]
    assert gate.split("shapes[ellipse]") == ("shapes", "ellipse")
    assert gate.split("transport") == ("transport", None)


def test_a_case_requirement_is_met_by_its_own_quick_run_or_the_full_validation():
    entry = {"passed": True, "n_checks": 1, "failed": [], "summary_hash": "x",
             "created": "now", "wall_s": 1.0}
    rec = {"validations": {"shapes": {"quick": {**entry, "passed": False}}}}
    assert gate.entry_for(rec, "shapes[ellipse]") is None  # quick shapes ran no ellipse
    rec["validations"]["shapes[ellipse]"] = {"quick": entry}
    assert gate.entry_for(rec, "shapes[ellipse]").passed
    rec["validations"]["shapes"]["full"] = {**entry, "passed": False}
    assert not gate.entry_for(rec, "shapes[ellipse]").passed  # the full run covers it


def test_fresh_cache_runs_the_validations_once_then_stamps(fakes, tmp_path, capsys):
    (tmp_path / "t.toml").write_text(TRACERS)
    assert main(["run", str(tmp_path / "t.toml"), "--out", str(tmp_path / "a.nc"),
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "flow-crosscheck has not run for this code version" in out and "quick mode" in out
    assert fakes.runs == {"flow-crosscheck": 1, "transport": 1}
    assert main(["run", str(tmp_path / "t.toml"), "--out", str(tmp_path / "b.nc"),
                 "--no-progress"]) == 0
    assert "has not run" not in capsys.readouterr().out
    assert fakes.runs == {"flow-crosscheck": 1, "transport": 1}  # not again
    a, b = _stamp(tmp_path / "a.nc"), _stamp(tmp_path / "b.nc")
    assert a["checks_passed"] == ["flow-crosscheck", "transport"] and not a["bypassed"]
    assert a["code_version"] == gate.code_identity()["code_version"]
    assert gate.snapshot(a["record_hash"])["validations"]["transport"]["quick"]["passed"]
    assert b["record_hash"] == a["record_hash"]  # the record did not change in between

    assert main(["provenance", str(tmp_path / "a.nc"), "--json", "-"]) == 0
    prov = json.loads(capsys.readouterr().out)
    assert prov["validation"] == a and prov["current_code_matches"] is True
    assert prov["record"]["key"] == gate.code_key()
    assert main(["provenance", str(tmp_path / "a.nc")]) == 0
    text = capsys.readouterr().out
    assert "passed: flow-crosscheck, transport" in text and "matches" in text


def test_a_failed_validation_stops_the_run_with_its_check(fakes, tmp_path, capsys):
    fakes.fail = {"transport"}
    (tmp_path / "t.toml").write_text(TRACERS)
    assert main(["run", str(tmp_path / "t.toml"), "--out", str(tmp_path / "a.nc"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "transport: transport.fake = 1.5 (reference 1, rel_error 0.5, tolerance 0.1)" in err
    assert "--unvalidated" in err and not (tmp_path / "a.nc").exists()

    assert main(["run", str(tmp_path / "t.toml"), "--out", str(tmp_path / "a.nc"),
                 "--no-progress", "--unvalidated"]) == 0
    st = _stamp(tmp_path / "a.nc")
    assert st["bypassed"] and st["checks_passed"] == ["flow-crosscheck"]
    assert st["required"] == ["flow-crosscheck", "transport"]
    assert fakes.runs == {"flow-crosscheck": 1, "transport": 1}  # --unvalidated runs none
    assert main(["provenance", str(tmp_path / "a.nc")]) == 0
    assert "BYPASSED" in capsys.readouterr().out


def test_the_record_changes_with_the_code_version(fakes, tmp_path, monkeypatch):
    first = gate.ensure(["transport"], progress=lambda s: None)
    ident = gate.code_identity()
    for change in ({"commit": "0abc123"}, {"dirty": not ident["dirty"]},
                   {"source_hash": "0" * 16}, {"versions": {**ident["versions"], "numba": "0"}}):
        assert gate.code_key({**ident, **change}) != gate.code_key(ident), change
    # the same uncommitted tree the next day (the version string's .dYYYYMMDD) is the same code
    assert gate.code_key({**ident, "code_version": "0.1.dev1+gabc.d20990101"}) == \
        gate.code_key(ident)
    monkeypatch.setattr(gate, "code_identity", lambda: {**ident, "source_hash": "f" * 16})
    second = gate.ensure(["transport"], progress=lambda s: None)
    assert fakes.runs == {"transport": 2}  # a new code version is validated again
    assert second.record_hash != first.record_hash
    assert gate.snapshot(second.record_hash)["code"]["source_hash"] == "f" * 16


def test_source_hash_sees_every_package_and_the_scenes():
    names = [n for n, _ in gate._sources()]
    for needed in ("flow/version.py", "fiber/output.py", "transport/sweep.py",
                   "validation/gate.py", "studies/contact/head_on_1e4.toml"):
        assert needed in names
    assert len(names) == len(set(names))


def test_validate_and_report_write_the_record(fakes, tmp_path, capsys):
    from validation.report import build_report

    assert main(["validate", "equilibrium", "--quick"]) == 0
    rec = gate.load_record()
    assert rec["validations"]["equilibrium"]["quick"]["passed"] is True
    fakes.fail = {"contact"}
    build_report(tmp_path / "rep", only=["contact"], progress=lambda s: None)
    entry = gate.load_record()["validations"]["contact"]["quick"]
    assert entry["passed"] is False and entry["failed"][0]["name"] == "contact.fake"
    assert entry["n_checks"] == 1 and len(entry["summary_hash"]) == 16


def test_sweep_chunks_and_collected_dataset_are_stamped(fakes, tmp_path, capsys):
    (tmp_path / "base.toml").write_text(TRACERS)
    (tmp_path / "s.toml").write_text('base = "base.toml"\nmembers_per_task = 2\n[grid]\n'
                                     f'"flow.theta" = [0.0, {math.pi / 6}]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--workers", "0",
                 "--no-progress"]) == 0
    assert fakes.runs == {"flow-crosscheck": 1, "transport": 1}
    chunks = sorted(out.glob("point-*/chunk-*.nc"))
    assert len(chunks) == 4 and all(_stamp(c)["checks_passed"] for c in chunks)
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--collect"]) == 0
    with h5netcdf.File(out / "sweep.nc", "r") as f:
        st = stamps.from_attrs(dict(f.attrs))
    assert st == _stamp(chunks[0]) and not st["bypassed"]
    capsys.readouterr()
    assert main(["provenance", str(out / "sweep.nc"), "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["current_code_matches"] is True


def test_mixed_stamps_are_kept_and_an_unstamped_chunk_counts_as_bypassed(tmp_path):
    from transport.sweep import validation_attrs

    def write(name, attrs):
        with h5netcdf.File(tmp_path / name, "w") as f:
            f.attrs.update(attrs)
        return tmp_path / name

    a = {"validation.record_hash": "aa", "validation.bypassed": 0,
         "validation.checks_passed": "transport"}
    files = [write("a.nc", a), write("b.nc", {**a, "validation.record_hash": "bb"})]
    got = validation_attrs(files)
    assert got["validation.record_hash"] == "aa;bb" and got["validation.bypassed"] == 0
    assert validation_attrs([*files, write("c.nc", {})])["validation.bypassed"] == 1
    assert validation_attrs([tmp_path / "c.nc"]) == {}


def test_provenance_of_unstamped_and_json_outputs(tmp_path, capsys):
    with h5netcdf.File(tmp_path / "old.nc", "w") as f:
        f.attrs["code_version"] = "0.0"
    assert main(["provenance", str(tmp_path / "old.nc")]) == 0
    assert "none recorded" in capsys.readouterr().out
    stamp = {"code_version": "1", "record_hash": "ab" * 8, "checks_passed": ["contact"],
             "bypassed": False}
    (tmp_path / "summary.json").write_text(json.dumps({"validation": stamp}))
    assert main(["provenance", str(tmp_path / "summary.json"), "--json", "-"]) == 0
    prov = json.loads(capsys.readouterr().out)
    assert prov["validation"] == stamp and prov["record"] is None
    assert prov["current_code_matches"] is False
    assert main(["provenance", str(tmp_path / "x.txt")]) == 2
    assert main(["provenance", str(tmp_path / "missing.nc")]) == 2


def test_a_study_on_a_fresh_cache_validates_once_and_stamps_its_summary(fakes, tmp_path,
                                                                        monkeypatch, capsys):
    from transport.studies import tracer_dispersion as td

    monkeypatch.setitem(td.SETTINGS, True, {"theta": [0.0, math.pi / 4], "peclet": [10.0],
                                            "members": 32, "t_end": 6.0})
    monkeypatch.setattr(td, "MIN_START", 0.3)
    args = ["study", "tracer-dispersion", "--quick", "--out", str(tmp_path / "s"),
            "--workers", "0", "--no-progress"]
    assert main(args) == 0
    assert fakes.runs == {"flow-crosscheck": 1, "transport": 1}
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert set(summary["validation"]) >= {"code_version", "record_hash", "checks_passed",
                                          "bypassed"}
    assert summary["validation"]["checks_passed"] == ["flow-crosscheck", "transport"]
    assert summary["code_version"] == gate.code_identity()["code_version"]
    assert [p["theta"] for p in summary["points"]] == [0.0, math.pi / 4]
    assert all(p["d_max"] > 0 and p["d_max_ci95"] > 0 for p in summary["points"])
    assert (tmp_path / "s" / "tracer_dispersion.png").exists()
    with h5netcdf.File(tmp_path / "s" / "tracer_dispersion.nc", "r") as f:
        assert stamps.from_attrs(dict(f.attrs)) == summary["validation"]
    assert main(args) == 0  # again: the record is there, nothing is validated again
    assert fakes.runs == {"flow-crosscheck": 1, "transport": 1}
    capsys.readouterr()
    assert main(["provenance", str(tmp_path / "s" / "summary.json"), "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["current_code_matches"] is True

    fakes.fail = {"flow-crosscheck"}
    ident = gate.code_identity()
    monkeypatch.setattr(gate, "code_identity", lambda: {**ident, "source_hash": "e" * 16})
    assert main([*args[:4], str(tmp_path / "t"), *args[5:]]) == 2
    assert "flow-crosscheck: flow-crosscheck.fake = 1.5" in capsys.readouterr().err
    assert not (tmp_path / "t" / "summary.json").exists()


class _Stop(Exception):
    pass


def _interrupted(tmp_path, name, attrs):
    """A tracer run of TRACERS stopped after its first block, started with ``attrs``."""
    import tomllib

    from fiber.output import run_to_file
    from fiber.run import scene_from_dict

    scene = scene_from_dict(tomllib.loads(TRACERS.replace("t_end = 0.02", "t_end = 2.0")))

    def stop(n):
        raise _Stop

    with pytest.raises(_Stop):
        run_to_file(scene, tmp_path / name, progress=stop, attrs=attrs)
    (tmp_path / "long.toml").write_text(scene.to_toml())
    return tmp_path / name


def test_a_resumed_run_keeps_what_its_first_part_rested_on(fakes, tmp_path, capsys,
                                                           monkeypatch):
    # started outside the gate (Python API, no stamp), resumed through it: bypassed
    path = _interrupted(tmp_path, "a.nc", None)
    assert main(["run", str(tmp_path / "long.toml"), "--out", str(path), "--resume",
                 "--no-progress"]) == 0
    st = _stamp(path)
    assert st["bypassed"] and st["checks_passed"] == ["flow-crosscheck", "transport"]

    # started under one code version, resumed under another: both kept, provenance says so
    first = gate.stamp_attrs(gate.ensure(["flow-crosscheck", "transport"],
                                         progress=lambda s: None))
    path = _interrupted(tmp_path, "b.nc", first)
    ident = gate.code_identity()
    monkeypatch.setattr(gate, "code_identity", lambda: {**ident, "source_hash": "d" * 16,
                                                        "code_version": "9.9"})
    assert main(["run", str(tmp_path / "long.toml"), "--out", str(path), "--resume",
                 "--no-progress"]) == 0
    st = _stamp(path)
    assert st["code_version"] == f"{ident['code_version']};9.9" and not st["bypassed"]
    assert stamps.is_mixed(st) and st["record_hash"].count(";") == 1
    capsys.readouterr()
    assert main(["provenance", str(path), "--json", "-"]) == 0
    prov = json.loads(capsys.readouterr().out)
    assert prov["current_code_matches"] is False and "several code versions" in prov["how"]


def test_stamps_combine_conservatively():
    a = {"code_version": "1", "record_hash": "aa", "checks_passed": ["x", "y"],
         "bypassed": False, "required": ["x", "y"]}
    b = {**a, "record_hash": "bb", "checks_passed": ["y"], "required": ["y", "z"]}
    got = stamps.combine([a, b])
    assert got["record_hash"] == "aa;bb" and got["code_version"] == "1"
    assert got["checks_passed"] == ["y"] and got["required"] == ["x", "y", "z"]
    assert not got["bypassed"] and stamps.combine([a, None])["bypassed"]
    assert stamps.combine([None, None]) is None
    assert stamps.from_attrs(stamps.to_attrs(got)) == got
    assert stamps.combine([got, a])["record_hash"] == "aa;bb"  # no repeats when folded
    assert stamps.resumed({}, stamps.to_attrs(a))["validation.bypassed"] == 1
