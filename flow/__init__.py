"""Stokes flow through a doubly periodic square array of pillars."""
from ._numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before any kernel module is imported

from .lattice import Lattice
from .shapes import (
    SHAPES,
    Circle,
    Ellipse,
    GeoFile,
    Polygon,
    Polygonal,
    PolylineFile,
    RegularPolygon,
    RoundedSquare,
    Shape,
    make_shape,
    register_shape,
)

__all__ = [
           "SHAPES",
           "Circle",
           "Ellipse",
           "GeoFile",
           "Lattice",
           "Polygon",
           "Polygonal",
           "PolylineFile",
           "RegularPolygon",
           "RoundedSquare",
           "Shape",
           "make_shape",
           "register_shape",
]
