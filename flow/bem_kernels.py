"""Free-space 2D Stokes kernels (viscosity 1) as dense matrices, in NumPy.

With ``r = x - y``, ``rho = |r|`` (Pozrikidis 1992, ch. 2 and 6):

- Stokeslet ``f`` at ``y``: ``u = (1/4pi) (-log rho f + (r.f) r / rho^2)``,
  ``p = (1/2pi) (r.f) / rho^2``, stress ``sigma = -(1/pi) (r.f) r r / rho^4``.
- Double layer (stresslet) with density ``tau`` on a curve with outward normal ``n``:
  ``u = (1/pi) int (r.n)(r.tau) r / rho^4 ds``,
  ``p = (1/pi) int [2 (r.tau)(r.n)/rho^4 - (tau.n)/rho^2] ds``. For a closed curve and constant
  ``tau`` it gives ``-tau`` inside and 0 outside; the exterior limit on the curve is
  ``(PV integral) + tau / 2`` and the smooth diagonal of the kernel is ``-(kappa/2pi) t t``.
- Rotlet of torque ``T``: ``u = (T/4pi) (-r_y, r_x) / rho^2``, no pressure.

Matrices map source strengths ``[f_x (n), f_y (n)]`` to ``[u_x (m), u_y (m)]`` (or tractions
``sigma . nu`` on target normals ``nu``). Weights (quadrature times speed) are folded into the
double-layer columns by the caller.
"""
from __future__ import annotations

import numpy as np


def _geometry(x: np.ndarray, y: np.ndarray):
    r = x[:, None, :] - y[None, :, :]  # (m, n, 2)
    rho2 = r[..., 0] ** 2 + r[..., 1] ** 2
    return r, rho2


def _blocks(b: np.ndarray) -> np.ndarray:
    """``(m, n, 2, 2)`` (target comp i, source comp k) -> ``(2m, 2n)``."""
    m, n = b.shape[:2]
    return b.transpose(2, 0, 3, 1).reshape(2 * m, 2 * n)


def stokeslet_velocity(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    r, rho2 = _geometry(x, y)
    rr = r[..., :, None] * r[..., None, :] / rho2[..., None, None]
    b = rr - 0.5 * np.log(rho2)[..., None, None] * np.eye(2)
    return _blocks(b / (4 * np.pi))


def stokeslet_traction(x: np.ndarray, nu: np.ndarray, y: np.ndarray) -> np.ndarray:
    r, rho2 = _geometry(x, y)
    rnu = np.einsum("mnd,md->mn", r, nu)
    b = -(rnu / rho2**2)[..., None, None] * r[..., :, None] * r[..., None, :] / np.pi
    return _blocks(b)


def double_layer_velocity(x: np.ndarray, y: np.ndarray, n: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Off-diagonal double layer; ``w`` = quadrature weight times ``|y'|``."""
    r, rho2 = _geometry(x, y)
    B = np.einsum("mnd,nd->mn", r, n)
    c = w[None, :] * B / (np.pi * rho2**2)
    return _blocks(c[..., None, None] * r[..., :, None] * r[..., None, :])


def double_layer_traction(x: np.ndarray, nu: np.ndarray, y: np.ndarray, n: np.ndarray,
                          w: np.ndarray) -> np.ndarray:
    """Traction ``(-p I + grad u + grad u^T) . nu`` of the double layer at targets off the curve."""
    r, rho2 = _geometry(x, y)
    B = np.einsum("mnd,nd->mn", r, n)
    rnu = np.einsum("mnd,md->mn", r, nu)
    nnu = np.einsum("nd,md->mn", n, nu)
    ri, rk = r[..., :, None], r[..., None, :]
    nui = nu[:, None, :, None]
    nk = n[None, :, None, :]
    ni = n[None, :, :, None]
    nuk = nu[:, None, None, :]
    eye = np.eye(2)
    inv4 = 1.0 / rho2**2
    # minus pi times the pressure coefficient of tau_k
    pressure = nk / rho2[..., None, None] - 2 * (B * inv4)[..., None, None] * rk
    grad = (nuk * B[..., None, None] * ri + rk * nnu[..., None, None] * ri
            + 2 * B[..., None, None] * rk * nui
            - 8 * (B * rnu / rho2)[..., None, None] * ri * rk
            + eye * (B * rnu)[..., None, None] + rk * ni * rnu[..., None, None])
    b = (pressure * nui + grad * inv4[..., None, None]) / np.pi
    return _blocks(b * w[None, :, None, None])


def rotlet_velocity(x: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """``(2m, 1)``: velocity of a unit rotlet at ``y0``."""
    r = x - y0[None, :]
    rho2 = np.sum(r**2, axis=1)
    return (np.concatenate([-r[:, 1], r[:, 0]]) / np.tile(rho2, 2) / (4 * np.pi))[:, None]


def rotlet_traction(x: np.ndarray, nu: np.ndarray, y0: np.ndarray) -> np.ndarray:
    r = x - y0[None, :]
    rho2 = np.sum(r**2, axis=1)
    c = 1 / (4 * np.pi * rho2**2)
    exx = 2 * c * r[:, 0] * r[:, 1]
    exy = c * (r[:, 1] ** 2 - r[:, 0] ** 2)
    tx = 2 * (exx * nu[:, 0] + exy * nu[:, 1])
    ty = 2 * (exy * nu[:, 0] - exx * nu[:, 1])
    return np.concatenate([tx, ty])[:, None]


def pillar_velocity(x: np.ndarray, b, shift: np.ndarray) -> np.ndarray:
    """Velocity matrix of the pillar's completed double layer centred at ``shift``:
    columns ``[tau (2N), F (2), T (1)]``; ``b`` a :class:`flow.bem.Boundary` (its nodes ``x``,
    ``normal`` and ``weights``)."""
    c = shift[None, :]
    return np.hstack([double_layer_velocity(x, b.x + c, b.normal, b.weights),
                      stokeslet_velocity(x, c), rotlet_velocity(x, shift)])


def pillar_traction(x: np.ndarray, nu: np.ndarray, b, shift: np.ndarray) -> np.ndarray:
    """Traction matrix (normal ``nu`` at ``x``) of the same layer as :func:`pillar_velocity`."""
    c = shift[None, :]
    return np.hstack([double_layer_traction(x, nu, b.x + c, b.normal, b.weights),
                      stokeslet_traction(x, nu, c), rotlet_traction(x, nu, shift)])
