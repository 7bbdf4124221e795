"""``[physical]``: a filament scene in laboratory units, from which its dimensionless groups follow.

A length sweep at fixed flow, bending rigidity, filament diameter and viscosity (a sorting
device, physics.md section 5) changes more than ``L/a``. It changes the elastoviscous number
``mu_bar = 8 pi mu L^4 u_inf / (B a c)`` (about ``L^4``), the slenderness
``c = -ln(alpha^2 e)`` with ``alpha = d/L`` (physics.md section 2), and ``l_p/L = B/(kT L)``
(physics.md section 3). Give the laboratory values in ``[physical]``. The scene then sets
``filament.L_over_a``, ``filament.c``, ``filament.lp_over_L`` and ``flow.mu_bar`` from them and
writes both forms, so a run file records both. A dimensionless value given beside
``[physical]`` must agree with it: :func:`derived_tables` names the key that does not.

Units: micrometres for lengths, nanometres for the filament's diameter, pN um^2 for ``B``
(actin: about 0.07, i.e. ``l_p`` about 17 um at room temperature), mPa s for the viscosity
(water: about 1), um/s for the superficial flow speed ``u_inf``, kelvin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from ._check import check

#: Boltzmann's constant in pN um / K (1.380649e-23 J/K).
K_B = 1.380649e-5
#: ``c = -ln(alpha^2 e) > 0`` needs ``alpha = d/L`` below ``e^(-1/2)``.
ALPHA_MAX = math.exp(-0.5)
#: Relative disagreement a dimensionless value given beside ``[physical]`` may have.
AGREE_RTOL = 1e-9


@dataclass(frozen=True)
class Physical:
    """``[physical]``: the filament, the fluid and the flow in laboratory units."""

    #: Filament contour length ``L`` (um).
    length_um: float = 1.0
    #: Filament diameter ``d`` (nm); ``alpha = d / L``.
    diameter_nm: float = 10.0
    #: Bending rigidity ``B`` (pN um^2).
    bending_rigidity_pN_um2: float = 0.07
    #: Viscosity ``mu`` (mPa s).
    viscosity_mPa_s: float = 1.0
    #: Superficial flow speed ``u_inf`` (um/s).
    flow_speed_um_s: float = 10.0
    #: Pillar diameter ``a`` (um), the unit of length of the scene.
    pillar_diameter_um: float = 1.0
    #: Temperature (K); ``kT`` sets ``l_p = B / kT``.
    temperature_K: float = 298.15

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            check(isinstance(v, float | int) and not isinstance(v, bool)
                  and 0 < v < math.inf, f"physical.{f.name}", "> 0 and finite", v)
            object.__setattr__(self, f.name, float(v))
        alpha = self.alpha
        if not alpha < ALPHA_MAX:
            raise ValueError(
                f"physical.diameter_nm = {self.diameter_nm:g} with physical.length_um = "
                f"{self.length_um:g} gives alpha = d/L = {alpha:.3g} and c = -ln(alpha^2 e) = "
                f"{self.c:.3g}: slender-body theory needs alpha < "
                f"{ALPHA_MAX:.4f} (c > 0); a thinner or a longer filament")

    @property
    def alpha(self) -> float:
        """Slenderness ``d / L``."""
        return self.diameter_nm * 1e-3 / self.length_um

    @property
    def c(self) -> float:
        """``-ln(alpha^2 e)`` (physics.md section 2)."""
        return -2.0 * math.log(self.alpha) - 1.0

    @property
    def persistence_length_um(self) -> float:
        """``l_p = B / kT`` (um)."""
        return self.bending_rigidity_pN_um2 / (K_B * self.temperature_K)

    @property
    def tau_s(self) -> float:
        """The unit of time ``tau = 8 pi mu L^4 / (B c)`` (s): mPa s um^4 / (pN um^2) = 1e-3 s."""
        return (8 * math.pi * self.viscosity_mPa_s * self.length_um ** 4
                / (self.bending_rigidity_pN_um2 * self.c) * 1e-3)

    def groups(self) -> dict[str, dict[str, float]]:
        """The dimensionless values the scene takes (physics.md section 3), as tables."""
        return {"filament": {"L_over_a": self.length_um / self.pillar_diameter_um,
                             "c": self.c,
                             "lp_over_L": self.persistence_length_um / self.length_um},
                "flow": {"mu_bar": self.tau_s * self.flow_speed_um_s
                         / self.pillar_diameter_um}}

    def to_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Physical:
        if not isinstance(d, dict):
            raise ValueError("[physical] must be a table")  # noqa: TRY004 -- bad input: ValueError
        allowed = {f.name for f in fields(cls)}
        for key in d:
            if key not in allowed:
                raise ValueError(f"unknown key physical.{key}; allowed {sorted(allowed)}")
        return cls(**d)


def derived_tables(tables: dict[str, Any]) -> tuple[dict[str, Any], Physical | None]:
    """``tables`` with the dimensionless values of its ``[physical]`` section filled in, and
    that section (``None`` without one). A value already given must agree to
    :data:`AGREE_RTOL`; the error names it and both forms."""
    if "physical" not in tables:
        return tables, None
    phys = Physical.from_dict(tables["physical"])
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in tables.items()
           if k != "physical"}
    for section, values in phys.groups().items():
        table = out.setdefault(section, {})
        if not isinstance(table, dict):
            raise ValueError(f"[{section}] must be a table")  # noqa: TRY004 -- as above
        for key, value in values.items():
            given = table.get(key)
            if given is not None and not (
                    isinstance(given, float | int) and not isinstance(given, bool)
                    and math.isclose(given, value, rel_tol=AGREE_RTOL)):
                raise ValueError(
                    f"{section}.{key} = {given!r} disagrees with [physical], which gives "
                    f"{value:.10g}; give one form, or values that agree")
            table[key] = value
    return out, phys
