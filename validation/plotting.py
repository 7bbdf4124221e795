"""Figure helpers shared by the validation plot functions (matplotlib, headless)."""
from __future__ import annotations

from pathlib import Path

from .registry import Figure


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, caption: str, dpi: int = 120) -> Figure:
    """Lay out, write and close ``fig``; return it as a report :class:`Figure`."""
    from transport.figstyle import readable_log_ticks

    readable_log_ticks(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return Figure(path, caption)
