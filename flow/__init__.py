"""Stokes flow through a doubly periodic square array of pillars."""
from .lattice import Lattice
from .shapes import SHAPES, Circle, Ellipse, Shape, make_shape

__all__ = ["Lattice", "Shape", "Circle", "Ellipse", "SHAPES", "make_shape"]
