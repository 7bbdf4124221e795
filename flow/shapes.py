"""Obstacle shapes: closed smooth (or polygonal) pillar cross-sections, centred at the origin.

One shape object serves every consumer: the FEM mesher (:meth:`Shape.gmsh_curve_loop`), the
boundary-integral solver (:meth:`Shape.boundary`, a ``2 pi``-periodic counter-clockwise
parametrisation with its derivatives) and contact (:meth:`Shape.signed_distance`). Lengths are in
units of the pillar diameter ``a``. New shapes subclass :class:`Shape` and register in
:data:`SHAPES`.
"""
from __future__ import annotations

import hashlib
import json
import math
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np

from . import obstacle_kernels as ok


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
    #: Boundary curvature continuous (C2 or better). The boundary-integral solve, whose
    #: trapezoid rule is spectral only on smooth curves, refuses shapes with ``smooth = False``:
    #: corners (polygon) or curvature jumps (rounded square, C1 only; there the BEM drag was
    #: measured 3 % off at 256 nodes). The FEM solve and contact take every shape.
    smooth: ClassVar[bool] = True

    @abstractmethod
    def distance_kernel(self) -> tuple[int, np.ndarray]:
        """``(kind, params)``: the shape's kind for :func:`flow.obstacle_kernels.shape_gap`
        (``shape_gap(kind, params, x, y) -> (g, nx, ny)`` inside numba code)."""

    def params(self) -> dict[str, Any]:
        """Parameters that define the shape (for metadata, scenes, cache keys)."""
        return {"shape": self.kind, **asdict(self)}  # type: ignore[call-overload]

    def digest(self) -> str:
        """Hash of the geometry (16 hex digits): of :meth:`params`; of the vertices for a polygon
        (:class:`Polygonal`), so a cache keyed on it follows an outline file's content."""
        return _digest(self.params())

    def corners(self) -> np.ndarray:
        """Convex corners ``(k, 2)`` of the boundary (where the velocity gradient is singular
        and a node's contact normal ranges over a cone); none for a curve with a tangent
        everywhere."""
        return np.zeros((0, 2))

    def grading_points(self) -> np.ndarray:
        """Points ``(k, 2)`` of the boundary the FEM mesh is graded toward: the convex corners,
        and where the curvature jumps (there the velocity's second derivatives are singular,
        which caps a P2 solve at second order)."""
        return self.corners()

    def min_curvature_radius(self) -> float:
        """Smallest radius of curvature of the boundary (0 where it has corners). The generic
        implementation samples the curvature of :meth:`boundary`; shapes with a closed form
        override it."""
        t = np.linspace(0.0, 2 * math.pi, 4096, endpoint=False)
        d1, d2 = self.boundary(t, 1), self.boundary(t, 2)
        kappa = np.abs(d1[0] * d2[1] - d1[1] * d2[0]) / np.hypot(d1[0], d1[1]) ** 3
        return float(1.0 / kappa.max())

    def signed_distance(self, points: np.ndarray, samples: int = 512
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance ``g`` (positive in the fluid) and unit outward normal at the nearest
        boundary point, for ``points`` of shape ``(n, 2)``.

        The generic implementation polishes the nearest of ``samples`` boundary samples by
        Newton on the parameter (fewer samples suffice for points near the boundary); shapes
        with a closed form override it and ignore ``samples``.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        t = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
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

    def _reference_distance(self, reference: Callable, points: np.ndarray):
        """:meth:`signed_distance` from the NumPy reference of :meth:`distance_kernel` (a
        closed form: the reference takes arrays)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        g, nx, ny = reference(self.distance_kernel()[1], pts[:, 0], pts[:, 1])
        return g, np.column_stack([nx, ny])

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

    def min_curvature_radius(self) -> float:
        return self.diameter / 2

    def signed_distance(self, points: np.ndarray, samples: int = 512
                        ) -> tuple[np.ndarray, np.ndarray]:
        return self._reference_distance(ok.circle_gap_reference, points)

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        return occ.addCurveLoop([occ.addCircle(x0, y0, 0.0, self.diameter / 2)])

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        return ok.SHAPE_CIRCLE, np.array([self.diameter / 2])


@dataclass(frozen=True)
class Ellipse(Shape):
    """Elliptical pillar with semi-axes ``semi_x``, ``semi_y`` (units of ``a``) along its body
    axes, turned counter-clockwise by ``angle`` (radians) about its centre."""

    kind: ClassVar[str] = "ellipse"
    semi_x: float = 0.6
    semi_y: float = 0.4
    angle: float = 0.0

    def __post_init__(self) -> None:
        _positive("semi_x", self.semi_x)
        _positive("semi_y", self.semi_y)
        _angle("angle", self.angle)

    @property
    def mirror_symmetric(self) -> bool:  # type: ignore[override]
        return self.angle == 0.0

    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        k = derivative % 4
        c, s = np.cos(t), np.sin(t)
        body = np.stack([self.semi_x * [c, -s, -c, s][k], self.semi_y * [s, c, -s, -c][k]])
        return _turn(body, self.angle)

    def half_extent(self) -> tuple[float, float]:
        c, s = math.cos(self.angle), math.sin(self.angle)
        a, b = self.semi_x, self.semi_y
        return (math.hypot(a * c, b * s), math.hypot(a * s, b * c))

    def area(self) -> float:
        return math.pi * self.semi_x * self.semi_y

    def min_curvature_radius(self) -> float:
        """``b^2 / a`` at the ends of the major axis ``a``."""
        a, b = max(self.semi_x, self.semi_y), min(self.semi_x, self.semi_y)
        return b * b / a

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        turn = self.angle
        if self.semi_x >= self.semi_y:
            e = occ.addEllipse(x0, y0, 0.0, self.semi_x, self.semi_y)
        else:  # OCC wants the major radius first: an x-major ellipse turned by 90 degrees more
            e = occ.addEllipse(x0, y0, 0.0, self.semi_y, self.semi_x)
            turn += math.pi / 2
        if turn != 0.0:
            occ.rotate([(1, e)], x0, y0, 0.0, 0.0, 0.0, 1.0, turn)
        return occ.addCurveLoop([e])

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        return ok.SHAPE_ELLIPSE, np.array([self.semi_x, self.semi_y, math.cos(self.angle),
                                           math.sin(self.angle)])


def _angle(name: str, value: float) -> None:
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite angle in radians, got {value!r}")


def _turn(v: np.ndarray, angle: float) -> np.ndarray:
    """Columns of ``v`` ``(2, n)`` turned counter-clockwise by ``angle`` (exact for 0)."""
    if angle == 0.0:
        return v
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _arclength_map(t: np.ndarray, perimeter: float) -> np.ndarray:
    """Arc length ``s`` in ``[0, perimeter)`` of the uniform-speed parameter ``t`` (period 2 pi)."""
    return np.mod(np.asarray(t, dtype=float), 2 * math.pi) * (perimeter / (2 * math.pi))


@dataclass(frozen=True)
class RoundedSquare(Shape):
    """Square of half-side ``half_side`` with corners rounded to ``corner_radius``, turned
    counter-clockwise by ``angle`` (radians; 0: sides along the axes).

    The boundary is C1 (four straight sides joined by quarter circles; the curvature jumps from
    0 to ``1/corner_radius``). Area ``(2 h)^2 - (4 - pi) r^2``. Parametrised by arc length,
    starting at ``(h, 0)``. Lengths in units of ``a``; the default has width ``a``.
    """

    kind: ClassVar[str] = "rounded_square"
    fourfold: ClassVar[bool] = True  # a turned square is still invariant under 90 degrees
    smooth: ClassVar[bool] = False  # C1 only: the curvature jumps where arcs meet sides
    half_side: float = 0.5
    corner_radius: float = 0.1
    angle: float = 0.0

    def __post_init__(self) -> None:
        _positive("half_side", self.half_side)
        _positive("corner_radius", self.corner_radius)
        if not self.corner_radius < self.half_side:
            raise ValueError(f"corner_radius must lie in (0, half_side = {self.half_side:g}) "
                             f"(a circle is the fully rounded limit), got {self.corner_radius!r}")
        _angle("angle", self.angle)

    @property
    def mirror_symmetric(self) -> bool:  # type: ignore[override]
        return self.angle == 0.0

    @property
    def perimeter(self) -> float:
        return 8 * (self.half_side - self.corner_radius) + 2 * math.pi * self.corner_radius

    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        h, r = self.half_side, self.corner_radius
        c = h - r
        quarter = 2 * c + math.pi * r / 2  # one side (centred on an axis) plus one arc
        s = np.mod(_arclength_map(t, self.perimeter) + c, self.perimeter)
        q = np.minimum(np.floor(s / quarter), 3).astype(int)
        u = s - q * quarter
        side = u < 2 * c
        phi = np.where(side, 0.0, (u - 2 * c) / r)
        cs, sn = np.cos(phi), np.sin(phi)
        speed = self.perimeter / (2 * math.pi)
        if derivative == 0:
            local = np.stack([np.where(side, h, c + r * cs), np.where(side, u - c, c + r * sn)])
        elif derivative == 1:
            local = speed * np.stack([np.where(side, 0.0, -sn), np.where(side, 1.0, cs)])
        elif derivative == 2:
            k = np.where(side, 0.0, speed**2 / r)
            local = np.stack([-k * cs, -k * sn])
        else:
            raise ValueError(f"derivative must be 0, 1 or 2 for a rounded square, "
                             f"got {derivative!r}")
        return _turn(_rotate_quarters(local, q), self.angle)

    def half_extent(self) -> tuple[float, float]:
        c = self.half_side - self.corner_radius  # the arcs' centres, turned, plus the radius
        centres = _turn(np.array([[c, -c, -c, c], [c, c, -c, -c]]), self.angle)
        e = np.abs(centres).max(axis=1) + self.corner_radius
        return (float(e[0]), float(e[1]))

    def area(self) -> float:
        return (2 * self.half_side) ** 2 - (4 - math.pi) * self.corner_radius**2

    def min_curvature_radius(self) -> float:
        return self.corner_radius

    def signed_distance(self, points: np.ndarray, samples: int = 512
                        ) -> tuple[np.ndarray, np.ndarray]:
        return self._reference_distance(ok.rounded_square_gap_reference, points)

    def grading_points(self) -> np.ndarray:
        """The eight points where a side meets an arc (curvature 0 to ``1/corner_radius``)."""
        h, c = self.half_side, self.half_side - self.corner_radius
        pts = [_rotate_point(x, y, k) for k in range(4) for x, y in ((h, -c), (h, c))]
        return _turn(np.array(pts).T, self.angle).T

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        return ok.SHAPE_ROUNDED, np.array([self.half_side, self.corner_radius,
                                           math.cos(self.angle), math.sin(self.angle)])

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        """Four OCC lines and four circle arcs, counter-clockwise from ``(h, -c)`` (turned)."""
        h, c = self.half_side, self.half_side - self.corner_radius
        curves = []
        for k in range(4):
            def rot(x, y, k=k):
                p = _turn(np.array([_rotate_point(x, y, k)]).T, self.angle)
                return float(p[0, 0]), float(p[1, 0])
            p = [occ.addPoint(x0 + px, y0 + py, 0.0, mesh_size)
                 for px, py in (rot(h, -c), rot(h, c), rot(c, c))]
            curves.append((p[0], p[1], p[2]))
        tags = []
        for k, (a, b, centre) in enumerate(curves):
            nxt = curves[(k + 1) % 4][0]
            tags.append(occ.addLine(a, b))
            tags.append(occ.addCircleArc(b, centre, nxt))
        return occ.addCurveLoop(tags)


def _rotate_point(x: float, y: float, k: int) -> tuple[float, float]:
    """Rotate ``(x, y)`` by ``k`` quarter turns counter-clockwise."""
    for _ in range(k % 4):
        x, y = -y, x
    return x, y


def _rotate_quarters(v: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotate each column of ``v`` ``(2, n)`` by ``q`` quarter turns counter-clockwise."""
    angle = q * (math.pi / 2)
    c, s = np.rint(np.cos(angle)), np.rint(np.sin(angle))
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]])


