"""The periodic square lattice of pillars: spacing and obstacle shape, validated once."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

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
        if s <= need:
            raise ValueError(
                f"spacing (lambda/a) must exceed the pillar's width {need:g} so that pillars do "
                f"not touch or overlap (allowed: spacing > {need:g}), got {s!r}")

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
        """Narrowest fluid gap between neighbouring pillars (along the axes)."""
        hx, hy = self.shape.half_extent()
        return self.spacing - 2 * max(hx, hy)

    def params(self) -> dict[str, Any]:
        return {"spacing": self.spacing, **self.shape.params()}
