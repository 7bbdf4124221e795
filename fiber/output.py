"""Run a scene into a NetCDF file (h5netcdf), frame by frame, resumable.

Filament runs save two cadences. Every ``integrator.save_every`` steps (dimension ``time``):
``com (member, time, xy)`` the unwrapped centre of mass, ``end_to_end (member, time, xy)``,
``orientation (member, time)`` (:func:`track`), ``time`` in units of ``tau`` and ``step``;
among obstacles also the contact track (:func:`contact_track`): ``gap (member, time)`` the
smallest node gap, ``pillar (member, time, xy)`` the lattice index of that node's pillar and
``gap_other (member, time)`` the smallest gap of the nodes whose own pillar is another one
(``inf`` if every node's is that one; the transport modes of
:mod:`transport.modes` are functions of these saved frames).
Every ``integrator.shape_every`` steps (dimension ``shape_time``; default every frame): the
full shapes ``x (member, shape_time, node, xy)`` (unwrapped node positions, units of ``a``) and
states ``q (member, shape_time, dof)``. So a run over hundreds of cells keeps its transport
track at a fine cadence without storing every node of every frame. ``q_last (member, dof)``
is the state after the last frame and, for obstacle scenes, ``state_<name> (member, ...)`` the
adaptive step state (:meth:`fiber.contact.stepper.ContactStepper.checkpoint`); ``resume``
continues from them with the same random streams (results identical to an uninterrupted run).

Tracer runs (:mod:`fiber.tracer`) save ``x (member, time, xy)`` the unwrapped positions and
``hits (member, time)`` the wall hits so far, time in units of ``a^2 / D_0``.

Attributes: the scene as TOML (``scene_toml``), every scene parameter as ``section.key``,
``kind`` (filament or tracer), ``time_unit``, ``length_unit`` and the code version. The
``time`` dimension is unlimited and grows by one frame per save, so an interrupted run keeps
every saved frame.
"""
from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import h5netcdf
import numpy as np

from flow import stamps
from flow.obstacle_kernels import as_periods
from flow.version import code_version

from .contact.stepper import STATE_DIMS, ContactStepper, write_stats
from .geometry import positions
from .run import initial_states, stepper_for
from .scene import Scene
from .tracer import TracerScene, TracerStepper, tracer_initial

log = logging.getLogger(__name__)


def _attrs(scene) -> dict:
    tracer = isinstance(scene, TracerScene)
    out = {"scene_toml": scene.to_toml(), "code_version": code_version(),
           "units": ("lengths in pillar diameters a; time in a^2/D0" if tracer else
                     "lengths in pillar diameters a; time in tau = 8 pi mu L^4/(B c)"),
           "length_unit": "a", "time_unit": TracerScene.time_unit if tracer else "tau",
           "kind": "tracer" if tracer else "filament"}
    for sec, values in scene.to_dict().items():
        for k, v in values.items():
            out[f"{sec}.{k}"] = np.asarray(v, dtype=float) if isinstance(v, tuple) else (
                int(v) if isinstance(v, bool) else v)
    return out


def _resumed_attrs(old: dict, new: dict) -> dict:
    """``new`` for a resumed file: its stamp combined with the file's (:mod:`flow.stamps`)."""
    plain = {k: v for k, v in new.items() if not k.startswith(stamps.PREFIX)}
    stamp = {k: v for k, v in new.items() if k.startswith(stamps.PREFIX)}
    return plain | (stamps.resumed(old, stamp) if stamp else {})


def _checkpoint(stepper, members: int) -> dict[str, np.ndarray]:
    """State beyond ``q`` that a filament resume needs: none for the plain stepper (its state
    is ``q`` and the step), the adaptive step state among obstacles."""
    return stepper.checkpoint(members) if isinstance(stepper, ContactStepper) else {}


