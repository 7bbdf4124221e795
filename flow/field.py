"""The one velocity-lookup interface used by filaments, tracers and probes.

A :class:`VelocityField` gives the imposed velocity at positions in units of the pillar
diameter ``a``, normalised by the superficial velocity ``u_inf`` (lattice flows) or by the rate
(shear, extension). For numba kernels it exposes an integer kind and one flat ``float64`` data
array::

    kind, data = field.kernel()
    ux, uy = velocity_at(kind, data, x, y)     # callable from inside @njit code

so an integrator takes ``(kind, data)`` and never knows which flow it is advancing in. The kind
is an integer rather than the lookup function itself: a kernel that took a function as an
argument would be typed by that function object, which differs in every process, so numba's
on-disk cache would miss and recompile the integrator in every process. A new flow adds its
lookup, a kind and a branch of :func:`velocity_at`.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import table_kernels as TK

#: Flow kinds of :func:`velocity_at`.
FLOW_ZERO, FLOW_UNIFORM, FLOW_SHEAR, FLOW_EXTENSION, FLOW_BICUBIC, FLOW_BILINEAR = range(6)
#: Kind of each tabulated interpolant (:data:`flow.table_kernels.INTERPOLANTS`).
INTERPOLANT_KINDS = {"bicubic-band": FLOW_BICUBIC, "bilinear": FLOW_BILINEAR}


@njit(cache=True)
def velocity_at(kind, data, x, y):
    """``(ux, uy)`` of the flow of kind ``kind`` with data ``data`` at ``(x, y)``."""
    if kind == FLOW_BICUBIC:
        return TK.bicubic_band(data, x, y)
    if kind == FLOW_BILINEAR:
        return TK.bilinear(data, x, y)
    if kind == FLOW_UNIFORM:
        return data[0], data[1]
    if kind == FLOW_SHEAR:
        return data[0] * y, 0.0
    if kind == FLOW_EXTENSION:
        return data[0] * x, -data[0] * y
    return 0.0, 0.0


class VelocityField(ABC):
    """Imposed flow ``u(x)``."""

    #: True when the field is zero everywhere (integrators skip it).
    is_zero: bool = False

    @abstractmethod
    def kernel(self) -> tuple[int, np.ndarray]:
        """``(kind, data)`` for :func:`velocity_at` (``velocity_at(kind, data, x, y) ->
        (ux, uy)`` inside numba code)."""

    def velocity(self, points: np.ndarray) -> np.ndarray:
        """Velocity at ``points`` of shape ``(n, 2)``; returns ``(n, 2)``."""
        kind, data = self.kernel()
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return _evaluate(kind, data, pts)


@njit(cache=True)
def _evaluate(kind, data, pts):
    out = np.empty_like(pts)
    for i in range(pts.shape[0]):
        ux, uy = velocity_at(kind, data, pts[i, 0], pts[i, 1])
        out[i, 0] = ux
        out[i, 1] = uy
    return out


@dataclass(frozen=True)
class NoFlow(VelocityField):
    """Quiescent fluid."""

    is_zero = True

    def kernel(self):
        return FLOW_ZERO, np.zeros(1)


@dataclass(frozen=True)
class Uniform(VelocityField):
    """``u = speed (cos theta, sin theta)``."""

    speed: float = 1.0
    theta: float = 0.0

    def kernel(self):
        return FLOW_UNIFORM, np.array([self.speed * np.cos(self.theta),
                                   self.speed * np.sin(self.theta)])


@dataclass(frozen=True)
class Shear(VelocityField):
    """Simple shear ``u = (rate y, 0)``; compressional axis at 135 degrees."""

    rate: float = 1.0

    def kernel(self):
        return FLOW_SHEAR, np.array([float(self.rate)])


@dataclass(frozen=True)
class Extension(VelocityField):
    """Planar extension ``u = rate (x, -y)``; the y axis is compressional."""

    rate: float = 1.0

    def kernel(self):
        return FLOW_EXTENSION, np.array([float(self.rate)])
