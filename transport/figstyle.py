"""Figure conventions shared by every report figure (transport's study figures and the
validation plots): tick labels that a reader can read at the page's width."""
from __future__ import annotations

import math

#: A log axis spanning fewer decades than this gets labels at 2 and 5 of each decade only
#: (matplotlib labels every minor tick of a short log axis, and they overlap).
SHORT_LOG_DECADES = 2.0


def _sparse_formatter():
    from matplotlib.ticker import LogFormatterSciNotation

    class Sparse(LogFormatterSciNotation):
        """Minor labels at mantissas 2 and 5 only."""

        def __call__(self, x, pos=None):
            if x <= 0:
                return ""
            m = x / 10 ** math.floor(math.log10(x) + 1e-12)
            if min(abs(m - 2.0), abs(m - 5.0)) > 1e-6:
                return ""
            return super().__call__(x, pos)

    return Sparse(labelOnlyBase=False, minor_thresholds=(math.inf, math.inf))


def readable_log_ticks(fig) -> None:
    """On every short log axis of ``fig`` (under :data:`SHORT_LOG_DECADES`), label the minor
    ticks at 2 and 5 only, so that labels such as ``2x10^-1 3x10^-1 4x10^-1`` do not run into
    each other. Call after the limits are final (before saving)."""
    for ax in fig.axes:
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            if axis.get_scale() != "log":
                continue
            lo, hi = sorted(lim)
            if lo > 0 and math.log10(hi / lo) < SHORT_LOG_DECADES:
                axis.set_minor_formatter(_sparse_formatter())
