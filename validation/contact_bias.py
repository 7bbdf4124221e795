"""Bias sequences of the restricted-Gibbs checks (``contact.equilibrium.*``):
``python -m validation.contact_bias`` prints, per case and quantity, the relative bias at
``DT, 2 DT, 4 DT, 8 DT`` over 8 seeds, the paired slope in ``dt``
(:func:`validation.contact_equilibrium.case_sequence`) and the bound at ``DT`` that
:data:`validation.contact_equilibrium.BIAS` was written from."""
from __future__ import annotations

from .contact_equilibrium import CASES, case_sequence


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    for name in CASES:
        r = case_sequence(name)
        print(f"case {name} ({r['wall_s']:.0f} s; relative biases in %)")
        for k, q in r["quantities"].items():
            seq = "  ".join(f"{100 * b:+.3f}+-{100 * e:.3f}" for b, e in zip(
                q["bias"], q["stderr"], strict=True))
            print(f"  {k:13s} at DT x {{1,2,4,8}}: {seq}")
            print(f"  {'':13s} slope {q['slope']:.4g} +- {q['slope_stderr']:.3g}, bias at DT "
                  f"{100 * q['bias_at_dt']:+.4f} %, bound {100 * q['bias_bound']:.4f} %",
                  flush=True)


if __name__ == "__main__":  # pragma: no cover
    main()
