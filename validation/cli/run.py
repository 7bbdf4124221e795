"""``postarray run SCENE.toml --out RUN.nc [--resume]``: simulate a filament or tracer scene."""
from __future__ import annotations

import argparse

from .common import add_unvalidated_argument


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate a filament or point-tracer scene (TOML) into a NetCDF file")
    p.add_argument("scene", help="scene file (TOML: [filament] or [tracer], [flow] [integrator] [ensemble] "
                   "[obstacles])")
    p.add_argument("--out", required=True, metavar="RUN.nc", help="output NetCDF file")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from its last saved frame")
    add_unvalidated_argument(p)
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from fiber.integrate import NonFiniteError
    from fiber.output import run_to_file
    from fiber.run import load_scene

    scene = load_scene(args.scene)
    attrs = _stamp(scene, args)
    total = scene.integrator.n_steps
    with tqdm(total=total, unit="step", disable=not args.progress) as bar:
        try:
            path = run_to_file(scene, args.out, resume=args.resume, progress=bar.update,
                               attrs=attrs)
        except NonFiniteError as exc:
            raise RuntimeError(f"{exc}; frames saved so far are in {args.out}") from exc
    print(f"wrote {path} ({total} steps, {scene.ensemble.size} members)")
    return 0


def _stamp(scene, args: argparse.Namespace) -> dict:
    """The validation gate of the scene (:mod:`validation.gate`), as file attributes (a
    resumed file combines them with its own: :func:`fiber.output.run_to_file`)."""
    from pathlib import Path

    from validation.gate import gate_scenes, stamp_attrs

    if Path(args.out).exists() and not args.resume:  # before minutes of validation
        raise ValueError(f"{args.out} exists (use --resume to continue it)")
    stamp = gate_scenes([scene], unvalidated=args.unvalidated)
    return stamp_attrs(stamp) if stamp is not None else {}
