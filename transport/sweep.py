"""Parameter sweeps: a base scene over a full-factorial grid of scene keys, run in chunks.

A sweep file (TOML)::

    base = "scene.toml"        # relative to the sweep file; or inline tables [scene.filament] ...
    members_per_task = 16      # ensemble members per task (default 16)
    [grid]                     # full factorial; the last key varies fastest
    "flow.theta" = [0.0, 0.5236]
    "filament.L_over_a" = [0.7, 1.7]

Grid point ``p`` is the base scene with its keys set (``itertools.product`` order). Its ensemble
is split into chunks of ``members_per_task`` members, one task each, run into
``DIR/point-PPPP/chunk-CCCC.nc`` by :func:`fiber.output.run_to_file`. Member ``m`` has its own
random stream and initial draw, so a chunk equals the same members of the whole run and the
files do not depend on how many workers ran them, or in which order. Every point uses the base
seed: points differ only by their parameters (common random numbers).

A chunk runs into ``chunk-CCCC.partial.nc`` with ``resume=True`` and is renamed when finished: a
killed sweep loses what its running chunks did since their last saved frame, and running it
again skips finished chunks and resumes partial ones. ``DIR/sweep.json`` (:meth:`Sweep.manifest`)
pins the sweep to its directory; another sweep is refused there. :func:`collect` gathers the
transport figures of every point (:func:`transport.observables.summarize`) into one dataset.
"""
from __future__ import annotations

import itertools
import json
import logging
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

log = logging.getLogger(__name__)

SWEEP_KEYS = ("base", "scene", "members_per_task", "grid")
MANIFEST = "sweep.json"


class Task(NamedTuple):
    """One chunk: ensemble members ``start..stop-1`` of grid point ``point``."""

    point: int
    chunk: int
    start: int
    stop: int

    def path(self, out: Path) -> Path:
        """The finished run file of this chunk under the sweep directory ``out``."""
        return out / f"point-{self.point:04d}" / f"chunk-{self.chunk:04d}.nc"

    def __str__(self) -> str:
        return f"point {self.point} chunk {self.chunk} (members {self.start}..{self.stop - 1})"


@dataclass(frozen=True)
class Sweep:
    """A base scene (its TOML tables) over a full-factorial grid of ``section.key`` values."""

    #: The base scene's TOML tables, as written (a point sets its grid keys in them).
    base: dict[str, dict[str, Any]]
    #: Dotted scene key -> the values it takes (scalars, no repeats).
    grid: dict[str, tuple]
    #: Ensemble members per task (the last chunk of a point may hold fewer).
    members_per_task: int = 16
    #: Each point's scene, built (and so validated) on construction.
    scenes: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        n = self.members_per_task
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
            raise ValueError(f"members_per_task must be an integer >= 1, got {n!r}")
        for key, values in self.grid.items():
            _check_axis(key, values)
            for v in values:  # one key at a time first, so an error names that key
                _scene(_with(self.base, {key: v}), f"grid {key} = {v!r}")
        scenes = tuple(_scene(_with(self.base, p), f"grid point {i} {p}")
                       for i, p in enumerate(self.points()))
        object.__setattr__(self, "scenes", scenes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.grid.values())

    def points(self) -> list[dict[str, Any]]:
        """Grid key -> value of every point, in point order."""
        return [dict(zip(self.grid, combo)) for combo in itertools.product(*self.grid.values())]

    def chunks(self, point: int) -> list[Task]:
        """The chunks of one point: ``members_per_task`` members each, the last maybe fewer."""
        n, size = self.members_per_task, self.scenes[point].ensemble.size
        return [Task(point, c, a, min(a + n, size)) for c, a in enumerate(range(0, size, n))]

    def tasks(self) -> list[Task]:
        """Every chunk of every point, point by point."""
        return [t for p in range(len(self.scenes)) for t in self.chunks(p)]

    def manifest(self) -> dict[str, Any]:
        """The sweep as ``sweep.json`` holds it (JSON-able), without the code version."""
        return {"grid": {k: list(v) for k, v in self.grid.items()},
                "members_per_task": self.members_per_task,
                "base_toml": _scene(self.base, "base scene").to_toml(),
                "points": [{"point": p, "params": params, "scene_toml": scene.to_toml(),
                            "chunks": [[t.start, t.stop] for t in self.chunks(p)]}
                           for p, (params, scene) in enumerate(zip(self.points(), self.scenes))]}


