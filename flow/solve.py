"""Method-independent entry point of the cell solve (what ``postarray flow solve`` calls)."""
from __future__ import annotations

from typing import Any

from .lattice import Lattice


def solve_summary(lattice: Lattice, method: str, h: float | None = None,
                  export: str | None = None, n_boundary: int | None = None) -> dict[str, Any]:
    """Solve and return ``{spacing, area_fraction, method, drag, permeability, dofs, wall_s, h}``.

    ``h`` is the FEM mesh size (``null`` for BEM), ``n_boundary`` the BEM boundary nodes;
    ``dofs`` the number of unknowns of either linear system.
    """
    if method not in SOLVERS:
        raise ValueError(f"method must be one of {sorted(SOLVERS)}, got {method!r}")
    return SOLVERS[method](lattice, h=h, export=export, n_boundary=n_boundary)


def _fem_summary(lattice: Lattice, h, export, n_boundary) -> dict[str, Any]:
    from . import fem

    if n_boundary is not None:
        raise ValueError("n_boundary applies to method 'bem' only")
    sol = fem.solve(lattice, h=fem.DEFAULT_H if h is None else h)
    if export:
        fem.export(sol, export)
    return {
        "spacing": lattice.spacing,
        **({} if lattice.square else {"spacing_y": lattice.spacing_y}),
        "area_fraction": lattice.area_fraction,
        "method": "fem",
        "drag": sol.drag,
        "permeability": sol.permeability,
        "dofs": sol.dofs,
        "wall_s": sol.wall_s,
        "h": sol.h,
        "divergence_error": sol.divergence_error,
        "shape": lattice.shape.params(),
    }


def _bem_summary(lattice: Lattice, h, export, n_boundary) -> dict[str, Any]:
    from . import bem

    if h is not None or export:
        raise ValueError("h and export apply to method 'fem' only")
    settings = bem.BEMSettings() if n_boundary is None else bem.BEMSettings(n_boundary=n_boundary)
    sol = bem.solve(lattice, settings)
    return {
        "spacing": lattice.spacing,
        "area_fraction": lattice.area_fraction,
        "method": "bem",
        "drag": sol.drag,
        "permeability": sol.permeability,
        "dofs": sol.dofs,
        "wall_s": sol.wall_s,
        "h": None,
        "n_boundary": settings.n_boundary,
        "no_slip_residual": sol.no_slip,
        "shape": lattice.shape.params(),
    }


#: Cell solvers by ``--method``.
SOLVERS = {"fem": _fem_summary, "bem": _bem_summary}
