"""Advance ensembles of filaments: the Python face of :mod:`fiber.kernels`.

:class:`Stepper` holds one scene's constants and advances states ``q (M, N + 1)`` in place;
:func:`integrate` runs from node positions and returns saved frames (a scene runs through
:mod:`fiber.run`).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numba
import numpy as np

from flow.field import NoFlow, VelocityField

from . import batched, kernels
from . import metropolis as mh
from .geometry import positions, state_from_positions
from .scene import Filament

log = logging.getLogger(__name__)

#: Value of the reserved last entry of the kernels' ``par`` array.
PAR_RESERVED = 0.0
#: Advertised accuracy/stability bound of the explicit flow term: strain per step.
ADVERTISED_STRAIN_PER_STEP = 0.1


def advertised_dt(mu_bar: float) -> float:
    """Largest advertised ``dt`` (units of ``tau``) in a flow of strength ``mu_bar``.

    Bending and tension are implicit, so only the explicit flow term bounds the step:
    ``dt = 0.1 / mu_bar`` (strain 0.1 per step). Without flow there is no bound.
    """
    return ADVERTISED_STRAIN_PER_STEP / mu_bar if mu_bar > 0 else float("inf")


def resolve_implicitness(implicitness: float | str | None, noise: bool,
                         metropolis: bool = False) -> float:
    """The bending weight ``alpha`` of a run: ``"auto"`` (or ``None``) is 1/2 (Crank-Nicolson,
    second order) without noise and 1 with noise.

    With noise, ``alpha > 1/2`` comes with the extra bending noise of covariance
    ``(2 alpha - 1) kT A`` (:func:`fiber.kernels.step`), which keeps the Gibbs measure exact for a
    frozen mobility at any ``dt`` as Crank-Nicolson does; at ``alpha = 1`` the grid-scale modes
    that ``dt`` does not resolve are re-drawn each step instead of flipped (Crank-Nicolson's
    amplification tends to -1), and their flipping is what biased the mode variances of flexible
    filaments (measured, ``l_p/L = 1``, ``N = 32``, ``dt = 1e-4``, 512 members over ``0.5 tau``:
    ``<a_3^2>`` +0.69 % (z = 5.3) at ``alpha = 1/2``, +0.11 % (z = 0.8) at ``alpha = 1``).
    """
    if implicitness is None or implicitness == "auto":
        return 1.0 if noise and not metropolis else 0.5
    if isinstance(implicitness, str) or not 0.5 <= implicitness <= 1.0:
        raise ValueError(f"implicitness must be 'auto' or a number in [0.5, 1], "
                         f"got {implicitness!r}")
    if metropolis and implicitness != 0.5:
        raise ValueError("metropolis=True needs implicitness 0.5 (its proposal density is that "
                         f"of the Crank-Nicolson step), got {implicitness!r}")
    return float(implicitness)


class NonFiniteError(RuntimeError):
    """A filament's state went non-finite; ``member``, ``step`` and ``time`` say where."""

    def __init__(self, member: int, step: int, time: float):
        super().__init__(f"filament state became non-finite: member {member}, step {step}, "
                         f"time {time:.6g} tau (the last finite state was kept)")
        self.member, self.step, self.time = member, step, time


@dataclass(frozen=True)
class Trajectory:
    """Saved frames: ``time (T,)`` in ``tau``, ``x (M, T, N, 2)`` and ``q (M, T, N + 1)``."""

    time: np.ndarray
    x: np.ndarray
    q: np.ndarray


#: ``[integrator] flow_term`` values, in the order of :data:`fiber.kernels.FLOW_EULER`,
#: :data:`~fiber.kernels.FLOW_TRAPEZOID`.
FLOW_TERMS = ("euler", "trapezoid", "heun")