class Polygonal(Shape):
    """A closed simple polygon, counter-clockwise around the origin (its vertices from
    :meth:`_vertices`): the geometry every polygonal shape shares.

    Not smooth (``smooth = False``): corners make the velocity gradient singular there, so
    smooth-boundary solvers refuse it; the FEM mesher (graded toward the convex corners,
    :meth:`corners`) and contact accept it. The parametrisation is by arc length from vertex 0
    (its second derivative is zero on every side). The symmetry flags are False: a particular
    polygon may be symmetric, but nothing relies on it.
    """

    smooth: ClassVar[bool] = False
    #: Turning angle (degrees) above which a convex vertex is a corner the mesh grades toward
    #: (below it the vertex is a chord joint of a sampled curve, e.g. from a ``.geo`` file).
    CORNER_TURN: ClassVar[float] = 10.0

    @abstractmethod
    def _vertices(self) -> np.ndarray:
        """Vertices ``(n, 2)``, counter-clockwise."""

    @property
    def _v(self) -> np.ndarray:
        return self._vertices()

    @property
    def _r(self) -> float:
        """Radius the corners are rounded by (``rounding``, of :class:`Polygon` and
        :class:`RegularPolygon`; 0: sharp)."""
        return float(getattr(self, "rounding", 0.0))

    def _check_rounding(self) -> None:
        r = self._r
        if not (math.isfinite(r) and r >= 0.0):
            raise ValueError(f"rounding must be a finite radius >= 0 (units of a), got {r!r}")
        if r > 0.0 and np.any(self._arcs() < 0.0):  # a right turn: a reflex vertex
            raise ValueError(f"rounding = {r!r} needs a convex polygon (a reflex vertex has "
                             "no arc); round a non-convex outline in its drawing instead")

    def _sides(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Side vectors ``e_i = v_{i+1} - v_i``, their lengths and outward unit normals."""
        v = self._v
        e = np.roll(v, -1, axis=0) - v
        length = np.hypot(e[:, 0], e[:, 1])
        return e, length, np.column_stack([e[:, 1], -e[:, 0]]) / length[:, None]

    def _arcs(self) -> np.ndarray:
        """Turning angle of the arc at each vertex ``i + 1`` (from side ``i``'s normal to side
        ``i + 1``'s)."""
        _, _, nrm = self._sides()
        nxt = np.roll(nrm, -1, axis=0)
        return np.arctan2(nrm[:, 0] * nxt[:, 1] - nrm[:, 1] * nxt[:, 0],
                          np.sum(nrm * nxt, axis=1))

    def _rounded_boundary(self, t: np.ndarray, derivative: int) -> np.ndarray:
        """:meth:`boundary` with rounded corners: side ``i`` moved out by ``r``, then the arc
        of radius ``r`` around vertex ``i + 1``, by arc length from side 0's start."""
        v, r = self._v, self._r
        e, length, nrm = self._sides()
        arc = r * self._arcs()
        start = np.concatenate([[0.0], np.cumsum(length + arc)[:-1]])
        total = float(np.sum(length + arc))
        s = _arclength_map(t, total)
        k = np.clip(np.searchsorted(start, s, side="right") - 1, 0, len(v) - 1)
        u = s - start[k]
        side = u < length[k]
        a = np.arctan2(nrm[k, 1], nrm[k, 0]) + np.where(side, 0.0, (u - length[k]) / r)
        cs, sn = np.cos(a), np.sin(a)
        tang = e[k] / length[k][:, None]
        speed = total / (2 * math.pi)
        if derivative == 0:
            on_side = v[k] + r * nrm[k] + np.where(side, u, 0.0)[:, None] * tang
            on_arc = np.roll(v, -1, axis=0)[k] + r * np.column_stack([cs, sn])
            return np.where(side[:, None], on_side, on_arc).T
        if derivative == 1:
            return speed * np.where(side[:, None], tang, np.column_stack([-sn, cs])).T
        if derivative == 2:
            k2 = np.where(side, 0.0, speed**2 / r)
            return np.stack([-k2 * cs, -k2 * sn])
        raise ValueError(f"derivative must be 0, 1 or 2 for a polygon, got {derivative!r}")

    def _check_polygon(self, name: str) -> None:
        v = self._v
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be >= 3 finite (x, y) pairs, got shape {v.shape}")
        e = np.roll(v, -1, axis=0) - v
        if np.any(np.hypot(e[:, 0], e[:, 1]) == 0):
            raise ValueError(f"{name} must not repeat consecutively (zero-length side)")
        if _shoelace(v) <= 0:
            raise ValueError(f"{name} must be counter-clockwise (positive signed area)")
        if _self_intersecting(v):
            raise ValueError(f"{name} must form a simple polygon (sides must not cross)")
        self._check_rounding()
        if self.signed_distance(np.zeros((1, 2)))[0][0] >= 0:
            raise ValueError(f"{name} must enclose the pillar centre (0, 0) strictly")

    @property
    def perimeter(self) -> float:
        return float(np.sum(self._sides()[1])) + 2 * math.pi * self._r

    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        if self._r > 0.0:
            return self._rounded_boundary(t, derivative)
        v = self._v
        e = np.roll(v, -1, axis=0) - v
        length = np.hypot(e[:, 0], e[:, 1])
        start = np.concatenate([[0.0], np.cumsum(length)[:-1]])
        s = _arclength_map(t, float(length.sum()))
        k = np.clip(np.searchsorted(start, s, side="right") - 1, 0, len(v) - 1)
        if derivative == 0:
            return (v[k] + ((s - start[k]) / length[k])[:, None] * e[k]).T
        if derivative == 1:
            return (e[k] / length[k][:, None]).T * (length.sum() / (2 * math.pi))
        if derivative == 2:
            return np.zeros((2, s.size))
        raise ValueError(f"derivative must be 0, 1 or 2 for a polygon, got {derivative!r}")

    def half_extent(self) -> tuple[float, float]:
        a = np.abs(self._v).max(axis=0) + self._r
        return (float(a[0]), float(a[1]))

    def area(self) -> float:
        r = self._r  # a convex polygon's r-neighbourhood: Steiner's formula
        return _shoelace(self._v) + r * float(np.sum(self._sides()[1])) + math.pi * r * r

    def min_curvature_radius(self) -> float:
        return self._r  # 0: the corners

    def grading_points(self) -> np.ndarray:
        """The convex corners; with rounding, where each arc meets its two sides (curvature 0
        to ``1 / rounding``)."""
        if self._r == 0.0:
            return self.corners()
        v, r = self._v, self._r
        _, _, nrm = self._sides()
        return np.concatenate([v + r * np.roll(nrm, 1, axis=0), v + r * nrm])

    def corners(self) -> np.ndarray:
        if self._r > 0.0:
            return np.zeros((0, 2))
        v = self._v
        a, b = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
        turn = np.degrees(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
                                     np.sum(a * b, axis=1)))
        return v[turn > self.CORNER_TURN]

    def signed_distance(self, points: np.ndarray, samples: int = 512
                        ) -> tuple[np.ndarray, np.ndarray]:
        if self._r > 0.0:
            return self._reference_distance(ok.rounded_polygon_gap_reference, points)
        return self._reference_distance(ok.polygon_gap_reference, points)

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        if self._r > 0.0:
            return ok.SHAPE_ROUNDED_POLYGON, np.concatenate([[self._r],
                                                             ok.polygon_params(self._v)])
        return ok.SHAPE_POLYGON, ok.polygon_params(self._v)

    def digest(self) -> str:
        """Hash of the vertices alone (and the rounding, where there is one): a polygon is the
        same geometry whatever it was read from (a copied outline file, or :class:`Polygon` of
        the same vertices)."""
        if self._r > 0.0:
            return _digest({"polygon": True, "rounding": self._r}, self._v)
        return _digest({"polygon": True}, self._v)

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        if self._r > 0.0:  # sides moved out by r, joined by OCC circle arcs around the vertices
            v, r = self._v, self._r
            _, _, nrm = self._sides()
            n = len(v)
            a = [occ.addPoint(x0 + p[0], y0 + p[1], 0.0, mesh_size) for p in v + r * nrm]
            b = [occ.addPoint(x0 + p[0], y0 + p[1], 0.0, mesh_size)
                 for p in np.roll(v, -1, axis=0) + r * nrm]
            c = [occ.addPoint(x0 + p[0], y0 + p[1], 0.0, mesh_size)
                 for p in np.roll(v, -1, axis=0)]
            tags = []
            for i in range(n):
                tags.append(occ.addLine(a[i], b[i]))
                tags.append(occ.addCircleArc(b[i], c[i], a[(i + 1) % n]))
            return occ.addCurveLoop(tags)
        pts = [occ.addPoint(x0 + x, y0 + y, 0.0, mesh_size) for x, y in self._v]
        n = len(pts)
        return occ.addCurveLoop([occ.addLine(pts[i], pts[(i + 1) % n]) for i in range(n)])


@dataclass(frozen=True)
class Polygon(Polygonal):
    """Closed simple polygon, vertices ``((x, y), ...)`` counter-clockwise around the origin
    (see :class:`Polygonal`). Lengths in units of ``a``; the default is the equilateral
    triangle inscribed in a circle of diameter ``a``, pointing along +y.
    """

    kind: ClassVar[str] = "polygon"
    vertices: tuple[tuple[float, float], ...] = tuple(
        (0.5 * math.cos(a), 0.5 * math.sin(a)) for a in (math.pi / 2, 7 * math.pi / 6,
                                                          11 * math.pi / 6))
    #: Corner radius (units of ``a``): the pillar is the set within ``rounding`` of the
    #: polygon (convex polygons only), its corners arcs around the vertices.
    rounding: float = 0.0

    def __post_init__(self) -> None:
        try:
            v = np.asarray(self.vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"vertices must be a list of (x, y) pairs, "
                             f"got {self.vertices!r}") from exc
        if v.ndim != 2 or v.shape[1] != 2:
            raise ValueError(f"vertices must be >= 3 finite (x, y) pairs, got {self.vertices!r}")
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in v))
        self._check_polygon("vertices")

    def _vertices(self) -> np.ndarray:
        return np.asarray(self.vertices, dtype=float)

    def params(self) -> dict[str, Any]:
        extra = {"rounding": self.rounding} if self.rounding else {}
        return {"shape": self.kind, "vertices": [list(p) for p in self.vertices], **extra}