def _check_axis(key: Any, values: Any) -> None:
    section, _, name = str(key).partition(".")
    if not (section and name):
        raise ValueError(f"grid key {key!r} must be 'section.key' (e.g. 'flow.theta')")
    if not (isinstance(values, (list, tuple)) and values):
        raise ValueError(f"grid {key} must be a non-empty array of values, got {values!r}")
    for v in values:
        _require(isinstance(v, (bool, int, float, str)),
                 f"grid {key} values must be numbers, booleans or strings, got {v!r}")
    _require(len(set(map(repr, values))) == len(values), f"grid {key} repeats a value: {values}")


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _with(base: dict, params: dict[str, Any]) -> dict:
    """The tables ``base`` with the dotted keys of ``params`` set."""
    tables = {name: dict(table) if isinstance(table, dict) else table
              for name, table in base.items()}
    for key, value in params.items():
        section, _, name = key.partition(".")
        table = tables.setdefault(section, {})
        _require(isinstance(table, dict), f"grid {key}: [{section}] must be a table")
        table[name] = value
    return tables


def _scene(tables: dict, where: str):
    """The scene of ``tables`` (:func:`fiber.run.scene_from_dict`); errors say ``where``."""
    from fiber.run import scene_from_dict

    try:
        return scene_from_dict(tables)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


def sweep_from_dict(d: dict[str, Any], root: str | Path = ".") -> Sweep:
    """A sweep from its TOML tables; a ``base`` path is relative to ``root``."""
    unknown = sorted(set(d) - set(SWEEP_KEYS))
    if unknown:
        raise ValueError(f"unknown sweep key(s) {unknown}; allowed {list(SWEEP_KEYS)}")
    if ("base" in d) == ("scene" in d):
        raise ValueError("a sweep needs exactly one of base = 'scene.toml' or a [scene] table")
    if "base" in d:
        if not isinstance(d["base"], str):
            raise ValueError(f"base must be a path to a scene file, got {d['base']!r}")
        with open(Path(root) / d["base"], "rb") as fh:
            base = tomllib.load(fh)
    else:
        base = d["scene"]
        _require(isinstance(base, dict), "[scene] must be a table of scene tables")
    grid = d.get("grid", {})
    _require(isinstance(grid, dict), "[grid] must be a table of 'section.key' = [values]")
    return Sweep(base, {k: tuple(v) if isinstance(v, list) else v for k, v in grid.items()},
                 d.get("members_per_task", Sweep.members_per_task))


def load_sweep(path: str | Path) -> Sweep:
    """:func:`sweep_from_dict` of a sweep file (a ``base`` path is relative to it)."""
    path = Path(path)
    with open(path, "rb") as fh:
        return sweep_from_dict(tomllib.load(fh), path.parent)


def claim(sweep: Sweep, out: str | Path) -> Path:
    """Write ``out/sweep.json``, or check that the one there describes ``sweep``."""
    from flow.version import code_version

    out = Path(out).resolve()
    path = out / MANIFEST
    if path.exists():
        check_same(sweep, out)
        return out
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({**sweep.manifest(), "code_version": code_version()}, indent=1))
    tmp.replace(path)
    return out


def check_same(sweep: Sweep, out: Path) -> dict[str, Any]:
    """The manifest in ``out``, which must describe ``sweep``."""
    from flow.version import code_version

    path = out / MANIFEST
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: {out} holds no sweep")
    theirs = json.loads(path.read_text())
    mine = sweep.manifest()
    differ = [k for k in mine if theirs.get(k) != mine[k]]
    if differ:
        raise ValueError(f"{path} describes another sweep ({', '.join(differ)} differ); "
                         "use a new --out directory, or restore the sweep file and base scene")
    if theirs.get("code_version") != code_version():
        log.warning("%s was started with code %s, this is %s", path, theirs.get("code_version"),
                    code_version())
    return theirs


class BudgetExceeded(RuntimeError):
    """A chunk ran past its wall-clock budget (its frames so far are kept, resumable)."""


