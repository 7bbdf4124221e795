"""``postarray calibrate NAME ...``: rerun validations at independent seed offsets and tabulate
their statistical checks' false failures and z (:mod:`validation.calibration`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from .common import write_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    from validation.calibration import OFFSETS

    p = sub.add_parser("calibrate", help="rerun validations at seed offsets 1..K: false "
                       "failures and z of every statistical check (exit 1 if it fails)")
    p.add_argument("names", nargs="+", metavar="NAME", help="validations to calibrate")
    p.add_argument("--offsets", type=int, default=OFFSETS, metavar="K",
                   help=f"seed offsets 1..K (default {OFFSETS})")
    p.add_argument("--first", type=int, default=1, metavar="K0",
                   help="first seed offset (default 1): offsets K0 .. K0 + K - 1")
    p.add_argument("--full", action="store_true", help="full mode (default: quick)")
    p.add_argument("--out", default="calibration", metavar="DIR",
                   help="write calibration.json and calibration.png here")
    p.set_defaults(func=_calibrate)


def _calibrate(args: argparse.Namespace) -> int:
    from flow.version import code_version
    from validation.calibration import calibrate, passed, plot, save
    from validation.registry import validations

    known = validations()
    bad = [n for n in args.names if n not in known]
    if bad:
        raise ValueError(f"unknown validation {', '.join(bad)}; known: {', '.join(known)}")
    table = calibrate(args.names, args.offsets, quick=not args.full, progress=print,
                      first=args.first)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json({**table, "validations": args.names, "code_version": code_version()},
               str(out / "calibration.json"))
    plot(table, out / "calibration.png")
    if not args.full and args.first == 1:  # the report shows the quick calibration
        save(table, args.names)
    width = max((len(r["name"]) for r in table["checks"]), default=10)
    for r in table["checks"]:
        print(f"{'FAIL' if r['failures'] else 'ok  '}  {r['name']:<{width}}  failures "
              f"{len(r['failures'])}/{r['runs']}  z mean {r['z_mean']:+.2f} spread "
              f"{r['z_spread']:.2f}")
    ks = table["ks"]
    print(f"{len(table['checks'])} statistical checks x {args.offsets} offsets: "
          f"{table['false_failures']} false failures; pooled z against N(0, 1): KS p = "
          f"{ks['p']:.3g} (n = {ks['n']}, must exceed {ks['p_min']}) in {table['wall_s']:.0f} s")
    return 0 if passed(table) else 1
