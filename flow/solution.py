"""What every cell-flow solver returns: unit solves and the quantities derived from them.

A solver's solution class (:class:`flow.fem.FEMSolution`, :class:`flow.bem_solution.BEMSolution`)
inherits :class:`CellSolution` and provides ``lattice``, ``fields`` (the unit solves it actually
computed, each with ``direction`` and ``mean_velocity``) and ``unit_velocity(field, pts)`` (a
stored unit field at fluid points of the centre cell). Drag, permeability, the combination for
any ``Theta`` and velocity evaluation anywhere are then defined once, here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class RotatedField:
    """The y-driven solve of a 4-fold symmetric pillar: ``u_y(x) = R u_x(R^T x)``."""

    base: object
    mean_velocity: np.ndarray
    direction: np.ndarray


class CellSolution:
    """Mixin of the derived quantities of a cell solve (see the module docstring)."""

    @property
    def drag(self) -> float:
        """``F / (mu U) = G S^2 / (mu U)`` for the x-driven unit solve (``G = mu = 1``)."""
        fx = self.fields[0]
        return self.lattice.cell_area / float(fx.mean_velocity @ fx.direction)

    @property
    def permeability(self) -> float:
        """``K`` in units of ``a^2`` (``mu U / G``; ``K / S^2 = 1 / D``)."""
        return self.lattice.cell_area / self.drag

    def drag_at(self, theta: float) -> float:
        """``F . e / (mu U . e)`` for a pressure gradient along ``e = (cos theta, sin theta)``."""
        e = np.array([math.cos(theta), math.sin(theta)])
        mean = sum(ei * f.mean_velocity for ei, f in zip(e, self.unit_fields()))
        return self.lattice.cell_area / float(mean @ e)

    def unit_fields(self) -> list:
        """The x- and y-driven unit solves (the second rotated from the first if not solved)."""
        if len(self.fields) == 2:
            return list(self.fields)
        fx = self.fields[0]
        mv = fx.mean_velocity
        return [fx, RotatedField(fx, np.array([-mv[1], mv[0]]), np.array([0.0, 1.0]))]

    def forcing_for(self, theta: float) -> np.ndarray:
        """Coefficients of the unit solves whose mean velocity is ``(cos theta, sin theta)``."""
        M = np.column_stack([f.mean_velocity for f in self.unit_fields()])
        return np.linalg.solve(M, np.array([math.cos(theta), math.sin(theta)]))

    def wrap(self, points: np.ndarray) -> np.ndarray:
        """Points mapped into the centre cell ``[-S_x/2, S_x/2) x [-S_y/2, S_y/2)``."""
        S = np.array(self.lattice.periods)
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return (pts + S / 2) % S - S / 2

    def velocity(self, points: np.ndarray, theta: float = 0.0) -> np.ndarray:
        """Velocity normalised by the superficial velocity at ``points`` ``(n, 2)`` (any cell).

        Points are wrapped into the cell; points inside the pillar raise ``ValueError``
        (round-off on the surface counts as fluid).
        """
        wrapped = self.wrap(points)
        g, _ = signed_distance(self.lattice.shape, wrapped)
        if np.any(g < -1e-12):
            raise ValueError(f"{int(np.sum(g < -1e-12))} point(s) lie inside the pillar")
        u = np.zeros_like(wrapped)
        for c, f in zip(self.forcing_for(theta), self.unit_fields()):
            if c != 0.0:
                u += c * self.field_velocity(f, wrapped)
        return u

    def field_velocity(self, f, pts: np.ndarray) -> np.ndarray:
        """Velocity of unit solve ``f`` (stored or rotated) at fluid points of the cell."""
        if isinstance(f, RotatedField):  # R the rotation by +90 degrees
            ux = self.unit_velocity(f.base, np.column_stack([pts[:, 1], -pts[:, 0]]))
            return np.column_stack([-ux[:, 1], ux[:, 0]])
        return self.unit_velocity(f, pts)


def signed_distance(shape, pts: np.ndarray, chunk: int = 4096):
    """Signed distance and normal of ``pts`` ``(n, 2)`` to ``shape``: its numba kernel
    (:func:`flow.obstacle_kernels.gaps`; a test holds it to the NumPy reference), or, for a
    shape without one, ``shape.signed_distance`` in chunks (the generic one holds an
    ``n x 512`` array)."""
    from . import obstacle_kernels as ok

    pts = np.ascontiguousarray(np.atleast_2d(pts), dtype=float)
    g = np.empty(pts.shape[0])
    n = np.empty_like(pts)
    try:
        kind, params = shape.distance_kernel()
    except NotImplementedError:
        kind = None
    if kind in ok.SHAPE_REFERENCES:
        ok.gaps(kind, np.ascontiguousarray(params, dtype=float), pts, g, n)
        return g, n
    for i in range(0, pts.shape[0], chunk):
        g[i:i + chunk], n[i:i + chunk] = shape.signed_distance(pts[i:i + chunk])
    return g, n
