"""``postarray transport RUN.nc [RUN2.nc ...] --json OUT [--figure PNG] [--frame lab]``:
transport figures."""
from __future__ import annotations

import argparse

from .common import add_fit_arguments, write_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("transport", help="mean velocity, MSD tensor and dispersion of a run "
                       "(bootstrap errors over members)")
    p.add_argument("runs", nargs="+", metavar="RUN.nc",
                   help="run file(s) of one ensemble (several: chunks of it)")
    p.add_argument("--json", default=None, metavar="OUT", help="write the figures here")
    p.add_argument("--figure", default=None, metavar="PNG",
                   help="Sigma(t) with its 95%% band and the fitted MSD (default: beside --json)")
    p.add_argument("--frame", choices=("array", "lab"), default="array",
                   help="axes of the figures: the array's (as simulated) or, for a tilted "
                   "array (flow.tilt), the laboratory's (default: %(default)s)")
    add_fit_arguments(p)
    p.set_defaults(func=_transport)


def _transport(args: argparse.Namespace) -> int:
    from pathlib import Path

    from flow.version import code_version
    from transport.observables import fit_both, load_track, plot_msd, summary

    if args.skip < 0:
        raise ValueError(f"--skip must be >= 0, got {args.skip!r}")
    track = load_track(args.runs)
    if args.frame == "lab":
        track = track.in_lab()
    if args.skip > 0:
        track = track.skip(args.skip)
    fits = fit_both(track, args.estimator, min_start=args.min_start)
    out = {**summary(track, *fits), "code_version": code_version()}
    figure = args.figure or (str(Path(args.json).with_suffix(".png")) if args.json else None)
    if figure:
        plot_msd(track, figure, fits)  # the fits the JSON reports, not fresh defaults
        out["figure"] = figure
    print(write_json(out, args.json))
    return 0
