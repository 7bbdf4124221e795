"""The pip route end to end (issue: installs like a library).

Builds the sdist and, from it, the wheel (``python -m build``) out of a copy of the build's
inputs as the working tree has them (pyproject, README, packages, scenes; no ``.git``: the
version is passed as the checkout computes it), installs the
wheel into a fresh virtual env, and runs the CLI from an empty directory with ``HOME`` in the
test's temp dir: ``postarray validate relaxation --quick``, one contact case, ``postarray run``
of a copied example scene, ``postarray report --quick`` on one validation and one benchmark.
Every command must pass, and nothing may be written outside that directory and the user cache
(``$HOME/.cache/postarray``, from platformdirs): the venv's files are compared before and after,
``HOME`` may hold only that cache (and matplotlib's own), ``TMPDIR`` must be left empty, and the
work dir holds exactly the files the commands were asked to write. (The code in the venv does
not know the source tree; it is not compared, so editing it while the test runs is harmless.)

The venv gets the wheel alone (``--no-deps``) and reads the dependencies from this test's
environment through a ``.pth`` file: the test checks what the wheel ships and where it writes
without downloading half a gigabyte. ``POSTARRAY_WHEEL_DEPS=install`` installs the wheel with
its dependencies from the package index instead (the full route of a new user).
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.wheel
ROOT = Path(__file__).resolve().parent.parent
#: Third-party caches a run may create under HOME (matplotlib's font cache); not postarray's.
THIRD_PARTY_HOME = {".cache/matplotlib", ".config/matplotlib"}


def _sh(cmd, **kw) -> subprocess.CompletedProcess:
    t0 = time.perf_counter()
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=False,
                          **kw)
    shown = " ".join([Path(str(cmd[0])).name, *map(str, cmd[1:])])
    print(f"{time.perf_counter() - t0:7.1f} s  {shown}")  # pytest -rP shows the timings
    assert proc.returncode == 0, (f"{' '.join(map(str, cmd))} exited {proc.returncode}\n"
                                  f"--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n"
                                  f"{proc.stderr[-3000:]}")
    return proc


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``root`` with its size and mtime (ns)."""
    out = {}
    for p in root.rglob("*"):
        if p.is_file() or p.is_symlink():
            st = p.lstat()
            out[p.relative_to(root).as_posix()] = (st.st_size, st.st_mtime_ns)
    return out


#: What the build reads from the tree (pyproject's packages and the shipped scenes).
BUILD_INPUTS = ("pyproject.toml", "README.md", "flow", "fiber", "transport", "validation",
                "studies")


def _dependency_paths() -> list[str]:
    """Where this test's environment has its packages (venv, system, user site)."""
    import site

    paths = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"],
             *site.getsitepackages()}
    if site.ENABLE_USER_SITE:
        paths.add(site.getusersitepackages())
    return sorted(p for p in paths if Path(p).is_dir())


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """(venv python, env for the commands, work dir, HOME, TMPDIR, version), wheel installed."""
    from flow.version import code_version

    base = tmp_path_factory.mktemp("wheel")
    src, dist, venv = base / "src", base / "dist", base / "venv"
    src.mkdir()
    for name in BUILD_INPUTS:  # the working tree as it is, without git or build leftovers
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(ROOT / name, src / name)
    version = code_version()
    build_env = {**os.environ, "SETUPTOOLS_SCM_PRETEND_VERSION_FOR_POSTARRAY": version}
    _sh([sys.executable, "-m", "build", "--no-isolation", "--outdir", dist, src], env=build_env)
    wheels, sdists = list(dist.glob("*.whl")), list(dist.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, list(dist.iterdir())

    _sh([sys.executable, "-m", "venv", "--without-pip", venv])
    py = venv / "bin" / "python"
    pip = [sys.executable, "-m", "pip", "--python", py, "install", "-q"]
    if os.environ.get("POSTARRAY_WHEEL_DEPS") == "install":
        _sh([*pip, wheels[0]])
    else:
        _sh([*pip, "--no-deps", wheels[0]])
        site = Path(_sh([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
                    .stdout.strip())
        (site / "_postarray_test_deps.pth").write_text("\n".join(_dependency_paths()) + "\n")

    home, work, tmp = base / "home", base / "work", base / "tmp"
    for d in (home, work, tmp):
        d.mkdir()
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("POSTARRAY_", "NUMBA_", "XDG_", "PYTHON", "MPL"))}
    # no bytecode: the borrowed dependencies' folders must stay as they are (checked below)
    env.update(HOME=str(home), PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}",
               MPLBACKEND="Agg", TMPDIR=str(tmp), PYTHONDONTWRITEBYTECODE="1")
    return py, env, work, home, tmp, version