def track(q: np.ndarray, ds: float) -> dict[str, np.ndarray]:
    """Fine-cadence observables of states ``q (M, N + 1)``: centre of mass ``com (M, 2)``
    (mean of the nodes), ``end_to_end (M, 2)`` (last node minus first) and ``orientation
    (M,)``, the angle from the x axis of the gyration tensor's dominant eigenvector, in
    ``(-pi/2, pi/2]`` (physics.md section 5 measures it from the flow direction: subtract
    ``flow.theta``, or :attr:`fiber.scene.Flow.array_theta` in a tilted array)."""
    return _shape_track(positions(q, ds))


def _shape_track(x: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`track` from node positions ``x (M, N, 2)``."""
    com = x.mean(axis=1)
    d = x - com[:, None, :]
    gxx, gyy = np.mean(d[..., 0] ** 2, axis=1), np.mean(d[..., 1] ** 2, axis=1)
    gxy = np.mean(d[..., 0] * d[..., 1], axis=1)
    phi = 0.5 * np.arctan2(2.0 * gxy, gxx - gyy)
    return {"com": com, "end_to_end": x[:, -1] - x[:, 0], "orientation": phi}


class CutOffError(ValueError):
    """A run file whose state and frames disagree: killed while a block of frames was written
    (HDF5 writes are not atomic); it cannot be resumed, only started again."""


def cut_off(f) -> str | None:
    """Why the open run file ``f`` cannot be resumed because it was cut off while a block of
    frames was written (its saved state and its last frame are at different steps), or ``None``.
    A file without a saved state (a tracer run) is never cut off."""
    k = f.dimensions["time"].size
    if "q_last_step" not in f.variables or k == 0:
        return None
    state, frame = int(f["q_last_step"][...]), int(f["step"][k - 1])
    if state == frame:
        return None
    return (f"the file was cut off while a frame was written (its state is at step {state}, "
            f"its last frame at step {frame})")


def contact_track(x: np.ndarray, shape, spacing) -> dict[str, np.ndarray]:
    """Pillar proximity of node positions ``x (M, N, 2)`` among pillars ``shape`` on the
    lattice ``spacing`` (one spacing, or the sides ``(S_x, S_y)``; pillar ``(i, j)`` at
    ``(i S_x, j S_y)``): ``gap (M,)`` the smallest
    signed node gap, ``pillar (M, 2)`` the index of that node's pillar and ``gap_other (M,)``
    the smallest gap among the nodes whose own pillar (that of their cell) is a different one
    (``inf`` if every node's is the same; a node's gap to a pillar other than its own is not
    computed).

    A node's pillar is that of its cell, the nearest one for the shapes mirror symmetric about
    both axes (:func:`flow.obstacle_kernels.lattice_gap`, ``reach = 0``); for others it is the
    home pillar, whose gap bounds the nearest one from above.
    """
    m, n, _ = x.shape
    periods = np.array(as_periods(spacing))
    finite = math.isfinite(periods[0])
    home = np.floor(x / periods + 0.5) if finite else np.zeros_like(x)
    local = x - home * (periods if finite else 0.0)
    g = shape.signed_distance(local.reshape(-1, 2))[0].reshape(m, n)
    k = np.argmin(g, axis=1)
    rows = np.arange(m)
    pillar = home[rows, k].astype(np.int32)
    other = np.any(home != pillar[:, None, :], axis=2)
    gap_other = np.where(other, g, np.inf).min(axis=1)
    return {"gap": g[rows, k], "pillar": pillar, "gap_other": gap_other}


class _FilamentFile:
    """Layout of a filament run file (see the module docstring)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        i = scene.integrator
        self.shape_every = i.shape_every or i.save_every
        obs = scene.obstacles
        self.pillars = None if obs is None else (obs.obstacle, obs.periods)

    def frame(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """The fine-cadence variables of one frame: :func:`track`, and among obstacles
        :func:`contact_track`."""
        x = positions(q, self.scene.filament.ds)  # once for both tracks
        out = _shape_track(x)
        if self.pillars is not None:
            out |= contact_track(x, *self.pillars)
        return out

    def create(self, f, q0: np.ndarray, state: dict[str, np.ndarray], members) -> None:
        m, nq = q0.shape
        f.dimensions = {"member": m, "time": None, "shape_time": None, "node": nq - 1,
                        "xy": 2, "dof": nq}
        f.create_variable("member", ("member",), np.int64)[:] = members
        f.create_variable("time", ("time",), float).attrs["units"] = "tau"
        f.create_variable("step", ("time",), np.int64)
        f.create_variable("com", ("member", "time", "xy"), float,
                          chunks=(m, 64, 2)).attrs["units"] = "a"
        f.create_variable("end_to_end", ("member", "time", "xy"), float,
                          chunks=(m, 64, 2)).attrs["units"] = "a"
        f.create_variable("orientation", ("member", "time"), float,
                          chunks=(m, 64)).attrs["units"] = "rad from the x axis"
        if self.pillars is not None:
            f.create_variable("gap", ("member", "time"), float,
                              chunks=(m, 64)).attrs["units"] = "a"
            f.create_variable("gap_other", ("member", "time"), float,
                              chunks=(m, 64)).attrs["units"] = "a"
            f.create_variable("pillar", ("member", "time", "xy"), np.int32,
                              chunks=(m, 64, 2)).attrs["units"] = "lattice index"
        f.create_variable("shape_time", ("shape_time",), float).attrs["units"] = "tau"
        f.create_variable("shape_step", ("shape_time",), np.int64)
        f.create_variable("x", ("member", "shape_time", "node", "xy"), float,
                          chunks=(m, 1, nq - 1, 2)).attrs["units"] = "a"
        f.create_variable("q", ("member", "shape_time", "dof"), float, chunks=(m, 1, nq))
        f.create_variable("q_last", ("member", "dof"), float)
        f.create_variable("q_last_step", (), np.int64)
        for name, value in state.items():
            extra = STATE_DIMS[name]
            for d, size in zip(extra, value.shape[1:]):
                if d not in f.dimensions:
                    f.dimensions[d] = size
            f.create_variable(f"state_{name}", ("member", *extra), value.dtype)

    def append(self, f, q: np.ndarray, step: int, state: dict[str, np.ndarray]) -> None:
        self.append_block(f, [(q, step, state)])

    def append_block(self, f, frames: list[tuple[np.ndarray, int, dict]]) -> None:
        """Write frames ``(q, step, state)`` (in step order) with one write per variable: a
        variable written frame by frame costs milliseconds per frame in HDF5, more than the
        steps between two frames (measured: 52 ms per frame against 8 ms of stepping)."""
        q_last, step_last, state = frames[-1]
        for name, value in state.items():  # the state first: a frame never lacks its state
            f[f"state_{name}"][...] = value
        f["q_last"][...] = q_last
        f["q_last_step"][...] = step_last
        qs = np.stack([fr[0] for fr in frames], axis=1)            # (M, n, dof)
        steps = np.array([fr[1] for fr in frames], dtype=np.int64)
        dt, ds = self.scene.integrator.dt, self.scene.filament.ds
        shaped = (steps % self.shape_every == 0) | (steps == self.scene.integrator.n_steps)
        if shaped.any():
            k, n = f.dimensions["shape_time"].size, int(shaped.sum())
            f.resize_dimension("shape_time", k + n)
            f["q"][:, k:k + n, :] = qs[:, shaped]
            f["x"][:, k:k + n, :, :] = positions(qs[:, shaped], ds)
            f["shape_time"][k:k + n] = steps[shaped] * dt
            f["shape_step"][k:k + n] = steps[shaped]
        m, n, dof = qs.shape
        k = f.dimensions["time"].size
        f.resize_dimension("time", k + n)
        for name, value in self.frame(qs.reshape(m * n, dof)).items():
            if name in f.variables:  # a file begun before the contact track keeps its layout
                f[name][:, k:k + n, ...] = value.reshape(m, n, *value.shape[1:])
        f["time"][k:k + n] = steps * dt
        f["step"][k:k + n] = steps  # last: a frame counts once its step is written

    def last(self, f) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if (why := cut_off(f)) is not None:
            raise CutOffError(f"--resume: {why}; start the run again")
        state = {name[len("state_"):]: np.array(f[name][...])
                 for name in f.variables if name.startswith("state_")}
        return np.array(f["q_last"][...]), state


class _TracerFile:
    """Layout of a tracer run file: ``x (member, time, xy)`` unwrapped positions and
    ``hits (member, time)`` the wall hits so far."""

    def __init__(self, scene: TracerScene):
        self.scene = scene

    def create(self, f, x0: np.ndarray, state, members) -> None:
        m = len(x0)
        f.dimensions = {"member": m, "time": None, "xy": 2}
        f.create_variable("member", ("member",), np.int64)[:] = members
        f.create_variable("time", ("time",), float).attrs["units"] = "a^2/D0"
        f.create_variable("step", ("time",), np.int64)
        f.create_variable("x", ("member", "time", "xy"), float,
                          chunks=(m, 256, 2)).attrs["units"] = "a"
        f.create_variable("hits", ("member", "time"), np.int64, chunks=(m, 256))

    def append(self, f, x: np.ndarray, step: int, state) -> None:
        self.append_block(f, x[:, None], state["hits"][:, None], np.array([step]))

    def append_block(self, f, xs: np.ndarray, hits: np.ndarray, steps: np.ndarray) -> None:
        k, n = f.dimensions["time"].size, len(steps)
        f.resize_dimension("time", k + n)
        f["x"][:, k:k + n, :] = xs
        f["hits"][:, k:k + n] = hits
        f["time"][k:k + n] = steps * self.scene.integrator.dt
        f["step"][k:k + n] = steps

    def last(self, f) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        k = f.dimensions["time"].size - 1
        return np.array(f["x"][:, k, :]), {"hits": np.array(f["hits"][:, k])}


#: Frames are written in blocks, at least every ``FLUSH_SECONDS`` of wall time: a killed run
#: loses at most that much work; any exception flushes what was computed. Each block opens and
#: closes the file: ``h5netcdf.File.flush`` does not flush HDF5's buffers (h5netcdf 1.9), so a
#: file held open loses everything since it was opened when the process is killed (measured: a
#: chunk killed after 97 000 steps kept its first frame only).
FLUSH_SECONDS, FLUSH_FRAMES = 2.0, 4096


def _flush(path: Path, layout, buffer: list) -> None:
    frames = buffer[:]
    buffer.clear()  # frames leave the buffer before they are written: never written twice
    if frames:
        with h5netcdf.File(path, "a") as f:
            layout.append_block(f, frames)


#: Tracer steps (members x steps) per kernel call of a tracer run: one block of frames.
TRACER_BLOCK_STEPS = 20_000_000


def _run_tracers(stepper, layout, path, x, members, step, hits, progress) -> None:
    """Tracer frames in blocks of about :data:`TRACER_BLOCK_STEPS` steps, one kernel call and
    one write each (a killed run loses at most the block in progress)."""
    integ = stepper.scene.integrator
    every, total = integ.save_every, integ.n_steps
    per_block = max(1, TRACER_BLOCK_STEPS // max(1, len(members) * every))
    while step < total:
        n_frames = min(per_block, (total - step) // every)
        if n_frames == 0:  # a last, shorter frame
            xs, hs = stepper.frames(x, members, step, 1, total - step, hits)
            steps = np.array([total])
        else:
            xs, hs = stepper.frames(x, members, step, n_frames, every, hits)
            steps = step + every * np.arange(1, n_frames + 1)
        with h5netcdf.File(path, "a") as f:  # closed per block: written to disk (_flush)
            layout.append_block(f, xs, hs, steps)
        if progress is not None:
            progress(int(steps[-1] - step))
        step = int(steps[-1])


def _last_frame(path: Path, scene, layout, members: np.ndarray):
    with h5netcdf.File(path, "r") as f:
        if f.attrs["scene_toml"] != scene.to_toml():
            raise ValueError(f"--resume: {path} was written for a different scene")
        if not np.array_equal(np.asarray(f["member"][:]), members):
            raise ValueError(f"--resume: {path} holds other ensemble members")
        k = f.dimensions["time"].size
        if k == 0:
            raise ValueError(f"--resume: {path} holds no frames")
        state, extra = layout.last(f)
        return state, int(f["step"][k - 1]), extra


def run_to_file(scene, path: str | Path, resume: bool = False, progress=None,
                members: np.ndarray | None = None, attrs: dict | None = None) -> Path:
    """Run ``scene`` (filament or tracer) writing frames to ``path``; ``progress(n_steps_done)``
    is called per frame (tracers: per block of frames). ``attrs``: further file attributes,
    set at the start and again on resume; a validation stamp among them (``validation.*``,
    :mod:`flow.stamps`) is combined on resume with the one the file was started under.

    ``members`` (default ``0..ensemble.size-1``) are the ensemble members to run: member ``m``
    has its own random stream and initial draw, so a chunk of an ensemble run alone equals the
    same members of the whole run (sweeps split ensembles this way).

    Raises :class:`~fiber.integrate.NonFiniteError` (member, step, time) if a filament blows up;
    every frame saved before that is kept in the file.
    """
    path = Path(path)
    integ = scene.integrator
    members = (np.arange(scene.ensemble.size) if members is None
               else np.asarray(members, dtype=np.int64))
    if (members.ndim != 1 or len(members) == 0 or len(np.unique(members)) != len(members)
            or members.min() < 0 or members.max() >= scene.ensemble.size):
        raise ValueError(f"members must be distinct indices in [0, ensemble.size = "
                         f"{scene.ensemble.size}), got {members.tolist()[:8]}")
    tracer = isinstance(scene, TracerScene)
    if tracer:
        stepper, layout = TracerStepper(scene), _TracerFile(scene)
    else:
        stepper, layout = stepper_for(scene), _FilamentFile(scene)
    if resume and path.exists():
        q, step, extra = _last_frame(path, scene, layout, members)
        if isinstance(stepper, ContactStepper):
            if not extra:
                raise ValueError(f"--resume: {path} holds no adaptive step state (written "
                                 "before obstacle runs saved it); start it again")
            stepper.restore(extra, step)
        log.info("resuming %s at step %d", path, step)
        if attrs:
            with h5netcdf.File(path, "a") as f:
                f.attrs.update(_resumed_attrs(dict(f.attrs), attrs))
    else:
        if path.exists() and not resume:
            raise ValueError(f"{path} exists (use --resume to continue it)")
        q = tracer_initial(scene, members) if tracer else initial_states(scene, members)
        step = 0
        extra = {"hits": np.zeros(len(members), np.int64)} if tracer else _checkpoint(
            stepper, len(members))
        path.parent.mkdir(parents=True, exist_ok=True)
        with h5netcdf.File(path, "w") as f:
            f.attrs.update(_attrs(scene) | dict(attrs or {}))
            layout.create(f, q, extra, members)
            layout.append(f, q, 0, extra)
    total = integ.n_steps
    if tracer:
        _run_tracers(stepper, layout, path, q, members, step, extra["hits"], progress)
        return path
    buffer: list = []
    last_flush = time.monotonic()
    try:
        while step < total:
            n = min(integ.save_every, total - step)
            stepper.advance(q, members, step, n)
            extra = _checkpoint(stepper, len(members))
            step += n
            buffer.append((q.copy(), step, {k: v.copy() for k, v in extra.items()}))
            if time.monotonic() - last_flush > FLUSH_SECONDS or len(buffer) >= FLUSH_FRAMES:
                _flush(path, layout, buffer)
                last_flush = time.monotonic()
            if progress is not None:
                progress(n)
    finally:  # an exception (or Ctrl-C) keeps every frame computed so far
        _flush(path, layout, buffer)
    if isinstance(stepper, ContactStepper) and integ.n_steps > 0:
        write_stats(stepper, path)  # rejection counts, accepted-dt statistics, gap histograms
    return path


__all__ = ["CutOffError", "contact_track", "cut_off", "run_to_file", "track"]
