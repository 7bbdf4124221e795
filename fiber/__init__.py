"""Semiflexible filaments: Brownian inextensible elastica under local slender-body theory.

Model (``physics.md`` sections 2-3, units of ``a`` and ``tau = 8 pi mu L^4/(B c)``)::

    x_t = mu_bar u(x) + ell^4 Mhat (-x_ssss + (sigma x_s)_s) + noise,  s in [0, ell = L/a]

discretised on ``N`` nodes as a chain of equal rods (tangent angles, exactly inextensible), the
bending force Crank-Nicolson-implicit, tension from the rod constraints each step, thermal noise
with the Ito drift of the configuration-dependent mobility (:mod:`fiber.kernels`).

Entry points (signatures kept stable):

``integrate(x0, flow, filament, dt, n_steps, save_every=None, *, mu_bar=1.0, seed=0,
members=None, implicitness=0.5, ito_drift=True) -> Trajectory``
    Advance positions ``x0 (M, N, 2)`` (units of ``a``, equal segment lengths ``L/a/(N-1)``) in a
    :class:`flow.field.VelocityField` scaled by ``mu_bar``; deterministic when
    ``filament.lp_over_L`` is ``inf``. Returns ``Trajectory(time (T,), x (M, T, N, 2),
    q (M, T, N+1))``, frame 0 being ``x0``.
``simulate(scene) -> Trajectory``
    The same for a :class:`Scene` (TOML: ``Scene.load(path)``).
``Stepper(filament, dt, flow, mu_bar, seed, implicitness, ito_drift).advance(q, members, step0,
n_steps)``
    Lower level: advance states ``q = (X0, Y0, theta_0..theta_{N-2})`` in place.

Scenes with obstacles (an ``[obstacles]`` section, or a ``lattice`` flow) run on
:class:`fiber.contact.stepper.ContactStepper` (same ``advance``; hard contact solved inside the
implicit step, or the paper's rule, with a per-member adaptive ``dt``; :mod:`fiber.contact`).
"""
import flow as _flow  # noqa: F401  (first: keys numba's cache by the code version)

from .geometry import beam_beta, beam_mode, bent_state, positions, state_from_positions
from .integrate import NonFiniteError, Stepper, Trajectory, integrate
from .run import simulate
from .scene import Ensemble, Filament, Flow, Integrator, Scene

__all__ = [
           "Ensemble",
           "Filament",
           "Flow",
           "Integrator",
           "NonFiniteError",
           "Scene",
           "Stepper",
           "Trajectory",
           "beam_beta",
           "beam_mode",
           "bent_state",
           "integrate",
           "positions",
           "simulate",
           "state_from_positions",
]
