"""Obstacle shapes: closed smooth (or polygonal) pillar cross-sections, centred at the origin.

One shape object serves every consumer: the FEM mesher (:meth:`Shape.gmsh_curve_loop`), the
boundary-integral solver (:meth:`Shape.boundary`, a ``2 pi``-periodic counter-clockwise
parametrisation with its derivatives) and contact (:meth:`Shape.signed_distance`). Lengths are in
units of the pillar diameter ``a``. New shapes subclass :class:`Shape` and register in
:data:`SHAPES`.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


class Shape(ABC):
    """Interface of an obstacle cross-section centred at the origin."""

    #: Registry key (``[obstacles] shape = ...`` in a scene).
    kind: ClassVar[str]

    @abstractmethod
    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Boundary point (``derivative=0``) or its ``t``-derivative, shape ``(2, len(t))``.

        ``t`` in ``[0, 2 pi)``; counter-clockwise, so the fluid lies to the right of the
        tangent and the outward normal is ``(y', -x') / |x'|``.
        """

    @abstractmethod
    def half_extent(self) -> tuple[float, float]:
        """Half-widths of the bounding box along x and y."""

    @abstractmethod
    def area(self) -> float:
        """Cross-sectional area."""

    #: Mirror symmetric about both coordinate axes (one quadrant suffices for tables).
    mirror_symmetric: ClassVar[bool] = False
    #: Invariant under rotation by 90 degrees (the y-driven flow is the x-driven one rotated).
    fourfold: ClassVar[bool] = False

    def params(self) -> dict[str, Any]:
        """Parameters that define the shape (for metadata, scenes, cache keys)."""
        return {"shape": self.kind, **asdict(self)}  # type: ignore[call-overload]

    def signed_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance ``g`` (positive in the fluid) and unit outward normal at the nearest
        boundary point, for ``points`` of shape ``(n, 2)``.

        The generic implementation polishes the nearest of many boundary samples by Newton on
        the parameter; shapes with a closed form override it.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        t = np.linspace(0.0, 2 * math.pi, 512, endpoint=False)
        b = self.boundary(t)
        d2 = (pts[:, :1] - b[0][None]) ** 2 + (pts[:, 1:] - b[1][None]) ** 2
        tt = t[np.argmin(d2, axis=1)]
        for _ in range(30):  # Newton on d/dt |x(t) - p|^2 / 2 = (x - p) . x' = 0
            x, x1, x2 = (self.boundary(tt, k) for k in (0, 1, 2))
            r = x - pts.T
            f = np.sum(r * x1, axis=0)
            df = np.sum(x1 * x1, axis=0) + np.sum(r * x2, axis=0)
            step = f / np.where(np.abs(df) > 1e-300, df, 1.0)
            tt = tt - np.clip(step, -0.2, 0.2)
            if np.max(np.abs(step)) < 1e-14:
                break
        x, x1 = self.boundary(tt), self.boundary(tt, 1)
        normal = np.stack([x1[1], -x1[0]]) / np.hypot(x1[0], x1[1])
        r = pts.T - x
        g = np.hypot(r[0], r[1]) * np.sign(np.sum(r * normal, axis=0))
        return g, normal.T

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        """Add the boundary to a gmsh OCC model centred at ``(x0, y0)``; return the curve loop.

        Generic shapes use a closed periodic B-spline through boundary samples; shapes with an
        exact CAD primitive override this so isoparametric elements see the true curve.
        """
        n = 64
        t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        b = self.boundary(t)
        pts = [occ.addPoint(x0 + b[0, i], y0 + b[1, i], 0.0, mesh_size) for i in range(n)]
        curve = occ.addBSpline(pts + [pts[0]])
        return occ.addCurveLoop([curve])


@dataclass(frozen=True)
class Circle(Shape):
    """Circular pillar of the given diameter (units of ``a``; default 1)."""

    kind: ClassVar[str] = "circle"
    mirror_symmetric: ClassVar[bool] = True
    fourfold: ClassVar[bool] = True
    diameter: float = 1.0

    def __post_init__(self) -> None:
        _positive("diameter", self.diameter)

    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        r = self.diameter / 2
        t = np.asarray(t, dtype=float)
        k = derivative % 4
        c, s = np.cos(t), np.sin(t)
        return r * np.stack([[c, -s, -c, s][k], [s, c, -s, -c][k]])

    def half_extent(self) -> tuple[float, float]:
        return (self.diameter / 2, self.diameter / 2)

    def area(self) -> float:
        return math.pi * self.diameter**2 / 4

    def signed_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        rho = np.hypot(pts[:, 0], pts[:, 1])
        safe = np.where(rho > 0, rho, 1.0)
        normal = np.where(rho[:, None] > 0, pts / safe[:, None], np.array([1.0, 0.0]))
        return rho - self.diameter / 2, normal

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        return occ.addCurveLoop([occ.addCircle(x0, y0, 0.0, self.diameter / 2)])


@dataclass(frozen=True)
class Ellipse(Shape):
    """Axis-aligned elliptical pillar with semi-axes ``semi_x``, ``semi_y`` (units of ``a``)."""

    kind: ClassVar[str] = "ellipse"
    mirror_symmetric: ClassVar[bool] = True
    semi_x: float = 0.6
    semi_y: float = 0.4

    def __post_init__(self) -> None:
        _positive("semi_x", self.semi_x)
        _positive("semi_y", self.semi_y)

    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        k = derivative % 4
        c, s = np.cos(t), np.sin(t)
        return np.stack([self.semi_x * [c, -s, -c, s][k], self.semi_y * [s, c, -s, -c][k]])

    def half_extent(self) -> tuple[float, float]:
        return (self.semi_x, self.semi_y)

    def area(self) -> float:
        return math.pi * self.semi_x * self.semi_y

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        if self.semi_x >= self.semi_y:
            e = occ.addEllipse(x0, y0, 0.0, self.semi_x, self.semi_y)
        else:  # OCC wants the major radius first: rotate an x-major ellipse by 90 degrees
            e = occ.addEllipse(x0, y0, 0.0, self.semi_y, self.semi_x)
            occ.rotate([(1, e)], x0, y0, 0.0, 0.0, 0.0, 1.0, math.pi / 2)
        return occ.addCurveLoop([e])


#: Shapes by their scene key.
SHAPES: dict[str, type[Shape]] = {cls.kind: cls for cls in (Circle, Ellipse)}


def make_shape(kind: str = "circle", **params: Any) -> Shape:
    """Build a shape from its scene key and parameters (errors name the offending key)."""
    if kind not in SHAPES:
        raise ValueError(f"shape must be one of {sorted(SHAPES)}, got {kind!r}")
    cls = SHAPES[kind]
    allowed = set(cls.__dataclass_fields__)  # type: ignore[attr-defined]
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(unknown)} for shape {kind!r}; "
                         f"allowed: {sorted(allowed)}")
    return cls(**params)
