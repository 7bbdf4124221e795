"""Measured decay rates of free-free bending modes (deterministic, no flow).

The filament starts in beam mode ``n`` with a small amplitude; the rate is the slope of
``-log |a(t)|``, ``a`` the projection of the angles on ``W_n'``, fitted over ``t lambda_n`` in
``[0.2, 2]``. Reference (``references.md`` section 4): ``lambda_n = (beta_n L)^4 (1 + 2/c)`` in
units of ``1/tau``.
"""
from __future__ import annotations

import numpy as np

from .geometry import beam_beta, beam_mode, bent_state, segment_midpoints
from .integrate import run_states
from .scene import Filament

#: Initial end deflection over L (linear regime).
AMPLITUDE = 1e-4


def rate_reference(n: int, c: float) -> float:
    """``(beta_n L)^4 (1 + 2/c)``."""
    return beam_beta(n) ** 4 * (1.0 + 2.0 / c)


def measured_rate(n: int, nodes: int, dt_lambda: float, c: float = 8.2103,
                  implicitness: float = 0.5, hydrodynamics: str = "local",
                  lam: float | None = None) -> float:
    """Decay rate (units ``1/tau``) of mode ``n`` with ``nodes`` nodes and ``dt = dt_lambda /
    lambda_n`` (``lam``: the rate that sets ``dt`` and the fit window, default the local
    model's); ``hydrodynamics = "nonlocal"`` runs the non-local step
    (:mod:`fiber.nonlocal_step`), whose mode shapes differ from the beam's: the projection on
    the beam mode then decays at the slowest rate it holds, mode ``n``'s after the fit window's
    start."""
    lam = rate_reference(n, c) if lam is None else lam
    dt = dt_lambda / lam
    fil = Filament(nodes=nodes, c=c, hydrodynamics=hydrodynamics)
    q = bent_state(nodes, fil.L_over_a, 0.0, n, AMPLITUDE)[None]
    n_steps = int(np.ceil(2.0 / dt_lambda))
    save = max(1, n_steps // 40)
    from .run import plain_stepper

    traj = run_states(plain_stepper(fil, dt, implicitness=implicitness), q, np.arange(1),
                      n_steps, save)
    shape = beam_mode(n, segment_midpoints(nodes))[1]
    amp = np.abs(traj.q[0, :, 2:] @ shape)
    use = traj.time * lam >= 0.2
    return float(-np.polyfit(traj.time[use], np.log(amp[use]), 1)[0])


def observed_order(x: np.ndarray, err: np.ndarray) -> float:
    """Slope of ``log err`` against ``log x`` (least squares)."""
    return float(np.polyfit(np.log(x), np.log(err), 1)[0])
