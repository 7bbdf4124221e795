"""Brownian point tracers in the pillar lattice: the transport pipeline's exact test bed.

A tracer scene has a ``[tracer]`` section instead of ``[filament]`` (physics.md section 6).
Units: length ``a`` (pillar diameter), time ``a^2 / D_0``; the Peclet number
``Pe = u_inf a / D_0`` (``u_inf`` the superficial velocity) sets the flow, so ``flow.mu_bar``
(a filament parameter) is refused. Dynamics, one Euler-Maruyama step::

    x' = x + Pe u(x) dt + sqrt(2 dt) xi,    xi ~ N(0, I),

with, by default (``[integrator] drift = "heun"``), the trapezoidal flow term
``Pe (u(x) + u(x*)) dt / 2`` at the predictor ``x*`` above (same noise): the Euler flow term
biases the mean velocity by O(dt) (measured: -1 % across the flow at ``Pe = 10``,
``Theta = pi/6``, ``dt = 2.5e-4``). Then, if ``x'`` lies inside a pillar (signed distance ``g < 0``, outward normal ``p`` at the
nearest boundary point), the hard contact of physics.md section 4a for a single point:
``reflection`` (default) mirrors the overshoot, ``x' - 2 g p`` (weak order 1; Bossy, Gobet &
Talay 2004), ``projection`` puts it on the wall, ``x' - g p`` (order 1/2 in boundary
statistics). Member ``m`` draws from its own counter-based stream ``(seed, m)``
(:mod:`fiber.rng`) and starts from its own draw of the stationary density (uniform over the
fluid of one cell), so a member's path does not depend on the ensemble, on chunking or on the
thread count. Positions are never wrapped: the kernels fold them into the cell for the flow
and gap lookups, and run files hold the unwrapped path.

The kernel takes the flow and the pillar shape as integer kinds (no function arguments), so
numba's on-disk cache serves every process.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numba import njit, prange

from flow import obstacle_kernels as ok
from flow.field import FLOW_UNIFORM, FLOW_ZERO, velocity_at
from flow.obstacle_kernels import SHAPE_NONE

from .contact.params import ObstacleParams, check_same_cell
from .initial import member_rng
from .rng import fill_normals, stream_key
from .scene import Ensemble, Flow, _check, _section, _toml_value, check_run_times

#: ``[flow] kind`` values a tracer scene accepts.
TRACER_FLOW_KINDS = ("none", "uniform", "lattice")
#: ``[tracer] initial``: the stationary density (uniform over the fluid of one cell) or a point.
TRACER_INITIAL = ("uniform", "point")
#: Obstacle keys that mean something for a point (the rest belong to filament contact).
TRACER_OBSTACLE_KEYS = ("shape", "spacing", "spacing_y", "rule", "scheme")
#: Flow-term schemes (``[integrator] drift``).
DRIFTS = ("heun", "euler")
#: Wall treatments (``[obstacles] scheme``; ``auto`` is reflection).
TRACER_SCHEMES = ("auto", "reflection", "projection")

#: Reflections tried before a step falls back to the projection (a mirrored point can land in
#: a neighbouring pillar only if the overshoot exceeds the gap between pillars).
MAX_REFLECTIONS = 4


@dataclass(frozen=True)
class Tracer:
    """``[tracer]``: a Brownian point (``D_0 = 1``)."""

    #: ``Pe = u_inf a / D_0``; 0 is pure diffusion.
    peclet: float = 0.0
    #: ``uniform``: each member drawn uniformly over the fluid of one cell (stationary);
    #: ``point``: every member starts at ``position``.
    initial: str = "uniform"
    #: Start of every member when ``initial = "point"`` (units of ``a``).
    position: tuple[float, float] = (0.6, 0.6)

    def __post_init__(self):
        object.__setattr__(self, "position", tuple(float(v) for v in self.position))
        _check(0 <= self.peclet < math.inf, "tracer.peclet", ">= 0 and finite", self.peclet)
        _check(self.initial in TRACER_INITIAL, "tracer.initial", f"one of {TRACER_INITIAL}",
               self.initial)
        _check(len(self.position) == 2 and all(math.isfinite(v) for v in self.position),
               "tracer.position", "a pair of finite numbers [x, y]", self.position)


@dataclass(frozen=True)
class TracerIntegrator:
    """``[integrator]`` of a tracer scene (times in units of ``a^2 / D_0``)."""

    dt: float = 1e-4
    t_end: float = 1.0
    #: Steps between saved positions.
    save_every: int = 100
    seed: int = 0
    #: Flow term: ``heun`` (predictor-corrector, second order for the drift) or ``euler``.
    drift: str = "heun"

    def __post_init__(self):
        _check(self.drift in DRIFTS, "integrator.drift", f"one of {DRIFTS}", self.drift)
        check_run_times(self)

    @property
    def n_steps(self) -> int:
        return round(self.t_end / self.dt)


@dataclass(frozen=True)
class TracerScene:
    """A point-tracer scene: ``[tracer] [flow] [integrator] [ensemble] [obstacles]``.

    A ``lattice`` flow brings its own pillars (hard, reflecting) unless ``[obstacles]`` says
    otherwise; ``[obstacles]`` takes ``shape`` (and its parameters), ``spacing``, ``rule``
    (``hard`` or ``none``) and ``scheme`` (:data:`TRACER_SCHEMES`).
    """

    tracer: Tracer = field(default_factory=Tracer)
    flow: Flow = field(default_factory=Flow)
    integrator: TracerIntegrator = field(default_factory=TracerIntegrator)
    ensemble: Ensemble = field(default_factory=Ensemble)
    obstacles: ObstacleParams | None = None

    #: Units written into run files.
    time_unit = "a^2/D0"
    length_unit = "a"

    def __post_init__(self):
        fl, ob = self.flow, self.obstacles
        _check(fl.kind in TRACER_FLOW_KINDS, "flow.kind", f"one of {TRACER_FLOW_KINDS} for a "
               "tracer", fl.kind)
        if ob is None and fl.kind == "lattice":
            object.__setattr__(self, "obstacles", ObstacleParams(spacing=fl.spacing,
                                                                 spacing_y=fl.spacing_y))
            ob = self.obstacles
        if ob is not None:
            _check(ob.rule in ("hard", "none"), "obstacles.rule", "'hard' or 'none' for a "
                   "tracer", ob.rule)
            _check(ob.scheme in TRACER_SCHEMES, "obstacles.scheme",
                   f"one of {TRACER_SCHEMES} for a tracer", ob.scheme)
            if fl.kind == "lattice":
                check_same_cell(fl, ob)
        if self.tracer.peclet > 0 and fl.kind == "none":
            raise ValueError(f"tracer.peclet = {self.tracer.peclet!r} needs a flow: set "
                             "flow.kind to 'lattice' or 'uniform' (or peclet = 0)")
        if fl.kind == "uniform" and ob is not None and ob.rule != "none":
            raise ValueError("flow.kind = 'uniform' with hard pillars is no Stokes flow past "
                             "them; use flow.kind = 'lattice' (or obstacles.rule = 'none')")
        if self.tracer.initial == "uniform" and (ob is None or not math.isfinite(ob.spacing)):
            raise ValueError("tracer.initial = 'uniform' needs a pillar lattice (a finite "
                             "obstacles.spacing); use 'point' otherwise")

    @property
    def walls(self) -> bool:
        """Whether pillars reflect tracers."""
        return self.obstacles is not None and self.obstacles.rule == "hard"

    @property
    def reflects(self) -> bool:
        return self.obstacles is None or self.obstacles.scheme in ("auto", "reflection")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TracerScene:
        sections = {f.name: f for f in fields(cls)}
        unknown = set(d) - set(sections)
        if unknown:
            raise ValueError(f"unknown section(s) {sorted(unknown)} in a tracer scene; allowed "
                             f"{sorted(sections)}")
        flow = d.get("flow", {})
        if isinstance(flow, dict) and "mu_bar" in flow:
            raise ValueError("flow.mu_bar is refused for tracers: their flow strength is "
                             "tracer.peclet (Pe = u_inf a / D_0)")
        ob = d.get("obstacles")
        if ob is not None:
            if not isinstance(ob, dict):
                raise ValueError("[obstacles] must be a table")
            from flow.shapes import SHAPES

            kind = ob.get("shape", "circle")
            shape_keys = {f.name for f in fields(SHAPES[kind])} if kind in SHAPES else set()
            bad = set(ob) - set(TRACER_OBSTACLE_KEYS) - shape_keys
            if bad:
                raise ValueError(f"obstacles key(s) {sorted(bad)} apply to filaments only; a "
                                 f"tracer scene allows {sorted(set(TRACER_OBSTACLE_KEYS))} and "
                                 "the shape's parameters")
        tracer = _section(Tracer, "tracer", d.get("tracer", {}))
        return cls(tracer=tracer, flow=_section(Flow, "flow", flow),
                   integrator=_section(TracerIntegrator, "integrator", d.get("integrator", {})),
                   ensemble=_section(Ensemble, "ensemble", d.get("ensemble", {})),
                   obstacles=None if ob is None else ObstacleParams.from_dict(ob))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        out = {name: {g.name: getattr(getattr(self, name), g.name)
                      for g in fields(getattr(self, name))}
               for name in ("tracer", "flow", "integrator", "ensemble")}
        del out["flow"]["mu_bar"]
        for key in ("tilt", "spacing_y"):  # added later: earlier scenes keep their text
            if out["flow"][key] == 0.0:
                del out["flow"][key]
        if self.obstacles is not None:
            full = self.obstacles.to_dict()
            shape_keys = set(full) - {"spacing", "spacing_y", "rule", "delta", "search_radius",
                                      "scheme", "eps_c", "m", "push_limit"}
            out["obstacles"] = {k: v for k, v in full.items()
                                if k in TRACER_OBSTACLE_KEYS or k in shape_keys}
        return out

    def to_toml(self) -> str:
        return "\n".join(f"[{name}]\n" + "".join(f"{k} = {_toml_value(v)}\n"
                                                  for k, v in sec.items())
                         for name, sec in self.to_dict().items())

    def save(self, path) -> None:
        from pathlib import Path

        Path(path).write_text(self.to_toml())


# --------------------------------------------------------------------------- kernel


@njit(cache=True)
def tracer_gaps(shape_kind, oparams, periods, reach, pts, g):
    """Signed distance of every row of ``pts (n, 2)`` to the nearest pillar into ``g``."""
    for i in range(pts.shape[0]):
        g[i] = ok.lattice_gap(shape_kind, oparams, periods, reach, pts[i, 0], pts[i, 1])[0]


@njit(cache=True, parallel=True)
def advance_tracers(x, members, seed, step0, n_frames, every, par, flow_kind, fdata,
                    shape_kind, oparams, periods, reach, hits, out_x, out_hits):
    """Advance tracers ``x (M, 2)`` by ``n_frames * every`` steps in place (parallel over
    members), recording the positions ``out_x (M, n_frames, 2)`` and the wall hits so far
    ``out_hits (M, n_frames)`` after every ``every`` steps.

    ``par = [dt, Pe, reflect, heun]``; member ``m`` draws the two normals of global step
    ``step0 + k`` from stream ``members[m]``. ``hits[m]`` counts the steps that ended inside a
    pillar and were sent back (reflected or projected).
    """
    dt, pe, reflect, heun = par[0], par[1], par[2] != 0.0, par[3] != 0.0
    amp = math.sqrt(2.0 * dt)
    for m in prange(x.shape[0]):
        key = stream_key(seed, members[m])
        z = np.empty(2)
        px, py = x[m, 0], x[m, 1]
        count = hits[m]
        for f in range(n_frames):
            for j in range(every):
                fill_normals(key, step0 + f * every + j, z)
                ux, uy = 0.0, 0.0
                if flow_kind != FLOW_ZERO:
                    ux, uy = velocity_at(flow_kind, fdata, px, py)
                nx = px + pe * ux * dt + amp * z[0]
                ny = py + pe * uy * dt + amp * z[1]
                if heun and flow_kind != FLOW_ZERO:
                    # predictor (brought back into the fluid if it landed in a pillar), then
                    # the trapezoidal drift with the same noise (weak order 2 for additive noise)
                    if shape_kind != SHAPE_NONE:
                        g, gx, gy = ok.lattice_gap(shape_kind, oparams, periods, reach, nx, ny)
                        if g < 0.0:
                            nx -= 2.0 * g * gx
                            ny -= 2.0 * g * gy
                    vx, vy = velocity_at(flow_kind, fdata, nx, ny)
                    nx = px + 0.5 * pe * (ux + vx) * dt + amp * z[0]
                    ny = py + 0.5 * pe * (uy + vy) * dt + amp * z[1]
                if shape_kind != SHAPE_NONE:
                    g, gx, gy = ok.lattice_gap(shape_kind, oparams, periods, reach, nx, ny)
                    if g < 0.0:
                        count += 1
                        if reflect:
                            for _ in range(MAX_REFLECTIONS):
                                nx -= 2.0 * g * gx
                                ny -= 2.0 * g * gy
                                g, gx, gy = ok.lattice_gap(shape_kind, oparams, periods,
                                                           reach, nx, ny)
                                if g >= 0.0:
                                    break
                        for _ in range(MAX_REFLECTIONS):  # projection (or a reflection that
                            if g >= -1e-14:              # kept landing inside): onto the wall
                                break
                            nx -= g * gx
                            ny -= g * gy
                            g, gx, gy = ok.lattice_gap(shape_kind, oparams, periods, reach, nx, ny)
                px, py = nx, ny
            out_x[m, f, 0], out_x[m, f, 1] = px, py
            out_hits[m, f] = count
        x[m, 0], x[m, 1] = px, py
        hits[m] = count


def advance_tracers_reference(x, members, seed, step0, n_steps, dt, pe, reflect, velocity,
                              gap, heun=True):
    """NumPy reference of :func:`advance_tracers` (one reflection or projection per step):
    ``velocity(pts) -> (n, 2)``, ``gap(pts) -> (g, normal)`` vectorised callables."""
    from .rng import normals_reference

    x = np.array(x, dtype=float)
    z = np.array([[normals_reference(seed, int(m), step0 + k, 2) for k in range(n_steps)]
                  for m in members])
    for k in range(n_steps):
        u = velocity(x)
        noise = math.sqrt(2 * dt) * z[:, k]
        new = x + pe * u * dt + noise
        if heun:
            g, p = gap(new)
            pred = new - 2.0 * np.minimum(g, 0.0)[:, None] * p
            new = x + 0.5 * pe * (u + velocity(pred)) * dt + noise
        g, p = gap(new)
        inside = g < 0
        new[inside] -= (2.0 if reflect else 1.0) * g[inside, None] * p[inside]
        x = new
    return x


# --------------------------------------------------------------------------- stepper


class TracerWalls:
    """The reflecting pillars of a tracer scene as kernel arguments ``(shape kind, params,
    periods, reach)`` (:data:`SHAPE_NONE` without walls), with a NumPy-facing ``gaps``."""

    def __init__(self, scene: TracerScene):
        self.kernel_args = (SHAPE_NONE, np.zeros(1), (1.0, 1.0), 0)
        if scene.walls:
            ob = scene.obstacles
            self.kernel_args = (*ob.obstacle.distance_kernel(),
                                ob.periods, 0 if ob.obstacle.mirror_symmetric else 1)

    def gaps(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance of points ``(n, 2)`` to the nearest pillar (``inf`` without walls)."""
        pts = np.ascontiguousarray(pts, dtype=float).reshape(-1, 2)
        g = np.empty(len(pts))
        tracer_gaps(*self.kernel_args, pts, g)
        return g