def test_wheel_ships_what_the_cli_needs(wheel_env):
    py, env, work, home, tmp, version = wheel_env
    venv = py.parent.parent
    listing = "import importlib.metadata as m; print(*m.files('postarray'), sep='\\n')"
    wheel_names = _sh([py, "-c", listing], env=env, cwd=work).stdout.split()
    for needed in ("validation/studies/contact/head_on_1e4.toml",
                   "validation/studies/lattice_point.toml",
                   "validation/benchmarks/filament_speed.py", "flow/version.py"):
        assert needed in wheel_names, needed
    assert not any(n.startswith(("tests/", "benchmarks/", "studies/")) for n in wheel_names)

    # the venv, and the environment its .pth lends it the dependencies from
    envs = sorted({venv, *map(Path, (sysconfig.get_paths()["purelib"],
                                     sysconfig.get_paths()["platlib"]))})
    envs_before = [_tree(e) for e in envs]

    def run(*args):
        return _sh(args, env=env, cwd=work)

    where = run("python", "-c", "import flow, validation; print(flow.__file__)").stdout.strip()
    assert Path(where).is_relative_to(venv), where
    assert run("postarray", "--version").stdout.strip() == f"postarray {version}"

    out = run("postarray", "validate", "relaxation", "--quick").stdout
    assert "0 failed" in out
    out = run("postarray", "validate", "contact", "--quick", "--case", "head_on_1e4",
              "--json", "contact.json").stdout
    assert "0 failed" in out
    contact = json.loads((work / "contact.json").read_text())
    assert contact["code_version"] == version
    checks = contact["checks"]
    assert checks and all(c["passed"] for c in checks)
    assert any(c["name"] == "contact.head_on_1e4.completed" for c in checks)

    run("postarray", "scenes", "copy", "tracer_lattice", "tracers.toml")
    scene = (work / "tracers.toml").read_text()
    assert "t_end = 60.0" in scene and "size = 64" in scene  # the edit below must take
    (work / "tracers.toml").write_text(scene.replace("t_end = 60.0", "t_end = 2.0")
                                            .replace("size = 64", "size = 8"))
    # a lattice scene rests on flow-crosscheck and transport (validation.gate): minutes in
    # quick mode, so this run goes past the gate and must be stamped so
    run("postarray", "run", "tracers.toml", "--out", "tracers.nc", "--no-progress",
        "--unvalidated")
    prov = json.loads(run("postarray", "provenance", "tracers.nc", "--json", "-").stdout)
    assert prov["validation"]["bypassed"] and prov["current_code_matches"]
    assert prov["validation"]["required"] == ["flow-crosscheck", "transport"]
    stamp, frames = run("python", "-c", "import h5netcdf; f = h5netcdf.File('tracers.nc', 'r'); "
                        "print(f.attrs['code_version'], f.dimensions['time'].size)"
                        ).stdout.split()
    assert stamp == version and int(frames) > 1

    out = run("postarray", "report", "--quick", "--only", "relaxation", "--only",
              "filament_speed", "--out", "report").stdout
    assert "2 sections passed, 0 failed" in out
    summary = json.loads((work / "report" / "summary.json").read_text())
    assert summary["code_version"] == version
    assert [s["name"] for s in summary["sections"]] == ["relaxation", "filament_speed"]

    info = json.loads(run("postarray", "cache", "info", "--json", "-").stdout)
    default = run("python", "-c", "import platformdirs; print(platformdirs.user_cache_dir("
                                  "'postarray', appauthor=False))").stdout.strip()
    assert info["root"] == default and Path(default).is_relative_to(home)
    assert info["parts"]["numba"]["files"] > 0 and info["parts"]["tables"]["files"] == 1
    assert info["parts"]["validation"]["files"] >= 2  # relaxation's record and a snapshot

    # nothing written outside the work dir and the cache
    for e, before in zip(envs, envs_before, strict=True):
        assert _tree(e) == before, f"{e} was written to"
    written = {p.relative_to(home).as_posix() for p in home.glob("*/*")}
    assert written - THIRD_PARTY_HOME == {Path(default).relative_to(home).as_posix()}, written
    assert all(p.is_dir() for p in home.iterdir()), list(home.iterdir())
    assert sorted(p.name for p in work.iterdir()) == ["contact.json", "report", "tracers.nc",
                                                     "tracers.toml"]
    assert list(tmp.iterdir()) == [], "temporary files were left behind"