@dataclass(frozen=True)
class RegularPolygon(Polygonal):
    """Regular polygon of ``sides`` sides inscribed in a circle of diameter ``diameter``
    (units of ``a``), vertex 0 at the angle ``pi/2 + angle`` (default: pointing along +y;
    the triangle of deterministic lateral displacement arrays is ``sides = 3``)."""

    kind: ClassVar[str] = "regular_polygon"
    sides: int = 3
    diameter: float = 1.0
    angle: float = 0.0
    #: Corner radius (units of ``a``), as :attr:`Polygon.rounding`.
    rounding: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.sides, bool) or not isinstance(self.sides, (int, np.integer)) \
                or not 3 <= self.sides <= 1000:
            raise ValueError(f"sides must be an integer in [3, 1000], got {self.sides!r}")
        _positive("diameter", self.diameter)
        _angle("angle", self.angle)
        self._check_rounding()

    def params(self) -> dict[str, Any]:
        out = super().params()
        if not self.rounding:  # sharp: the parameters (and keys) of before rounding existed
            out.pop("rounding")
        return out

    def _vertices(self) -> np.ndarray:
        a = math.pi / 2 + self.angle + 2 * math.pi * np.arange(self.sides) / self.sides
        return 0.5 * self.diameter * np.column_stack([np.cos(a), np.sin(a)])


