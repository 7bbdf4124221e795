"""Small helpers on 2 x 2 transport tensors shared by the cell problem and the observables."""
from __future__ import annotations

import math

import numpy as np


def d_max(D: np.ndarray) -> tuple[float, float]:
    """Largest eigenvalue of the symmetric ``D (2, 2)`` and the direction of its eigenvector
    (radians from the x axis, in ``(-pi/2, pi/2]``)."""
    values, vectors = np.linalg.eigh(np.asarray(D, dtype=float))
    angle = math.atan2(vectors[1, -1], vectors[0, -1])
    if angle > math.pi / 2:
        angle -= math.pi
    elif angle <= -math.pi / 2:
        angle += math.pi
    return float(values[-1]), angle
