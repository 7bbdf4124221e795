"""``postarray validate NAME``: run one validation module and write its checks."""
from __future__ import annotations

import argparse

from .common import write_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    from validation.registry import validations

    p = sub.add_parser("validate", help="run a validation module (exit 1 if any check fails)")
    vsub = p.add_subparsers(dest="validation", required=True, metavar="NAME")
    for name, val in sorted(validations().items()):
        v = vsub.add_parser(name, help=val.title, description=val.description)
        v.add_argument("--quick", action="store_true", help="fewer/cheaper cases")
        v.add_argument("--json", default=None, metavar="OUT", help="write the checks here")
        v.add_argument("--seed-offset", type=int, default=0, metavar="K",
                       help="run on random streams independent of every other offset's "
                            "(0, the default, is the recorded run; K > 0 is not recorded)")
        if val.cases:
            v.add_argument("--case", action="append", choices=val.cases, metavar="CASE",
                           help=f"run only this case's checks (repeatable): "
                                f"{', '.join(val.cases)}")
        v.set_defaults(func=_validate)


def _validate(args: argparse.Namespace) -> int:
    from flow.version import code_version
    from validation.gate import record
    from validation.registry import run_validation
    from validation.seeds import check_offset

    cases = getattr(args, "case", None)
    offset = check_offset(args.seed_offset)  # a ValueError: exit 2 naming --seed-offset
    out = run_validation(args.validation, quick=args.quick, cases=cases, seed_offset=offset)
    # a part of a validation is not the validation, and the gate's record is the offset-0 run:
    # only whole runs at offset 0 are recorded
    if not cases and offset == 0:
        record(args.validation, args.quick, [c.to_json() for c in out.checks], out.wall_s)
    write_json({**out.to_json(), "code_version": code_version(), "seed_offset": offset},
               args.json)
    width = max(len(c.name) for c in out.checks) if out.checks else 10
    for c in out.checks:
        mark = "PASS" if c.passed else "FAIL"
        print(f"{mark}  {c.name:<{width}}  value={c.value:.10g}  ref={c.reference:.10g}  "
              f"err={c.rel_error:.2e}  tol={c.tolerance:.1e}  ({c.wall_s:.2f}s)")
    n_fail = sum(not c.passed for c in out.checks)
    print(f"{args.validation}: {len(out.checks) - n_fail} passed, {n_fail} failed "
          f"in {out.wall_s:.1f}s")
    return 1 if n_fail else 0