class _FileOutline(Polygonal):
    """A polygon read from a user's file (see :class:`PolylineFile`, :class:`GeoFile`).

    ``scale`` multiplies the file's coordinates into units of ``a``; with ``centre`` the
    outline is shifted so that its area centroid is the pillar centre. Clockwise outlines are
    reversed. The vertices are read once, at construction; :meth:`digest` hashes them, so a
    cached flow table follows the file's content, not its name.
    """

    file: str
    scale: float
    centre: bool

    def _prepare(self, raw: np.ndarray) -> None:
        _positive("scale", self.scale)
        v = np.asarray(raw, dtype=float) * self.scale
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"file {self.file!r} must hold >= 3 (x, y) points, "
                             f"got shape {v.shape}")
        if len(v) > 3 and np.allclose(v[0], v[-1]):
            v = v[:-1]  # a closed outline repeats its first point
        if _shoelace(v) < 0:
            v = v[::-1]
        if self.centre:
            v = v - _centroid(v)
        object.__setattr__(self, "_outline", np.ascontiguousarray(v))
        self._check_polygon(f"the outline in file {self.file!r}")

    def _vertices(self) -> np.ndarray:
        return self._outline


@dataclass(frozen=True)
class PolylineFile(_FileOutline):
    """A closed polyline from a text file: two columns ``x y`` (``#`` comments; the first point
    may be repeated at the end), read with :func:`numpy.loadtxt`."""

    kind: ClassVar[str] = "polyline"
    file: str = ""
    scale: float = 1.0
    centre: bool = True

    def __post_init__(self) -> None:
        path = _user_file("file", self.file, (".txt", ".dat", ".csv", ".xy", ""))
        try:
            raw = np.loadtxt(path, comments="#", delimiter="," if path.suffix == ".csv" else None,
                             ndmin=2)
        except ValueError as exc:
            raise ValueError(f"file {self.file!r} must hold two numeric columns x y: "
                             f"{exc}") from exc
        self._prepare(raw)


