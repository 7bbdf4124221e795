"""``postarray study NAME [--quick | --full] --out DIR``: run a study behind the validation gate."""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from .common import add_speed_arguments, add_unvalidated_argument, quiet_dask
from .provenance import read_stamp


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="run a study (data as NetCDF, figures as PNG, "
                                     "summary.json) on validated code")
    p.add_argument("name", nargs="?", metavar="NAME", help="the study (see --list)")
    p.add_argument("--list", action="store_true", help="list the studies")
    add_speed_arguments(p, "small ensembles, short runs", "the study's full statistics")
    p.add_argument("--out", metavar="DIR", help="output directory (required unless --list)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local dask worker processes (default: this machine's cores); 0: none")
    add_unvalidated_argument(p)
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=_study)


def _study(args: argparse.Namespace) -> int:
    from transport.studies import get, studies

    if args.list or args.name is None:
        for s in studies().values():
            print(f"{s.name:<20} {s.title}")
        return 0
    if not args.out:
        raise ValueError("--out DIR is required")
    quiet_dask(args.verbose)
    summary = run_study(get(args.name), Path(args.out), args.quick, args.workers,
                        args.unvalidated, args.progress)
    print(f"wrote {Path(args.out) / 'summary.json'} ({', '.join(summary['figures'])})")
    return 0


def run_study(study, out: Path, quick: bool, workers: int | None = None,
              unvalidated: bool = False, progress: bool = True) -> dict:
    """The gate, then the study; writes and returns ``out/summary.json``."""
    from flow.version import code_version
    from validation.check import _jsonable
    from validation.gate import gate_scenes, stamp_attrs

    stamp = gate_scenes(study.scenes(quick), transport=study.transport,
                        unvalidated=unvalidated)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = study.run(out, quick, workers, stamp_attrs(stamp) if stamp else None, progress)
    # the stamp of the data (chunks run now and earlier, combined), not of this call alone
    validation = read_stamp(out / summary["data"])[1] if summary.get("data") else None
    validation = validation or (stamp.to_json() if stamp else {
        "code_version": code_version(), "record_hash": None, "checks_passed": [],
        "bypassed": False, "required": []})
    summary = {**summary, "title": study.title, "code_version": code_version(),
               "validation": validation, "wall_s": time.perf_counter() - t0}
    (out / "summary.json").write_text(json.dumps(_jsonable(summary), indent=1) + "\n")
    return summary
