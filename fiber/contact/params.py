"""Pillars as obstacles: the ``[obstacles]`` scene section, its lattice and step-size control.

:class:`ObstacleParams` is the problem description (what a scene says: shape, spacing, contact
rule and its parameters); :class:`ObstacleLattice` binds it to the geometry kernels for one
filament length; :class:`AdaptiveStep` is the reject-and-retry ``dt`` rule in Python form (the
njit loop is :func:`fiber.contact.loop.advance_contact`).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from flow import obstacle_kernels as ok
from flow.lattice import Lattice
from flow.shapes import SHAPES, Shape, make_shape

from . import evans as ck

log = logging.getLogger(__name__)

#: Contact rules a scene may name (``[obstacles] rule``): the hard, frictionless contact of
#: physics.md s.4a (the reference), the paper's rule of s.4b, or ``none`` (the pillars shape the
#: flow but do not stop filaments; only on request, and written into the run file).
RULES = ("hard", "evans", "none")
#: Hard-rule schemes (``[obstacles] scheme``).
SCHEMES = ("auto", "projection", "reflection", "hold")
#: Longest side of a rectangular cell over its shortest: the neighbour search of
#: :func:`flow.obstacle_kernels.lattice_gap` is exact up to ``sqrt(3)``.
MAX_ASPECT = math.sqrt(3.0)


def _freeze(value: Any) -> Any:
    """Nested lists (polygon vertices from TOML) as nested tuples, so parameters hash."""
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    return value


def _finite(name: str, value: Any, lo: float, hi: float, *, allow_inf: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    ok = ok and (value == math.inf and allow_inf or math.isfinite(value) and lo < value < hi)
    if not ok:
        raise ValueError(f"{name} must be a number in ({lo:g}, {hi:g}), got {value!r}")


@dataclass(frozen=True)
class ObstacleParams:
    """The ``[obstacles]`` section: pillar shape, lattice spacing and contact rule.

    Lengths in units of the pillar diameter ``a``, except the cut-off ``eps_c``, which is in
    units of the filament length ``L`` (the key ``eps_c`` holds ``eps_c / L``). ``rule``
    picks the contact (:data:`RULES`); ``delta`` and ``search_radius`` belong to the hard rule,
    ``m`` and ``push_limit`` to the paper's; ``eps_c`` is the paper's layer and, for both
    rules, the gap below which a step counts as in contact (contact time, episodes).
    ``spacing = inf`` is a single isolated pillar at the origin (contact stress tests in uniform
    flow; a lattice flow needs a finite spacing).
    """

    #: Shape key in :data:`flow.shapes.SHAPES` (circle, ellipse, rounded_square, polygon).
    shape: str = "circle"
    #: The shape's parameters (circle: ``diameter`` = 1); in TOML they sit beside ``shape``.
    shape_params: tuple[tuple[str, Any], ...] = ()
    #: Centre-to-centre spacing ``lambda / a`` (paper: 1.2); ``inf`` for one pillar.
    spacing: float = 1.2
    #: Contact rule (:data:`RULES`): ``hard`` (physics.md s.4a), ``evans`` (the paper's, s.4b)
    #: or ``none``.
    rule: str = "hard"
    #: Hard rule: target gap of the linearised complementarity, units of ``a``. Small beside
    #: every gap the statistics resolve (its shift of the wall biases ``P(gap < 0.01 a)`` by
    #: about ``delta / 0.01 a`` = 0.1 %) and large beside round-off. The angle update's
    #: second-order error is often larger; the repair passes absorb it (measured, validation
    #: ``contact``: 4 % to 67 % of the steps repaired, under 5 % retried).
    delta: float = 1e-5
    #: Hard rule: nodes closer than this to a pillar (units of ``a``) get a contact row at the
    #: start of a step; a node from farther away that would end inside gets one in a repair.
    search_radius: float = 0.05
    #: Hard rule: what a trial step that ends inside a pillar becomes. ``projection``: the
    #: contact forces of the LCP put it on the boundary; ``reflection``: the overshoot is
    #: mirrored (twice the projection's forces); ``hold``: a penetration caused by the step's
    #: noise holds the state for that step (exact for the restricted Gibbs measure whatever
    #: ``dt``, :func:`fiber.contact.hard._hold_verdict`), one caused by its deterministic part
    #: gets the projection; ``auto``: ``hold`` with noise and no flow (the target is then the
    #: restricted Gibbs measure), ``projection`` otherwise (with flow, holding freezes the
    #: filament: measured in the wrapping case, 70 % of the steps held and the COM speed halved
    #: at every ``dt`` tried; projection converges in ``dt``).
    scheme: str = "auto"
    #: Contact cut-off in units of ``L``, i.e. ``eps_c / L`` (paper: 0.005).
    eps_c: float = 0.005
    #: Exponent of the repulsion factor ``1 - (eps_c / g)^m`` (paper: 4).
    m: float = 4.0
    #: Extra rejection: a step whose contact correction moves a node by more than
    #: ``push_limit * eps_c`` is rejected (:func:`~fiber.contact.evans.member_max_push`;
    #: ``2 / m`` is the explicit stability bound). 0 = off, the bare paper rule, which at the
    #: paper's ``dt`` throws pressed filaments out of the contact layer by whole pillar
    #: diameters (measured: 4 a within 4e-5 tau at mu_bar = 1e4, dt = 2e-7). Nonzero also
    #: rejects a step that lands a node in the layer at under half its old gap (see
    #: :mod:`fiber.contact.evans_step`).
    push_limit: float = 0.5
    #: A rectangular cell's spacing along y (``0``: square, ``spacing`` along both axes); at
    #: most :data:`MAX_ASPECT` times the other side, either way. Written only when set.
    spacing_y: float = 0.0
    _shape: Shape = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        items = self.shape_params
        items = items.items() if isinstance(items, dict) else items
        shape = make_shape(self.shape, **dict(items))
        canonical = {k: v for k, v in shape.params().items() if k != "shape"}  # defaults filled in
        object.__setattr__(self, "shape_params", tuple(sorted((k, _freeze(v))
                                                              for k, v in canonical.items())))
        object.__setattr__(self, "_shape", shape)
        _finite("spacing", self.spacing, 0.0, math.inf, allow_inf=True)
        if self.spacing_y != 0:
            _finite("spacing_y", self.spacing_y, 0.0, math.inf)
            if not math.isfinite(self.spacing):
                raise ValueError("obstacles.spacing_y must be 0 for one pillar (spacing = inf)")
            aspect = max(self.spacing_y / self.spacing, self.spacing / self.spacing_y)
            if aspect > MAX_ASPECT:
                raise ValueError(
                    f"obstacles.spacing_y must lie within a factor sqrt(3) of spacing (the "
                    f"contact's search over the 8 neighbouring cells is exact up to that "
                    f"aspect; allowed: [{self.spacing / MAX_ASPECT:.6g}, "
                    f"{self.spacing * MAX_ASPECT:.6g}] or 0), got {self.spacing_y!r}")
        if math.isfinite(self.spacing):
            self.lattice()  # pillars must not touch (error names spacing)
        if self.rule not in RULES:
            raise ValueError(f"obstacles.rule must be one of {RULES}, got {self.rule!r}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"obstacles.scheme must be one of {SCHEMES}, got {self.scheme!r}")
        _finite("delta", self.delta, 0.0, 0.01)
        _finite("search_radius", self.search_radius, 0.0, math.inf)
        _finite("eps_c", self.eps_c, 0.0, 1.0)
        _finite("m", self.m, 0.0, math.inf)
        if self.push_limit != 0:
            _finite("push_limit", self.push_limit, 0.0, math.inf)

    def reflects(self) -> bool:
        """Whether the hard rule mirrors the overshoot (``scheme = "reflection"``)."""
        return self.scheme == "reflection"

    def holds(self, noise: bool, flow: bool) -> bool:
        """Whether the hard rule holds a step whose penetration is its noise's (``scheme``
        ``hold``, or ``auto`` with noise and without flow)."""
        return self.scheme == "hold" or (self.scheme == "auto" and noise and not flow)

    @property
    def obstacle(self) -> Shape:
        """The pillar cross-section."""
        return self._shape

    @property
    def periods(self) -> tuple[float, float]:
        """The cell's sides ``(S_x, S_y)`` (``(inf, inf)``: one pillar)."""
        return float(self.spacing), float(self.spacing_y or self.spacing)

    def lattice(self) -> Lattice:
        """The flow solvers' lattice (finite spacing only)."""
        if not math.isfinite(self.spacing):
            raise ValueError("spacing must be finite for a lattice flow (inf is one pillar)")
        return Lattice(self.spacing, self._shape, self.spacing_y or None)

    def to_dict(self) -> dict[str, Any]:
        """Flat TOML table: ``shape``, its parameters and the other fields."""
        shape = {k: v for k, v in self._shape.params().items() if k != "shape"}
        return {"shape": self.shape, **shape, "spacing": self.spacing,
                **({"spacing_y": self.spacing_y} if self.spacing_y else {}),
                "rule": self.rule, "delta": self.delta, "search_radius": self.search_radius,
                "scheme": self.scheme,
                "eps_c": self.eps_c, "m": self.m, "push_limit": self.push_limit}

    @classmethod
    def from_dict(cls, table: dict[str, Any]) -> ObstacleParams:
        """Inverse of :meth:`to_dict`; unknown keys are named with the allowed ones."""
        own = {f.name for f in fields(cls) if f.init and f.name != "shape_params"}
        kind = table.get("shape", cls.shape)
        if kind not in SHAPES:
            raise ValueError(f"obstacles.shape must be one of {sorted(SHAPES)}, got {kind!r}")
        allowed = {f.name for f in fields(SHAPES[kind])}  # type: ignore[arg-type]
        unknown = set(table) - own - allowed
        if unknown:
            raise ValueError(f"unknown key(s) {sorted(unknown)} in [obstacles] with shape "
                             f"{kind!r}; allowed: {sorted(own | allowed)}")
        shape_params = {k: v for k, v in table.items() if k in allowed}
        return cls(shape_params=shape_params, **{k: v for k, v in table.items() if k in own})


