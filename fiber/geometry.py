"""Discrete centreline geometry: state ``q = (X0, Y0, theta_0..theta_{N-2})`` <-> node positions.

Free-free beam modes (``references.md`` section 4): ``cos(beta) cosh(beta) = 1`` and
``W_n(x) = cosh(beta x) + cos(beta x) - s_n (sinh(beta x) + sin(beta x))``, ``x = s/L``,
``s_n = (cosh beta - cos beta)/(sinh beta - sin beta)``.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq


def positions(q: np.ndarray, ds: float) -> np.ndarray:
    """Node positions ``(..., N, 2)`` of states ``q`` of shape ``(..., N + 1)``."""
    q = np.asarray(q, dtype=float)
    steps = ds * np.stack([np.cos(q[..., 2:]), np.sin(q[..., 2:])], axis=-1)
    x = np.concatenate([np.zeros(q.shape[:-1] + (1, 2)), np.cumsum(steps, axis=-2)], axis=-2)
    return x + q[..., None, :2]


def state_from_positions(x: np.ndarray, rtol: float = 1e-8) -> tuple[np.ndarray, float]:
    """``(q, ds)`` of positions ``(M, N, 2)`` whose segments all have one length ``ds``.

    Angles are unwrapped along each filament. Raises ``ValueError`` when segment lengths differ
    by more than ``rtol`` (the discrete filament is inextensible).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 3 or x.shape[2] != 2 or x.shape[1] < 8:
        raise ValueError(f"x0 must have shape (members, nodes >= 8, 2), got {x.shape}")
    d = np.diff(x, axis=1)
    lengths = np.hypot(d[..., 0], d[..., 1])
    ds = float(lengths.mean())
    if not np.all(np.abs(lengths - ds) <= rtol * ds):
        raise ValueError(f"x0: segment lengths must be equal (relative spread <= {rtol}); "
                         f"got spread {np.ptp(lengths) / ds:.2e}")
    theta = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    return np.concatenate([x[:, 0, :], theta], axis=1), ds


def beam_beta(n: int) -> float:
    """``beta_n L``, the ``n``-th positive root of ``cos(b) cosh(b) = 1`` (free-free beam)."""
    if n < 1:
        raise ValueError(f"mode must be >= 1, got {n}")
    guess = (n + 0.5) * np.pi
    return brentq(lambda b: np.cos(b) * np.cosh(b) - 1.0, guess - 0.4, guess + 0.4, xtol=1e-14)


def beam_mode(n: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Free-free mode ``W_n(x)`` and ``dW_n/dx`` on ``x = s/L`` in ``[0, 1]``; ``W_n(0) = 2``."""
    b = beam_beta(n)
    sn = (np.cosh(b) - np.cos(b)) / (np.sinh(b) - np.sin(b))
    bx = b * np.asarray(x, dtype=float)
    w = np.cosh(bx) + np.cos(bx) - sn * (np.sinh(bx) + np.sin(bx))
    dw = b * (np.sinh(bx) - np.sin(bx) - sn * (np.cosh(bx) + np.cos(bx)))
    return w, dw


def segment_midpoints(n_nodes: int) -> np.ndarray:
    """``s/L`` at the midpoints of the ``n_nodes - 1`` segments."""
    return (np.arange(n_nodes - 1) + 0.5) / (n_nodes - 1)


def bent_state(n_nodes: int, ell: float, angle: float = 0.0, mode: int = 0,
               amplitude: float = 0.0, center=(0.0, 0.0)) -> np.ndarray:
    """State of a filament at ``angle`` bent into beam mode ``mode`` (0: straight).

    ``theta(s) = angle + amplitude W_n'(s/L) / 2``, i.e. a normal deflection ``amplitude L
    W_n / 2`` to first order (``|W_n| <= 2``, so ``amplitude`` is the end deflection over L); the
    centre of mass is put at ``center`` (units of ``a``).
    """
    ns = n_nodes - 1
    theta = np.full(ns, float(angle))
    if mode:
        theta += 0.5 * amplitude * beam_mode(mode, segment_midpoints(n_nodes))[1]
    q = np.concatenate([[0.0, 0.0], theta])
    com = positions(q, ell / ns).mean(axis=0)
    q[:2] = np.asarray(center, dtype=float) - com
    return q
