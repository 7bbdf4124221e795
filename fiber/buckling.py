"""Linear stability of a straight free filament on the compressional axis of a planar strain.

Derivation (from the model of ``physics.md`` section 2, checked against ``references.md`` 5).
Flow ``u = rate (-x, y)``; filament ``x(s) = (s, h(s, t))``, ``s`` in ``[-L/2, L/2]``, force
``f = -B x_ssss + (sigma x_s)_s``, mobility ``M = [(c+2)(I - tt) + 2c tt] / (8 pi mu)``.

* Base state (``h = 0``, at rest): the tangential balance ``0 = -rate s + 2c sigma_0' / (8 pi mu)``
  with ``sigma_0(+-L/2) = 0`` gives the compressive tension
  ``sigma_0 = -(8 pi mu rate / 4c) (L^2/4 - s^2)``.
* Normal (y) component at first order in ``h``: ``u_y = rate h``; ``(M f)_y`` has the normal part
  ``(c+2) [-B h'''' + (sigma_0 h')'] / (8 pi mu)`` and, because ``M`` turns with the tangent
  ``t = (1, h')``, the cross term ``(2c - (c+2)) t_x t_y f_x / (8 pi mu) = (c-2) h' sigma_0' /
  (8 pi mu)``; the tension perturbation is even in ``h`` and drops out.
* Lengths in ``L``, time in ``1/rate``, ``eta = 8 pi mu rate L^4 / (B c)``:

  ``sigma h = h + a s h' - b ((1/4 - s^2) h')' - (k / eta) h''''``,
  ``a = (c-2)/(2c)``, ``b = (c+2)/(4c)``, ``k = (c+2)/c``, ``h'' = h''' = 0`` at ``s = +-1/2``,

  which is ``references.md`` section 5 exactly. ``c -> inf`` gives ``a = 1/2, b = 1/4, k = 1``,
  the leading-order problem (thresholds 153.2, 774.4, 1930.7, Young & Shelley 2007).
  ``h = 1`` (rate 1, drift along the extensional axis) and ``h = s`` (rate ``1 + a + 2b = 2``,
  Jeffery rotation away from the compressional axis) are rigid eigenmodes for every ``eta``.

Discretisation: Legendre-Galerkin on ``x = 2s`` in ``[-1, 1]`` with the weak form
``sigma (v, h) = (v, h) + a (v, s h') + b ((1/4 - s^2) v', h') - (k/eta) (v'', h'')``, in which the
free-end conditions are natural (the tension boundary term vanishes with ``sigma_0``), so the
full basis ``P_0 ... P_{N-1}`` is used; rigid modes lie exactly in it. Even and odd Legendre
polynomials decouple (the operator commutes with ``s -> -s``). Bending mode ``n`` is counted as
the free-free beam modes are: odd ``n`` even in ``s`` (1: C shape, 3: W shape), even ``n`` odd
in ``s`` (2: S shape); rank ``(n + 1) // 2`` among the non-rigid modes of that parity.
Growth rates are in units of ``rate``; multiply by ``eta`` for units of the suite's ``tau``.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
from numpy.polynomial import legendre
from scipy.integrate import cumulative_simpson
from scipy.optimize import brentq

log = logging.getLogger(__name__)

#: Default slenderness ``alpha = d/L`` (``physics.md`` section 2) and ``c = -ln(alpha^2 e)``.
DEFAULT_ALPHA = 0.01
DEFAULT_C = -math.log(DEFAULT_ALPHA**2 * math.e)


def coefficients(c: float) -> tuple[float, float, float]:
    """``(a, b, k)`` of the linearised equation; ``c = inf`` gives the leading order (1/2, 1/4, 1)."""
    if not c > 0:
        raise ValueError(f"c must be > 0 (or math.inf), got {c!r}")
    if math.isinf(c):
        return 0.5, 0.25, 1.0
    return (c - 2) / (2 * c), (c + 2) / (4 * c), (c + 2) / c


def mode_parity(mode: int) -> tuple[int, int]:
    """``(parity, rank)`` of bending mode ``mode`` (1 = C, 2 = S, 3 = W): parity 0 even, 1 odd."""
    if not (isinstance(mode, (int, np.integer)) and mode >= 1):
        raise ValueError(f"mode must be an integer >= 1, got {mode!r}")
    return (mode + 1) % 2, (mode + 1) // 2


@dataclass(frozen=True)
class ExtensionStability:
    """Legendre-Galerkin solver of the linearised problem at slenderness ``c``.

    ``n_modes``: Legendre polynomials per parity (``2 n_modes`` in all). Convergence is
    exponential (about 1.7 decades per mode at ``eta = 500``); 10-16 give modes 1-3 to 1e-12.
    Beyond ~20 the bending block (entries ~ ``N^8``) costs digits to round-off.
    """

    c: float = DEFAULT_C
    n_modes: int = 14

    def __post_init__(self):
        coefficients(self.c)
        if not (isinstance(self.n_modes, (int, np.integer)) and 3 <= self.n_modes <= 80):
            raise ValueError(f"n_modes must be an integer in [3, 80], got {self.n_modes!r}")

    @cached_property
    def _matrices(self) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per parity: ``(M, A0, K)`` with ``A = A0 - K / eta`` (weak form times 2, in ``x``)."""
        a, b, k = coefficients(self.c)
        n = 2 * self.n_modes
        x, w = legendre.leggauss(n + 4)
        eye = np.eye(n)
        p = legendre.legval(x, eye)                          # (n, q): P_i(x_q)
        dp = legendre.legval(x, legendre.legder(eye, 1, axis=0))
        d2p = legendre.legval(x, legendre.legder(eye, 2, axis=0))
        mass = (p * w) @ p.T
        a0 = mass + a * (p * w * x) @ dp.T + b * (dp * w * (1 - x**2)) @ dp.T
        stiff = 16 * k * (d2p * w) @ d2p.T
        out = {}
        for parity in (0, 1):
            idx = np.arange(parity, n, 2)
            sub = np.ix_(idx, idx)
            out[parity] = (mass[sub], a0[sub], stiff[sub])
        return out

    def spectrum(self, eta: float, parity: int) -> tuple[np.ndarray, np.ndarray]:
        """Non-rigid eigenvalues (descending real part) and eigenvectors of one parity.

        The rigid mode of the parity (``P_0`` for even, ``P_1`` for odd) is identified as the
        eigenvector parallel to it, checked to have growth rate 1 (even) or 2 (odd), and removed.
        """
        if not eta > 0:
            raise ValueError(f"eta must be > 0, got {eta!r}")
        if parity not in (0, 1):
            raise ValueError(f"parity must be 0 (even) or 1 (odd), got {parity!r}")
        mass, a0, stiff = self._matrices[parity]
        vals, vecs = scipy.linalg.eig(a0 - stiff / eta, mass)
        vecs = vecs / np.linalg.norm(vecs, axis=0)
        rigid = int(np.argmax(np.abs(vecs[0])))
        expected = 1.0 + parity
        if abs(vecs[0, rigid]) < 1 - 1e-8 or abs(vals[rigid] - expected) > 1e-8 * expected:
            raise RuntimeError(f"rigid mode of parity {parity} not found (eta={eta})")
        keep = np.delete(np.arange(vals.size), rigid)
        order = keep[np.argsort(-vals[keep].real)]
        return vals[order], vecs[:, order]

    def growth_rate(self, eta: float, mode: int = 1) -> float:
        """Real part of the growth rate of bending mode ``mode``, in units of the strain rate."""
        parity, rank = mode_parity(mode)
        return float(self.spectrum(eta, parity)[0][rank - 1].real)

    def mode_coefficients(self, eta: float, mode: int = 1) -> np.ndarray:
        """Legendre coefficients, in ``x = 2 s``, of the eigenfunction of bending mode ``mode``."""
        parity, rank = mode_parity(mode)
        coef = np.zeros(2 * self.n_modes)
        coef[parity::2] = self.spectrum(eta, parity)[1][:, rank - 1].real
        return coef

    def shape(self, eta: float, mode: int = 1, s: np.ndarray | None = None,
              derivative: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``(s, d^m h / ds^m)`` of bending mode ``mode`` (default 201 points); max h = +1."""
        s = np.linspace(-0.5, 0.5, 201) if s is None else np.asarray(s, dtype=float)
        coef = self.mode_coefficients(eta, mode)
        grid = legendre.legval(np.linspace(-1, 1, 401), coef)
        scale = grid[np.argmax(np.abs(grid))]
        deriv = legendre.legder(coef, derivative) * 2.0**derivative if derivative else coef
        return s, legendre.legval(2 * s, deriv) / scale

    def threshold(self, mode: int = 1, eta_lo: float = 10.0, eta_hi: float = 3e4,
                  xtol: float = 1e-12) -> float:
        """``eta`` at which bending mode ``mode`` has zero growth rate (brentq in ``log eta``)."""
        grid = np.geomspace(eta_lo, eta_hi, 40)
        rates = [self.growth_rate(e, mode) for e in grid]
        cross = np.flatnonzero(np.diff(np.sign(rates)) > 0)
        if cross.size == 0:
            raise ValueError(f"no threshold of mode {mode} in eta in [{eta_lo}, {eta_hi}]")
        i = cross[0]
        root = brentq(lambda q: self.growth_rate(math.exp(q), mode),
                      math.log(grid[i]), math.log(grid[i + 1]), xtol=xtol)
        log.debug("threshold c=%s mode=%d N=%d: %.10g", self.c, mode, self.n_modes, math.exp(root))
        return math.exp(root)


def compressional_strain(grad_u: np.ndarray) -> tuple[float, np.ndarray]:
    """Strain rate and unit direction of the compressional axis of a 2D velocity gradient.

    ``grad_u[i, j] = d u_i / d x_j``; the rate is minus the most negative eigenvalue of the
    symmetric part. Shear ``u = (gamma y, 0)`` gives ``gamma / 2`` along ``(1, -1)/sqrt(2)``.
    """
    g = np.asarray(grad_u, dtype=float)
    if g.shape != (2, 2):
        raise ValueError(f"grad_u must have shape (2, 2), got {g.shape}")
    vals, vecs = np.linalg.eigh(0.5 * (g + g.T))
    if not vals[0] < 0:
        raise ValueError("grad_u has no compressional direction")
    return float(-vals[0]), vecs[:, 0]


def frozen_threshold(grad_u: np.ndarray, solver: ExtensionStability, mode: int = 1) -> float:
    """Quasi-static threshold of a filament frozen on the compressional axis of ``grad_u``.

    ``eta`` is built on the scale of ``grad_u`` (for shear, ``gamma``): the filament sees the
    planar strain ``rate`` of :func:`compressional_strain`, so ``eta_c = eta_c,ext / rate``.
    The rotational part only turns the filament and is frozen out.
    """
    rate, _ = compressional_strain(grad_u)
    return solver.threshold(mode) / rate


#: Velocity gradient of simple shear ``u = (gamma y, 0)`` with ``gamma = 1``.
SHEAR = np.array([[0.0, 1.0], [0.0, 0.0]])


def shear_quasi_static_gain(solver: ExtensionStability, eta: float, angle: float,
                            mode: int = 1, points: int = 400) -> tuple[float, float]:
    """Largest log-amplification of bending mode ``mode`` over one flip in shear, quasi-statically.

    A rigid rod at angle ``theta`` in ``u = (gamma y, 0)`` turns as ``theta_t = -gamma sin^2
    theta``, so ``u = -cot theta`` falls at rate ``gamma`` and, in the compressional quadrant
    (``u > 0``), the rod feels the planar strain ``gamma u / (1 + u^2)``. Freezing the shape
    adiabatically, ``d ln A / d(gamma t) = sigma(eta u/(1+u^2)) u/(1+u^2)``; integrated (Simpson)
    from ``u0 = -cot(angle)`` towards 0 (the last interval left out: ``sigma`` diverges
    like ``1/u`` there) its running maximum is the gain. Returns ``(gain,
    orientation at the maximum)``.
    """
    if not 0.5 * math.pi < angle < math.pi:
        raise ValueError(f"angle must be in the compressional quadrant (pi/2, pi), got {angle!r}")
    u = np.linspace(-1 / math.tan(angle), 0.0, points + 1)[:-1]
    strain = u / (1 + u**2)
    rate = np.array([solver.growth_rate(eta * e, mode) * e for e in strain])
    gain = cumulative_simpson(rate, x=-u, initial=0.0)
    i = int(np.argmax(gain))
    return float(gain[i]), float(math.pi - math.atan2(1.0, u[i]))


def shear_gain_bound(solver: ExtensionStability, eta: float, mode: int = 1,
                     points: int = 400) -> tuple[float, float]:
    """The largest quasi-static log-gain of bending mode ``mode`` over one flip in shear, over all
    start angles, and the start angle that attains it: ``(gain, angle)``.

    Along the rod's rotation the felt strain ``eta u / (1 + u^2)`` (``u = -cot theta``) first
    rises, then falls, so the frozen growth rate is positive on one interval of ``u``. A flip
    gains most if it starts where that interval begins, the larger root of
    ``eta u / (1 + u^2) = eta_c,ext`` (earlier starts add decay first, later ones miss growth):
    ``u* = (1 + sqrt(1 - 4 r^2)) / (2 r)``, ``r = eta_c,ext / eta``. At or below the shear
    threshold (``r >= 1/2``) nothing grows: ``(0, nan)``.
    """
    r = solver.threshold(mode) / eta
    if r >= 0.5:
        return 0.0, math.nan
    u_star = (1.0 + math.sqrt(1.0 - 4.0 * r * r)) / (2.0 * r)
    angle = math.pi - math.atan2(1.0, u_star)
    return shear_quasi_static_gain(solver, eta, angle, mode, points)[0], angle
