"""``postarray scenes list | copy NAME [DEST]``: the shipped scenes, as starting points."""
from __future__ import annotations

import argparse
import shutil
import sys

from .common import add_json_output, emit_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenes", help="list the shipped example and validation scenes; copy one")
    ssub = p.add_subparsers(dest="scenes_command", required=True, metavar="ACTION")
    ls = ssub.add_parser("list", help="name, kind and description of every shipped scene")
    add_json_output(ls, "the list")
    ls.set_defaults(func=_list)
    cp = ssub.add_parser("copy", help="copy a shipped scene to edit and run it "
                                      "(a sweep file comes with the scene it is based on)")
    cp.add_argument("name", help="scene name, as `postarray scenes list` prints it")
    cp.add_argument("dest", nargs="?", default=None,
                    help="file or directory to copy into (default: the working directory)")
    cp.add_argument("--force", action="store_true", help="overwrite an existing file")
    cp.set_defaults(func=_copy)


def _list(args: argparse.Namespace) -> int:
    from validation.scenes import shipped

    scenes = shipped()
    rows = [{"name": s.name, "kind": s.kind, "description": s.description}
            for s in scenes.values()]
    if emit_json({"scenes": rows}, args.json):
        return 0
    width = max(len(r["name"]) for r in rows)
    cols = shutil.get_terminal_size((100, 24)).columns
    room = max(20, cols - width - 13)
    for r in rows:
        desc = r["description"]
        desc = desc if len(desc) <= room else desc[:room - 3] + "..."
        print(f"{r['name']:<{width}}  {r['kind']:<8}  {desc}")
    print(f"{len(rows)} scenes; copy one with: postarray scenes copy NAME [DEST]",
          file=sys.stderr)
    return 0


def _copy(args: argparse.Namespace) -> int:
    from validation.scenes import copy

    for path in copy(args.name, args.dest, force=args.force):
        print(f"wrote {path}")
    return 0
