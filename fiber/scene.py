"""A scene: what to simulate, as a frozen dataclass tree that round-trips to TOML.

Sections ``[filament]``, ``[flow]``, ``[integrator]``, ``[ensemble]`` (one field of :class:`Scene`
each), ``[obstacles]`` (:class:`fiber.contact.params.ObstacleParams`) and ``[physical]``
(:class:`fiber.physical.Physical`: laboratory units that set the dimensionless groups). Without an
``[obstacles]`` section a scene has no pillars and does no contact work, except a ``lattice`` flow: its own
pillars are hard obstacles by default (circles at ``flow.spacing``); running through them
without contact must be asked for (``[obstacles] rule = "none"``) and is written into the
scene's TOML and so into its run file. Units are those of
``physics.md`` section 3: lengths in pillar diameters ``a``, time in ``tau = 8 pi mu L^4/(B c)``.
Unknown keys and out-of-range values raise ``ValueError`` naming the key.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from flow.field import Extension, NoFlow, Shear, Uniform, VelocityField

from ._check import check as _check
from .contact.params import ObstacleParams
from .physical import Physical, derived_tables

FLOW_KINDS = ("none", "uniform", "shear", "extension", "lattice")
#: ``[filament] initial``: the given shape, or a draw from the Gibbs measure (:mod:`fiber.initial`).
INITIAL_KINDS = ("shape", "equilibrium")
#: ``[filament] hydrodynamics`` values.
HYDRODYNAMICS = ("local", "nonlocal")


@dataclass(frozen=True)
class Filament:
    """``[filament]``: the filament and its initial shape."""

    #: Length over pillar diameter ``ell = L/a``.
    L_over_a: float = 1.0
    #: Persistence length over length; ``inf`` = no thermal noise.
    lp_over_L: float = math.inf
    #: Slenderness ``c = -ln(alpha^2 e)``; default ``alpha = 0.01``.
    c: float = 8.2103
    #: Number of nodes ``N``.
    nodes: int = 32
    #: Initial orientation (radians from x).
    angle: float = 0.0
    #: Initial free-free bending mode (0: straight).
    mode: int = 0
    #: End deflection of that mode over ``L``.
    amplitude: float = 0.0
    #: Initial centre of mass, units of ``a``.
    center: tuple[float, float] = (0.0, 0.0)
    #: ``shape``: every member starts from the shape above; ``equilibrium``: each member drawn
    #: from the discrete chain's Gibbs measure (among pillars: restricted to outside them, centre
    #: of mass uniform over one cell), :mod:`fiber.initial`.
    initial: str = "shape"
    #: ``local``: the local drag of physics.md section 2; ``nonlocal``: with the non-local
    #: slender-body operator (physics.md section 7, :mod:`fiber.nonlocal_step`).
    hydrodynamics: str = "local"

    def __post_init__(self):
        object.__setattr__(self, "lp_over_L", float(self.lp_over_L))
        object.__setattr__(self, "center", tuple(float(v) for v in self.center))
        _check(0 < self.L_over_a < math.inf, "filament.L_over_a", "> 0 and finite", self.L_over_a)
        _check(self.lp_over_L > 0, "filament.lp_over_L", "> 0 (inf allowed)", self.lp_over_L)
        _check(0 < self.c < math.inf, "filament.c", "> 0 and finite", self.c)
        _check(isinstance(self.nodes, int) and self.nodes >= 8, "filament.nodes",
               "an integer >= 8", self.nodes)
        _check(isinstance(self.mode, int) and 0 <= self.mode <= 8, "filament.mode",
               "an integer in [0, 8]", self.mode)
        _check(abs(self.amplitude) <= 0.2, "filament.amplitude", "in [-0.2, 0.2] (small)",
               self.amplitude)
        _check(len(self.center) == 2, "filament.center", "a pair [x, y]", self.center)
        _check(self.initial in INITIAL_KINDS, "filament.initial", f"one of {INITIAL_KINDS}",
               self.initial)
        _check(self.hydrodynamics in HYDRODYNAMICS, "filament.hydrodynamics",
               f"one of {HYDRODYNAMICS}", self.hydrodynamics)

    @property
    def ds(self) -> float:
        """Segment length in units of ``a``."""
        return self.L_over_a / (self.nodes - 1)

    @property
    def kT(self) -> float:
        """Thermal energy in units of ``B/a``: ``(L/l_p) / ell``."""
        return 0.0 if math.isinf(self.lp_over_L) else 1.0 / (self.lp_over_L * self.L_over_a)


@dataclass(frozen=True)
class Flow:
    """``[flow]``: the imposed flow, ``x_t = mu_bar u(x) + ...``."""

    kind: str = "none"
    #: Elastoviscous number ``tau u_inf / a`` (uniform, lattice) or rate times ``tau``.
    mu_bar: float = 0.0
    #: Mean-flow direction (radians from the laboratory's x axis), uniform and lattice flows.
    theta: float = 0.0
    #: A tilted array (sorting devices tilt the array against the flow): the array's axes are
    #: turned by ``tilt`` (radians, counter-clockwise) against the laboratory's. Positions, the
    #: saved paths and the pillars (at ``(i, j) spacing``) are in the array's frame, in which the
    #: flow runs at :attr:`array_theta` ``= theta - tilt``: a tilted array is exactly the
    #: untilted one at that angle. :meth:`transport.observables.Track.in_lab` turns results into
    #: the laboratory frame. Uniform and lattice flows; written into a scene only when set.
    tilt: float = 0.0
    #: Lattice spacing ``lambda/a`` (lattice flow).
    spacing: float = 1.2
    #: A rectangular cell's spacing along y (lattice flow; 0: square). Must equal
    #: ``obstacles.spacing_y``; written into a scene only when set.
    spacing_y: float = 0.0
    #: Lattice flow: the table's grid, intervals per quadrant side (:mod:`flow.table`; the
    #: default is the validated table; half of it measures the table's share of an error).
    table_grid: int = 256

    def __post_init__(self):
        _check(self.kind in FLOW_KINDS, "flow.kind", f"one of {FLOW_KINDS}", self.kind)
        _check(0 <= self.mu_bar < math.inf, "flow.mu_bar", ">= 0 and finite", self.mu_bar)
        _check(math.isfinite(self.theta), "flow.theta", "finite", self.theta)
        _check(-math.pi <= self.tilt <= math.pi, "flow.tilt", "in [-pi, pi] (radians)", self.tilt)
        _check(self.tilt == 0.0 or self.kind in ("uniform", "lattice"), "flow.tilt",
               "0 unless flow.kind is 'uniform' or 'lattice' (the flows with a direction)",
               self.tilt)
        _check(self.spacing > 0.0, "flow.spacing", "> 0 (and wide enough that pillars do not "
               "overlap: obstacles.spacing, which must equal it, is checked against the shape)",
               self.spacing)
        _check(self.spacing_y == 0.0 or (self.spacing_y > 0.0 and self.kind == "lattice"),
               "flow.spacing_y", "0 (square) or, for a lattice flow, > 0", self.spacing_y)
        _check(isinstance(self.table_grid, int) and not isinstance(self.table_grid, bool)
               and 8 <= self.table_grid <= 4096, "flow.table_grid", "an integer in [8, 4096]",
               self.table_grid)

    @property
    def active(self) -> bool:
        return self.kind != "none" and self.mu_bar > 0

    @property
    def array_theta(self) -> float:
        """The mean-flow direction in the array's frame, the one simulated: ``theta - tilt``
        (``theta`` itself when the array is not tilted)."""
        return self.theta - self.tilt

    def field(self, lattice=None) -> VelocityField:
        """The velocity field ``u`` (multiplied by ``mu_bar`` in the equations).

        A ``lattice`` flow is tabulated for ``lattice`` (a :class:`flow.Lattice`; default:
        circular pillars at ``spacing``), built by BEM on first use, then read from the cache.
        """
        if self.kind == "lattice":
            return _lattice_field(self, lattice)
        return {"none": NoFlow(), "uniform": Uniform(1.0, self.array_theta), "shear": Shear(1.0),
                "extension": Extension(1.0)}[self.kind]


def _lattice_field(flow: Flow, lattice=None) -> VelocityField:
    """Tabulated flow through ``lattice`` (default: circular pillars at ``flow.spacing``)."""
    from flow import Lattice
    from flow.table import LatticeFlow
    from flow.table_store import cached_table

    return LatticeFlow(cached_table(lattice or Lattice(flow.spacing, spacing_y=flow.spacing_y
                                                       or None), flow.table_grid),
                       flow.array_theta)


def resolve_files(d: dict[str, Any], base: Path) -> dict[str, Any]:
    """The scene tables ``d`` with a relative ``[obstacles] file`` (a pillar outline) made
    relative to ``base``, the scene file's folder, as a user writing the scene expects."""
    ob = d.get("obstacles")
    if isinstance(ob, dict) and isinstance(ob.get("file"), str):
        path = Path(ob["file"]).expanduser()
        if not path.is_absolute():
            d = {**d, "obstacles": {**ob, "file": str((Path(base) / path).resolve())}}
    return d


