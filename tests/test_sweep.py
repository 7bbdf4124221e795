"""Sweeps: files independent of the workers, a killed sweep resumed bit for bit, bad grids and
changed sweeps refused before anything runs, failed chunks reported, collect."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5netcdf
import numpy as np
import pytest
import xarray as xr

import validation.cli
from fiber.output import run_to_file
from fiber.run import scene_from_dict
from transport.sweep import collect, load_sweep, run_sweep, run_sweeps, unfinished

SCENE = """\
[filament]
nodes = 8
lp_over_L = 5.0
initial = "equilibrium"
[integrator]
dt = 1e-4
t_end = {t_end}
save_every = {save_every}
[ensemble]
size = {size}
"""
GRID = {"filament.lp_over_L": [5.0, 10.0], "integrator.dt": [1e-4, 2e-4]}


def write_sweep(root: Path, grid=None, t_end=0.02, save_every=10, size=6,
                members_per_task=2) -> Path:
    """A sweep file and its base scene in ``root``."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "scene.toml").write_text(SCENE.format(t_end=t_end, save_every=save_every, size=size))
    lines = ['base = "scene.toml"', f"members_per_task = {members_per_task}", "[grid]"]
    lines += [f'"{k}" = {json.dumps(v)}' for k, v in (GRID if grid is None else grid).items()]
    (root / "sweep.toml").write_text("\n".join(lines) + "\n")
    return root / "sweep.toml"


def run_files(out: Path) -> dict[str, dict[str, np.ndarray]]:
    """Every variable of every finished run file under ``out``, by relative path."""
    files = {}
    for path in sorted(out.glob("point-*/chunk-*.nc")):
        with h5netcdf.File(path, "r") as f:
            files[str(path.relative_to(out))] = {k: np.array(v[...])
                                                 for k, v in f.variables.items()}
    return files


def assert_same_files(a: Path, b: Path) -> None:
    fa, fb = run_files(a), run_files(b)
    assert fa and list(fa) == list(fb)
    for name in fa:
        assert list(fa[name]) == list(fb[name]), name
        for var in fa[name]:
            assert np.array_equal(fa[name][var], fb[name][var]), (name, var)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A sweep run in this process: (sweep file, directory)."""
    root = tmp_path_factory.mktemp("finished")
    path = write_sweep(root)
    run_sweep(load_sweep(path), root / "out", workers=0, progress=False)
    return path, root / "out"


@pytest.fixture(scope="module")
def cluster():
    """A two-process dask cluster (one thread each), reached through its address."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as c:
        yield c.scheduler_address


@pytest.fixture
def cli():
    """``postarray`` (the sweep command is registered in ``COMMAND_MODULES``)."""
    assert "validation.cli.sweep" in validation.cli.COMMAND_MODULES
    return validation.cli.main


def test_points_and_chunks(finished):
    sweep = load_sweep(finished[0])
    assert sweep.shape == (2, 2)
    assert sweep.points()[1] == {"filament.lp_over_L": 5.0, "integrator.dt": 2e-4}
    assert sweep.scenes[1].integrator.dt == 2e-4 and sweep.scenes[2].filament.lp_over_L == 10.0
    assert [(t.start, t.stop) for t in sweep.tasks() if t.point == 3] == [(0, 2), (2, 4), (4, 6)]
    manifest = json.loads((finished[1] / "sweep.json").read_text())
    assert manifest["points"][1]["params"] == sweep.points()[1]
    assert manifest["base_toml"] == sweep.scenes[0].to_toml() and manifest["code_version"]


def test_files_independent_of_workers(finished, cluster, tmp_path):
    """The same run files, bit for bit, in this process and on two dask workers (one worker:
    :func:`test_killed_sweep_resumes_bit_for_bit`)."""
    run_sweep(load_sweep(finished[0]), tmp_path, scheduler=cluster, progress=False)
    assert_same_files(finished[1], tmp_path)


