#!/usr/bin/env python3
"""Newcomer entry point: ``python3 tasks.py report`` or ``python3 tasks.py test``.

Each task first makes sure ``.venv/`` exists and holds an editable install of this repo
(re-installing only when ``pyproject.toml`` changed), so both commands are idempotent and work
on a fresh machine that has nothing but Python 3.11+.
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


def _stamp() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def ensure_env() -> None:
    """Create the virtual env and install the package in editable mode if needed."""
    if sys.version_info < (3, 11):  # noqa: UP036 -- runs under whatever python3 is
        sys.exit(f"postarray needs Python >= 3.11, this is {sys.version.split()[0]}")
    if not PY.exists():
        print(f"[tasks] creating virtual env in {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    if not STAMP.exists() or STAMP.read_text() != _stamp():
        print("[tasks] installing postarray (editable) and its dependencies", flush=True)
        subprocess.run([PY, "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
        subprocess.run([PY, "-m", "pip", "install", "-q", "-e", f"{ROOT}[dev]"], check=True)
        STAMP.write_text(_stamp())


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"report", "test", "setup"}:
        print(__doc__)
        return 2
    ensure_env()
    task, rest = argv[0], argv[1:]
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
