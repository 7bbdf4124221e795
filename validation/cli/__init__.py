"""The ``postarray`` command line: one module per command group, each adding its parsers.

A command module exposes ``add_parser(subparsers)`` and sets ``func`` on its parsers; a new
command group only has to be listed in :data:`COMMAND_MODULES`.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

#: Command modules, each with ``add_parser(subparsers)``.
COMMAND_MODULES = [
    "validation.cli.flow",
    "validation.cli.validate",
    "validation.cli.calibrate",
    "validation.cli.report",
    "validation.cli.run",
    "validation.cli.transport",
    "validation.cli.sweep",
    "validation.cli.scenes",
    "validation.cli.cache",
    "validation.cli.provenance",
    "validation.cli.study",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="postarray",
        description="Semiflexible polymers in Stokes flow through periodic pillar arrays.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the code version (the one written into every output file)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


class _Version(argparse.Action):
    """``--version``, computed only when asked (it imports the packages)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from flow.version import code_version

        print(f"postarray {code_version()}")
        parser.exit()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # ``postarray ... | head``: the reader left; end quietly
        _silence_stdout()
        return 141  # 128 + SIGPIPE, as a shell reports a command killed by the broken pipe
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"postarray: error: {exc}", file=sys.stderr)
        return 2


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot raise again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
