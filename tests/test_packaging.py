"""What the wheel ships and where the code writes: package list, shipped scenes, the cache, the
version (issue: installs like a library). The wheel itself is built and run in test_wheel.py."""
import json
import tomllib
from pathlib import Path

import pytest

from validation.cli import main

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_pyproject_lists_every_package_of_the_source_tree():
    """The package list is explicit (studies/ is mapped); it must not miss a subpackage."""
    setup = PYPROJECT["tool"]["setuptools"]
    found = sorted(".".join(p.parent.relative_to(ROOT).parts)
                   for top in ("flow", "fiber", "transport", "validation")
                   for p in (ROOT / top).rglob("__init__.py"))
    mapped = setup["package-dir"]
    assert mapped == {"validation.studies": "studies"}
    shipped = sorted({".".join(("validation", *p.parent.relative_to(ROOT).parts))
                      for p in (ROOT / "studies").rglob("*.toml")})
    assert sorted(setup["packages"]) == sorted(set(found) | set(shipped))


def test_package_data_covers_every_shipped_scene():
    """Every shipped file (scenes, and the pillar outlines beside them) is package data."""
    from fnmatch import fnmatch

    data = PYPROJECT["tool"]["setuptools"]["package-data"]
    for p in (ROOT / "studies").rglob("*"):
        if p.is_dir() or "__pycache__" in p.parts or p.suffix == ".py":
            continue
        package = ".".join(("validation", *p.parent.relative_to(ROOT).parts))
        assert any(fnmatch(p.name, pat) for pat in data.get(package, [])), p


def test_shipped_scenes_are_read_through_the_package():
    from fiber.run import scene_from_dict
    from validation.scenes import get, load, shipped

    scenes = shipped()
    on_disk = {p.relative_to(ROOT / "studies").with_suffix("").as_posix()
               for p in (ROOT / "studies").rglob("*.toml")}
    assert set(scenes) == on_disk
    for required in ("lattice_point", "shear_brownian", "extension_buckling", "tracer_lattice",
                     "contact/head_on_1e4", "contact/wrapping"):
        assert required in scenes, required
    for s in scenes.values():
        assert s.description, f"{s.name} has no leading comment"
        if s.kind != "sweep" and "file" not in s.data().get("obstacles", {}):
            scene_from_dict(s.data())
        elif s.kind != "sweep":  # an outline beside the scene: read relative to it
            load(s.name)
    assert load("lattice_point").flow.mu_bar == 8e3
    assert get("tracer_lattice.toml").kind == "tracer"
    with pytest.raises(ValueError, match="no shipped scene 'nope'.*lattice_point"):
        get("nope")
    with pytest.raises(ValueError, match="sweep file"):
        load("tracer_sweep")


def test_scenes_copy(tmp_path, monkeypatch):
    from transport.sweep import load_sweep
    from validation.scenes import copy, get

    monkeypatch.chdir(tmp_path)
    assert copy("contact/wrapping") == [tmp_path / "wrapping.toml"]
    assert (tmp_path / "wrapping.toml").read_text() == get("contact/wrapping").text()
    with pytest.raises(ValueError, match="wrapping.toml exists; pass --force"):
        copy("contact/wrapping")
    copy("contact/wrapping", force=True)
    (tmp_path / "mine").mkdir()
    written = copy("tracer_sweep", tmp_path / "mine")
    assert written == [tmp_path / "mine" / "tracer_sweep.toml",
                       tmp_path / "mine" / "tracer_lattice.toml"]
    assert load_sweep(written[0]).tasks()
    assert copy("lattice_point", tmp_path / "new" / "point.toml") == [
        tmp_path / "new" / "point.toml"]
    with pytest.raises(ValueError, match="DEST must be a directory or a .toml file"):
        copy("lattice_point", tmp_path / "point.txt")


