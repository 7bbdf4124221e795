"""``postarray study NAME [--quick | --full] --out DIR``: run a study behind the validation gate."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..study import run_study
from .common import add_speed_arguments, add_unvalidated_argument, quiet_dask


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="run a study (data as NetCDF, figures as PNG, "
                                     "summary.json) on validated code")
    p.add_argument("name", nargs="?", metavar="NAME", help="the study (see --list)")
    p.add_argument("--list", action="store_true", help="list the studies")
    add_speed_arguments(p, "small ensembles, short runs", "the study's full statistics")
    p.add_argument("--out", metavar="DIR", help="output directory (required unless --list)")
    p.add_argument("--runs", metavar="DIR", default=None,
                   help="where the simulations go (default OUT/runs); studies given the same "
                        "DIR share the runs of a common sweep, and a killed study resumes")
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
                        args.unvalidated, args.progress, args.runs)
    print(f"wrote {Path(args.out) / 'summary.json'} ({', '.join(summary['figures'])})")
    return 0
