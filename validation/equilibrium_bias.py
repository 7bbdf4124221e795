"""Bias sequences of the equilibrium validation's statistical checks.

Each ``.z`` check of :mod:`validation.equilibrium` compares a time average of the plain dynamic
step with the exact Gibbs value of the discrete chain, so the only bias left is the step's: a
first-order weak scheme (backward-Euler bending with its compensating noise and the exact Ito
drift) biases the stationary averages by ``O(dt)``. The sequence reruns the validation's quick
case at ``dt, 2 dt, 4 dt, 8 dt`` (larger steps: the bias grows and is resolved where at ``dt``
it hides under the noise; every step stays stable, the bending is implicit), each over
``seeds`` independent seeds (:mod:`validation.seeds` offsets of a base of its own), so that per
quantity

(the method: :mod:`validation.bias_sequence`)

- the relative bias ``<X> / X_exact - 1`` at each step is the pooled mean over seeds, with its
  standard error from the members;
- its slope ``k`` in ``dt`` from common random numbers: every step reruns the same seeds (the
  same initial Gibbs samples and noise streams), so the seed-to-seed noise, common to the
  steps, cancels in each seed's differences ``X(h) - X(dt)`` against ``h - dt`` (least squares
  per seed, ``k`` their mean, its error their spread over ``sqrt(n)``). Measured: the error of
  ``k`` is no smaller than that of a fit through the origin of the pooled means (the
  trajectories decorrelate within a run, so the steps share little beyond their initial
  samples), but unlike that fit it does not mistake the seeds' common offset, the same at
  every step, for a slope (the pooled fit's slopes were up to 5x the paired ones, printed
  beside them);
- the observed order from the paired differences ``X(8 dt) - X(4 dt)`` and ``X(4 dt) -
  X(2 dt)`` (their ratio is ``2^p``), where both are resolved;
- the **bias bound** at the validation's ``dt`` is ``|k dt| + 2 se(k) dt`` (relative), the
  bias estimate ``k dt``;
- the standard error is checked: the spread of the per-seed ``z`` at ``dt`` (bias removed) must
  be 1 within ``1/sqrt(2 (n - 1))``.

``python -m validation.equilibrium_bias`` measures it (:func:`validation.equilibrium.case_sequence`)
and prints the table that :data:`validation.equilibrium.BIAS` was written from.
"""
from __future__ import annotations

from .bias_sequence import print_sequence
from .equilibrium import CASES, case_sequence


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    for lp, c in CASES:
        print_sequence(f"l_p/L {lp:g}, c {c:g}", case_sequence(lp, c))


if __name__ == "__main__":  # pragma: no cover
    main()
