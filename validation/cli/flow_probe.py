"""``postarray flow probe`` and ``postarray flow table build|info`` (BEM, FEM or table velocity)."""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from .common import parse_shape, write_json

SOURCES = ("bem", "fem", "table")


def add_parsers(fsub: argparse._SubParsersAction) -> None:
    p = fsub.add_parser("probe", help="velocity at points (units of a, pillar at the origin)")
    p.add_argument("--spacing", type=float, required=True, help="lambda/a")
    p.add_argument("--theta", type=float, default=0.0, help="mean-flow angle in radians")
    p.add_argument("--points", required=True, metavar="PTS.csv", help="CSV with columns x,y")
    p.add_argument("--source", choices=SOURCES, default="bem")
    p.add_argument("--json", default=None, metavar="OUT")
    p.add_argument("--allow-inside", action="store_true",
                   help="give velocity 0 at points inside a pillar instead of failing")
    _shape_args(p)
    p.add_argument("--grid", type=int, default=None, help="table grid (intervals per quadrant side)")
    p.add_argument("--interpolation", default=None, help="table interpolation")
    p.set_defaults(func=_probe)

    t = fsub.add_parser("table", help="build or inspect tabulated flows")
    tsub = t.add_subparsers(dest="table_command", required=True, metavar="SUBCOMMAND")
    b = tsub.add_parser("build", help="build (or fetch from the cache) the table of a geometry")
    b.add_argument("--spacing", type=float, required=True, help="lambda/a")
    _shape_args(b)
    b.add_argument("--grid", type=int, default=None, help="intervals per quadrant side (default 256)")
    b.add_argument("--interpolation", default=None, help="default interpolation recorded")
    b.add_argument("--n-boundary", type=int, default=None, help="BEM boundary nodes")
    b.add_argument("--out", default=None, metavar="FILE.npz", help="also copy the table here")
    b.add_argument("--rebuild", action="store_true", help="ignore a cached table")
    b.add_argument("--json", default=None, metavar="OUT", help="write the metadata here")
    b.set_defaults(func=_table_build)
    i = tsub.add_parser("info", help="verify a table file and print its metadata")
    i.add_argument("file")
    i.add_argument("--json", default=None, metavar="OUT")
    i.set_defaults(func=_table_info)


def _shape_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--shape", default="circle", help="obstacle shape (default circle)")
    p.add_argument("--shape-param", action="append", default=[], metavar="KEY=VALUE",
                   help="shape parameter, e.g. semi_x=0.6 (repeatable)")


def _lattice(args):
    from flow import Lattice


    return Lattice(args.spacing, parse_shape(args.shape, args.shape_param))


def read_points(path: str) -> np.ndarray:
    """Points ``(n, 2)`` from a CSV with a header naming columns ``x`` and ``y``."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or not {"x", "y"} <= set(rows[0]):
        raise ValueError(f"--points {path}: need a CSV header with columns x,y")
    try:
        pts = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--points {path}: non-numeric coordinate ({exc})") from exc
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"--points {path}: coordinates must be finite")
    return pts


def probe_velocity(lattice, source: str, pts: np.ndarray, theta: float, allow_inside: bool,
                   grid=None, interpolation=None) -> np.ndarray:
    """Velocity ``(n, 2)`` normalised by the superficial velocity; inside points are an error
    unless ``allow_inside`` (then 0)."""
    from flow.solution import signed_distance

    S = lattice.spacing
    g, _ = signed_distance(lattice.shape, (pts + S / 2) % S - S / 2)
    inside = g < 0
    if np.any(inside) and not allow_inside:
        raise ValueError(f"{int(inside.sum())} point(s) lie inside a pillar "
                         "(use --allow-inside to give them velocity 0)")
    u = np.zeros_like(pts)
    fluid = pts[~inside]
    if fluid.size:
        u[~inside] = _solver(lattice, source, grid, interpolation, theta)(fluid)
    return u


def _solver(lattice, source, grid, interpolation, theta):
    if source == "bem":
        from flow import bem

        sol = bem.solve(lattice)
        return lambda p: sol.velocity(p, theta)
    if source == "fem":
        from flow import fem

        sol = fem.solve(lattice)
        return lambda p: sol.velocity(p, theta)
    from flow.table import LatticeFlow
    from flow.table_store import cached_table

    flow = LatticeFlow(cached_table(lattice, grid), theta, interpolation)
    return flow.velocity


def _probe(args: argparse.Namespace) -> int:
    lattice = _lattice(args)
    pts = read_points(args.points)
    u = probe_velocity(lattice, args.source, pts, args.theta, args.allow_inside, args.grid,
                       args.interpolation)
    out = {"points": pts.tolist(), "velocity": u.tolist(), "source": args.source,
           "spacing": lattice.spacing, "theta": args.theta}
    text = write_json(out, args.json)
    if not args.json:
        print(text)
    return 0


def _table_build(args: argparse.Namespace) -> int:
    import shutil

    from flow.bem import BEMSettings
    from flow.table_store import cache_dir, cache_key, cached_table

    lattice = _lattice(args)
    settings = BEMSettings() if args.n_boundary is None else BEMSettings(n_boundary=args.n_boundary)
    table = cached_table(lattice, args.grid, args.interpolation, settings, rebuild=args.rebuild)
    path = cache_dir() / f"flow-table-{cache_key(lattice, table.n, settings)}.npz"
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, args.out)
    print(write_json({"file": str(args.out or path), **table.metadata}, args.json))
    return 0


def _table_info(args: argparse.Namespace) -> int:
    from flow.table_store import load

    table = load(args.file)
    print(write_json({"file": args.file, "verified": True, **table.metadata}, args.json))
    return 0
