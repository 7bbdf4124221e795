"""Regenerate ``encounters.npz``: hand-picked simulated encounters for ``tests/test_modes.py``.

Run from the repo root after the quick gallery runs of ``postarray study fig4 --quick --runs R``
exist: ``python tests/data/make_encounters.py R``. Each pick (run directory tag, point, member,
start frame, the mode read off its conformation sequence by eye) is cut out with a margin of
frames on either side and saved with the scene's ``L/a``, ``mu_bar``, ``theta`` and spacing.
``--show DIR`` draws the candidates of every mode instead, to pick from.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

#: (tag prefix, point, member, start frame, mode by eye)
PICKS: list[tuple[str, int, int, int, str]] = [
    ("gallery", 1, 0, 87, "trapping"),        # Theta = pi/8: wraps the pillar's left side, 7 t_L
    ("gallery-weak", 1, 3, 207, "vaulting"),  # mu_bar = 120: hinges on the pillar, turns 120 deg
    ("gallery", 0, 0, 28, "squeezing"),       # Theta = 0: a U through the gap above the pillar
    ("gallery-weak", 1, 0, 6, "gliding"),     # mu_bar = 120: slides off the pillar's top left
]
#: Frames kept before and after each picked encounter.
MARGIN = 40


def _frames(root: Path, tag: str, point: int):
    from transport.lattice import load_shapes
    from transport.modes import load_frames

    d = next(p for p in sorted(root.iterdir()) if p.name.startswith(tag + "-"))
    paths = sorted((d / f"point-{point:04d}").glob("chunk-*.nc"))
    return load_frames(paths), load_shapes(paths)[0]


def show(root: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from transport.modes import MODES, classify

    out.mkdir(parents=True, exist_ok=True)
    for tag, npts in (("gallery", 4), ("gallery-weak", 2)):
        for point in range(npts):
            fr, x = _frames(root, tag, point)
            log = classify(fr)
            for mode in range(4):
                sel = np.flatnonzero((log["mode"] == mode) & ~log["censored"])[:6]
                if not len(sel):
                    continue
                fig, axes = plt.subplots(1, len(sel), figsize=(3 * len(sel), 3), squeeze=False)
                for ax, k in zip(axes[0], sel):
                    m = int(np.flatnonzero(fr.members == log["member"][k])[0])
                    a = int(np.searchsorted(fr.time, log["start"][k]))
                    b = a + round(log["duration"][k] / np.median(np.diff(fr.time)))
                    c = log["pillar"][k] * fr.spacing
                    for j, i in enumerate(np.linspace(a, b - 1, 8).round().astype(int)):
                        ax.plot(*(x[m, i] - c).T, color=plt.cm.plasma(j / 8), lw=1)
                    t = np.linspace(0, 2 * np.pi, 100)
                    for di in (-1, 0, 1):
                        for dj in (-1, 0, 1):
                            ax.plot(0.5 * np.cos(t) + di * fr.spacing,
                                    0.5 * np.sin(t) + dj * fr.spacing, "k", lw=0.6)
                    ax.set_xlim(-1.2, 1.2)
                    ax.set_ylim(-1.2, 1.2)
                    ax.set_aspect("equal")
                    ax.set_title(f"m{log['member'][k]} f{a} {log['duration'][k] / fr.t_adv:.2f}tL "
                                 f"turn {np.degrees(log['turn'][k]):.0f}", fontsize=7)
                fig.suptitle(f"{tag} point {point}: classified {MODES[mode]}", fontsize=8)
                fig.savefig(out / f"{tag}-{point}-{MODES[mode]}.png", dpi=80)
                plt.close(fig)


def make(root: Path, path: Path) -> None:
    """Each pick's frames from ``MARGIN`` before its encounter to ``MARGIN`` after it, as
    arrays ``NAME_i`` (``com``, ``end_to_end``, ``gap``, ``gap_other``, ``pillar``, ``time``),
    ``params_i`` (``L/a``, ``mu_bar``, ``theta``, spacing), ``mode_i`` and ``offset_i`` (the
    encounter's first frame in the excerpt)."""
    from transport.modes import classify

    out: dict[str, np.ndarray] = {}
    for i, (tag, point, member, start, mode) in enumerate(PICKS):
        fr, _ = _frames(root, tag, point)
        log = classify(fr)
        k = int(np.flatnonzero((log["member"] == member)
                               & np.isclose(log["start"], fr.time[start]))[0])
        m = int(np.flatnonzero(fr.members == member)[0])
        stop = start + round(log["duration"][k] / np.median(np.diff(fr.time)))
        a, b = max(0, start - MARGIN), min(len(fr.time), stop + MARGIN)
        for name, v in (("com", fr.com), ("end_to_end", fr.end_to_end), ("gap", fr.gap),
                        ("gap_other", fr.gap_other), ("pillar", fr.pillar)):
            out[f"{name}_{i}"] = v[m, a:b]
        out[f"time_{i}"] = fr.time[a:b]
        out[f"params_{i}"] = np.array([fr.ell, fr.mu_bar, fr.theta, fr.spacing])
        out[f"mode_{i}"] = np.array(mode)
        out[f"offset_{i}"] = np.array(start - a)
    np.savez_compressed(path, **out)


if __name__ == "__main__":
    root = Path(sys.argv[1])
    if len(sys.argv) > 3 and sys.argv[2] == "--show":
        show(root, Path(sys.argv[3]))
    else:
        make(root, Path(__file__).with_name("encounters.npz"))
