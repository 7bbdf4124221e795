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
from dataclasses import asdict, dataclass, fields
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

    def min_curvature_radius(self) -> float:
        """``b^2 / a`` at the ends of the major axis ``a``."""
        a, b = max(self.semi_x, self.semi_y), min(self.semi_x, self.semi_y)
        return b * b / a

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        if self.semi_x >= self.semi_y:
            e = occ.addEllipse(x0, y0, 0.0, self.semi_x, self.semi_y)
        else:  # OCC wants the major radius first: rotate an x-major ellipse by 90 degrees
            e = occ.addEllipse(x0, y0, 0.0, self.semi_y, self.semi_x)
            occ.rotate([(1, e)], x0, y0, 0.0, 0.0, 0.0, 1.0, math.pi / 2)
        return occ.addCurveLoop([e])

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        return ok.SHAPE_ELLIPSE, np.array([self.semi_x, self.semi_y])


def _arclength_map(t: np.ndarray, perimeter: float) -> np.ndarray:
    """Arc length ``s`` in ``[0, perimeter)`` of the uniform-speed parameter ``t`` (period 2 pi)."""
    return np.mod(np.asarray(t, dtype=float), 2 * math.pi) * (perimeter / (2 * math.pi))


@dataclass(frozen=True)
class RoundedSquare(Shape):
    """Axis-aligned square of half-side ``half_side`` with corners rounded to ``corner_radius``.

    The boundary is C1 (four straight sides joined by quarter circles; the curvature jumps from
    0 to ``1/corner_radius``). Area ``(2 h)^2 - (4 - pi) r^2``. Parametrised by arc length,
    starting at ``(h, 0)``. Lengths in units of ``a``; the default has width ``a``.
    """

    kind: ClassVar[str] = "rounded_square"
    mirror_symmetric: ClassVar[bool] = True
    fourfold: ClassVar[bool] = True
    smooth: ClassVar[bool] = False  # C1 only: the curvature jumps where arcs meet sides
    half_side: float = 0.5
    corner_radius: float = 0.1

    def __post_init__(self) -> None:
        _positive("half_side", self.half_side)
        _positive("corner_radius", self.corner_radius)
        if not self.corner_radius < self.half_side:
            raise ValueError(f"corner_radius must lie in (0, half_side = {self.half_side:g}) "
                             f"(a circle is the fully rounded limit), got {self.corner_radius!r}")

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
        return _rotate_quarters(local, q)

    def half_extent(self) -> tuple[float, float]:
        return (self.half_side, self.half_side)

    def area(self) -> float:
        return (2 * self.half_side) ** 2 - (4 - math.pi) * self.corner_radius**2

    def min_curvature_radius(self) -> float:
        return self.corner_radius

    def signed_distance(self, points: np.ndarray, samples: int = 512
                        ) -> tuple[np.ndarray, np.ndarray]:
        return self._reference_distance(ok.rounded_square_gap_reference, points)

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        return ok.SHAPE_ROUNDED, np.array([self.half_side, self.corner_radius])

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        """Four OCC lines and four circle arcs, counter-clockwise from ``(h, -c)``."""
        h, c = self.half_side, self.half_side - self.corner_radius
        curves = []
        for k in range(4):
            rot = lambda x, y: _rotate_point(x, y, k)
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


@dataclass(frozen=True)
class Polygon(Shape):
    """Closed simple polygon, vertices ``((x, y), ...)`` counter-clockwise around the origin.

    Not smooth (``smooth = False``): corners make the velocity singular there, so smooth-boundary
    solvers refuse it; the FEM mesher and contact accept it. The parametrisation is by arc
    length from vertex 0 (its second derivative is zero on every side). The symmetry flags are
    False: a particular polygon may be symmetric, but nothing relies on it. Lengths in units of
    ``a``; the default is the equilateral triangle inscribed in a circle of diameter ``a``.
    """

    kind: ClassVar[str] = "polygon"
    smooth: ClassVar[bool] = False
    vertices: tuple[tuple[float, float], ...] = tuple(
        (0.5 * math.cos(a), 0.5 * math.sin(a)) for a in (math.pi / 2, 7 * math.pi / 6,
                                                          11 * math.pi / 6))

    def __post_init__(self) -> None:
        try:
            v = np.asarray(self.vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"vertices must be a list of (x, y) pairs, "
                             f"got {self.vertices!r}") from exc
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"vertices must be >= 3 finite (x, y) pairs, got {self.vertices!r}")
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in v))
        e = np.roll(v, -1, axis=0) - v
        if np.any(np.hypot(e[:, 0], e[:, 1]) == 0):
            raise ValueError("vertices must not repeat consecutively (zero-length side)")
        if _shoelace(v) <= 0:
            raise ValueError("vertices must be counter-clockwise (positive signed area)")
        if _self_intersecting(v):
            raise ValueError("vertices must form a simple polygon (sides must not cross)")
        if self.signed_distance(np.zeros((1, 2)))[0][0] >= 0:
            raise ValueError("vertices must enclose the pillar centre (0, 0) strictly")

    @property
    def _v(self) -> np.ndarray:
        return np.asarray(self.vertices, dtype=float)

    @property
    def perimeter(self) -> float:
        e = np.roll(self._v, -1, axis=0) - self._v
        return float(np.sum(np.hypot(e[:, 0], e[:, 1])))

    def boundary(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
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
        a = np.abs(self._v).max(axis=0)
        return (float(a[0]), float(a[1]))

    def area(self) -> float:
        return _shoelace(self._v)

    def min_curvature_radius(self) -> float:
        return 0.0  # the corners

    def params(self) -> dict[str, Any]:
        return {"shape": self.kind, "vertices": [list(p) for p in self.vertices]}

    def signed_distance(self, points: np.ndarray, samples: int = 512
                        ) -> tuple[np.ndarray, np.ndarray]:
        return self._reference_distance(ok.polygon_gap_reference, points)

    def distance_kernel(self) -> tuple[int, np.ndarray]:
        return ok.SHAPE_POLYGON, np.concatenate([[len(self.vertices)], self._v.ravel()])

    def gmsh_curve_loop(self, occ, x0: float, y0: float, mesh_size: float) -> int:
        pts = [occ.addPoint(x0 + x, y0 + y, 0.0, mesh_size) for x, y in self.vertices]
        n = len(pts)
        return occ.addCurveLoop([occ.addLine(pts[i], pts[(i + 1) % n]) for i in range(n)])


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


#: Shapes by their scene key.
SHAPES: dict[str, type[Shape]] = {cls.kind: cls for cls in (Circle, Ellipse, RoundedSquare,
                                                           Polygon)}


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
