"""Stokes flow through a doubly periodic square array of pillars."""
from .lattice import Lattice
from .shapes import SHAPES, Circle, Ellipse, Polygon, RoundedSquare, Shape, make_shape

__all__ = ["Lattice", "Shape", "Circle", "Ellipse", "RoundedSquare", "Polygon", "SHAPES",
           "make_shape"]