class Stepper:
    """Constants of one run and the kernel call: ``advance(q, members, step0, n_steps)``.

    ``metropolis=True`` (no flow, finite ``l_p`` only) advances by the Metropolis-adjusted step
    of :mod:`fiber.metropolis`: exact Gibbs sampling at any ``dt``, counting ``proposed`` and
    ``accepted``; rejections hold the state, so use it for equilibrium statistics, not dynamics.
    ``flow_term``: ``"euler"`` (explicit flow velocity) or ``"trapezoid"`` (the flow averaged
    over the step's two ends, :func:`fiber.kernels.flow_correction`; one more flow lookup and
    back-substitution per step).
    """

    def __init__(self, filament: Filament, dt: float, flow: VelocityField | None = None,
                 mu_bar: float = 1.0, seed: int = 0, implicitness: float | str | None = "auto",
                 ito_drift: bool = True, metropolis: bool = False, flow_term: str = "euler"):
        flow = NoFlow() if flow is None else flow
        if flow_term not in FLOW_TERMS:
            raise ValueError(f"flow_term must be one of {FLOW_TERMS}, got {flow_term!r}")
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be > 0 and finite, got {dt!r}")
        noise = filament.kT > 0
        implicitness = resolve_implicitness(implicitness, noise, metropolis)
        self.filament, self.dt, self.seed = filament, float(dt), int(seed)
        self.implicitness = implicitness
        has_flow = not flow.is_zero and mu_bar != 0
        self.fkind, self.data = flow.kernel()
        self.par = np.array([filament.L_over_a, filament.ds, filament.c, filament.kT, dt,
                             implicitness, mu_bar, PAR_RESERVED])
        self.flags = np.array([has_flow, noise, noise and ito_drift,
                               FLOW_TERMS.index(flow_term)], dtype=np.int64)
        self.metropolis = bool(metropolis)
        if self.metropolis:
            if has_flow or not noise:
                raise ValueError("metropolis=True needs noise (finite lp_over_L) and no flow "
                                 f"(got lp_over_L={filament.lp_over_L!r}, mu_bar={mu_bar!r}, "
                                 f"flow={type(flow).__name__})")
            self.flags[2] = 0  # the proposal is the step without the Ito drift
        #: Metropolis proposals made and accepted so far (``metropolis=True`` only).
        self.proposed = self.accepted = 0

    def advance(self, q: np.ndarray, members: np.ndarray, step0: int, n_steps: int) -> None:
        """Advance ``q (M, N + 1)`` by ``n_steps`` from global step ``step0``, in place.

        Raises :class:`NonFiniteError` (after advancing every other filament) if one blows up.
        """
        status = np.empty(len(q), dtype=np.int64)
        members = np.asarray(members, dtype=np.int64)
        if self.metropolis:
            acc = np.empty(len(q), dtype=np.int64)
            mh.advance_mh(q, members, self.seed, int(step0), int(n_steps), self.par,
                          self.flags, self.fkind, self.data, status, acc)
            self.accepted += int(acc.sum())
            self.proposed += int(np.where(status >= 0, status + 1, n_steps).sum())
        elif batched.supports(self.flags) and batched.worth_batching(
                len(q), numba.get_num_threads()):  # the same numbers as kernels.advance
            lanes = batched.lanes_for(len(q), numba.get_num_threads())
            batched.advance_b(q, members, self.seed, int(step0), int(n_steps), self.par,
                              self.flags, self.fkind, self.data, status, lanes)
        else:
            kernels.advance(q, members, self.seed, int(step0), int(n_steps), self.par,
                            self.flags, self.fkind, self.data, status)
        self._raise_nonfinite(status, members, step0)

    def _raise_nonfinite(self, status: np.ndarray, members: np.ndarray, step0: int) -> None:
        """:class:`NonFiniteError` for the first member whose kernel ``status`` is a step."""
        bad = np.flatnonzero(status >= 0)
        if bad.size:
            m = int(bad[0])
            step = int(step0 + status[m])
            raise NonFiniteError(int(members[m]), step, step * self.dt)


def integrate(x0: np.ndarray, flow: VelocityField | None, filament: Filament, dt: float,
              n_steps: int, save_every: int | None = None, *, mu_bar: float = 1.0,
              seed: int = 0, members: np.ndarray | None = None,
              implicitness: float | str | None = "auto",
              ito_drift: bool = True) -> Trajectory:
    """Advance filaments from positions ``x0 (M, N, 2)`` (units of ``a``) for ``n_steps``.

    Solves ``x_t = mu_bar u(x) + ell^4 Mhat (-x_ssss + (sigma x_s)_s) + noise``
    (``physics.md`` section 3) with the scheme of :mod:`fiber.kernels`; noise is on when
    ``filament.lp_over_L`` is finite. ``filament.nodes`` and ``L_over_a`` must match ``x0``.
    Frames are saved every ``save_every`` steps (default: first and last only), frame 0 being
    ``x0``. ``members`` (default ``0..M-1``) names each filament's random stream.
    """
    q, ds = state_from_positions(x0)
    if q.shape[1] - 1 != filament.nodes or not math.isclose(ds, filament.ds, rel_tol=1e-8):
        raise ValueError(f"x0 has {q.shape[1] - 1} nodes with ds = {ds:.6g}; filament needs "
                         f"{filament.nodes} with ds = {filament.ds:.6g}")
    members = np.arange(len(q)) if members is None else np.asarray(members, dtype=np.int64)
    stepper = Stepper(filament, dt, flow, mu_bar, seed, implicitness, ito_drift)
    return run_states(stepper, q, members, n_steps, save_every or n_steps)


def run_states(stepper: Stepper, q: np.ndarray, members: np.ndarray, n_steps: int,
               save_every: int) -> Trajectory:
    """Advance states ``q`` and collect a frame every ``save_every`` steps (and the last)."""
    q = np.array(q, dtype=float)
    marks = list(range(0, n_steps, save_every)) + [n_steps]
    frames, times = [q.copy()], [0.0]
    for a, b in zip(marks[:-1], marks[1:]):
        stepper.advance(q, members, a, b - a)
        frames.append(q.copy())
        times.append(b * stepper.dt)
    qs = np.stack(frames, axis=1)
    return Trajectory(np.array(times), positions(qs, stepper.filament.ds), qs)