def check_same_cell(fl, ob: ObstacleParams) -> None:
    """A lattice flow's cell (``flow.spacing``, ``flow.spacing_y``) must be the obstacles'."""
    for key in ("spacing", "spacing_y"):
        a, b = getattr(fl, key), getattr(ob, key)
        if not (a == b or math.isclose(a, b, rel_tol=1e-12)):
            raise ValueError(f"flow.{key} = {a!r} must equal obstacles.{key} = {b!r} for a "
                             f"lattice flow")


@dataclass(frozen=True)
class ObstacleLattice:
    """The obstacle lattice of a scene bound to its kernels, for a filament of length ``ell``.

    ``kernel_args`` ``(kind, params, periods, reach)`` (the shape kind of
    :func:`flow.obstacle_kernels.shape_gap`) is what njit integrators pass to
    :func:`fiber.contact.evans.contact_velocity` and :func:`~fiber.contact.evans.penetrates`.
    """

    params: ObstacleParams
    #: Filament length ``L / a`` (sets ``eps_c`` in units of ``a``).
    ell: float

    def __post_init__(self) -> None:
        _finite("ell (L/a)", self.ell, 0.0, math.inf)

    @property
    def eps_c(self) -> float:
        """Cut-off in units of ``a``: ``params.eps_c * L / a``."""
        return self.params.eps_c * self.ell

    @property
    def kernel_args(self) -> tuple[int, np.ndarray, tuple[float, float], int]:
        kind, data = self.params.obstacle.distance_kernel()
        reach = 0 if self.params.obstacle.mirror_symmetric else 1  # see lattice_gap
        return kind, data, self.params.periods, reach

    def gaps(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gap and outward normal of the nearest pillar for nodes ``x`` ``(n, 2)``."""
        x = np.ascontiguousarray(x, dtype=float).reshape(-1, 2)
        g, normal = np.empty(x.shape[0]), np.empty_like(x)
        ok.lattice_gaps(*self.kernel_args, x, g, normal)
        return g, normal

    def contact(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The contact rule applied to the explicit velocity ``F`` of nodes ``x`` ``(n, 2)``."""
        x = np.ascontiguousarray(x, dtype=float).reshape(-1, 2)
        F = np.ascontiguousarray(F, dtype=float).reshape(-1, 2)
        out, g, normal = np.empty_like(F), np.empty(x.shape[0]), np.empty_like(x)
        ck.contact_velocity(*self.kernel_args, x, F, self.eps_c, float(self.params.m), out, g,
                            normal)
        return out

    def min_gap(self, x: np.ndarray) -> np.ndarray:
        """Smallest gap per member of ``x`` ``(M, N, 2)``."""
        x = np.ascontiguousarray(x, dtype=float)
        out = np.empty(x.shape[0])
        ck.member_min_gap(*self.kernel_args, x, out)
        return out

    def penetrates(self, x: np.ndarray) -> np.ndarray:
        """``True`` for each member of ``x`` ``(M, N, 2)`` with a node at ``g <= 0``."""
        return self.min_gap(x) <= 0.0


class AdaptiveStep:
    """Reject-and-retry step size per ensemble member.

    Propose a step of ``dt`` (array ``(members,)``), then call :meth:`update` with the members
    whose step penetrated: those are rejected and retried at ``shrink * dt``; accepted members
    advance their clock and grow ``dt`` by ``grow`` up to ``dt_max``. ``dt`` below ``dt_min``
    raises (a step no smaller ``dt`` can fix).
    """

    def __init__(self, dt_max: float, members: int = 1, shrink: float = 0.5, grow: float = 1.25,
                 dt_min: float | None = None) -> None:
        _finite("dt_max", dt_max, 0.0, math.inf)
        _finite("shrink", shrink, 0.0, 1.0)
        _finite("grow", grow, 0.0, math.inf)
        if grow < 1.0:
            raise ValueError(f"grow must be a number in [1, inf), got {grow!r}")
        if isinstance(members, bool) or not isinstance(members, int) or members < 1:
            raise ValueError(f"members must be an integer >= 1, got {members!r}")
        dt_min = 1e-10 * dt_max if dt_min is None else dt_min
        _finite("dt_min", dt_min, 0.0, dt_max)
        self.dt_max, self.shrink, self.grow, self.dt_min = dt_max, shrink, grow, dt_min
        self.dt = np.full(members, float(dt_max))
        self.time = np.zeros(members)
        self.accepted = np.zeros(members, dtype=np.int64)
        self.rejected = np.zeros(members, dtype=np.int64)

    def update(self, rejected: np.ndarray) -> np.ndarray:
        """Record the outcome of the step just taken with ``self.dt``; return the accepted mask."""
        rej = np.asarray(rejected, dtype=bool).reshape(self.dt.shape)
        acc = ~rej
        self.time[acc] += self.dt[acc]
        self.accepted += acc
        self.rejected += rej
        ck.next_dts(self.dt.copy(), rej, self.dt_max, self.shrink, self.grow, self.dt)
        if np.any(self.dt < self.dt_min):
            raise RuntimeError(f"step size fell below dt_min = {self.dt_min:g} after "
                               f"{int(self.rejected.sum())} rejections")
        return acc

    @property
    def rejection_rate(self) -> float:
        """Rejected over attempted steps, all members together."""
        total = int(self.accepted.sum() + self.rejected.sum())
        return float(self.rejected.sum()) / total if total else 0.0

    @property
    def mean_dt(self) -> np.ndarray:
        """Mean accepted step per member (simulated time over accepted steps)."""
        return self.time / np.maximum(self.accepted, 1)