def run_chunk(scene_toml: str, path: str, start: int, stop: int,
              numba_threads: int | None = None, attrs: dict | None = None,
              budget_s: float | None = None) -> str:
    """Run members ``start..stop-1`` of a scene into ``path`` through ``*.partial.nc``
    (``attrs``: further file attributes, :func:`fiber.output.run_to_file`).

    Resumes a partial file left by an interrupted run (one that cannot be resumed, killed while
    being created or while a block of frames was written, is started again:
    :func:`_not_resumable`); a finished ``path`` is left as it is.
    ``numba_threads`` caps this thread's numba kernels (one per dask worker thread).
    ``budget_s``: wall-clock seconds (from its first frame: compiling the kernels does not
    count) after which the chunk stops with :class:`BudgetExceeded` (at a frame; the partial
    file keeps every frame and resumes later), for a scheme that may stall.
    """
    import numba

    from fiber.output import run_to_file
    from fiber.run import scene_from_dict

    final = Path(path)
    if final.exists():
        return str(final)
    if numba_threads is not None:
        numba.set_num_threads(min(numba_threads, numba.config.NUMBA_NUM_THREADS))
    partial = final.with_suffix(".partial.nc")
    if partial.exists() and (why := _not_resumable(partial)) is not None:
        log.warning("%s: %s; starting the chunk again", partial, why)
        partial.unlink()
    progress = None
    if budget_s is not None:
        import time

        t_stop, done = [None], [0]

        def progress(n: int) -> None:  # the clock starts at the first frame: after compiling
            done[0] += n
            t_stop[0] = t_stop[0] or time.monotonic() + budget_s
            if time.monotonic() > t_stop[0]:
                raise BudgetExceeded(f"{partial.name}: past its budget of {budget_s:g} s after "
                                     f"{done[0]} steps (kept; runs on when resumed)")
    scene = scene_from_dict(tomllib.loads(scene_toml))
    try:
        run_to_file(scene, partial, resume=True, members=np.arange(start, stop),
                    attrs=attrs, progress=progress)
    except BlockingIOError as exc:  # HDF5's lock: another process writes this chunk
        raise RuntimeError(f"{partial} is open in another process (is a sweep into this "
                           "directory still running?)") from exc
    partial.replace(final)
    return str(final)


def _not_resumable(path: Path) -> str | None:
    """Why ``path`` is not a run file a resume can read, or ``None`` if it is: it opens, its
    attributes and variables read, it holds a first frame, and its state is that of its last
    frame (:func:`fiber.output.cut_off`). A file killed while HDF5 created it can fail at any
    of these (``OSError``, or ``KeyError`` for a half-written object header)."""
    import h5netcdf

    from fiber.output import cut_off

    try:
        with h5netcdf.File(path, "r") as f:
            dict(f.attrs)
            for var in f.variables.values():
                var.shape  # noqa: B018 -- reads the object header
            if "step" not in f.variables or f.dimensions["time"].size == 0:
                return "it holds no frame (killed while being created?)"
            return cut_off(f)
    except BlockingIOError:
        return None  # locked by its writer: run_to_file reports it
    except (OSError, KeyError, ValueError) as exc:
        return f"it does not open as a run file ({type(exc).__name__}: killed while being created?)"


class _Job(NamedTuple):
    """One chunk to run: :func:`run_chunk`'s arguments, and the label its failure is named by."""

    label: Any
    scene_toml: str
    path: str
    start: int
    stop: int
    budget_s: float | None = None

    def run(self, numba_threads: int | None, attrs: dict | None) -> str:
        return run_chunk(self.scene_toml, self.path, self.start, self.stop, numba_threads,
                         attrs, self.budget_s)


def _run_here(jobs: list[_Job], attrs: dict | None = None
              ) -> Iterator[tuple[Any, BaseException | None]]:
    """Each job in this process, in order; a failure is yielded, not raised."""
    for job in jobs:
        try:
            job.run(None, attrs)
        except Exception as exc:  # noqa: BLE001 - one chunk's failure must not stop the others
            yield job.label, exc
        else:
            yield job.label, None


def _run_dask(jobs: list[_Job], workers: int | None, scheduler: str | None,
              attrs: dict | None = None) -> Iterator[tuple[Any, BaseException | None]]:
    """Each job as one dask task, yielded as it finishes (successfully or not)."""
    from distributed import as_completed

    with _client(workers, len(jobs), scheduler) as client:
        futures = {client.submit(_Job.run, job, 1, attrs, pure=False): job.label
                   for job in jobs}
        for future in as_completed(futures):
            try:
                future.result()
            except Exception as exc:  # noqa: BLE001 - also a lost (cancelled) task
                yield futures[future], exc
            else:
                yield futures[future], None


@contextmanager
def _client(workers: int | None, n_tasks: int, scheduler: str | None):
    """A client of the cluster at ``scheduler``, or of a local one of ``workers`` processes
    (default: the cores; no more than the tasks) of one thread each. The kernels parallelise
    over members with numba: one thread per process (its pool too), not cores squared."""
    from dask.system import CPU_COUNT
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    with (LocalCluster(n_workers=min(workers or CPU_COUNT, n_tasks), threads_per_worker=1,
                       processes=True, env={"NUMBA_NUM_THREADS": "1"}) as cluster,
          Client(cluster) as client):
        yield client


