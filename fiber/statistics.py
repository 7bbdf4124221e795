"""Shape statistics of saved states ``q (..., N + 1)`` and their equilibrium values.

References (``references.md`` section 3, 2D, free ends, ``l_p = B/kT``): cosine modes
``a_n = sqrt(2/L) int theta cos(n pi s/L) ds`` with ``<a_n^2> = L^2/(l_p n^2 pi^2)``; tangent
correlation ``<t(s).t(s')> = exp(-|s - s'|/(2 l_p))``; ``<R^2> = 4 l_p L - 8 l_p^2 (1 -
exp(-L/(2 l_p)))``. For the discrete chain (joint angles i.i.d. normal with variance
``ds/l_p``) the same quantities are known exactly: modes are the DCT-II eigenvectors of the
free-end Laplacian, ``<a_n^2> = ds^2 / (l_p 4 sin^2(n pi/(2(N-1))))``; segment tangent
correlation is the continuum one at the segment separation; ``<R^2> = ds^2 sum_ij
exp(-|i-j| ds/(2 l_p))``.
"""
from __future__ import annotations

import numpy as np


def mode_amplitudes(q: np.ndarray, L: float, n_modes: int = 4) -> np.ndarray:
    """``a_n``, ``n = 1..n_modes``, of the segment angles (midpoint rule); shape ``(..., n)``."""
    theta = q[..., 2:]
    ns = theta.shape[-1]
    ds = L / ns
    s = (np.arange(ns) + 0.5) * ds
    basis = np.sqrt(2.0 / L) * ds * np.cos(np.outer(np.arange(1, n_modes + 1), np.pi * s / L))
    return theta @ basis.T


def end_to_end_sq(q: np.ndarray, L: float) -> np.ndarray:
    """``|x_N - x_1|^2`` of each state."""
    theta = q[..., 2:]
    ds = L / theta.shape[-1]
    return ds**2 * (np.cos(theta).sum(-1) ** 2 + np.sin(theta).sum(-1) ** 2)


def tangent_correlation(q: np.ndarray, lag: int) -> np.ndarray:
    """Mean over pairs of ``t_j . t_{j+lag}`` along each filament."""
    theta = q[..., 2:]
    return np.cos(theta[..., lag:] - theta[..., :theta.shape[-1] - lag]).mean(-1)


def modes_continuum(L: float, lp: float, n_modes: int = 4) -> np.ndarray:
    n = np.arange(1, n_modes + 1)
    return L**2 / (lp * n**2 * np.pi**2)


def modes_discrete(L: float, lp: float, n_nodes: int, n_modes: int = 4) -> np.ndarray:
    ns = n_nodes - 1
    n = np.arange(1, n_modes + 1)
    return (L / ns) ** 2 / (lp * 4 * np.sin(n * np.pi / (2 * ns)) ** 2)


def r2_continuum(L: float, lp: float) -> float:
    return 4 * lp * L - 8 * lp**2 * (1 - np.exp(-L / (2 * lp)))


def r2_discrete(L: float, lp: float, n_nodes: int) -> float:
    ns = n_nodes - 1
    ds = L / ns
    k = np.abs(np.subtract.outer(np.arange(ns), np.arange(ns)))
    return float(ds**2 * np.exp(-k * ds / (2 * lp)).sum())


def tangent_continuum(separation: float, lp: float) -> float:
    return float(np.exp(-separation / (2 * lp)))


def equilibrium_states(n_members: int, n_nodes: int, L: float, lp: float,
                       rng: np.random.Generator) -> np.ndarray:
    """Exact samples of the discrete Gibbs measure (uniform orientation, COM at the origin)."""
    ns = n_nodes - 1
    ds = L / ns
    steps = rng.normal(0.0, np.sqrt(ds / lp), (n_members, ns - 1))
    theta = rng.uniform(0, 2 * np.pi, (n_members, 1)) + np.concatenate(
        [np.zeros((n_members, 1)), np.cumsum(steps, axis=1)], axis=1)
    q = np.concatenate([np.zeros((n_members, 2)), theta], axis=1)
    from .geometry import positions

    q[:, :2] -= positions(q, ds).mean(axis=1)
    return q
