"""Figure conventions shared by every report figure (transport's study figures and the
validation plots): tick labels that a reader can read at the page's width."""
from __future__ import annotations

import math

#: A log axis spanning fewer decades than this gets fewer minor labels (matplotlib labels
#: every minor tick of a short log axis, and they overlap).
SHORT_LOG_DECADES = 2.0


def _sparse_formatter(keep: tuple[int, ...] | None):
    """Minor labels at the mantissas ``keep`` only (``None``: every one)."""
    from matplotlib.ticker import LogFormatterSciNotation

    class Sparse(LogFormatterSciNotation):
        def __call__(self, x, pos=None):
            if x <= 0:
                return ""
            m = x / 10 ** math.floor(math.log10(x) + 1e-12)
            if keep is not None and min(abs(m - k) for k in keep) > 1e-6:
                return ""
            return super().__call__(x, pos)

    return Sparse(labelOnlyBase=False, minor_thresholds=(math.inf, math.inf))


def _keep(decades: float) -> tuple[int, ...] | None:
    """The minor mantissas labelled on a log axis spanning ``decades``: all of them below 0.3
    decades, 2, 3, 5 below one, 2 and 5 below :data:`SHORT_LOG_DECADES`."""
    return None if decades < 0.3 else (2, 3, 5) if decades < 1.0 else (2, 5)


def readable_log_ticks(fig) -> None:
    """On every short log axis of ``fig`` (under :data:`SHORT_LOG_DECADES`), label only some
    minor ticks (:func:`_keep`), so that labels such as ``2x10^-1 3x10^-1 4x10^-1`` do not run
    into each other and an axis within one decade still has two or three. Call after the
    limits are final (before saving)."""
    from matplotlib.ticker import FixedLocator, LogFormatterSciNotation

    for ax in fig.axes:
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            if axis.get_scale() != "log":
                continue
            # an axis whose ticks or minor labels its author chose is left as it is
            if (type(axis.get_minor_formatter()) is not LogFormatterSciNotation
                    or isinstance(axis.get_major_locator(), FixedLocator)):
                continue
            lo, hi = sorted(lim)
            if lo > 0 and math.log10(hi / lo) < SHORT_LOG_DECADES:
                axis.set_minor_formatter(_sparse_formatter(_keep(math.log10(hi / lo))))
