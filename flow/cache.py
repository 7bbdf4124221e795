"""Where postarray caches what it computes once: flow tables and numba's compiled kernels.

The cache root is ``$POSTARRAY_CACHE`` when set, else the user's cache directory
(``platformdirs.user_cache_dir("postarray")``: ``~/.cache/postarray`` on Linux, honouring
``$XDG_CACHE_HOME``; ``~/Library/Caches/postarray`` on macOS; ``%LOCALAPPDATA%\\postarray\\Cache``
on Windows). Never inside the installed package, which may be read-only and is shared by every
user of an environment. Under the root:

- ``tables/``: flow tables, one ``.npz`` per geometry and grid (:mod:`flow.table_store`);
- ``numba/<tag>/``: numba's on-disk cache, one directory per code version
  (:mod:`flow._numba_cache`);
- ``validation/``: the validation records, one per code version, and the snapshots outputs
  were stamped with (:mod:`validation.gate`).

Tables and kernels can be deleted at any time (``postarray cache clear``): they are rebuilt
on use. The validation records are not rebuilt (a deleted snapshot leaves the outputs stamped
with it without their record): ``postarray cache clear validation`` removes them, on request only.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

#: The environment variable that overrides the cache root.
ENV = "POSTARRAY_CACHE"
#: The cache's parts, as ``postarray cache clear`` names them.
PARTS = ("tables", "numba", "validation")
#: What ``postarray cache clear`` removes when no part is named: what is rebuilt on use.
REBUILT = ("tables", "numba")


def cache_root() -> Path:
    """``$POSTARRAY_CACHE`` or the user's cache directory for postarray (not created here)."""
    env = os.environ.get(ENV)
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("postarray", appauthor=False))


def root_source() -> str:
    """Where :func:`cache_root` came from: ``$POSTARRAY_CACHE`` or ``platformdirs``."""
    return f"${ENV}" if os.environ.get(ENV) else "platformdirs.user_cache_dir"


@dataclass(frozen=True)
class PartUsage:
    """Files and bytes under one part of the cache."""

    name: str
    path: Path
    files: int
    bytes: int
    #: Subdirectories directly under the part (numba: one per code version).
    entries: int


def _usage(name: str, path: Path) -> PartUsage:
    files = size = 0
    if path.is_dir():
        for p in path.rglob("*"):
            if p.is_file():
                files += 1
                size += p.stat().st_size
        entries = sum(1 for p in path.iterdir())
    else:
        entries = 0
    return PartUsage(name, path, files, size, entries)


def info() -> dict:
    """The cache root, where it came from, and the usage of each part (JSON-ready)."""
    root = cache_root()
    parts = [_usage(name, root / name) for name in PARTS]
    return {"root": str(root), "source": root_source(), "exists": root.is_dir(),
            "parts": {p.name: {"path": str(p.path), "files": p.files, "bytes": p.bytes,
                               "entries": p.entries} for p in parts},
            "bytes": sum(p.bytes for p in parts), "files": sum(p.files for p in parts)}


def clear(parts: tuple[str, ...] = REBUILT) -> dict[str, int]:
    """Delete the given parts of the cache; returns the bytes freed per part.

    Only the named parts under the root are removed, never the root itself (it may be a
    directory the user pointed ``$POSTARRAY_CACHE`` at).
    """
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise ValueError(f"cache PART must be one of {', '.join(PARTS)}, got {', '.join(bad)}")
    root = cache_root()
    freed = {}
    for name in parts:
        usage = _usage(name, root / name)
        if usage.path.is_dir():
            shutil.rmtree(usage.path)
        freed[name] = usage.bytes
    return freed


__all__ = ["ENV", "PARTS", "REBUILT", "cache_root", "clear", "info", "root_source"]
