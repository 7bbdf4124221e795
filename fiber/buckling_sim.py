"""Buckling measured with the suite's own integrator (only the public API of :mod:`fiber`).

Unbounded flows with ``L_over_a = 1``, so lengths are in ``L``, time in ``tau`` and the scene's
``mu_bar`` is ``eta = rate tau`` (extension ``u = eta (x, -y)``, compressional axis ``y``;
shear ``u = eta (y, 0)``, compressional axis at 135 degrees).

* Extension: straight filament on the y axis plus free-free beam mode 1 of end deflection
  ``amplitude L``. The bending amplitude is the projection of the tangent angles, less their
  mean (rigid rotation), on the beam-mode slope; translation does not enter. After the higher
  modes have decayed it is ``A ~ exp(sigma rate t)``; ``sigma`` is the slope of ``log |A|``
  against ``rate t`` fitted on ``[fit_from, t_strain]``.
* Shear: the same filament started at ``angle`` (in the compressional quadrant, 90..180
  degrees); bending energy ``E = sum (dtheta)^2 / (2 ds)`` (units ``B/L``) along one flip.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from . import Ensemble, Filament, Flow, Integrator, Scene, beam_mode, simulate

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimSettings:
    """Resolution of a buckling run; times in units of the inverse strain (shear) rate."""

    nodes: int = 128
    #: Time step times the rate.
    dt_strain: float = 2.5e-4
    #: Run length times the rate.
    t_strain: float = 3.0
    #: Start of the growth-rate fit (lets the higher beam modes decay).
    fit_from: float = 1.0
    #: Initial end deflection of beam mode 1 over ``L``.
    amplitude: float = 1e-6
    #: Frames saved per unit of ``rate t``.
    frames_per_strain: int = 40

    def __post_init__(self):
        if not (isinstance(self.nodes, int) and self.nodes >= 8):
            raise ValueError(f"nodes must be an integer >= 8, got {self.nodes!r}")
        if not 0 < self.dt_strain <= 0.05:
            raise ValueError(f"dt_strain must be in (0, 0.05], got {self.dt_strain!r}")
        if not 0 <= self.fit_from < self.t_strain < math.inf:
            raise ValueError(f"need 0 <= fit_from < t_strain < inf, got {self.fit_from!r}, "
                             f"{self.t_strain!r}")
        if not 0 < abs(self.amplitude) <= 1e-3:
            raise ValueError(f"amplitude must be in (0, 1e-3] (linear regime), got "
                             f"{self.amplitude!r}")
        if not (isinstance(self.frames_per_strain, int) and self.frames_per_strain >= 4):
            raise ValueError(f"frames_per_strain must be an integer >= 4, got "
                             f"{self.frames_per_strain!r}")


@dataclass(frozen=True)
class GrowthRun:
    """A measured growth rate (units of the strain rate) and the amplitude history."""

    c: float
    eta: float
    rate: float
    strain: np.ndarray
    amplitude: np.ndarray


def flow_scene(kind: str, c: float, eta: float, angle: float, settings: SimSettings) -> Scene:
    """Deterministic scene: straight filament at ``angle`` plus beam mode 1, in ``kind`` flow."""
    if not eta > 0:
        raise ValueError(f"eta must be > 0, got {eta!r}")
    dt = settings.dt_strain / eta
    n_steps = round(settings.t_strain / settings.dt_strain)
    every = max(1, round(1 / (settings.frames_per_strain * settings.dt_strain)))
    return Scene(
        filament=Filament(L_over_a=1.0, c=float(c), nodes=settings.nodes, angle=float(angle),
                          mode=1, amplitude=settings.amplitude),
        flow=Flow(kind=kind, mu_bar=float(eta)),
        integrator=Integrator(dt=dt, t_end=n_steps * dt, save_every=every))


def mode1_amplitude(q: np.ndarray) -> np.ndarray:
    """Projection of ``theta - mean(theta)`` on beam-mode-1 slope, states ``q (T, N + 1)``."""
    theta = q[:, 2:]
    ns = theta.shape[1]
    _, slope = beam_mode(1, (np.arange(ns) + 0.5) / ns)
    slope = slope - slope.mean()
    dev = theta - theta.mean(axis=1, keepdims=True)
    return dev @ slope / (slope @ slope)


def bending_energy(q: np.ndarray) -> np.ndarray:
    """``sum_j (theta_{j+1} - theta_j)^2 / (2 ds)`` in units of ``B/L`` (``L = 1``)."""
    theta = q[..., 2:]
    ds = 1.0 / theta.shape[-1]
    return np.sum(np.diff(theta, axis=-1) ** 2, axis=-1) / (2 * ds)


def extension_growth_rate(c: float, eta: float, settings: SimSettings = SimSettings()):
    """Simulate the filament on the compressional axis and fit the mode-1 growth rate."""
    traj = simulate(flow_scene("extension", c, eta, math.pi / 2, settings))
    strain = traj.time * eta
    amp = mode1_amplitude(traj.q[0])
    fit = strain >= settings.fit_from
    rate = float(np.polyfit(strain[fit], np.log(np.abs(amp[fit])), 1)[0])
    log.info("extension c=%.4g eta=%.5g: sigma=%.6g", c, eta, rate)
    return GrowthRun(float(c), float(eta), rate, strain, amp)


@dataclass(frozen=True)
class FlipRun:
    """One deterministic flip in shear: orientation, bending energy and mode-1 amplitude."""

    c: float
    eta: float
    #: ``gamma t``.
    strain: np.ndarray
    #: End-to-end orientation (radians, continuous), from ``angle`` down through 90 degrees.
    orientation: np.ndarray
    energy: np.ndarray
    amplitude: np.ndarray
    #: Node positions ``(T, N, 2)``.
    x: np.ndarray


def shear_flip(c: float, eta: float, angle: float = 0.95 * math.pi,
               end_angle: float = 0.25 * math.pi, settings: SimSettings = SimSettings()):
    """One flip in ``u = eta (y, 0)`` from ``angle`` until the rod would reach ``end_angle``.

    The run length is the rigid-rod (Jeffery, infinite aspect ratio) passage time
    ``cot(end_angle) - cot(angle)`` in units of ``1/gamma``.
    """
    if not 0.5 * math.pi < angle < math.pi:
        raise ValueError(f"angle must be in the compressional quadrant (pi/2, pi), got {angle!r}")
    if not 0 < end_angle < 0.5 * math.pi:
        raise ValueError(f"end_angle must be in (0, pi/2), got {end_angle!r}")
    t_flip = 1 / math.tan(end_angle) - 1 / math.tan(angle)
    settings = SimSettings(settings.nodes, settings.dt_strain, t_flip, 0.0, settings.amplitude,
                           settings.frames_per_strain)
    traj = simulate(flow_scene("shear", c, eta, angle, settings))
    q, x = traj.q[0], traj.x[0]
    chord = x[:, -1] - x[:, 0]
    orient = np.unwrap(np.arctan2(chord[:, 1], chord[:, 0]) % math.pi)
    log.info("shear flip c=%.4g eta=%.5g: max E/E0 = %.4g", c, eta,
             bending_energy(q).max() / bending_energy(q[0]))
    return FlipRun(float(c), float(eta), traj.time * eta, orient, bending_energy(q),
                   mode1_amplitude(q), x)


#: C-shape amplitude counted as buckled: end deflection 0.2 L (``|A| = 0.1``), ten times the
#: equilibrium rms (0.0101) of the mode-1 projection at ``l_p/L = 20`` (Gittes modes), so
#: thermal bending alone does not reach it (passage maxima at ``eta_c`` stay below 0.06).
BUCKLED_AMPLITUDE = 0.1


@dataclass(frozen=True)
class NoisyFlips:
    """Flips of thermal filaments in shear: the largest ``|A|`` of each compressional passage."""

    eta: float
    lp_over_L: float
    #: Max ``|mode-1 amplitude|`` over each completed passage of the compressional quadrant.
    peak_amplitude: np.ndarray
    buckled_amplitude: float

    @property
    def n_flips(self) -> int:
        return int(self.peak_amplitude.size)

    @property
    def fraction_buckled(self) -> float:
        return float(np.mean(self.peak_amplitude >= self.buckled_amplitude)) if self.n_flips \
            else math.nan


def _passage_peaks(orientation: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """Per completed compressional passage (turned angle in ``[k pi, k pi + pi/2)``) the max |A|."""
    turned = orientation[0] - orientation
    k = np.floor(turned / math.pi).astype(int)
    comp = (turned - k * math.pi) < 0.5 * math.pi
    completed = int(np.floor((turned.max() - 0.5 * math.pi) / math.pi)) + 1
    return np.array([np.abs(amplitude[comp & (k == p)]).max(initial=0.0)
                     for p in range(max(completed, 0))])


def noisy_shear_flips(c: float, eta: float, lp_over_L: float = 20.0, members: int = 4,
                      t_strain: float = 500.0, nodes: int = 24, dt_strain: float = 5e-3,
                      seed: int = 0) -> NoisyFlips:
    """Thermal filaments started along the flow in ``u = eta (y, 0)``; flips counted per member."""
    if not 0 < lp_over_L < math.inf:
        raise ValueError(f"lp_over_L must be > 0 and finite, got {lp_over_L!r}")
    if not (isinstance(members, int) and members >= 1):
        raise ValueError(f"members must be an integer >= 1, got {members!r}")
    n_steps = round(t_strain / dt_strain)
    every = max(1, round(0.05 / dt_strain))
    scene = Scene(
        filament=Filament(L_over_a=1.0, c=float(c), nodes=nodes, lp_over_L=float(lp_over_L)),
        flow=Flow(kind="shear", mu_bar=float(eta)),
        integrator=Integrator(dt=dt_strain / eta, t_end=n_steps * dt_strain / eta,
                              save_every=every, seed=seed),
        ensemble=Ensemble(size=members))
    traj = simulate(scene)
    peaks = []
    for m in range(members):
        chord = traj.x[m, :, -1] - traj.x[m, :, 0]
        orient = np.unwrap(np.arctan2(chord[:, 1], chord[:, 0]))
        peaks.append(_passage_peaks(orient, mode1_amplitude(traj.q[m])))
    out = NoisyFlips(float(eta), float(lp_over_L), np.concatenate(peaks), BUCKLED_AMPLITUDE)
    log.info("noisy shear eta=%.5g: %d flips, %.3f buckled", eta, out.n_flips,
             out.fraction_buckled)
    return out
