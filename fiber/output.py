"""Run a scene into a NetCDF file (h5netcdf), frame by frame, resumable.

Variables: ``x (member, time, node, xy)`` unwrapped node positions in units of ``a``,
``q (member, time, dof)`` the integrator state (exact resume), ``time (time)`` in units of
``tau``, ``step (time)``. Attributes: the scene as TOML (``scene_toml``), every scene parameter
as ``section.key`` and the code version. The ``time`` dimension is unlimited and grows by one
frame per save, so an interrupted run keeps every saved frame and ``resume`` continues from the
last one with the same random streams (results identical to an uninterrupted run). Obstacle
scenes also save, per frame, the adaptive step state (``state_<name> (member, time, ...)``,
:meth:`fiber.contact.stepper.ContactStepper.checkpoint`) that their resume restores.
"""
from __future__ import annotations

import logging
import subprocess
from importlib.metadata import version
from pathlib import Path

import h5netcdf
import numpy as np

from .contact.stepper import STATE_DIMS, ContactStepper, write_stats
from .geometry import positions
from .integrate import Stepper
from .run import initial_states, stepper_for
from .scene import Scene

log = logging.getLogger(__name__)


def code_version() -> str:
    """Package version and, inside a git checkout, the commit."""
    v = version("postarray")
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], check=False,
                          capture_output=True, text=True)
    return f"{v}+g{proc.stdout.strip()}" if proc.returncode == 0 else v


def _attrs(scene: Scene) -> dict:
    out = {"scene_toml": scene.to_toml(), "code_version": code_version(),
           "units": "lengths in pillar diameters a; time in tau = 8 pi mu L^4/(B c)"}
    for sec, values in scene.to_dict().items():
        for k, v in values.items():
            out[f"{sec}.{k}"] = np.asarray(v, dtype=float) if isinstance(v, tuple) else (
                int(v) if isinstance(v, bool) else v)
    return out


def _checkpoint(stepper: Stepper | ContactStepper, members: int) -> dict[str, np.ndarray]:
    """State beyond ``q`` that a resume needs: none for the plain stepper (its state is ``q``
    and the step), the adaptive step state among obstacles."""
    return stepper.checkpoint(members) if isinstance(stepper, ContactStepper) else {}


def _create(path: Path, scene: Scene, q0: np.ndarray, state: dict[str, np.ndarray],
            members: np.ndarray) -> None:
    m, nq = q0.shape
    with h5netcdf.File(path, "w") as f:
        f.dimensions = {"member": m, "time": None, "node": nq - 1, "xy": 2, "dof": nq}
        f.attrs.update(_attrs(scene))
        f.create_variable("x", ("member", "time", "node", "xy"), float,
                          chunks=(m, 1, nq - 1, 2)).attrs["units"] = "a"
        f.create_variable("q", ("member", "time", "dof"), float, chunks=(m, 1, nq))
        f.create_variable("time", ("time",), float).attrs["units"] = "tau"
        f.create_variable("step", ("time",), np.int64)
        f.create_variable("member", ("member",), np.int64)[:] = members
        for name, value in state.items():
            extra = STATE_DIMS[name]
            for d, size in zip(extra, value.shape[1:]):
                if d not in f.dimensions:
                    f.dimensions[d] = size
            f.create_variable(f"state_{name}", ("member", "time", *extra), value.dtype,
                              chunks=(m, 1, *value.shape[1:]))
    _append(path, q0, 0, scene, state)


def _append(path: Path, q: np.ndarray, step: int, scene: Scene,
            state: dict[str, np.ndarray]) -> None:
    with h5netcdf.File(path, "a") as f:
        k = f.dimensions["time"].size
        f.resize_dimension("time", k + 1)
        for name, value in state.items():  # before the frame's step: a frame has its state
            f[f"state_{name}"][:, k, ...] = value
        f["q"][:, k, :] = q
        f["x"][:, k, :, :] = positions(q, scene.filament.ds)
        f["time"][k] = step * scene.integrator.dt
        f["step"][k] = step


def _last_frame(path: Path, scene: Scene,
                members: np.ndarray) -> tuple[np.ndarray, int, dict[str, np.ndarray]]:
    with h5netcdf.File(path, "r") as f:
        if f.attrs["scene_toml"] != scene.to_toml():
            raise ValueError(f"--resume: {path} was written for a different scene")
        if not np.array_equal(np.asarray(f["member"][:]), members):
            raise ValueError(f"--resume: {path} holds other ensemble members")
        k = f.dimensions["time"].size
        if k == 0:
            raise ValueError(f"--resume: {path} holds no frames")
        state = {name[len("state_"):]: np.array(f[name][:, k - 1, ...])
                 for name in f.variables if name.startswith("state_")}
        return np.array(f["q"][:, k - 1, :]), int(f["step"][k - 1]), state


def run_to_file(scene: Scene, path: str | Path, resume: bool = False, progress=None,
                members: np.ndarray | None = None) -> Path:
    """Run ``scene`` writing frames to ``path``; ``progress(n_steps_done)`` is called per frame.

    ``members`` (default ``0..ensemble.size-1``) are the ensemble members to run: member ``m``
    has its own random stream and initial draw, so a chunk of an ensemble run alone equals the
    same members of the whole run (sweeps split ensembles this way).

    Raises :class:`~fiber.integrate.NonFiniteError` (member, step, time) if a filament blows up;
    every frame saved before that is kept in the file.
    """
    path = Path(path)
    integ = scene.integrator
    stepper = stepper_for(scene)
    members = (np.arange(scene.ensemble.size) if members is None
               else np.asarray(members, dtype=np.int64))
    if resume and path.exists():
        q, step, state = _last_frame(path, scene, members)
        if isinstance(stepper, ContactStepper):
            if not state:
                raise ValueError(f"--resume: {path} holds no adaptive step state (written "
                                 "before obstacle runs saved it); start it again")
            stepper.restore(state, step)
        log.info("resuming %s at step %d", path, step)
    else:
        if path.exists() and not resume:
            raise ValueError(f"{path} exists (use --resume to continue it)")
        q, step = initial_states(scene, members), 0
        path.parent.mkdir(parents=True, exist_ok=True)
        _create(path, scene, q, _checkpoint(stepper, len(members)), members)
    total = integ.n_steps
    while step < total:
        n = min(integ.save_every, total - step)
        stepper.advance(q, members, step, n)
        step += n
        _append(path, q, step, scene, _checkpoint(stepper, len(members)))
        if progress is not None:
            progress(n)
    if isinstance(stepper, ContactStepper) and integ.n_steps > 0:
        write_stats(stepper, path)  # rejection counts, accepted-dt statistics, gap histograms
    return path


__all__ = ["code_version", "run_to_file"]
