"""Bias sequences of the restricted-Gibbs checks (``contact.equilibrium.*``):
``python -m validation.contact_bias`` prints, per case and quantity, the relative bias at
``DT, 2 DT, 4 DT, 8 DT`` over 8 seeds, the paired slope in ``dt``
(:func:`validation.contact_equilibrium.case_sequence`) and the bound at ``DT`` that
:data:`validation.contact_equilibrium.BIAS` was written from."""
from __future__ import annotations

from .bias_sequence import print_sequence
from .contact_equilibrium import CASES, case_sequence


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    for name in CASES:
        print_sequence(f"case {name}", case_sequence(name))


if __name__ == "__main__":  # pragma: no cover
    main()
