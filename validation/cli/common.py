"""Helpers shared by command modules."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from validation.check import _jsonable


def write_json(obj: dict[str, Any], path: str | None) -> str:
    """Serialise ``obj`` (numpy-safe), write it to ``path`` if given, return the text."""
    text = json.dumps(_jsonable(obj), indent=2)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    return text


def add_json_output(p, what: str = "it") -> None:
    """``--json OUT``: write ``what`` as JSON to the file OUT, or to standard output for ``-``
    (:func:`emit_json`)."""
    p.add_argument("--json", default=None, metavar="OUT",
                   help=f"write {what} as JSON here ('-' for standard output)")


def emit_json(obj: dict[str, Any], dest: str | None) -> bool:
    """Write ``obj`` as :func:`add_json_output` says; False (nothing written) without ``dest``."""
    if not dest:
        return False
    text = write_json(obj, None if dest == "-" else dest)
    if dest == "-":
        print(text)
    return True


def quiet_dask(verbose: bool) -> None:
    """dask logs every scheduler and worker start and stop at INFO: only with ``--verbose``."""
    import logging

    import distributed  # noqa: F401 - its import sets its loggers' levels, reset here

    logging.getLogger("distributed").setLevel(logging.INFO if verbose else logging.WARNING)


def add_speed_arguments(p, quick: str, full: str) -> None:
    """``--quick`` (the default) or ``--full``, into ``args.quick``."""
    speed = p.add_mutually_exclusive_group()
    speed.add_argument("--quick", dest="quick", action="store_true", default=True,
                       help=f"{quick} (the default)")
    speed.add_argument("--full", dest="quick", action="store_false", help=full)


def add_unvalidated_argument(p) -> None:
    """``--unvalidated``: pass the validation gate (:mod:`validation.gate`)."""
    p.add_argument("--unvalidated", action="store_true",
                   help="do not require the validations this output rests on (none is run "
                        "first; the output is stamped bypassed if any had not passed)")


def add_fit_arguments(p, when: str = "") -> None:
    """``--estimator``, ``--min-start``, ``--skip`` of a dispersion fit
    (:func:`transport.observables.summarize`); ``when`` prefixes the help ("with --collect: ")."""
    p.add_argument("--estimator", default="time-averaged", choices=["time-averaged", "ensemble"],
                   help=f"{when}MSD estimator of the dispersion (default: time-averaged)")
    p.add_argument("--min-start", type=float, default=0.0, metavar="T",
                   help=f"{when}earliest start of the automatic fit window (a transient time)")
    p.add_argument("--skip", type=float, default=0.0, metavar="T",
                   help=f"{when}drop the first T time units (a transient) before fitting")


def parse_shape(kind: str, pairs: list[str]):
    """The pillar shape of ``--shape KIND --shape-param KEY=VALUE ...``."""
    from flow import make_shape

    params = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise ValueError(f"--shape-param must be KEY=VALUE, got {pair!r}")
        params[key] = float(value)
    return make_shape(kind, **params)
