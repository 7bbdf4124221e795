"""``postarray report``: run every validation and benchmark, write ``report/``."""
from __future__ import annotations

import argparse
from pathlib import Path

from .common import add_speed_arguments


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="run all validations, benchmarks and lattice studies; write an HTML report")
    p.add_argument("--out", default="report", help="output folder (default: report/)")
    add_speed_arguments(p, "quick defaults", "full-resolution validations")
    p.add_argument("--only", action="append", default=None, metavar="NAME",
                   help="run only this validation, benchmark or lattice study (repeatable; "
                        "default: every validation, benchmark, then study)")
    p.add_argument("--no-benchmarks", dest="benchmarks", action="store_false",
                   help="run no benchmark")
    p.add_argument("--no-studies", dest="studies", action="store_false",
                   help="run no lattice study")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="validations run N at a time in worker processes (default: the "
                        "number of cores, at most 2; 1: one after another in this process)")
    p.set_defaults(func=_report)


def _report(args: argparse.Namespace) -> int:
    import os

    from validation.report import build_report

    out = Path(args.out)
    jobs = min(2, os.cpu_count() or 1) if args.jobs is None else args.jobs
    if jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {jobs}")
    sections = build_report(out, quick=args.quick, only=args.only, benchmarks=args.benchmarks,
                            studies=args.studies, jobs=jobs)
    failed = [s.name for s in sections if not s.passed]
    print(f"report written to {out / 'index.html'} ({len(sections) - len(failed)} sections "
          f"passed, {len(failed)} failed{': ' + ', '.join(failed) if failed else ''})")
    return 1 if failed else 0
