"""Method-independent entry point of the cell solve (what ``postarray flow solve`` calls)."""
from __future__ import annotations

from typing import Any

from .lattice import Lattice


def solve_summary(lattice: Lattice, method: str, h: float | None = None,
                  export: str | None = None) -> dict[str, Any]:
    """Solve and return ``{spacing, area_fraction, method, drag, permeability, dofs, wall_s, h}``."""
    if method != "fem":
        raise ValueError(f"method must be one of ['fem'], got {method!r}")
    from . import fem

    sol = fem.solve(lattice, h=fem.DEFAULT_H if h is None else h)
    if export:
        fem.export(sol, export)
    return {
        "spacing": lattice.spacing,
        "area_fraction": lattice.area_fraction,
        "method": method,
        "drag": sol.drag,
        "permeability": sol.permeability,
        "dofs": sol.dofs,
        "wall_s": sol.wall_s,
        "h": sol.h,
        "divergence_error": sol.divergence_error,
        "shape": lattice.shape.params(),
    }
