"""Run a :class:`~fiber.scene.Scene`: its stepper (plain, or among pillars) and its frames.

The one place that picks the stepper, so neither :mod:`fiber.integrate` nor
:mod:`fiber.contact` imports the other's caller.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .contact.stepper import ContactStepper, contact_stepper_for, obstacle_flow
from .initial import initial_states
from .integrate import Stepper, Trajectory, run_states
from .scene import Scene


def stepper_for(scene: Scene) -> Stepper | ContactStepper:
    """The stepper of a scene: :class:`~fiber.contact.stepper.ContactStepper` among
    obstacles (rule ``hard`` or ``evans``; with ``hydrodynamics = "nonlocal"`` the hard rule's
    dense step), else :class:`~fiber.nonlocal_step.NonlocalStepper` with ``hydrodynamics =
    "nonlocal"`` or :class:`~fiber.integrate.Stepper` (same interface)."""
    i, fl, ob = scene.integrator, scene.flow, scene.obstacles
    if ob is not None and ob.rule != "none":
        return contact_stepper_for(scene)
    flow = obstacle_flow(scene) if ob is not None else (fl.field() if fl.active else None)
    return plain_stepper(scene.filament, i.dt, flow, fl.mu_bar, i.seed, i.implicitness,
                         i.ito_drift, i.flow_term)


def plain_stepper(filament, dt: float, flow=None, mu_bar: float = 1.0, seed: int = 0,
                  implicitness="auto", ito_drift: bool = True,
                  flow_term: str = "euler") -> Stepper:
    """The stepper of a filament without contact: :class:`~fiber.integrate.Stepper`, or
    :class:`~fiber.nonlocal_step.NonlocalStepper` when ``filament.hydrodynamics`` is
    ``"nonlocal"``."""
    if filament.hydrodynamics == "nonlocal":
        from .nonlocal_step import NonlocalStepper

        return NonlocalStepper(filament, dt, flow, mu_bar, seed, implicitness, ito_drift,
                               flow_term)
    return Stepper(filament, dt, flow, mu_bar, seed, implicitness, ito_drift,
                   flow_term=flow_term)


def scene_from_dict(d: dict) -> Scene:
    """A scene from its TOML tables: a filament :class:`~fiber.scene.Scene` (``[filament]``)
    or a point-tracer scene (``[tracer]``, :class:`fiber.tracer.TracerScene`)."""
    if "tracer" in d:
        if "filament" in d:
            raise ValueError("a scene has either [filament] or [tracer], not both")
        from .tracer import TracerScene

        return TracerScene.from_dict(d)
    return Scene.from_dict(d)


def load_scene(path) -> Scene:
    """:func:`scene_from_dict` of a TOML file (an outline ``[obstacles] file`` is read
    relative to the scene file, :func:`fiber.scene.resolve_files`)."""
    import tomllib

    from .scene import resolve_files

    with open(path, "rb") as fh:
        return scene_from_dict(resolve_files(tomllib.load(fh), Path(path).parent))


def simulate(scene: Scene) -> Trajectory:
    """Run a scene in memory (no file): frames every ``integrator.save_every`` steps."""
    i = scene.integrator
    members = np.arange(scene.ensemble.size)
    return run_states(stepper_for(scene), initial_states(scene), members, i.n_steps, i.save_every)


__all__ = ["initial_states", "load_scene", "plain_stepper", "scene_from_dict", "simulate",
           "stepper_for"]
