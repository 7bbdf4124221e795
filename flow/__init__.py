"""Stokes flow through a doubly periodic square array of pillars."""
from ._numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel module is imported

from .lattice import Lattice
from .shapes import SHAPES, Circle, Ellipse, Polygon, RoundedSquare, Shape, make_shape

__all__ = [
           "SHAPES",
           "Circle",
           "Ellipse",
           "Lattice",
           "Polygon",
           "RoundedSquare",
           "Shape",
           "make_shape",
]