def test_finished_sweep_runs_nothing_again(finished):
    stamps = {p: p.stat().st_mtime_ns for p in finished[1].rglob("*.nc")}
    run_sweep(load_sweep(finished[0]), finished[1], workers=2, progress=False)
    assert {p: p.stat().st_mtime_ns for p in finished[1].rglob("*.nc")} == stamps


def _wait_for(pattern: str, root: Path, proc: subprocess.Popen) -> None:
    end = time.monotonic() + 180.0
    while not list(root.glob(pattern)):
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < end, f"no {pattern} appeared"
        time.sleep(0.005)


def _wait_unlocked(path: Path) -> None:
    """Until the killed worker process is gone (it holds the HDF5 lock on ``path``). A file
    the kill left unreadable (killed while HDF5 created it: likely on a loaded machine) is
    also done: the sweep starts such a chunk again (test_unreadable_partial_started_again)."""
    end = time.monotonic() + 30.0
    while True:
        try:
            with h5netcdf.File(path, "r"):
                return
        except BlockingIOError:
            assert time.monotonic() < end, f"{path} stays locked"
            time.sleep(0.05)
        except (OSError, KeyError):  # not a readable HDF5 file
            return


def test_killed_sweep_resumes_bit_for_bit(tmp_path):
    """A sweep on one local dask worker, SIGKILLed (its process group) once a chunk finished and
    the next one runs; the sweep run again (in this process) gives the files of an
    uninterrupted sweep in this process."""
    path = write_sweep(tmp_path, {"filament.lp_over_L": [5.0]}, t_end=10.0, save_every=5000,
                       size=4)
    sweep = load_sweep(path)
    run_sweep(sweep, tmp_path / "ref", workers=0, progress=False)
    out = tmp_path / "out"
    script = ("import sys; from transport.sweep import load_sweep, run_sweep; "
              "run_sweep(load_sweep(sys.argv[1]), sys.argv[2], workers=1, progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", script, str(path), str(out)],
                            cwd=Path(__file__).parent.parent, start_new_session=True,
                            stderr=subprocess.DEVNULL)
    try:
        _wait_for("point-0000/chunk-????.nc", out, proc)
        _wait_for("point-0000/chunk-????.partial.nc", out, proc)
        time.sleep(0.1)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert len(unfinished(sweep, out)) == 1
    (partial,) = out.rglob("*.partial.nc")
    _wait_unlocked(partial)
    run_sweep(sweep, out, workers=0, progress=False)
    assert not list(out.rglob("*.partial.nc"))
    assert_same_files(tmp_path / "ref", out)


def test_partial_without_a_frame_started_again(finished, tmp_path):
    """A partial file that opens but holds no frame yet (killed after HDF5 wrote the header
    and before the first frame: seen on a loaded machine) is run again from the start."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(finished[1], out)
    (out / "point-0003" / "chunk-0002.nc").unlink()
    with h5netcdf.File(out / "point-0003" / "chunk-0002.partial.nc", "w") as f:
        f.attrs["scene_toml"] = "killed"
    run_sweep(load_sweep(finished[0]), out, workers=0, progress=False)
    assert_same_files(finished[1], out)


def test_unreadable_partial_started_again(finished, tmp_path):
    """A partial file HDF5 cannot open (killed while being created) is run again from the start."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(finished[1], out)
    (out / "point-0003" / "chunk-0002.nc").unlink()
    (out / "point-0003" / "chunk-0002.partial.nc").write_bytes(b"\x89HDF\r\n")
    run_sweep(load_sweep(finished[0]), out, workers=0, progress=False)
    assert_same_files(finished[1], out)


