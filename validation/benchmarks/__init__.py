"""The benchmarks the report runs: speed and work against precision, measured as ratios in one
run (a module each; ``benchmarks/NAME.py`` in a checkout is a thin entry point to it).

A benchmark module has ``main(argv)`` taking ``--out DIR [--quick]`` and writes
``DIR/result.json`` = ``{"title", "description", "table": [{...}], "figures": [{"path",
"caption"}]}`` through :func:`write_result`; :func:`run` calls it in this process.
"""
from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path
from typing import Any

from ..check import _jsonable
from ..registry import Figure

#: The benchmarks, in report order (module names under this package).
BENCHMARKS = ("fem_work_precision", "flow_work_precision", "filament_speed",
              "filament_work_precision", "contact_speed", "transport_speed", "lattice_step",
              "nonlocal_speed")


def parse_args(doc: str, name: str, argv: list[str] | None = None,
               repeat: bool = True) -> argparse.Namespace:
    """A benchmark's command line: ``--out DIR`` (default ``benchmarks/results/NAME``, created),
    ``--quick`` and, if ``repeat``, ``--repeat N`` (default: the benchmark's own)."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results") / name)
    ap.add_argument("--quick", action="store_true", help="fewer, cheaper cases (the report's)")
    if repeat:
        ap.add_argument("--repeat", type=int, default=None, metavar="N",
                        help="timing repeats (their spread is reported)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    return args


def write_result(outdir: Path, title: str, description: str, table: list[dict[str, Any]],
                 figures: list[Figure] = ()) -> Path:
    """Write ``outdir/result.json``, the form :func:`read_result` reads (numpy-safe)."""
    result = {"title": title, "description": description, "table": table,
              "figures": [{"path": str(Path(f.path).relative_to(outdir)), "caption": f.caption}
                          for f in figures]}
    path = Path(outdir) / "result.json"
    path.write_text(json.dumps(_jsonable(result), indent=2) + "\n")
    return path


def read_result(outdir: Path) -> dict[str, Any]:
    """``outdir/result.json`` with its figure paths made absolute (:class:`Figure` list)."""
    res = json.loads((Path(outdir) / "result.json").read_text())
    res["figures"] = [Figure(Path(outdir) / f["path"], f["caption"])
                      for f in res.get("figures", [])]
    return res


def run(name: str, outdir: Path, quick: bool) -> dict[str, Any]:
    """Run benchmark ``name`` into ``outdir`` in this process; returns its result."""
    if name not in BENCHMARKS:
        raise ValueError(f"benchmark must be one of {', '.join(BENCHMARKS)}, got {name!r}")
    module = importlib.import_module(f"{__name__}.{name}")
    module.main(["--out", str(outdir)] + (["--quick"] if quick else []))
    return read_result(outdir)


__all__ = ["BENCHMARKS", "parse_args", "read_result", "run", "write_result"]
