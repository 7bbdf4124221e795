"""Evaluation of the BEM representation anywhere in the fluid, including close to the pillar.

The periodic trapezoid rule on ``n`` nodes of arc spacing ``ds`` integrates the double layer
at a target a distance ``d`` from the curve with error ``~ exp(-2 pi d / ds)``: it loses all
digits for ``d < ds``. The density is a trigonometric polynomial, so it is upsampled exactly
(FFT zero padding) to ``n 2^k`` nodes; each (target, image) pair uses the coarsest level with
``d >= q ds_k`` (``q = 6``: error ~ ``e^-37``), found from the distance to that level's nodes.
Targets closer than ``q ds`` of the finest level are flagged for :func:`normal_line_values`.

Kernels are pure (arrays in, preallocated arrays out); ``*_reference`` are plain NumPy
versions with the same signature, and a test asserts they agree.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Required distance to the curve, in units of the level's largest arc spacing.
SAFETY = 6.0


@njit(cache=True)
def _dlp_sum(tx, ty, nodes, normals, weights, dens, lo, hi, sx, sy):
    ux = 0.0
    uy = 0.0
    dmin2 = 1e300
    for j in range(lo, hi):
        rx = tx - nodes[j, 0] - sx
        ry = ty - nodes[j, 1] - sy
        rho2 = rx * rx + ry * ry
        dmin2 = min(dmin2, rho2)
        c = weights[j] * (rx * normals[j, 0] + ry * normals[j, 1]) * (
            rx * dens[j, 0] + ry * dens[j, 1]) / (math.pi * rho2 * rho2)
        ux += c * rx
        uy += c * ry
    return ux, uy, dmin2


@njit(cache=True)
def _point_sources(tx, ty, cx, cy, fx, fy, torque):
    rx = tx - cx
    ry = ty - cy
    rho2 = rx * rx + ry * ry
    dot = (rx * fx + ry * fy) / rho2
    lg = -0.5 * math.log(rho2)
    ux = (lg * fx + dot * rx - torque * ry / rho2) / (4 * math.pi)
    uy = (lg * fy + dot * ry + torque * rx / rho2) / (4 * math.pi)
    return ux, uy


@njit(cache=True)
def evaluate(targets, nodes, normals, weights, dens, offsets, spacing_max, shifts, centre,
             proxies, strengths, out, close):
    """Velocity of the periodised representation at ``targets`` into ``out``; ``close[i]`` set
    to 1 where a target is too near the curve for the finest level.

    ``nodes, normals, weights, dens`` hold all levels concatenated (level ``k`` in rows
    ``offsets[k]:offsets[k+1]``), ``spacing_max[k]`` its largest arc spacing; ``shifts`` the
    image centres ``(9, 2)``; ``centre = (F_x, F_y, T)``; ``proxies, strengths`` ``(P, 2)``.
    """
    nlev = offsets.size - 1
    for i in range(targets.shape[0]):
        tx, ty = targets[i, 0], targets[i, 1]
        ux = 0.0
        uy = 0.0
        close[i] = 0
        for s in range(shifts.shape[0]):
            sx, sy = shifts[s, 0], shifts[s, 1]
            for k in range(nlev):
                vx, vy, d2 = _dlp_sum(tx, ty, nodes, normals, weights, dens, offsets[k],
                                      offsets[k + 1], sx, sy)
                h = spacing_max[k]
                if d2 - 0.25 * h * h >= (SAFETY * h) ** 2:
                    break
                if k == nlev - 1:
                    close[i] = 1
            px, py = _point_sources(tx, ty, sx, sy, centre[0], centre[1], centre[2])
            ux += vx + px
            uy += vy + py
        for j in range(proxies.shape[0]):
            px, py = _point_sources(tx, ty, proxies[j, 0], proxies[j, 1], strengths[j, 0],
                                    strengths[j, 1], 0.0)
            ux += px
            uy += py
        out[i, 0] = ux
        out[i, 1] = uy


def evaluate_reference(targets, nodes, normals, weights, dens, offsets, spacing_max, shifts,
                       centre, proxies, strengths, out, close):
    """NumPy version of :func:`evaluate` (same arguments and results)."""
    for i, (tx, ty) in enumerate(np.asarray(targets)):
        u = np.zeros(2)
        close[i] = 0
        for sx, sy in shifts:
            for k in range(offsets.size - 1):
                sl = slice(offsets[k], offsets[k + 1])
                r = np.array([tx - sx, ty - sy])[None, :] - nodes[sl]
                rho2 = np.sum(r**2, axis=1)
                c = weights[sl] * np.sum(r * normals[sl], 1) * np.sum(r * dens[sl], 1) / (np.pi * rho2**2)
                v = (c[:, None] * r).sum(axis=0)
                h = spacing_max[k]
                if rho2.min() - 0.25 * h * h >= (SAFETY * h) ** 2:
                    break
                if k == offsets.size - 2:
                    close[i] = 1
            u += v + _sources_reference(np.array([tx - sx, ty - sy]), centre)
        for (px, py), (fx, fy) in zip(proxies, strengths):
            u += _sources_reference(np.array([tx - px, ty - py]), np.array([fx, fy, 0.0]))
        out[i] = u


def _sources_reference(r: np.ndarray, c: np.ndarray) -> np.ndarray:
    rho2 = r @ r
    f = c[:2]
    rot = c[2] * np.array([-r[1], r[0]]) / rho2
    return (-0.5 * np.log(rho2) * f + (r @ f) * r / rho2 + rot) / (4 * np.pi)


def upsample(values: np.ndarray, factor: int) -> np.ndarray:
    """Trigonometric interpolation of periodic samples ``(n, ...)`` onto ``factor n`` nodes."""
    n = values.shape[0]
    if factor == 1:
        return values.copy()
    c = np.fft.fft(values, axis=0)
    m = factor * n
    out = np.zeros((m,) + values.shape[1:], dtype=complex)
    h = n // 2
    out[:h] = c[:h]
    out[m - h + 1:] = c[h + 1:]
    out[h] = 0.5 * c[h]  # split the Nyquist mode so the interpolant stays real
    out[m - h] = 0.5 * c[h]
    return np.real(np.fft.ifft(out, axis=0)) * factor