def test_cut_off_partial_started_again(finished, tmp_path, caplog):
    """A partial file whose saved state is not at its last frame (killed while a block of frames
    was written) is run again from the start, and the log says why."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(finished[1], out)
    chunk = out / "point-0003" / "chunk-0002.nc"
    partial = chunk.with_suffix(".partial.nc")
    chunk.replace(partial)
    with h5netcdf.File(partial, "a") as f:
        f["q_last_step"][...] = int(f["step"][0])
    with caplog.at_level("WARNING", logger="transport.sweep"):
        run_sweep(load_sweep(finished[0]), out, workers=0, progress=False)
    assert "cut off while a frame was written" in caplog.text
    assert_same_files(finished[1], out)


def test_chunk_past_its_budget_kept_and_resumed(finished, tmp_path):
    """A sweep whose chunks have no wall-clock budget left stops each chunk at a frame
    (BudgetExceeded, named per chunk), keeps what it ran, and runs on when started again."""
    sweep, out, failures = load_sweep(finished[0]), tmp_path / "out", []
    run_sweeps([(sweep, out, 0.0)], workers=0, progress=False, allow_failed=True,
               failures=failures)
    assert len(failures) == len(sweep.tasks())
    assert all("BudgetExceeded" in line and "past its budget" in line for line in failures)
    partials = sorted(out.rglob("*.partial.nc"))
    assert len(partials) == len(sweep.tasks())
    for partial in partials:
        with h5netcdf.File(partial, "r") as f:
            assert f.dimensions["time"].size in (2, 3)  # frame 0, and the one or two it ran
    with pytest.raises(RuntimeError, match=rf"{len(failures)} of {len(failures)} chunks failed"):
        run_sweeps([(sweep, tmp_path / "again", 0.0)], workers=0, progress=False)
    run_sweep(sweep, out, workers=0, progress=False)
    assert_same_files(finished[1], out)


def test_only_some_points_run(finished, tmp_path):
    """A SweepRun with points runs those points' chunks only, bit for bit as a whole sweep
    would; a point outside the grid is refused before anything runs."""
    from transport.sweep import SweepRun

    sweep, out = load_sweep(finished[0]), tmp_path / "out"
    run_sweeps([SweepRun(sweep, out, points=frozenset({1}))], workers=0, progress=False)
    assert sorted({t.point for t in unfinished(sweep, out)}) == [0, 2, 3]
    ref = run_files(finished[1])
    mine = run_files(out)
    assert list(mine) == [k for k in ref if k.startswith("point-0001")]
    for name in mine:
        for var in mine[name]:
            assert np.array_equal(mine[name][var], ref[name][var]), (name, var)
    with pytest.raises(ValueError, match=r"points \[4\] are not grid points.*0\.\.3"):
        run_sweeps([SweepRun(sweep, tmp_path / "other", points=frozenset({4}))], workers=0)
    assert not (tmp_path / "other").exists()


def test_inline_scene_same_as_base_file(finished, tmp_path):
    scene = (finished[0].parent / "scene.toml").read_text().replace("[", "[scene.")
    text = finished[0].read_text().replace('base = "scene.toml"', "")
    (tmp_path / "sweep.toml").write_text(text.replace("[grid]", scene + "[grid]"))
    assert load_sweep(tmp_path / "sweep.toml").manifest() == load_sweep(finished[0]).manifest()


def test_sweep_without_grid_is_the_base_scene_in_chunks(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, {}, size=3))
    assert sweep.points() == [{}] and [(t.start, t.stop) for t in sweep.tasks()] == [(0, 2), (2, 3)]
    assert sweep.scenes[0].to_toml() == scene_from_dict(sweep.base).to_toml()


@pytest.mark.parametrize("key, values, named", [
    ("filament.nope", [1.0], "filament.nope"),
    ("nosection.x", [1], "nosection"),
    ("nodot", [1], "nodot"),
    ("filament.lp_over_L", [5.0, -1.0], "filament.lp_over_L"),
    ("integrator.dt", ["fast"], "integrator.dt"),
    ("integrator.dt", [0.5], "integrator.t_end"),
    ("filament.nodes", [8, 8], "filament.nodes"),
    ("filament.nodes", [], "filament.nodes"),
])
def test_bad_grid_named_before_anything_runs(cli, tmp_path, capsys, key, values, named):
    path = write_sweep(tmp_path, {"filament.lp_over_L": [5.0, 10.0], key: values})
    assert cli(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "error" in err and named in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("edit, named", [
    (("members_per_task", "members_per_job"), "members_per_job"),
    (("members_per_task = 2", "members_per_task = 0"), "members_per_task"),
    (('base = "scene.toml"', 'base = "missing.toml"'), "missing.toml"),
])
def test_bad_sweep_file(cli, tmp_path, capsys, edit, named):
    path = write_sweep(tmp_path)
    path.write_text(path.read_text().replace(*edit))
    assert cli(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert named in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_negative_workers_refused(cli, finished, capsys):
    assert cli(["sweep", str(finished[0]), "--out", str(finished[1]), "--workers", "-1"]) == 2
    assert "workers" in capsys.readouterr().err


@pytest.mark.parametrize("change", ["grid", "base", "members_per_task"])
def test_changed_sweep_refused(cli, finished, tmp_path, capsys, change):
    path = write_sweep(tmp_path, grid=GRID | {"integrator.dt": [1e-4, 5e-5]} if change == "grid"
                       else None, members_per_task=3 if change == "members_per_task" else 2)
    if change == "base":
        (tmp_path / "scene.toml").write_text(SCENE.format(t_end=0.03, save_every=10, size=6))
    before = (finished[1] / "sweep.json").read_text()
    assert cli(["sweep", str(path), "--out", str(finished[1]), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "another sweep" in err and change in err
    assert (finished[1] / "sweep.json").read_text() == before


@pytest.mark.parametrize("where", ["in process", "two workers at a scheduler"])
def test_failed_chunk_reported_others_kept(where, request, tmp_path):
    """A chunk that raises (its partial file belongs to another scene) is named; the other
    chunks finish and are kept."""
    sweep = load_sweep(write_sweep(tmp_path, {"filament.lp_over_L": [5.0, 10.0]}))
    stale = tmp_path / "out" / "point-0001" / "chunk-0001.partial.nc"
    other = scene_from_dict(sweep.base | {"integrator": {"dt": 1e-4, "t_end": 1e-3}})
    run_to_file(other, stale, members=np.arange(2, 4))
    kw = ({"workers": 0} if where == "in process"
          else {"scheduler": request.getfixturevalue("cluster")})
    with pytest.raises(RuntimeError, match=r"1 of 6 chunks failed") as e:
        run_sweep(sweep, tmp_path / "out", progress=False, **kw)
    assert "point 1 chunk 1" in str(e.value) and "different scene" in str(e.value)
    assert [(t.point, t.chunk) for t in unfinished(sweep, tmp_path / "out")] == [(1, 1)]


def test_collect_refuses_unfinished(finished, tmp_path):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(finished[1], out)
    (out / "point-0001" / "chunk-0002.nc").unlink()
    with pytest.raises(RuntimeError, match=r"1 of 12 chunks missing(.|\n)*point 1 chunk 2"):
        collect(load_sweep(finished[0]), out)
    with pytest.raises(FileNotFoundError, match="no sweep"):
        collect(load_sweep(finished[0]), tmp_path / "empty")


def test_collect_grid_as_coordinates(cli, finished, tmp_path):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(finished[1], out)
    assert cli(["sweep", str(finished[0]), "--out", str(out), "--collect"]) == 0
    with xr.open_dataset(out / "sweep.nc", engine="h5netcdf") as ds:
        assert ds["d_max"].dims == ("filament.lp_over_L", "integrator.dt")
        assert list(ds["integrator.dt"].values) == GRID["integrator.dt"]
        point = {"filament.lp_over_L": 10.0, "integrator.dt": 2e-4, "i": "x", "j": "y"}
        assert np.isfinite(ds["dispersion"].sel(point)) and ds["dispersion_stderr"].sel(point) > 0
        assert (ds["members"] == 6).all() and ds["d_max"].attrs["units"] == "a^2/tau"
        assert json.loads(ds.attrs["sweep_json"])["grid"] == GRID
        # every grid cell holds its own point's figures (a transposed mapping fails here)
        from transport.observables import summarize

        sweep = load_sweep(finished[0])
        for p, params in enumerate(sweep.points()):
            expect = summarize([t.path(out) for t in sweep.chunks(p)])
            got = ds["d_max"].sel(params).item()
            assert got == pytest.approx(expect["d_max"], rel=1e-12), params
