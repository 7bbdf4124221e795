"""Analysis of trajectories: transport observables, the macrotransport cell problem, sweeps.

Data flows one way: :mod:`flow` and :mod:`fiber` produce fields and run files; this package
reads them (never the other way round); :mod:`validation` checks what it computes.
"""
import flow as _flow  # noqa: F401  (first: keys numba's cache by the code version)

