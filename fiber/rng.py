"""Counter-based normal deviates: member ``m``'s stream depends only on ``(seed, m, step)``.

``normal(seed, member, counter)`` hashes its arguments with the SplitMix64 finaliser (Steele,
Lea & Flood, OOPSLA 2014) and maps two hashes to a Gaussian pair by Box-Muller, so a member's
noise is the same whatever the ensemble size, the thread count or where a run was resumed.
``fill_normals`` is the numba kernel; ``normals_reference`` the NumPy version of it.
"""
from __future__ import annotations

import numpy as np
from numba import njit

_G = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO53 = 1.0 / 9007199254740992.0


@njit(cache=True)
def mix(x):
    """SplitMix64 finaliser of ``x + golden`` (uint64 in, uint64 out)."""
    z = x + _G
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True)
def stream_key(seed, member):
    """Key of member ``member``'s stream for the scene ``seed``."""
    return mix(mix(np.uint64(seed)) ^ mix(np.uint64(member) * _G))


@njit(cache=True)
def fill_normals(key, step, out):
    """Standard normals of step ``step`` (uint64 counter base) into ``out`` (even or odd length)."""
    n = out.shape[0]
    base = np.uint64(step) * np.uint64(n + (n & 1))
    for p in range((n + 1) // 2):
        c = base + np.uint64(2 * p)
        h1 = mix(key ^ mix(c))
        h2 = mix(key ^ mix(c + np.uint64(1)))
        u1 = (float(h1 >> _S11) + 1.0) * _TWO53
        u2 = float(h2 >> _S11) * _TWO53
        r = np.sqrt(-2.0 * np.log(u1))
        out[2 * p] = r * np.cos(2.0 * np.pi * u2)
        if 2 * p + 1 < n:
            out[2 * p + 1] = r * np.sin(2.0 * np.pi * u2)


def _mix_np(x):
    with np.errstate(over="ignore"):
        z = x + _G
        z = (z ^ (z >> _S30)) * _M1
        z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def normals_reference(seed: int, member: int, step: int, n: int) -> np.ndarray:
    """NumPy version of :func:`fill_normals` for the stream ``(seed, member)``."""
    with np.errstate(over="ignore"):
        key = _mix_np(_mix_np(np.uint64(seed)) ^ _mix_np(np.uint64(member) * _G))
        c = np.uint64(step) * np.uint64(n + (n & 1)) + np.arange(2 * ((n + 1) // 2),
                                                                 dtype=np.uint64)
    h = _mix_np(key ^ _mix_np(c))
    u1 = ((h[0::2] >> _S11).astype(float) + 1.0) * _TWO53
    u2 = (h[1::2] >> _S11).astype(float) * _TWO53
    r = np.sqrt(-2.0 * np.log(u1))
    z = np.empty(2 * len(u1))
    z[0::2], z[1::2] = r * np.cos(2 * np.pi * u2), r * np.sin(2 * np.pi * u2)
    return z[:n]
