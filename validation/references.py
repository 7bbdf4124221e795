"""Literature values of ``shared/references.md``, transcribed once (section numbers there)."""
from __future__ import annotations

import math

#: Section 1: dimensionless drag F/(mu U) of a square array of circular cylinders,
#: high-precision integral-equation values (Greengard & Kropinski 2004 style), by area fraction.
DRAG_HIGH_PRECISION = {
    0.05: 15.55782232,
    0.10: 24.83167525,
    0.20: 51.52694896,
    0.40: 217.8943147,
    0.60: 1763.573113,
}
DRAG_HIGH_PRECISION_SOURCE = "references.md s1: high-precision integral-equation solve"

#: Section 1: Sangani & Acrivos (1982), Table 1 (printed to 4 significant digits).
DRAG_SANGANI_ACRIVOS = {0.05: 15.56, 0.10: 24.83, 0.20: 51.53, 0.40: 217.89, 0.60: 1763.0}
DRAG_SANGANI_ACRIVOS_SOURCE = "Sangani & Acrivos 1982, Table 1"

#: Section 1: Hasimoto (1959) constant, as published (3 decimals).
HASIMOTO_CONSTANT = 0.738


def hasimoto_drag(c: float, constant: float = HASIMOTO_CONSTANT) -> float:
    """Dilute drag ``F/(mu U) = 4 pi / (-0.5 ln c - 0.738 + c - 0.887 c^2 + 2.039 c^3)``.

    Hasimoto (1959) with the Sangani & Acrivos (1982) higher-order terms.
    """
    return 4 * math.pi / (-0.5 * math.log(c) - constant + c - 0.887 * c**2 + 2.039 * c**3)


def hasimoto_constant_from_drag(c: float, drag: float) -> float:
    """The constant that makes :func:`hasimoto_drag` reproduce ``drag`` at ``c``."""
    return -0.5 * math.log(c) + c - 0.887 * c**2 + 2.039 * c**3 - 4 * math.pi / drag


def lubrication_drag(c: float) -> float:
    """Near-touching drag ``9 pi / (2 sqrt 2) delta^(-5/2)``, ``delta = 1 - sqrt(c / (pi/4))``.

    Within 0.1 % of exact for ``c >= 0.7`` (references.md s1).
    """
    delta = 1 - math.sqrt(c / (math.pi / 4))
    return 9 * math.pi / (2 * math.sqrt(2)) * delta**-2.5


#: Sangani & Acrivos's value at c = 0.75, about 1 % low (unconverged series): plotted only.
DRAG_SANGANI_ACRIVOS_075 = 126300.0
