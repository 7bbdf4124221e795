"""Numba's on-disk cache in a directory keyed by the code version.

``cache=True`` kernels are keyed by their own source file and signature only, so after an edit
of a function they call (or of a package file they inline) a stale cache entry can be loaded,
or fail to load with ``ReferenceError: underlying object has vanished``. The cache therefore
lives in ``<cache root>/numba/<tag>`` (:mod:`flow.cache`), ``tag`` a hash of every Python source of the packages
that hold kernels plus the Python and numba versions: a working tree never needs a manual
clean, and checkouts of different versions never share entries. ``$NUMBA_CACHE_DIR``, when
set, is respected as it is (the user then owns its consistency). Must run before the first
``@njit(cache=True)`` decorator executes (each kernel package calls :func:`configure` first).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from .cache import cache_root
from .version import digest_files

#: Packages whose sources key the cache (every module with kernels, and what they inline).
KERNEL_PACKAGES = ("flow", "fiber", "transport")
_ROOT = Path(__file__).resolve().parent.parent
_configured: str | None = None


def code_tag() -> str:
    """Hash of the kernel packages' sources and of the Python and numba versions."""
    import numba

    files = ((str(path.relative_to(_ROOT)), path)
             for pkg in KERNEL_PACKAGES for path in sorted((_ROOT / pkg).rglob("*.py")))
    return digest_files(files, f"{sys.version_info[:3]} numba {numba.__version__}".encode())


def configure() -> str:
    """Point numba's cache at the keyed directory (once per process); returns it."""
    global _configured
    if _configured is not None:
        return _configured
    import numba

    if os.environ.get("NUMBA_CACHE_DIR"):
        _configured = os.environ["NUMBA_CACHE_DIR"]
    else:
        _configured = str(cache_root() / "numba" / code_tag())
        numba.config.CACHE_DIR = _configured
        _touch(Path(_configured))
        _prune(Path(_configured))
    return _configured


#: Other versions' cache directories untouched for this long are removed (seconds).
RETENTION_S = 14 * 86400


def _touch(current: Path) -> None:
    """Mark this version's directory as used now (reads alone do not update its mtime)."""
    try:
        current.mkdir(parents=True, exist_ok=True)
        os.utime(current)
    except OSError:
        pass


def _prune(current: Path) -> None:
    """Remove the cache directories of other code versions not used for :data:`RETENTION_S`."""
    import shutil
    import time

    try:
        others = [d for d in current.parent.iterdir() if d.is_dir() and d != current]
    except OSError:
        return
    now = time.time()
    for d in others:
        try:
            if now - d.stat().st_mtime > RETENTION_S:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:
            pass
