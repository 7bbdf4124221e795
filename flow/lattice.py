"""The periodic lattice of pillars, square or rectangular: spacings and obstacle shape,
validated once."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from .shapes import Circle, Shape


@dataclass(frozen=True)
class Lattice:
    """Lattice of identical pillars, one per cell, centred at the cell origin: square, or
    rectangular (``spacing_y`` set).

    Lengths in units of the pillar diameter ``a``; lattice vectors ``(spacing, 0)`` and
    ``(0, spacing_y)`` (``spacing_y`` defaults to ``spacing``: square). Area fraction ``c = area
    / (S_x S_y)`` (circle, square cell: ``pi / (4 lambda^2)``), porosity ``eps = 1 - c``
    (physics.md section 1).
    """

    #: Centre-to-centre spacing ``lambda / a`` (along x).
    spacing: float
    #: Pillar cross-section.
    shape: Shape = field(default_factory=Circle)
    #: Spacing along y of a rectangular cell (``None``, or equal to ``spacing``: square; a square
    #: lattice given it equal keeps ``None``, so it stays the same lattice).
    spacing_y: float | None = None

    def __post_init__(self) -> None:
        s = self.spacing
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0:
            raise ValueError(f"spacing (lambda/a) must be a finite number > 0, got {s!r}")
        sy = self.spacing_y
        if sy is not None:
            if (isinstance(sy, bool) or not isinstance(sy, (int, float)) or not math.isfinite(sy)
                    or sy <= 0):
                raise ValueError(f"spacing_y (lambda_y/a) must be a finite number > 0 or None "
                                 f"(square), got {sy!r}")
            if sy == s:
                object.__setattr__(self, "spacing_y", None)
        hx, hy = self.shape.half_extent()
        if self.square:
            need = 2 * max(hx, hy)
            if s <= need or self.min_gap <= 0:
                raise ValueError(
                    f"spacing (lambda/a) must exceed the pillar's width {need:g}: the cell "
                    f"[-S/2, S/2]^2 must hold its pillar, so that pillars do not touch or "
                    f"overlap and the cell solvers and flow tables see one pillar per cell "
                    f"(allowed: spacing > {need:g}), got {s!r}")
            return
        for name, value, need in (("spacing", s, 2 * hx), ("spacing_y", sy, 2 * hy)):
            if value <= need:
                raise ValueError(
                    f"{name} must exceed the pillar's extent {need:g} along its axis: the cell "
                    f"[-S_x/2, S_x/2] x [-S_y/2, S_y/2] must hold its pillar (allowed: {name} > "
                    f"{need:g}), got {value!r}")
        if self.min_gap <= 0:
            raise ValueError(f"spacing {s!r} x spacing_y {sy!r}: neighbouring pillars overlap "
                             f"(least gap {self.min_gap:.3g})")

    @property
    def square(self) -> bool:
        """A square cell (``spacing_y`` unset)?"""
        return self.spacing_y is None

    @property
    def period_y(self) -> float:
        """The cell's side along y: ``spacing_y``, or ``spacing`` for a square cell."""
        return self.spacing if self.spacing_y is None else self.spacing_y

    @property
    def periods(self) -> tuple[float, float]:
        """The cell's sides ``(S_x, S_y)``."""
        return self.spacing, self.period_y

    @property
    def cell_area(self) -> float:
        """``S_x S_y`` (``spacing**2`` for a square cell, as the solvers have always taken it)."""
        return self.spacing**2 if self.square else self.spacing * self.spacing_y

    def touching_spacing(self) -> float:
        """Smallest spacing at which neighbouring pillars do not overlap (they touch there).

        Geometry only: a lattice needs the larger spacing at which each pillar lies inside its
        own cell (``2 max(half_extent)``), which the cell solvers, the flow table's wall band
        and the contact's neighbour search assume. For a turned equilateral triangle the two
        differ: it touches its neighbours at area fraction 0.539, but leaves its cell above
        0.38 or so, depending on its turn."""
        if not self.square:
            raise ValueError("touching_spacing is defined for square lattices (one spacing)")
        if self.shape.mirror_symmetric:
            hx, hy = self.shape.half_extent()
            return 2 * max(hx, hy)
        lo, hi = 0.0, 2 * max(self.shape.half_extent())  # bounding boxes apart: no overlap
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _sampled_gap(self.shape, mid) <= 0 else (lo, mid)
        return hi

    @classmethod
    def from_area_fraction(cls, c: float, shape: Shape | None = None) -> Lattice:
        """Lattice with solid area fraction ``c`` (``0 < c < c_max``)."""
        shape = shape or Circle()
        hx, hy = shape.half_extent()
        c_max = shape.area() / (2 * max(hx, hy)) ** 2
        if not (isinstance(c, (int, float)) and math.isfinite(c) and 0 < c < c_max):
            raise ValueError(f"area_fraction must lie in (0, {c_max:.6g}) for this shape "
                             f"(touching pillars at the upper end), got {c!r}")
        return cls(math.sqrt(shape.area() / c), shape)

    @property
    def area_fraction(self) -> float:
        return self.shape.area() / self.cell_area

    @property
    def porosity(self) -> float:
        return 1.0 - self.area_fraction

    @property
    def min_gap(self) -> float:
        """Narrowest fluid gap between neighbouring pillars: along the axes for a pillar with
        both mirror symmetries (exact), else the least signed distance from the home pillar to
        the boundary samples of its eight neighbours (:func:`_sampled_gap`)."""
        if self.shape.mirror_symmetric:
            hx, hy = self.shape.half_extent()
            if self.square:
                return self.spacing - 2 * max(hx, hy)
            return min(self.spacing - 2 * hx, self.spacing_y - 2 * hy)
        return _sampled_gap(self.shape, self.spacing, self.spacing_y)

    def params(self) -> dict[str, Any]:
        return {"spacing": self.spacing, **({} if self.square else {"spacing_y": self.spacing_y}),
                **self.shape.params()}


#: Boundary samples per pillar of :func:`_sampled_gap` (plus the corners).
GAP_SAMPLES = 4096


@lru_cache(maxsize=256)
def _sampled_gap(shape: Shape, spacing: float, spacing_y: float | None = None) -> float:
    """Least signed distance from the pillar at the origin to the boundaries of the pillars at
    ``(i S_x, j S_y)``, ``(i, j)`` in ``{-1, 0, 1}^2 \\ 0``, on :data:`GAP_SAMPLES` boundary
    points and the corners (negative: they overlap). Between samples the true gap is smaller by
    at most the sagitta of a sample chord, ``(perimeter / GAP_SAMPLES)^2 / (8 R)``."""
    t = np.linspace(0.0, 2 * math.pi, GAP_SAMPLES, endpoint=False)
    b = np.concatenate([shape.boundary(t).T, shape.corners()])
    best = math.inf
    for i, j in ((1, 0), (0, 1), (1, 1), (1, -1), (-1, 0), (0, -1), (-1, -1), (-1, 1)):
        g, _ = shape.signed_distance(b + np.array([i * spacing, j * (spacing_y or spacing)]))
        best = min(best, float(g.min()))
    return best
