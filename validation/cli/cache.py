"""``postarray cache info | clear``: where flow tables and compiled kernels are kept."""
from __future__ import annotations

import argparse

from .common import add_json_output, emit_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    from flow.cache import ENV, PARTS, REBUILT

    p = sub.add_parser("cache", help=f"the cache of flow tables and compiled kernels "
                                     f"(${ENV} overrides where it is)")
    csub = p.add_subparsers(dest="cache_command", required=True, metavar="ACTION")
    info = csub.add_parser("info", help="the cache directory, and files and size per part")
    add_json_output(info)
    info.set_defaults(func=_info)
    clear = csub.add_parser("clear", help="delete the flow tables and compiled kernels "
                                          "(rebuilt on use)")
    clear.add_argument("parts", nargs="*", metavar="PART",
                       help=f"these parts ({', '.join(PARTS)}; default: {', '.join(REBUILT)}; "
                            "validation records are removed only when named)")
    clear.set_defaults(func=_clear)


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError


def _info(args: argparse.Namespace) -> int:
    from flow.cache import info

    out = info()
    if emit_json(out, args.json):
        return 0
    print(f"cache root: {out['root']} (from {out['source']}"
          f"{'' if out['exists'] else '; not created yet'})")
    for name, part in out["parts"].items():
        extra = f", {part['entries']} code versions" if name == "numba" else ""
        print(f"  {name:<10} {part['files']:>6} files  {_size(part['bytes']):>10}{extra}  "
              f"{part['path']}")
    print(f"  {'total':<10} {out['files']:>6} files  {_size(out['bytes']):>10}")
    return 0


def _clear(args: argparse.Namespace) -> int:
    from flow.cache import REBUILT, cache_root, clear

    freed = clear(tuple(args.parts) or REBUILT)
    for name, n in freed.items():
        print(f"removed {cache_root() / name} ({_size(n)})")
    return 0
