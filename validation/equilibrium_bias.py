"""Bias sequences of the equilibrium validation's statistical checks.

Each ``.z`` check of :mod:`validation.equilibrium` compares a time average of the plain dynamic
step with the exact Gibbs value of the discrete chain, so the only bias left is the step's: a
first-order weak scheme (backward-Euler bending with its compensating noise and the exact Ito
drift) biases the stationary averages by ``O(dt)``. The sequence reruns the validation's quick
case at ``dt, 2 dt, 4 dt, 8 dt`` (larger steps: the bias grows and is resolved where at ``dt``
it hides under the noise; every step stays stable, the bending is implicit), each over
``seeds`` independent seeds (:mod:`validation.seeds` offsets of a base of its own). The
method, its estimates and bound: :mod:`validation.bias_sequence`. Measured here: the
error of the paired slope ``k`` is no smaller than that of a fit through the origin of the
pooled means (the trajectories decorrelate within a run, so the steps share little beyond
their initial samples), but unlike that fit it does not mistake the seeds' common offset, the
same at every step, for a slope (the pooled fit's slopes were up to 5x the paired ones,
printed beside them).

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