@dataclass(frozen=True)
class GeoFile(_FileOutline):
    """The outline of a gmsh ``.geo`` file: its curves meshed by gmsh with elements at most
    ``resolution`` long (units of ``a`` after ``scale``) and walked into one closed polygon.

    The file must define the pillar's boundary as curves forming one closed loop (points,
    lines, circle arcs, splines ...; surfaces and other loops are not allowed). A curved
    boundary becomes its chords: their sagitta ``resolution^2 / (8 R)`` at curvature radius
    ``R`` is the geometric error (3e-6 a at the default and ``R = a/2``).
    """

    kind: ClassVar[str] = "geo"
    file: str = ""
    scale: float = 1.0
    centre: bool = True
    resolution: float = 0.005

    def __post_init__(self) -> None:
        path = _user_file("file", self.file, (".geo",))
        _positive("resolution", self.resolution)
        self._prepare(_geo_outline(path, self.resolution / self.scale))


def _user_file(name: str, file: str, suffixes: tuple[str, ...]) -> Path:
    if not isinstance(file, str) or not file:
        raise ValueError(f"{name} must be the path of an outline file, got {file!r}")
    path = Path(file).expanduser()
    if not path.is_file():
        raise ValueError(f"{name} {file!r} does not exist (relative paths are read from the "
                         f"working directory {Path.cwd()})")
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{name} {file!r} must end in one of {[x for x in suffixes if x]}")
    return path


