"""Regenerate ``labelled_encounters.npz``: encounters drawn at random and labelled by the
independent rule of ``tests/independent_modes.py``, for ``tests/test_modes.py``.

The hand-picked encounters of ``encounters.npz`` were chosen among candidates the classifier
had already grouped. These are not: the encounters are those the independent rule finds, drawn
with a fixed seed from each point of the runs below, ``PER_MODE`` of each mode as that rule
labels them (random draws alone would hold almost no trapping or vaulting: by count they are
a few per cent), and labelled by that rule, which was written from the paper's definitions
without the classifier.

Run from the repo root after the quick report (its runs are under ``report/lattice-runs``):
``python tests/data/make_labelled.py report/lattice-runs``. Each draw is cut out with
``MARGIN`` advective times of frames on either side and saved with the scene's ``L/a``,
``mu_bar``, ``theta`` and spacing, its label, whether the rule found it ambiguous, and the
encounter's frame span in the excerpt.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from independent_modes import label  # tests/ is not a package

#: (run directory tag prefix, points): the angle sweep at the paper's point, a weaker flow, the
#: short and the long filament at Theta = pi/4, and the weak-flow gallery (where vaulting is).
RUNS = (("theta", (0, 1, 2, 3)), ("mu_bar500", (0,)), ("ell0.4-theta0.785398", (0,)),
        ("ell1.7-theta0.785398", (0,)), ("gallery-weak", (0, 1)))
PER_MODE = 2
MODES = ("trapping", "vaulting", "squeezing", "gliding")
SEED = 20261225
#: Frames kept before and after each encounter, in advective times t_L.
MARGIN = 2.5


def _frames(root: Path, tag: str, point: int):
    from transport.modes import load_frames

    dirs = [p for p in sorted(root.iterdir()) if p.name.startswith(tag + "-")
            and p.name[len(tag) + 1:].isalnum()]
    # the newest run of that tag (the report keeps earlier code versions' runs beside it)
    d = max(dirs, key=lambda p: (p / "sweep.json").stat().st_mtime)
    return load_frames(sorted((d / f"point-{point:04d}").glob("chunk-*.nc")))


def make(root: Path, path: Path) -> None:
    rng = np.random.default_rng(SEED)
    out: dict[str, np.ndarray] = {}
    i = 0
    for tag, points in RUNS:
        for point in points:
            fr = _frames(root, tag, point)
            dt = float(np.median(np.diff(fr.time)))
            margin = math.ceil(MARGIN * fr.t_adv / dt)
            found = []
            for m in range(len(fr.members)):
                for e in label(fr.time, fr.com[m], fr.end_to_end[m], fr.gap[m], fr.pillar[m],
                               fr.ell, fr.mu_bar, fr.spacing):
                    if not e["censored"]:
                        found.append((m, e))
            pick = []
            for mode in MODES:
                of = [j for j, (_, e) in enumerate(found) if e["mode"] == mode]
                pick += list(rng.choice(of, size=min(PER_MODE, len(of)), replace=False))
            for j in sorted(pick):
                m, e = found[j]
                a, b = max(0, e["start"] - margin), min(len(fr.time), e["stop"] + margin)
                for name, v in (("com", fr.com), ("end_to_end", fr.end_to_end),
                                ("gap", fr.gap), ("gap_other", fr.gap_other),
                                ("pillar", fr.pillar)):
                    # single precision (two thirds of the file; 3e-5 a at the longest runs'
                    # unwrapped positions, far below the criteria's 0.02-0.05 a)
                    out[f"{name}_{i}"] = v[m, a:b].astype(
                        np.int32 if name == "pillar" else np.float32)
                out[f"time_{i}"] = fr.time[a:b]
                out[f"params_{i}"] = np.array([fr.ell, fr.mu_bar, fr.theta, *fr.spacing])
                out[f"mode_{i}"] = np.array(e["mode"])
                out[f"ambiguous_{i}"] = np.array(bool(e["ambiguous"]))
                out[f"why_{i}"] = np.array(e["why"])
                out[f"span_{i}"] = np.array([e["start"] - a, e["stop"] - a])
                out[f"source_{i}"] = np.array(f"{tag} point {point} member "
                                              f"{int(fr.members[m])} frame {e['start']}")
                i += 1
            print(f"{tag} point {point}: {len(found)} encounters, drew {len(pick)}")
    np.savez_compressed(path, **out)
    print(f"{i} encounters -> {path}")


if __name__ == "__main__":
    make(Path(sys.argv[1]), Path(__file__).with_name("labelled_encounters.npz"))