@dataclass(frozen=True)
class SweepRun:
    """One sweep of :func:`run_sweeps`: into the directory ``out``, each chunk within a
    wall-clock budget of ``budget_s`` (:func:`run_chunk`; ``None``: none), only the chunks of
    the grid ``points`` (``None``: every point)."""

    sweep: Sweep
    out: str | Path
    budget_s: float | None = None
    points: frozenset[int] | None = None


def run_sweep(sweep: Sweep, out: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              attrs: dict | None = None) -> list[Path]:
    """Run every unfinished chunk of ``sweep`` into the directory ``out``; the run files.
    ``attrs``: further attributes of every chunk file written now (the validation stamp).

    ``workers``: dask worker processes on this machine (default: its cores); ``0``: in this
    process, without dask. ``scheduler``: the address of a running dask cluster instead (its
    workers must see ``out`` at the same path). A failed chunk does not stop the others;
    afterwards :class:`RuntimeError` names every failed one; finished chunks are kept. Local
    workers are spawned processes: a script calling this needs ``if __name__ == "__main__":``.
    """
    return run_sweeps([(sweep, out)], workers, scheduler, progress, attrs)[0]


def run_sweeps(sweeps: list[tuple], workers: int | None = None,
               scheduler: str | None = None, progress: bool = True,
               attrs: dict | None = None, allow_failed: bool = False,
               failures: list[str] | None = None) -> list[list[Path]]:
    """:func:`run_sweep` of several sweeps as one set of tasks on one cluster (a study's
    sweeps: each worker compiles its kernels once): ``(sweep, out)`` pairs or
    :class:`SweepRun` (a budget per chunk, or only some points). Returns each sweep's run files
    (of every point). ``allow_failed``: log failed chunks instead of raising (their files
    are then missing or partial; :func:`unfinished` lists them); ``failures`` receives one line
    per failed chunk."""
    from tqdm import tqdm

    _require(scheduler is None or workers is None,
             "give either workers (a local cluster) or scheduler, not both")
    _require(workers is None or workers >= 0, f"workers must be >= 0, got {workers}")
    runs = [item if isinstance(item, SweepRun) else SweepRun(*item) for item in sweeps]
    jobs, total, done = [], 0, 0
    for run in runs:
        if run.points is not None:
            bad = sorted(p for p in run.points if not 0 <= p < len(run.sweep.scenes))
            _require(not bad, f"points {bad} are not grid points of the sweep into {run.out} "
                              f"(0..{len(run.sweep.scenes) - 1})")
    for run in runs:
        sweep, out = run.sweep, claim(run.sweep, run.out)

        def wanted(t: Task, run=run) -> bool:
            return run.points is None or t.point in run.points

        tasks = [t for t in sweep.tasks() if wanted(t)]
        todo = [t for t in unfinished(sweep, out) if wanted(t)]
        label = out.name if len(runs) > 1 else ""
        jobs += [_Job(f"{label}: {t}" if label else t, sweep.scenes[t.point].to_toml(),
                      str(t.path(out)), t.start, t.stop, run.budget_s)
                 for t in todo]
        total, done = total + len(tasks), done + len(tasks) - len(todo)
    failed = []
    if jobs:
        outcomes = (_run_here(jobs, attrs) if workers == 0 and scheduler is None
                    else _run_dask(jobs, workers, scheduler, attrs))
        with tqdm(total=total, initial=done, unit="chunk", disable=not progress) as bar:
            for task, exc in outcomes:
                if exc is not None:
                    log.error("%s failed: %s: %s", task, type(exc).__name__, exc)
                    failed.append(f"{task}: {type(exc).__name__}: {exc}")
                bar.update()
    if failures is not None:
        failures += failed
    if failed and not allow_failed:
        raise RuntimeError(f"{len(failed)} of {total} chunks failed (the others are kept; "
                           "run the sweep again to retry them):\n  " + "\n  ".join(failed))
    return [[t.path(Path(run.out).resolve()) for t in run.sweep.tasks()] for run in runs]


