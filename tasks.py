#!/usr/bin/env python3
"""Newcomer entry point: ``python3 tasks.py report`` or ``python3 tasks.py test``.

Each task first makes sure ``.venv/`` exists and holds an editable install of this repo with the
extras it needs (the report: ``report``; the tests: ``dev``), re-installing only when
``pyproject.toml`` changed or an extra is missing, so both commands are idempotent and work on a
fresh machine that has nothing but Python 3.11+.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
STAMP = VENV / ".postarray-install-stamp"


#: The extras each task needs: the report only setuptools-scm (a checkout's live version,
#: flow/version.py); the tests the whole source-checkout set (pyproject.toml's ``dev``).
EXTRAS = {"report": "report", "test": "dev", "setup": "dev"}
#: What each extra holds of the others (``dev`` includes ``report``).
COVERS = {"report": {"report"}, "dev": {"dev", "report"}}
#: pip from which an editable install of a pyproject-only package works (PEP 660).
PIP_EDITABLE = (21, 3)


def _hash() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def _installed() -> set[str]:
    """Extras installed for this pyproject.toml (an older stamp, the bare hash: ``dev``)."""
    if not STAMP.exists():
        return set()
    text = STAMP.read_text().strip()
    digest, _, extras = text.partition(" ")
    if digest != _hash():
        return set()
    return set(extras.split(",")) if extras else set(COVERS["dev"])


def _pip_version() -> tuple[int, ...]:
    out = subprocess.run([PY, "-m", "pip", "--version"], capture_output=True, text=True,
                         check=True).stdout.split()[1]
    return tuple(int(p) for p in out.split(".")[:2] if p.isdigit())


def ensure_env(task: str = "test") -> None:
    """Create the virtual env and install the package (editable) with the extras ``task``
    needs, if not yet installed for this ``pyproject.toml``."""
    if sys.version_info < (3, 11):  # noqa: UP036 -- runs under whatever python3 is
        sys.exit(f"postarray needs Python >= 3.11, this is {sys.version.split()[0]}")
    if not PY.exists():
        print(f"[tasks] creating virtual env in {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    extra, have = EXTRAS[task], _installed()
    if extra not in have:
        print(f"[tasks] installing postarray (editable) and its dependencies [{extra}]",
              flush=True)
        if _pip_version() < PIP_EDITABLE:
            subprocess.run([PY, "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
        subprocess.run([PY, "-m", "pip", "install", "-q", "-e", f"{ROOT}[{extra}]"], check=True)
        have |= COVERS[extra]
        STAMP.write_text(f"{_hash()} {','.join(sorted(have))}")


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"report", "test", "setup"}:
        print(__doc__)
        return 2
    task, rest = argv[0], argv[1:]
    ensure_env(task)
    os.chdir(ROOT)
    if task == "setup":
        return 0
    if task == "report":
        cmd = [str(PY), "-m", "validation.cli", "report", "--quick", "--out", "report", *rest]
    else:
        # one pytest worker per core (pytest-xdist; the longest tests are handed out first,
        # tests/conftest.py); ``-n 0`` among the arguments runs them in this process
        workers = [] if any(a.startswith(("-n", "--numprocesses", "no:xdist")) for a in rest) \
            else ["-n", "auto"]
        cmd = [str(PY), "-m", "pytest", "-m", "not slow", "-q", *workers, *rest]
    return subprocess.call(cmd)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
