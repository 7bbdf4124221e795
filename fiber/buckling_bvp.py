"""Second, independent discretisation of the linear buckling problem: collocation BVP solve.

Solves the strong form of ``fiber.buckling``'s equation (coefficients from
:func:`fiber.buckling.coefficients`, nothing else shared)

``h'''' = (eta / k) [(1 - sigma) h + a s h' - b ((1/4 - s^2) h'' - 2 s h')]``

on the half filament ``s`` in ``[0, 1/2]`` with ``scipy.integrate.solve_bvp`` (4th-order
Lobatto IIIA collocation, adaptive mesh): free end ``h'' = h''' = 0`` at ``s = 1/2``; at
``s = 0`` the parity conditions (even: ``h' = h''' = 0``; odd: ``h = h'' = 0``) and the
amplitude ``h''(0) = 1`` (even) or ``h'''(0) = 1`` (odd), which the rigid modes ``h = 1`` and
``h = s`` cannot meet, so they are excluded by construction (with ``h(0) = 1`` continuation
above threshold lands on ``h = 1``). The unknown parameter is ``eta`` (threshold, ``sigma = 0``)
or ``sigma`` (growth rate at given ``eta``). The mode is selected by starting from free-free
beam mode ``n`` at ``eta = 1`` (bending dominated) and continuing in ``eta``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp

from .buckling import coefficients, mode_parity
from .geometry import beam_beta


def _beam_guess(s: np.ndarray, mode: int) -> np.ndarray:
    """Free-free beam mode on ``[0, 1/2]`` and derivatives, h''(0) or h'''(0) = 1."""
    parity, _ = mode_parity(mode)
    beta = beam_beta(mode)
    if parity == 0:
        p, q = math.cosh(beta / 2), math.cos(beta / 2)
        h = [p * np.cos(beta * s) + q * np.cosh(beta * s),
             beta * (-p * np.sin(beta * s) + q * np.sinh(beta * s)),
             beta**2 * (-p * np.cos(beta * s) + q * np.cosh(beta * s)),
             beta**3 * (p * np.sin(beta * s) + q * np.sinh(beta * s))]
        return np.array(h) / (beta**2 * (q - p))
    p, q = math.sinh(beta / 2), math.sin(beta / 2)
    h = [p * np.sin(beta * s) + q * np.sinh(beta * s),
         beta * (p * np.cos(beta * s) + q * np.cosh(beta * s)),
         beta**2 * (-p * np.sin(beta * s) + q * np.sinh(beta * s)),
         beta**3 * (-p * np.cos(beta * s) + q * np.cosh(beta * s))]
    return np.array(h) / (beta**3 * (q - p))


def _solve(c: float, mode: int, eta: float | None, sigma: float, guess, tol: float):
    a, b, k = coefficients(c)
    parity, _ = mode_parity(mode)
    s, y0, p0 = guess

    def rhs(s, y, p):
        e, sg = (p[0], sigma) if eta is None else (eta, p[0])
        tension = b * ((0.25 - s**2) * y[2] - 2 * s * y[1])
        return np.vstack([y[1], y[2], y[3], (e / k) * ((1 - sg) * y[0] + a * s * y[1] - tension)])

    def bc(ya, yb, p):
        start = [ya[1], ya[3], ya[2] - 1] if parity == 0 else [ya[0], ya[2], ya[3] - 1]
        return np.array(start + [yb[2], yb[3]])

    sol = solve_bvp(rhs, bc, s, y0, p=[p0], tol=tol, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed (c={c}, mode={mode}): {sol.message}")
    return sol


def _continue(c: float, mode: int, eta_stop: float, stop_at_zero: bool, tol: float):
    """Follow ``sigma(eta)`` of one mode from ``eta = 1`` (beam mode, ``sigma ~ -k beta^4/eta``).

    Geometric steps of at most 40 % in ``eta``; stops at ``eta_stop`` or, with ``stop_at_zero``,
    at the first step where ``sigma`` turns positive. Returns the last solution and its ``eta``.
    """
    k = coefficients(c)[2]
    s = np.linspace(0.0, 0.5, 101)
    eta = 1.0
    sol = _solve(c, mode, eta, 0.0, (s, _beam_guess(s, mode), -k * beam_beta(mode) ** 4), tol)
    n_steps = max(1, math.ceil(math.log(eta_stop) / math.log(1.4)))
    for e in np.geomspace(1.0, eta_stop, n_steps + 1)[1:]:
        new = _solve(c, mode, float(e), 0.0, (s, sol.sol(s), sol.p[0]), tol)
        if stop_at_zero and new.p[0] > 0:
            return sol, eta
        sol, eta = new, float(e)
    return sol, eta


def bvp_threshold(c: float, mode: int = 1, eta_max: float = 3e4, tol: float = 1e-7) -> float:
    """Threshold ``eta_c`` of bending mode ``mode`` at slenderness ``c`` by solve_bvp.

    Continues the stable mode up in ``eta`` to the last step before ``sigma > 0``, then solves
    for ``eta`` with ``sigma = 0``.
    """
    sol, eta = _continue(c, mode, eta_max, True, tol)
    if eta >= eta_max:
        raise ValueError(f"no threshold of mode {mode} below eta_max={eta_max}")
    s = np.linspace(0.0, 0.5, 101)
    return float(_solve(c, mode, None, 0.0, (s, sol.sol(s), eta), tol).p[0])


def bvp_growth_rate(c: float, eta: float, mode: int = 1, tol: float = 1e-7) -> float:
    """Growth rate (units of the strain rate) of mode ``mode`` at ``eta`` by continuation."""
    if not eta > 1:
        raise ValueError(f"eta must be > 1, got {eta!r}")
    return float(_continue(c, mode, eta, False, tol)[0].p[0])