def check_run_times(integ) -> None:
    """The ``[integrator]`` keys every scene kind shares: ``dt``, ``t_end``, ``save_every``,
    ``seed``."""
    _check(0 < integ.dt < math.inf, "integrator.dt", "> 0", integ.dt)
    _check(integ.dt <= integ.t_end < math.inf, "integrator.t_end", ">= dt and finite",
           integ.t_end)
    _check(isinstance(integ.save_every, int) and integ.save_every >= 1,
           "integrator.save_every", "an integer >= 1", integ.save_every)
    _check(isinstance(integ.seed, int) and 0 <= integ.seed < 2**63, "integrator.seed",
           "an integer in [0, 2^63)", integ.seed)


@dataclass(frozen=True)
class Integrator:
    """``[integrator]``: time stepping (times in units of ``tau``)."""

    dt: float = 1e-5
    t_end: float = 1e-2
    #: Steps between saved frames (centre of mass, end-to-end vector, orientation).
    save_every: int = 100
    seed: int = 0
    #: Steps between saved full shapes (a multiple of ``save_every``; 0: every frame).
    shape_every: int = 0
    #: Weight of the new step in the bending force (1/2: Crank-Nicolson, 1: backward Euler with
    #: the compensating bending noise); "auto": 1/2 without noise, 1 with noise
    #: (:func:`fiber.integrate.resolve_implicitness`).
    implicitness: float | str = "auto"
    #: Include the exact Ito drift (turn off only to measure its effect).
    ito_drift: bool = True
    #: Flow term: "euler" (explicit) or "trapezoid" (the flow velocity averaged over the step's
    #: two ends; :func:`fiber.kernels.flow_correction`).
    flow_term: str = "euler"
    #: With obstacles: the largest nodal displacement (units of ``a``) the flow correction may
    #: make in one step (the Euler step's error estimate); the step size follows it, at most
    #: ``dt``. 0: a fixed step (shrunk only on contact rejections). Needs ``flow_term =
    #: "trapezoid"``.
    flow_tolerance: float = 0.0

    def __post_init__(self):
        check_run_times(self)
        _check(isinstance(self.shape_every, int) and self.shape_every >= 0
               and self.shape_every % self.save_every == 0, "integrator.shape_every",
               "0 or a positive multiple of integrator.save_every", self.shape_every)
        _check(self.implicitness == "auto" or (not isinstance(self.implicitness, (str, bool))
                                               and 0.5 <= self.implicitness <= 1.0),
               "integrator.implicitness", "'auto' or a number in [0.5, 1]", self.implicitness)
        _check(self.flow_term in ("euler", "trapezoid", "heun"), "integrator.flow_term",
               "'euler', 'trapezoid' or 'heun'", self.flow_term)
        _check(not isinstance(self.flow_tolerance, bool) and isinstance(self.flow_tolerance,
                                                                        (int, float))
               and 0.0 <= self.flow_tolerance < 1.0, "integrator.flow_tolerance",
               "a number in [0, 1) (units of a; 0: fixed step)", self.flow_tolerance)
        _check(self.flow_tolerance == 0.0 or self.flow_term != "euler",
               "integrator.flow_tolerance", "0 unless integrator.flow_term is 'trapezoid' or "
               "'heun' (the error estimate is their correction)", self.flow_tolerance)

    @property
    def n_steps(self) -> int:
        return round(self.t_end / self.dt)


