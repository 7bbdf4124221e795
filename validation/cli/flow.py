"""``postarray flow ...``: solve the unit-cell flow."""
from __future__ import annotations

import argparse

from .common import parse_shape, write_json

#: Flow solvers by ``--method``; each is ``solve(lattice, h=None, ...) -> summary dict``.
METHODS = ("fem", "bem")


def add_parser(sub: argparse._SubParsersAction) -> None:
    flow = sub.add_parser("flow", help="Stokes flow in the periodic unit cell")
    fsub = flow.add_subparsers(dest="flow_command", required=True, metavar="SUBCOMMAND")
    p = fsub.add_parser("solve", help="solve the cell problem and report drag and permeability")
    p.add_argument("--spacing", type=float, required=True, help="lambda/a (> pillar width)")
    p.add_argument("--method", choices=METHODS, default="fem")
    p.add_argument("--h", type=float, default=None, help="FEM mesh size in units of a")
    p.add_argument("--n-boundary", type=int, default=None,
                   help="BEM boundary nodes on the pillar (even, >= 16; default 256)")
    p.add_argument("--shape", default="circle", help="obstacle shape (default circle)")
    p.add_argument("--shape-param", action="append", default=[], metavar="KEY=VALUE",
                   help="shape parameter, e.g. semi_x=0.6 (repeatable)")
    p.add_argument("--export", default=None, metavar="FILE.vtu",
                   help="write the velocity and pressure fields for ParaView")
    p.add_argument("--json", default=None, metavar="OUT", help="also write the summary here")
    p.set_defaults(func=_solve)
    from . import flow_probe

    flow_probe.add_parsers(fsub)


def _solve(args: argparse.Namespace) -> int:
    from flow import Lattice
    from flow.solve import solve_summary

    lattice = Lattice(args.spacing, parse_shape(args.shape, args.shape_param))
    summary = solve_summary(lattice, args.method, h=args.h, export=args.export,
                            n_boundary=args.n_boundary)
    print(write_json(summary, args.json))
    return 0
