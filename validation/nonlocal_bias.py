"""Bias sequence of the non-local equilibrium checks (``nonlocal.equilibrium.*.z``): the quick
free ensemble of :func:`validation.nonlocal_sbt.equilibrium_sample` at ``dt, 2 dt, 4 dt, 8 dt``
over 8 seeds (:func:`validation.bias_sequence.stationary_sequence`: the same seeds at every
step, the paired slope). ``python -m validation.nonlocal_bias`` prints the table
:data:`validation.nonlocal_sbt.EQ_BIAS` was written from."""
from __future__ import annotations

from .bias_sequence import SEEDS, print_sequence, stationary_sequence
from .nonlocal_sbt import EQ_DT, EQ_RUN, equilibrium_sample


def sequence(n_seeds: int = SEEDS) -> dict:
    members, t_end = EQ_RUN[True]
    return stationary_sequence(lambda h: equilibrium_sample(members, t_end, h)[0], EQ_DT,
                               n_seeds)


def main() -> None:  # pragma: no cover -- a measurement, run by hand
    print_sequence("non-local free equilibrium (quick ensemble)", sequence())


if __name__ == "__main__":  # pragma: no cover
    main()
