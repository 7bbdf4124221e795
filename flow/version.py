"""The code version: one string, written into every output file (run NetCDF, flow table, sweep
manifest and dataset, report summary) and printed by ``postarray --version``.

Its single source is git through setuptools-scm (``[tool.setuptools_scm]`` in pyproject.toml):
``0.1.devN+gHASH`` (``.dYYYYMMDD`` appended for a tree with uncommitted changes), the same string
the wheel built from that tree carries as its version. In a source checkout with git and
setuptools-scm (the ``dev`` extra, which ``tasks.py`` installs) it is computed live, so an
editable install does not report the version it was installed at; otherwise (an installed
wheel; a checkout without git or without setuptools-scm) it is the installed metadata, i.e.
the version at install time; code neither in git nor installed reports ``0.0`` (the
``fallback_version`` of pyproject.toml).
"""
from __future__ import annotations

import functools
import hashlib
import shutil
from collections.abc import Iterable
from pathlib import Path

#: The ``fallback_version`` of pyproject.toml, for code that is neither in git nor installed.
FALLBACK = "0.0"
_ROOT = Path(__file__).resolve().parent.parent


def source_checkout() -> Path | None:
    """The repository root when this code runs from a git checkout of the project, else None."""
    if (_ROOT / "pyproject.toml").is_file() and (_ROOT / ".git").exists():
        return _ROOT
    return None


def digest_files(files: Iterable[tuple[str, Path]], seed: bytes = b"") -> str:
    """SHA-256 (16 hex digits) of ``seed`` and of each file's name and bytes, in order: the
    hash of a set of sources that keys a cache or a record."""
    h = hashlib.sha256(seed)
    for name, path in files:
        h.update(name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@functools.cache
def code_version() -> str:
    """The version of the running code (see the module docstring); computed once per process."""
    root = source_checkout()
    if root is not None and shutil.which("git"):  # without git, scm would read stale PKG-INFO
        try:
            from setuptools_scm import get_version
        except ImportError:
            pass
        else:
            try:
                return get_version(root=str(root))
            except (LookupError, OSError):  # git unusable here: the installed metadata
                pass
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("postarray")
    except PackageNotFoundError:
        return FALLBACK


__all__ = ["FALLBACK", "code_version", "digest_files", "source_checkout"]
