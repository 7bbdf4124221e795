"""The periodic square lattice of pillars: spacing and obstacle shape, validated once."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from .shapes import Circle, Shape


@dataclass(frozen=True)
class Lattice:
    """Square lattice of identical pillars, one per cell, centred at the cell origin.

    Lengths in units of the pillar diameter ``a``; lattice vectors ``(spacing, 0)`` and
    ``(0, spacing)``. Area fraction ``c = area / spacing^2`` (circle: ``pi / (4 lambda^2)``),
    porosity ``eps = 1 - c`` (physics.md section 1).
    """

    #: Centre-to-centre spacing ``lambda / a``.
    spacing: float
    #: Pillar cross-section.
    shape: Shape = field(default_factory=Circle)

    def __post_init__(self) -> None:
        s = self.spacing
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0:
            raise ValueError(f"spacing (lambda/a) must be a finite number > 0, got {s!r}")
        hx, hy = self.shape.half_extent()
        need = 2 * max(hx, hy)
        if s <= need or self.min_gap <= 0:
            raise ValueError(
                f"spacing (lambda/a) must exceed the pillar's width {need:g}: the cell "
                f"[-S/2, S/2]^2 must hold its pillar, so that pillars do not touch or overlap "
                f"and the cell solvers and flow tables see one pillar per cell (allowed: "
                f"spacing > {need:g}), got {s!r}")

    def touching_spacing(self) -> float:
        """Smallest spacing at which neighbouring pillars do not overlap (they touch there).

        Geometry only: a lattice needs the larger spacing at which each pillar lies inside its
        own cell (``2 max(half_extent)``), which the cell solvers, the flow table's wall band
        and the contact's neighbour search assume. For a turned equilateral triangle the two
        differ: it touches its neighbours at area fraction 0.539, but leaves its cell above
        0.38 or so, depending on its turn."""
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
        return self.shape.area() / self.spacing**2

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
            return self.spacing - 2 * max(hx, hy)
        return _sampled_gap(self.shape, self.spacing)

    def params(self) -> dict[str, Any]:
        return {"spacing": self.spacing, **self.shape.params()}


#: Boundary samples per pillar of :func:`_sampled_gap` (plus the corners).
GAP_SAMPLES = 4096


@lru_cache(maxsize=256)
def _sampled_gap(shape: Shape, spacing: float) -> float:
    """Least signed distance from the pillar at the origin to the boundaries of the pillars at
    ``spacing * (i, j)``, ``(i, j)`` in ``{-1, 0, 1}^2 \\ 0``, on :data:`GAP_SAMPLES` boundary
    points and the corners (negative: they overlap). Between samples the true gap is smaller by
    at most the sagitta of a sample chord, ``(perimeter / GAP_SAMPLES)^2 / (8 R)``."""
    t = np.linspace(0.0, 2 * math.pi, GAP_SAMPLES, endpoint=False)
    b = np.concatenate([shape.boundary(t).T, shape.corners()])
    best = math.inf
    for i, j in ((1, 0), (0, 1), (1, 1), (1, -1), (-1, 0), (0, -1), (-1, -1), (-1, 1)):
        g, _ = shape.signed_distance(b + spacing * np.array([i, j]))
        best = min(best, float(g.min()))
    return best
