"""Seed offsets: one validation run on random streams independent of every other offset.

``postarray validate NAME --seed-offset K`` (and :func:`validation.registry.run_validation`)
sets the offset for the duration of a run; every random draw of a validation takes its seed
through :func:`seed`. Offset 0 returns the module's own seed unchanged, so today's records and
results stay bit for bit; offset ``K > 0`` maps ``(base, K)`` through NumPy's ``SeedSequence``
(a hash of both), so two offsets, or two bases at one offset, share no stream. The calibration
(:mod:`validation.calibration`) reruns the statistical validations over offsets ``1..20``.
"""
from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator

import numpy as np

_OFFSET: contextvars.ContextVar[int] = contextvars.ContextVar("seed_offset", default=0)
#: Largest offset accepted (the calibration uses 1..20).
MAX_OFFSET = 10**6


def offset() -> int:
    """The seed offset in force (0 outside :func:`seed_offset`)."""
    return _OFFSET.get()


def seed(base: int) -> int:
    """The seed of a validation's draw whose own seed is ``base``, at the offset in force:
    ``base`` itself at offset 0, else a hash of ``(base, offset)`` in ``[0, 2^62)``."""
    k = _OFFSET.get()
    if k == 0:
        return int(base)
    state = np.random.SeedSequence([int(base), k]).generate_state(2, dtype=np.uint32)
    return int((int(state[0]) << 30) ^ int(state[1])) % (1 << 62)


def check_offset(k: int) -> int:
    """``k`` if it is an allowed seed offset, else a ValueError naming ``--seed-offset``."""
    if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= MAX_OFFSET:
        raise ValueError(f"--seed-offset must be an integer in [0, {MAX_OFFSET}], got {k!r}")
    return k


@contextlib.contextmanager
def seed_offset(k: int) -> Iterator[int]:
    """Run the enclosed draws at seed offset ``k``."""
    token = _OFFSET.set(check_offset(k))
    try:
        yield k
    finally:
        _OFFSET.reset(token)


__all__ = ["MAX_OFFSET", "check_offset", "offset", "seed", "seed_offset"]
