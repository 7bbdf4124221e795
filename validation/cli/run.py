"""``postarray run SCENE.toml --out RUN.nc [--resume]``: simulate a filament or tracer scene."""
from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate a filament or point-tracer scene (TOML) into a NetCDF file")
    p.add_argument("scene", help="scene file (TOML: [filament] or [tracer], [flow] [integrator] [ensemble] "
                   "[obstacles])")
    p.add_argument("--out", required=True, metavar="RUN.nc", help="output NetCDF file")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from its last saved frame")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from fiber.integrate import NonFiniteError
    from fiber.output import run_to_file
    from fiber.run import load_scene

    scene = load_scene(args.scene)
    total = scene.integrator.n_steps
    with tqdm(total=total, unit="step", disable=not args.progress) as bar:
        try:
            path = run_to_file(scene, args.out, resume=args.resume, progress=bar.update)
        except NonFiniteError as exc:
            raise RuntimeError(f"{exc}; frames saved so far are in {args.out}") from exc
    print(f"wrote {path} ({total} steps, {scene.ensemble.size} members)")
    return 0
