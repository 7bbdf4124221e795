"""``postarray sweep SWEEP.toml --out DIR [--workers N | --scheduler ADDRESS] [--collect]``."""
from __future__ import annotations

import argparse

from .common import add_fit_arguments, add_unvalidated_argument, quiet_dask

EPILOG = """\
Each (grid point, chunk of members_per_task members) is one task writing
DIR/point-PPPP/chunk-CCCC.nc; the files do not depend on the number of workers. Running
the same command again skips finished chunks and resumes interrupted ones.
With --scheduler, the cluster's workers must import postarray and see DIR at the same
path (a shared file system), e.g. a dask-jobqueue SLURMCluster(cores=16, processes=16,
...) scaled with cluster.scale(jobs=4): pass its cluster.scheduler_address."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a scene over a parameter grid (dask), or --collect it",
                       epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", metavar="SWEEP.toml",
                   help="sweep file: base = 'scene.toml' (or a [scene] table), "
                        "members_per_task, [grid] 'section.key' = [values]")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep directory")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="local dask worker processes (default: this machine's cores); "
                            "0: run in this process without dask")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on the dask cluster at ADDRESS (e.g. tcp://host:8786) instead")
    p.add_argument("--collect", action="store_true",
                   help="run nothing: gather the finished sweep's transport figures into "
                        "DIR/sweep.nc")
    add_fit_arguments(p, "with --collect: ")
    add_unvalidated_argument(p)
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from transport.sweep import collect, load_sweep, run_sweep

    quiet_dask(args.verbose)

    if args.skip < 0:
        raise ValueError(f"--skip must be >= 0, got {args.skip!r}")
    sweep = load_sweep(args.sweep)
    if args.collect:
        path = Path(args.out) / "sweep.nc"
        collect(sweep, args.out, args.estimator, args.skip, args.min_start).to_netcdf(
            path, engine="h5netcdf")
        print(f"wrote {path} ({len(sweep.points())} points over {', '.join(sweep.grid)})")
        return 0
    from transport.sweep import MANIFEST, check_same
    from validation.gate import gate_scenes, stamp_attrs

    if (Path(args.out) / MANIFEST).exists():  # another sweep there: say so before validating
        check_same(sweep, Path(args.out).resolve())
    stamp = gate_scenes(sweep.scenes, transport=True, unvalidated=args.unvalidated)
    files = run_sweep(sweep, args.out, args.workers, args.scheduler, args.progress,
                      attrs=stamp_attrs(stamp) if stamp else None)
    print(f"{args.out}: {len(sweep.points())} points, {len(files)} chunks finished")
    return 0