@dataclass(frozen=True)
class Ensemble:
    """``[ensemble]``: independent members (one random stream each)."""

    size: int = 1

    def __post_init__(self):
        _check(isinstance(self.size, int) and self.size >= 1, "ensemble.size",
               "an integer >= 1", self.size)


@dataclass(frozen=True)
class Scene:
    """A complete scene; each field is one TOML section."""

    filament: Filament = field(default_factory=Filament)
    flow: Flow = field(default_factory=Flow)
    integrator: Integrator = field(default_factory=Integrator)
    ensemble: Ensemble = field(default_factory=Ensemble)
    #: Pillars as obstacles (``None``: none; a lattice flow gets its own pillars, hard).
    obstacles: ObstacleParams | None = None
    #: The scene in laboratory units (:mod:`fiber.physical`), which set ``filament.L_over_a``,
    #: ``filament.c``, ``filament.lp_over_L`` and ``flow.mu_bar``; ``None``: dimensionless only.
    physical: Physical | None = None

    def __post_init__(self):
        if self.obstacles is None and self.flow.kind == "lattice":
            object.__setattr__(self, "obstacles", ObstacleParams(spacing=self.flow.spacing,
                                                                 spacing_y=self.flow.spacing_y))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scene:
        sections = {f.name: f for f in fields(cls)}
        unknown = set(d) - set(sections)
        if unknown:
            raise ValueError(f"unknown section(s) {sorted(unknown)}; allowed {sorted(sections)}")
        d, physical = derived_tables(d)  # [physical] sets the dimensionless groups
        obstacles = d.get("obstacles")
        if obstacles is not None and not isinstance(obstacles, dict):
            raise ValueError("[obstacles] must be a table")
        return cls(**{name: _section(f.default_factory, name, d.get(name, {}))
                      for name, f in sections.items() if name not in _OPTIONAL},
                   obstacles=None if obstacles is None else ObstacleParams.from_dict(obstacles),
                   physical=physical)

    @classmethod
    def load(cls, path: str | Path) -> Scene:
        with open(path, "rb") as fh:
            return cls.from_dict(resolve_files(tomllib.load(fh), Path(path).parent))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        out = {f.name: {g.name: getattr(getattr(self, f.name), g.name)
                        for g in fields(getattr(self, f.name))
                        if (f.name, g.name, getattr(getattr(self, f.name), g.name))
                        not in _OMIT_DEFAULT}
               for f in fields(self) if f.name not in _OPTIONAL}
        if self.obstacles is not None:
            out["obstacles"] = self.obstacles.to_dict()
        if self.physical is not None:  # both forms recorded; reloading checks they agree
            out["physical"] = self.physical.to_dict()
        return out

    def to_toml(self) -> str:
        return "\n".join(f"[{name}]\n" + "".join(f"{k} = {_toml_value(v)}\n"
                                                  for k, v in sec.items())
                         for name, sec in self.to_dict().items())

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_toml())


#: Sections that may be absent (``None``), not tables of defaults.
_OPTIONAL = ("obstacles", "physical")
#: Keys added after scenes were first written, left out of a scene's tables at their default
#: so that every earlier scene keeps its text (and its runs their content-named directories).
_OMIT_DEFAULT = {("filament", "hydrodynamics", "local"), ("flow", "tilt", 0.0),
                 ("flow", "spacing_y", 0.0)}


def _section(cls, name: str, values: dict[str, Any]):
    allowed = {f.name: f for f in fields(cls)}
    if not isinstance(values, dict):
        raise ValueError(f"[{name}] must be a table")
    for key in values:
        if key not in allowed:
            raise ValueError(f"unknown key {name}.{key}; allowed {sorted(allowed)}")
    kw = {}
    for key, v in values.items():
        default = getattr(cls(), key)
        if isinstance(v, str) and v.lower() in ("inf", "+inf") and isinstance(default, float):
            v = math.inf
        if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if isinstance(default, tuple) and isinstance(v, list):
            v = tuple(v)
        if type(v) is not type(default):
            raise ValueError(f"{name}.{key} must be of type {type(default).__name__}, got {v!r}")
        kw[key] = v
    return cls(**kw)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)