def _geo_outline(path: Path, size: float) -> np.ndarray:
    """Ordered boundary nodes of the closed curve loop of a ``.geo`` file (gmsh 1D mesh)."""
    import gmsh

    from .gmsh_lock import GMSH_LOCK as _GMSH_LOCK

    with _GMSH_LOCK:
        gmsh.initialize(interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.open(str(path))
            gmsh.option.setNumber("Mesh.MeshSizeMax", size)
            gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
            gmsh.model.mesh.generate(1)
            tags, coords, _ = gmsh.model.mesh.getNodes(1, -1, includeBoundary=True)
            xyz = dict(zip(tags.tolist(), coords.reshape(-1, 3)[:, :2]))
            edges = []
            for dim, tag in gmsh.model.getEntities(1):
                types, _, nodes = gmsh.model.mesh.getElements(dim, tag)
                for ty, nd in zip(types, nodes):
                    if ty != 1:
                        raise ValueError(f"unexpected element type {ty}")
                    edges.extend(np.asarray(nd, dtype=np.int64).reshape(-1, 2).tolist())
        except Exception as exc:  # gmsh raises bare Exception
            raise ValueError(f"file {str(path)!r}: gmsh could not mesh its curves ({exc})") from exc
        finally:
            gmsh.finalize()
    return _walk_loop(edges, xyz, str(path))


def _walk_loop(edges: list, xyz: dict, what: str) -> np.ndarray:
    """Points of the single closed loop formed by ``edges`` (node pairs), in order."""
    nbr: dict[int, list[int]] = {}
    for a, b in edges:
        nbr.setdefault(a, []).append(b)
        nbr.setdefault(b, []).append(a)
    if not nbr or any(len(v) != 2 for v in nbr.values()):
        raise ValueError(f"file {what!r}: its curves must form one closed loop (every point "
                         f"joined to exactly two others)")
    start = next(iter(nbr))
    order, prev, cur = [start], None, start
    while True:
        nxt = nbr[cur][0] if nbr[cur][0] != prev else nbr[cur][1]
        if nxt == start:
            break
        order.append(nxt)
        prev, cur = cur, nxt
    if len(order) != len(nbr):
        raise ValueError(f"file {what!r}: its curves form {len(nbr) - len(order) and 'more than'} "
                         f"one loop; the pillar must be one closed curve")
    return np.array([xyz[k] for k in order])


def _centroid(v: np.ndarray) -> np.ndarray:
    x, y = v[:, 0], v[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = 0.5 * cross.sum()
    return np.array([np.sum((x + np.roll(x, -1)) * cross), np.sum((y + np.roll(y, -1)) * cross)]
                    ) / (6 * a)


def _digest(params: dict, vertices: np.ndarray | None = None) -> str:
    h = hashlib.sha256(json.dumps(params, sort_keys=True).encode())
    if vertices is not None:
        h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _shoelace(v: np.ndarray) -> float:
    """Signed area of the closed polygon ``v`` ``(n, 2)`` (positive if counter-clockwise)."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _self_intersecting(v: np.ndarray) -> bool:
    """True if two non-adjacent sides of the closed polygon ``v`` touch or cross."""
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)
    cross = lambda o, p, q: (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            d1, d2 = cross(a[j], b[j], a[i]), cross(a[j], b[j], b[i])
            d3, d4 = cross(a[i], b[i], a[j]), cross(a[i], b[i], b[j])
            if d1 * d2 <= 0 and d3 * d4 <= 0 and not (d1 == d2 == d3 == d4 == 0 and
                                                      _disjoint_collinear(a[i], b[i], a[j], b[j])):
                return True
    return False


def _disjoint_collinear(p0, p1, q0, q1) -> bool:
    """Collinear segments ``p`` and ``q`` do not overlap (their x or y ranges are disjoint)."""
    for k in (0, 1):
        if max(p0[k], p1[k]) < min(q0[k], q1[k]) or max(q0[k], q1[k]) < min(p0[k], p1[k]):
            return True
    return False


#: Shape kinds read from a user's file (a stored table keeps their vertices instead).
FILE_KINDS = ("polyline", "geo")

#: Shapes by their scene key.
SHAPES: dict[str, type[Shape]] = {cls.kind: cls for cls in (Circle, Ellipse, RoundedSquare,
                                                           Polygon, RegularPolygon,
                                                           PolylineFile, GeoFile)}


def register_shape(cls: type[Shape]) -> type[Shape]:
    """Add a shape class to :data:`SHAPES` under its ``kind`` (a class decorator); refuses a
    kind that is taken or a class that is not a frozen dataclass :class:`Shape` with a
    distance kernel (subclass :class:`Polygonal` to inherit the polygon's)."""
    import dataclasses

    if not (isinstance(cls, type) and issubclass(cls, Shape)):
        raise TypeError(f"a shape must subclass flow.shapes.Shape, got {cls!r}")
    kind = getattr(cls, "kind", None)
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"{cls.__name__} needs a class attribute kind (its scene key)")
    old = SHAPES.get(kind)
    redefined = old is not None and (old.__module__, old.__qualname__) == (cls.__module__,
                                                                          cls.__qualname__)
    if old is not None and old is not cls and not redefined:  # a re-run script may redefine
        raise ValueError(f"shape kind {kind!r} is taken by {old.__name__}")
    if not (dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen):
        raise TypeError(f"{cls.__name__} must be a frozen dataclass (shapes are hashed and "
                        "compared by their parameters)")
    SHAPES[kind] = cls
    return cls


def make_shape(kind: str = "circle", **params: Any) -> Shape:
    """Build a shape from its scene key and parameters (errors name the offending key)."""
    if kind not in SHAPES:
        raise ValueError(f"shape must be one of {sorted(SHAPES)}, got {kind!r}")
    cls = SHAPES[kind]
    allowed = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(unknown)} for shape {kind!r}; "
                         f"allowed: {sorted(allowed)}")
    return cls(**params)