#: Variables of ``sweep.nc``: name -> (where in :func:`transport.observables.summarize`'s
#: figures, dimensions beyond the grid's, type, units in the run's length L and time T).
FIGURES = {
    "members": (("members",), (), np.int64, "1"),
    "duration": (("duration",), (), float, "{T}"),
    "mean_velocity": (("mean_velocity",), ("i",), float, "{L}/{T}"),
    "mean_velocity_stderr": (("mean_velocity_stderr",), ("i",), float, "{L}/{T}"),
    "dispersion": (("dispersion",), ("i", "j"), float, "{L}^2/{T}"),
    "dispersion_stderr": (("dispersion_stderr",), ("i", "j"), float, "{L}^2/{T}"),
    "d_max": (("d_max",), (), float, "{L}^2/{T}"),
    "d_max_stderr": (("d_max_stderr",), (), float, "{L}^2/{T}"),
    "d_max_direction": (("d_max_direction",), (), float, "rad"),
    "fit_window": (("fit_window",), ("bound",), float, "{T}"),
    "linearity_z": (("linearity", "z"), (), float, "1"),
    "linear": (("linearity", "linear"), (), bool, "1"),
    "cells_traversed": (("cells_traversed",), (), float, "1"),
}
#: Figures the same at every point, kept as attributes.
FIGURE_ATTRS = ("estimator", "time_unit", "length_unit")
COMPONENTS = {"i": ["x", "y"], "j": ["x", "y"], "bound": ["start", "end"]}


def unfinished(sweep: Sweep, out: str | Path) -> list[Task]:
    """The chunks of ``sweep`` without a finished run file in ``out``."""
    out = Path(out).resolve()
    return [t for t in sweep.tasks() if not t.path(out).exists()]


def collect(sweep: Sweep, out: str | Path, estimator: str = "time-averaged",
            skip: float = 0.0, min_start: float = 0.0):
    """The transport figures of every point of a finished sweep, one :class:`xarray.Dataset`.

    One dimension per grid key (its values the coordinate), the variables of :data:`FIGURES`
    (:func:`transport.observables.summarize` of each point's chunks, ``estimator``, ``skip``
    and ``min_start`` passed on); attributes: ``sweep.json`` and the code versions. Raises :class:`RuntimeError`
    naming the missing chunks of an unfinished sweep.
    """
    import xarray as xr

    from flow.version import code_version

    out = Path(out).resolve()
    manifest = check_same(sweep, out)
    missing = unfinished(sweep, out)
    if missing:
        listed = "\n  ".join(map(str, missing[:20]))
        more = f"\n  ... and {len(missing) - 20} more" if len(missing) > 20 else ""
        raise RuntimeError(f"{out}: sweep not finished, {len(missing)} of {len(sweep.tasks())} "
                           f"chunks missing (run the sweep again):\n  {listed}{more}")
    figures = [_summary(sweep, out, p, estimator, skip, min_start)
               for p in range(len(sweep.scenes))]
    dims, first = tuple(sweep.grid), figures[0]
    data = {}
    for name, (keys, extra, dtype, units) in FIGURES.items():
        values = np.array([_dig(f, keys) for f in figures], dtype=dtype)
        t_unit = first["time_unit"]
        units = units.format(L=first["length_unit"],
                             T=f"({t_unit})" if "/" in t_unit else t_unit)
        data[name] = (dims + extra, values.reshape(sweep.shape + values.shape[1:]),
                      {"units": units})
    coords = {k: np.asarray(v) for k, v in sweep.grid.items()} | COMPONENTS
    attrs = {k: first[k] for k in FIGURE_ATTRS} | {
        "sweep_json": json.dumps(manifest), "base_toml": manifest["base_toml"],
        "code_version": code_version(), "sweep_code_version": manifest["code_version"]}
    attrs |= validation_attrs([t.path(out) for t in sweep.tasks()])
    return xr.Dataset(data, coords, attrs)


def validation_attrs(paths: list[Path]) -> dict[str, Any]:
    """The validation stamp of run files ``paths`` combined (:func:`flow.stamps.combine`:
    chunks run at different times keep every code version and record, a chunk without a stamp
    counts as bypassed), as ``validation.*`` attributes; none if no file has a stamp."""
    import h5netcdf

    from flow import stamps

    parts = []
    for path in paths:
        with h5netcdf.File(path, "r") as f:
            parts.append(stamps.from_attrs(dict(f.attrs)))
    stamp = stamps.combine(parts)
    return stamps.to_attrs(stamp) if stamp is not None else {}


def _summary(sweep: Sweep, out: Path, point: int, estimator: str, skip: float,
             min_start: float) -> dict:
    from transport.observables import summarize

    try:
        return summarize([t.path(out) for t in sweep.chunks(point)], estimator=estimator,
                         skip=skip, min_start=min_start)
    except ValueError as exc:
        raise ValueError(f"grid point {point} {sweep.points()[point]}: {exc}") from exc


def _dig(figures: dict, keys: tuple[str, ...]):
    for k in keys:
        figures = figures[k]
    return np.nan if figures is None else figures
