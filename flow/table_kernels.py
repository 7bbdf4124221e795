"""Numba lookups of a tabulated cell flow: ``bicubic_band(data, x, y) -> (ux, uy)``, ``bilinear``.

``data`` is one flat ``float64`` array (built by :func:`flow.table.pack`): a header (see the
``H_*`` indices), then padded full-cell arrays. Two interpolants share it:

- ``bilinear``: the paper's scheme, bilinear on the Cartesian grid with ``u = 0`` at nodes inside
  the pillar (error ``O(h |grad u|)`` in cells the wall cuts).
- ``bicubic-band`` (default): tensor 4-point Lagrange (cubic) interpolation on the Cartesian grid
  in the bulk, and on a boundary-fitted band ``(theta, rho)``, ``x = (R(theta) + rho) e(theta)``,
  within ``rho < w`` of the pillar, whose ``rho = 0`` row holds the exact ``u = 0``; error
  ``O(h^4)`` up to the wall. ``R(theta)`` is the star-shaped radius, cubic-interpolated.

Positions are in units of ``a``, any cell (periodic wrap, pillar at the origin); points inside
the pillar return zero. ``*_reference`` are plain NumPy versions with the same signature.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

H_S, H_N, H_H, H_M, H_DT, H_NR, H_DR, H_W, H_NRAD, H_DRAD = range(10)
H_CUX, H_CUY, H_BUX, H_BUY, H_RAD = range(10, 15)
#: A rectangular cell's side, intervals and spacing along y (a square cell's: ``H_S``,
#: ``H_N`` and ``H_H`` again).
H_SY, H_NY, H_HY = range(15, 18)
HEADER = 20


@njit(cache=True)
def _lagrange(s):
    """Cubic Lagrange weights on nodes 0, 1, 2, 3 at ``s``."""
    return (-(s - 1) * (s - 2) * (s - 3) / 6, s * (s - 2) * (s - 3) / 2,
            -s * (s - 1) * (s - 3) / 2, s * (s - 1) * (s - 2) / 6)


@njit(cache=True)
def _wrap(data, x, y):
    S = data[H_S]
    Sy = data[H_SY]
    return x - S * math.floor(x / S + 0.5), y - Sy * math.floor(y / Sy + 0.5)


@njit(cache=True)
def _polar(data, x, y):
    """Angle in ``[0, 2 pi)`` and radial distance ``rho = |x| - R(theta)`` to the wall."""
    th = math.atan2(y, x)
    if th < 0.0:
        th += 2 * math.pi
    dr = data[H_DRAD]
    nrad = int(data[H_NRAD])
    q = min(int(th / dr), nrad - 1)
    w0, w1, w2, w3 = _lagrange(th / dr - q + 1)
    o = int(data[H_RAD]) + q
    R = w0 * data[o] + w1 * data[o + 1] + w2 * data[o + 2] + w3 * data[o + 3]
    return th, math.hypot(x, y) - R


@njit(cache=True)
def _tensor4(data, o_x, o_y, stride, i, si, j, sj):
    """Tensor 4x4 Lagrange sum over rows ``i..i+3`` and columns ``j..j+3`` of two arrays."""
    a0, a1, a2, a3 = _lagrange(si)
    b0, b1, b2, b3 = _lagrange(sj)
    ux = 0.0
    uy = 0.0
    for p in range(4):
        a = a0 if p == 0 else (a1 if p == 1 else (a2 if p == 2 else a3))
        base = (i + p) * stride + j
        vx = (b0 * data[o_x + base] + b1 * data[o_x + base + 1] + b2 * data[o_x + base + 2]
              + b3 * data[o_x + base + 3])
        vy = (b0 * data[o_y + base] + b1 * data[o_y + base + 1] + b2 * data[o_y + base + 2]
              + b3 * data[o_y + base + 3])
        ux += a * vx
        uy += a * vy
    return ux, uy


@njit(cache=True)
def bicubic_band(data, x, y):
    """Default lookup: cubic on the Cartesian grid in the bulk, on the wall band near the pillar."""
    x, y = _wrap(data, x, y)
    th, rho = _polar(data, x, y)
    if rho <= 0.0:
        return 0.0, 0.0
    if rho < data[H_W]:
        dt = data[H_DT]
        nt = 4 * int(data[H_M])
        q = min(int(th / dt), nt - 1)
        nr = int(data[H_NR])
        s = rho / data[H_DR]
        k = min(max(int(s) - 1, 0), nr - 3)
        return _tensor4(data, int(data[H_BUX]), int(data[H_BUY]), nr + 1, q, th / dt - q + 1,
                        k, s - k)
    n2 = 2 * int(data[H_N])
    m2 = 2 * int(data[H_NY])
    fx = (x + data[H_S] / 2) / data[H_H]
    fy = (y + data[H_SY] / 2) / data[H_HY]
    i = min(int(fx), n2 - 1)
    j = min(int(fy), m2 - 1)
    return _tensor4(data, int(data[H_CUX]), int(data[H_CUY]), m2 + 3, i, fx - i + 1, j, fy - j + 1)


@njit(cache=True)
def bilinear(data, x, y):
    """The paper's lookup: bilinear on the Cartesian grid, ``u = 0`` at nodes inside the pillar."""
    x, y = _wrap(data, x, y)
    _, rho = _polar(data, x, y)
    if rho <= 0.0:
        return 0.0, 0.0
    n2 = 2 * int(data[H_N])
    m2 = 2 * int(data[H_NY])
    fx = (x + data[H_S] / 2) / data[H_H]
    fy = (y + data[H_SY] / 2) / data[H_HY]
    i = min(int(fx), n2 - 1)
    j = min(int(fy), m2 - 1)
    tx = fx - i
    ty = fy - j
    stride = m2 + 3
    ox = int(data[H_CUX])
    oy = int(data[H_CUY])
    b = (i + 1) * stride + j + 1
    w00, w10, w01, w11 = (1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty
    ux = (w00 * data[ox + b] + w10 * data[ox + b + stride] + w01 * data[ox + b + 1]
          + w11 * data[ox + b + stride + 1])
    uy = (w00 * data[oy + b] + w10 * data[oy + b + stride] + w01 * data[oy + b + 1]
          + w11 * data[oy + b + stride + 1])
    return ux, uy


# ----------------------------------------------------------------- NumPy references


def _views(data):
    n2, m2, nt, nr = 2 * int(data[H_N]), 2 * int(data[H_NY]), 4 * int(data[H_M]), int(data[H_NR])
    c = (n2 + 3) * (m2 + 3)
    b = (nt + 3) * (nr + 1)
    cux = data[int(data[H_CUX]):][:c].reshape(n2 + 3, m2 + 3)
    cuy = data[int(data[H_CUY]):][:c].reshape(n2 + 3, m2 + 3)
    bux = data[int(data[H_BUX]):][:b].reshape(nt + 3, nr + 1)
    buy = data[int(data[H_BUY]):][:b].reshape(nt + 3, nr + 1)
    rad = data[int(data[H_RAD]):][:int(data[H_NRAD]) + 3]
    return cux, cuy, bux, buy, rad


def _lagrange_np(s):
    nodes = np.arange(4.0)
    return np.array([np.prod([(s - nodes[m]) / (nodes[k] - nodes[m]) for m in range(4) if m != k])
                     for k in range(4)])


def _reference_common(data, x, y):
    S = np.array([data[H_S], data[H_SY]])
    x, y = (np.array([x, y]) + S / 2) % S - S / 2
    th = np.arctan2(y, x) % (2 * np.pi)
    *_, rad = _views(data)
    dr = data[H_DRAD]
    q = min(int(th / dr), int(data[H_NRAD]) - 1)
    R = _lagrange_np(th / dr - q + 1) @ rad[q:q + 4]
    return x, y, th, np.hypot(x, y) - R


def _cell_reference(data, x, y):
    """Grid coordinates ``(fx, fy)`` of a centre-cell point and its cell ``(i, j)``."""
    fx, fy = (x + data[H_S] / 2) / data[H_H], (y + data[H_SY] / 2) / data[H_HY]
    return fx, fy, min(int(fx), 2 * int(data[H_N]) - 1), min(int(fy), 2 * int(data[H_NY]) - 1)


def bicubic_band_reference(data, x, y):
    """NumPy version of :func:`bicubic_band`."""
    x, y, th, rho = _reference_common(data, x, y)
    cux, cuy, bux, buy, _ = _views(data)
    if rho <= 0:
        return 0.0, 0.0
    if rho < data[H_W]:
        dt, nr = data[H_DT], int(data[H_NR])
        q = min(int(th / dt), 4 * int(data[H_M]) - 1)
        s = rho / data[H_DR]
        k = min(max(int(s) - 1, 0), nr - 3)
        a, b = _lagrange_np(th / dt - q + 1), _lagrange_np(s - k)
        return float(a @ bux[q:q + 4, k:k + 4] @ b), float(a @ buy[q:q + 4, k:k + 4] @ b)
    fx, fy, i, j = _cell_reference(data, x, y)
    a, b = _lagrange_np(fx - i + 1), _lagrange_np(fy - j + 1)
    return float(a @ cux[i:i + 4, j:j + 4] @ b), float(a @ cuy[i:i + 4, j:j + 4] @ b)


def bilinear_reference(data, x, y):
    """NumPy version of :func:`bilinear`."""
    x, y, _, rho = _reference_common(data, x, y)
    cux, cuy, *_ = _views(data)
    if rho <= 0:
        return 0.0, 0.0
    fx, fy, i, j = _cell_reference(data, x, y)
    a, b = np.array([1 - (fx - i), fx - i]), np.array([1 - (fy - j), fy - j])
    return (float(a @ cux[i + 1:i + 3, j + 1:j + 3] @ b),
            float(a @ cuy[i + 1:i + 3, j + 1:j + 3] @ b))


#: Interpolants by name: (numba kernel, NumPy reference).
INTERPOLANTS = {
    "bicubic-band": (bicubic_band, bicubic_band_reference),
    "bilinear": (bilinear, bilinear_reference),
}