def test_scenes_cli(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scenes", "list", "--json", "-"]) == 0
    rows = json.loads(capsys.readouterr().out)["scenes"]
    assert {"name", "kind", "description"} <= set(rows[0])
    assert {r["name"]: r["kind"] for r in rows}["tracer_sweep"] == "sweep"
    assert main(["scenes", "list"]) == 0
    assert "contact/head_on_1e4" in capsys.readouterr().out
    assert main(["scenes", "copy", "shear_brownian"]) == 0
    assert (tmp_path / "shear_brownian.toml").exists()
    assert main(["scenes", "copy", "shear_brownian"]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert main(["scenes", "copy", "nope"]) == 2
    assert "no shipped scene 'nope'" in capsys.readouterr().err


def test_cache_root_env_and_platformdirs(tmp_path, monkeypatch):
    from flow.cache import cache_root, root_source

    monkeypatch.setenv("POSTARRAY_CACHE", str(tmp_path / "c"))
    assert cache_root() == tmp_path / "c" and root_source() == "$POSTARRAY_CACHE"
    monkeypatch.delenv("POSTARRAY_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "xdg" / "postarray"
    assert root_source() == "platformdirs.user_cache_dir"
    # never inside the code: not beside the package, not in the source tree
    assert ROOT not in cache_root().parents


def test_flow_tables_and_numba_use_the_cache_root():
    import numba

    from flow.cache import cache_root
    from flow.table_store import cache_dir

    # The test session's cache (conftest or the user's): tables and kernels under one root.
    assert cache_dir() == cache_root() / "tables"
    if "NUMBA_CACHE_DIR" not in __import__("os").environ:
        assert Path(numba.config.CACHE_DIR).parent == cache_root() / "numba"


def test_cache_cli_info_and_clear(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("POSTARRAY_CACHE", str(tmp_path / "c"))
    (tmp_path / "c" / "tables").mkdir(parents=True)
    (tmp_path / "c" / "tables" / "flow-table-x.npz").write_bytes(b"x" * 2048)
    (tmp_path / "c" / "numba" / "abc").mkdir(parents=True)
    (tmp_path / "c" / "numba" / "abc" / "k.nbi").write_bytes(b"y" * 10)
    assert main(["cache", "info", "--json", "-"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["root"] == str(tmp_path / "c") and info["source"] == "$POSTARRAY_CACHE"
    assert info["parts"]["tables"]["files"] == 1 and info["parts"]["tables"]["bytes"] == 2048
    assert info["parts"]["numba"]["entries"] == 1 and info["bytes"] == 2058
    assert main(["cache", "info"]) == 0
    assert "2.0 KiB" in capsys.readouterr().out
    assert main(["cache", "clear", "tables"]) == 0
    assert not (tmp_path / "c" / "tables").exists() and (tmp_path / "c" / "numba").exists()
    assert main(["cache", "clear", "bogus"]) == 2
    assert "cache PART must be one of tables, numba, validation, got bogus" in \
        capsys.readouterr().err
    (tmp_path / "c" / "validation").mkdir()
    (tmp_path / "c" / "validation" / "r.json").write_text("{}")
    assert main(["cache", "clear"]) == 0  # what is rebuilt on use, not the records
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["validation"]
    assert main(["cache", "clear", "validation"]) == 0
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == []
    assert (tmp_path / "c").is_dir()  # the root a user pointed at is kept


def test_version_is_one_string_from_git(capsys):
    from flow.version import code_version, source_checkout

    v = code_version()
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"postarray {v}"
    if source_checkout() is not None:
        import subprocess

        from setuptools_scm import get_version

        assert v == get_version(root=str(ROOT))
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=7", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        assert f"+g{head}" in v
    assert PYPROJECT["tool"]["setuptools_scm"]["fallback_version"] == "0.0"


def test_validate_case_runs_named_cases_only(monkeypatch, capsys):
    from validation import Outcome, compare
    from validation import registry as reg

    monkeypatch.setattr(reg, "_REGISTRY", dict(reg._REGISTRY))
    seen = []

    def run(quick, cases=None):
        seen.append(cases)
        return Outcome([compare(f"cased.{c}", "q", 1.0, 1.0, "ref", 0.1, 0.0)
                        for c in cases or ("a", "b")])

    reg.register("test-cased", "Cased", cases=("a", "b"))(run)
    assert [c.name for c in reg.run_validation("test-cased", True, ["b"]).checks] == ["cased.b"]
    with pytest.raises(ValueError, match="--case z: validation 'test-cased' has cases a, b"):
        reg.run_validation("test-cased", True, ["z"])
    assert reg.validations()["contact"].cases  # the contact validation's cases run alone
