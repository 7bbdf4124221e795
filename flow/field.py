"""The one velocity-lookup interface used by filaments, tracers and probes.

A :class:`VelocityField` gives the imposed velocity at positions in units of the pillar
diameter ``a``, normalised by the superficial velocity ``u_inf`` (lattice flows) or by the rate
(shear, extension). For numba kernels it exposes a pure function and one flat ``float64``
data array::

    fn, data = field.kernel()
    ux, uy = fn(data, x, y)        # callable from inside @njit code

so an integrator takes ``(fn, data)`` and never knows which flow it is advancing in.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit


class VelocityField(ABC):
    """Imposed flow ``u(x)``."""

    #: True when the field is zero everywhere (integrators skip it).
    is_zero: bool = False

    @abstractmethod
    def kernel(self) -> tuple[Callable, np.ndarray]:
        """``(fn, data)`` with ``fn(data, x, y) -> (ux, uy)`` numba-jitted."""

    def velocity(self, points: np.ndarray) -> np.ndarray:
        """Velocity at ``points`` of shape ``(n, 2)``; returns ``(n, 2)``."""
        fn, data = self.kernel()
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        return _evaluate(fn, data, pts)


@njit(cache=True)
def _evaluate(fn, data, pts):
    out = np.empty_like(pts)
    for i in range(pts.shape[0]):
        ux, uy = fn(data, pts[i, 0], pts[i, 1])
        out[i, 0] = ux
        out[i, 1] = uy
    return out


@njit(cache=True)
def _zero(data, x, y):
    return 0.0, 0.0


@njit(cache=True)
def _uniform(data, x, y):
    return data[0], data[1]


@njit(cache=True)
def _shear(data, x, y):
    return data[0] * y, 0.0


@njit(cache=True)
def _extension(data, x, y):
    return data[0] * x, -data[0] * y


@dataclass(frozen=True)
class NoFlow(VelocityField):
    """Quiescent fluid."""

    is_zero = True

    def kernel(self):
        return _zero, np.zeros(1)


@dataclass(frozen=True)
class Uniform(VelocityField):
    """``u = speed (cos theta, sin theta)``."""

    speed: float = 1.0
    theta: float = 0.0

    def kernel(self):
        return _uniform, np.array([self.speed * np.cos(self.theta),
                                   self.speed * np.sin(self.theta)])


@dataclass(frozen=True)
class Shear(VelocityField):
    """Simple shear ``u = (rate y, 0)``; compressional axis at 135 degrees."""

    rate: float = 1.0

    def kernel(self):
        return _shear, np.array([float(self.rate)])


@dataclass(frozen=True)
class Extension(VelocityField):
    """Planar extension ``u = rate (x, -y)``; the y axis is compressional."""

    rate: float = 1.0

    def kernel(self):
        return _extension, np.array([float(self.rate)])