class TracerStepper:
    """Constants of one tracer scene and the kernel call ``advance(x, members, step0, n)``."""

    def __init__(self, scene: TracerScene):
        self.scene = scene
        i, fl = scene.integrator, scene.flow
        self.dt, self.seed = float(i.dt), int(i.seed)
        pe = scene.tracer.peclet
        self.flow_kind, self.fdata = FLOW_ZERO, np.zeros(1)
        if pe > 0 and fl.kind == "uniform":
            self.flow_kind = FLOW_UNIFORM
            self.fdata = np.array([math.cos(fl.array_theta), math.sin(fl.array_theta)])
        elif pe > 0 and fl.kind == "lattice":
            field_ = lattice_field(scene)
            self.flow_kind, self.fdata = field_.kernel()
        self.walls = TracerWalls(scene)
        self.par = np.array([self.dt, pe, 1.0 if scene.reflects else 0.0,
                             1.0 if i.drift == "heun" else 0.0])

    def gaps(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance of points ``(n, 2)`` to the nearest pillar (``inf`` without walls)."""
        return self.walls.gaps(pts)

    def advance(self, x: np.ndarray, members: np.ndarray, step0: int, n_steps: int,
                hits: np.ndarray) -> None:
        """Advance ``x (M, 2)`` by ``n_steps`` in place; ``hits (M,)`` accumulates wall hits."""
        self.frames(x, members, step0, 1, n_steps, hits)

    def frames(self, x: np.ndarray, members: np.ndarray, step0: int, n_frames: int,
               every: int, hits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``x`` by ``n_frames * every`` steps in place in one kernel call; returns the
        positions ``(M, n_frames, 2)`` and cumulative wall hits ``(M, n_frames)`` after every
        ``every`` steps."""
        members = np.asarray(members, dtype=np.int64)
        out_x = np.empty((len(x), n_frames, 2))
        out_h = np.empty((len(x), n_frames), dtype=np.int64)
        advance_tracers(x, members, self.seed, int(step0), int(n_frames), int(every),
                        self.par, self.flow_kind, self.fdata, *self.walls.kernel_args, hits,
                        out_x, out_h)
        if not np.all(np.isfinite(x)):
            m = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
            raise RuntimeError(f"tracer member {int(members[m])} became non-finite")
        return out_x, out_h


def lattice_field(scene: TracerScene):
    """The tabulated lattice flow of a tracer scene (built by BEM once, then cached)."""
    from flow.table import LatticeFlow
    from flow.table_store import cached_table

    return LatticeFlow(cached_table(scene.obstacles.lattice(), scene.flow.table_grid),
                       scene.flow.array_theta)


def tracer_initial(scene: TracerScene, members: np.ndarray) -> np.ndarray:
    """Initial positions ``(len(members), 2)``: uniform over the fluid of the cell
    ``[0, S_x) x [0, S_y)`` (member ``m`` from its own stream), or ``tracer.position``."""
    tr = scene.tracer
    members = np.asarray(members, dtype=np.int64)
    if tr.initial == "point":
        x = np.repeat(np.asarray(tr.position, dtype=float)[None], len(members), axis=0)
        if np.any(TracerWalls(scene).gaps(x) < 0):
            raise ValueError(f"tracer.position {tr.position} lies inside a pillar")
        return x
    walls = TracerWalls(scene)  # the pillars only: no flow table is loaded for the draw
    S = np.array(scene.obstacles.periods)
    out = np.empty((len(members), 2))
    for k, m in enumerate(members):
        rng = member_rng(scene.integrator.seed, int(m))
        while True:
            p = rng.uniform(0.0, S, (64, 2))
            ok_ = walls.gaps(p) >= 0.0
            if ok_.any():
                out[k] = p[np.argmax(ok_)]
                break
    return out
