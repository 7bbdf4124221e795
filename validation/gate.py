"""Validation first, enforced: a record of which validations passed for this code version, and
the gate that lattice runs, sweeps and studies go through.

**The code version** (:func:`code_identity`): the version string (:mod:`flow.version`: package
version, git commit, and ``.dYYYYMMDD`` for a tree with uncommitted changes), the commit and a
dirty flag parsed from it, a hash of every source file of the packages (so two different sets of
uncommitted edits are two versions), and the Python, numpy, scipy, numba and scikit-fem
versions. Its hash, without the version string's date, is the record's key (:func:`code_key`).

**The record** (``<cache>/validation/<key>/``, :mod:`flow.cache`; one file per validation and
mode, ``code.json`` the identity): per validation and mode
(quick, full), whether it passed, its number of checks, the failing checks (name, value,
reference, tolerance), the hash of its checks' JSON and when it ran. ``postarray validate`` and
``postarray report`` write it. Every time an output is stamped, the record as it stands is also
kept as ``<cache>/validation/snapshots/<record_hash>.json``, so ``postarray provenance`` can show
what an output rested on after the record has grown.

**The gate** (:func:`ensure`): an output names the validations it rests on
(:func:`required_for`: the flow table and its cross-check for a lattice flow, the filament
equilibrium for filaments, contact when filaments meet obstacles, transport for tracers and
transport studies). A missing one is run in quick mode first; a failed one stops the command
with the failing check's name, value and tolerance, unless ``unvalidated`` (``--unvalidated``),
which runs nothing and stamps ``bypassed`` (if any of them had not passed). The stamp, ``{"code_version", "record_hash",
"checks_passed", "bypassed"}``, goes into ``summary.json`` as ``"validation"`` and into NetCDF
files as the attributes ``validation.code_version`` ... (:func:`stamp_attrs`).
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: Validations a lattice scene rests on, by what the scene contains.
FLOW_TABLE = "flow-crosscheck"
FILAMENT = "equilibrium"
CONTACT = "contact"
TRANSPORT = "transport"
NONLOCAL = "nonlocal"
SHAPES = "shapes"
LATTICES = "lattices"
#: Packages whose sources make up the code version (and the shipped scenes).
SOURCE_PACKAGES = ("flow", "fiber", "transport", "validation", "studies")
#: Dependencies whose versions are part of the code version.
DEPENDENCIES = ("numpy", "scipy", "numba", "scikit-fem")


class GateError(RuntimeError):
    """A validation the command rests on failed (the message names the failing checks)."""


def _sources() -> Iterable[tuple[str, Path]]:
    """(name, path) of every source file and shipped scene, named as in a checkout (so a wheel
    and the checkout it was built from hash alike)."""
    here = Path(__file__).resolve().parent  # validation/
    shipped = here / "studies" if (here / "studies").is_dir() else here.parent / "studies"
    for pkg in SOURCE_PACKAGES[:-1]:
        root = here.parent / pkg
        for p in sorted(root.rglob("*.py")):
            if shipped not in p.parents and "__pycache__" not in p.parts:
                yield f"{pkg}/{p.relative_to(root).as_posix()}", p
    for p in sorted(shipped.rglob("*")):
        if p.suffix in (".py", ".toml") and "__pycache__" not in p.parts:
            yield f"studies/{p.relative_to(shipped).as_posix()}", p


@functools.cache
def source_hash() -> str:
    """SHA-256 (16 hex digits) of every source file of the packages and the shipped scenes."""
    from flow.version import digest_files

    return digest_files(_sources())


@functools.cache
def code_identity() -> dict[str, Any]:
    """What identifies the running code (see the module docstring); JSON-ready."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    from flow.version import code_version

    v = code_version()
    commit = re.search(r"\+g([0-9a-f]+)", v)
    versions = {"python": platform.python_version()}
    for dep in DEPENDENCIES:
        try:
            versions[dep] = version(dep)
        except PackageNotFoundError:
            versions[dep] = None
    return {"code_version": v, "commit": commit.group(1) if commit else None,
            "dirty": bool(re.search(r"\.d\d{8}", v)), "source_hash": source_hash(),
            "versions": versions}


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def code_key(identity: dict[str, Any] | None = None) -> str:
    """The record's key: the hash of :func:`code_identity` without the version string (whose
    ``.dYYYYMMDD`` would make the same uncommitted tree another version the next day; the
    commit, the dirty flag and the source hash identify the code)."""
    ident = identity or code_identity()
    return _digest({k: v for k, v in ident.items() if k != "code_version"})


def record_dir() -> Path:
    from flow.cache import cache_root

    return cache_root() / "validation"


def _write_json(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")
    tmp.replace(path)


def load_record() -> dict[str, Any]:
    """This code version's record (empty if nothing was recorded yet): ``{"key", "code",
    "validations": {name: {mode: entry}}}``, read from ``<record dir>/<key>/``, one file per
    validation and mode (so processes recording at once never lose each other's entries)."""
    key = code_key()
    rec: dict[str, Any] = {"key": key, "code": code_identity(), "validations": {}}
    folder = record_dir() / key
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        name, _, mode = path.stem.rpartition(".")
        if mode in ("quick", "full"):
            rec["validations"].setdefault(name, {})[mode] = json.loads(path.read_text())
    return rec


def record_hash(record: dict[str, Any]) -> str:
    return _digest(record)


@dataclass(frozen=True)
class Entry:
    """One validation's outcome in one mode."""

    passed: bool
    n_checks: int
    failed: list[dict[str, Any]]
    summary_hash: str
    created: str
    wall_s: float

    @property
    def reason(self) -> str:
        """The failing checks (name, value, reference, tolerance), or the error it raised."""
        def one(c: dict[str, Any]) -> str:
            if "error" in c:
                return f"{c['name']}: {c['error']}"
            if isinstance(c.get("value"), float | int):
                return (f"{c['name']} = {c['value']:.6g} (reference {c['reference']:.6g}, "
                        f"rel_error {c['rel_error']:.3g}, tolerance {c['tolerance']:.3g})")
            return f"{c['name']} = {c.get('value')!r}"

        return "; ".join(one(c) for c in self.failed)


def record(name: str, quick: bool, checks: list[dict[str, Any]], wall_s: float,
           error: str | None = None) -> Entry:
    """Write validation ``name``'s outcome (its checks' JSON) into this code version's record."""
    failed = [{k: c.get(k) for k in ("name", "value", "reference", "rel_error", "tolerance")}
              for c in checks if not c["passed"]]
    if error is not None:
        failed.append({"name": f"{name} raised", "error": error.strip().splitlines()[-1]})
    from .check import _jsonable

    entry = Entry(error is None and not failed, len(checks), _jsonable(failed),
                  _digest(_jsonable(checks)), time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                  float(wall_s))
    folder = record_dir() / code_key()
    if not (folder / "code.json").exists():
        _write_json(folder / "code.json", code_identity())
    _write_json(folder / f"{name}.{'quick' if quick else 'full'}.json", asdict(entry))
    return entry


def split(name: str) -> tuple[str, str | None]:
    """``"shapes[ellipse]"`` -> ``("shapes", "ellipse")``: a requirement on one named case of a
    validation (the case its quick run leaves out); ``"transport"`` -> ``("transport", None)``."""
    base, _, case = name.partition("[")
    return base, (case.rstrip("]") or None) if case else None


def entry_for(rec: dict[str, Any], name: str) -> Entry | None:
    """The outcome the gate uses: the full run if there is one, else the quick one. For one
    case of a validation (``name[case]``) the whole validation's full run stands in for it,
    else the case's own quick run."""
    base, case = split(name)
    if case is not None:
        full = rec["validations"].get(base, {}).get("full")
        raw = full or rec["validations"].get(name, {}).get("quick")
        return Entry(**raw) if raw else None
    modes = rec["validations"].get(name, {})
    raw = modes.get("full") or modes.get("quick")
    return Entry(**raw) if raw else None


def required_for(scene, transport: bool = False) -> list[str]:
    """The validations an output made from ``scene`` rests on: the flow table's cross-check
    for a lattice flow; for filaments among pillars (a lattice flow's own, or ``[obstacles]``
    in any flow) the equilibrium and contact validations; transport for tracers and for
    ``transport`` outputs (sweeps, studies); the non-local operator's for a filament with
    ``hydrodynamics = "nonlocal"``; the shapes validation for a lattice flow among pillars
    other than circles (their FEM flow tables); the lattices validation for a rectangular cell
    (``spacing_y`` set, filaments or tracers). Where the quick validation does not run the
    scene's code path, the requirement names the case that does: ``shapes[<case>]`` for a
    pillar shape quick ``shapes`` leaves out (:func:`validation.shapes.case_for`),
    ``nonlocal[pillars]`` for the non-local step among pillars. Otherwise empty for a scene without pillars
    (free filaments in shear or extension: the gate is for lattice and obstacle scenes)."""
    from fiber.tracer import TracerScene

    lattice = scene.flow.kind == "lattice"
    ob = scene.obstacles
    rectangular = [LATTICES] if ob is not None and ob.spacing_y else []
    if isinstance(scene, TracerScene):
        return ([FLOW_TABLE, TRANSPORT] if lattice else []) + rectangular
    contact = scene.obstacles is not None and scene.obstacles.rule != "none"
    names = ([FLOW_TABLE] if lattice else []) + ([FILAMENT] if lattice or contact else [])
    names += [CONTACT] if contact else []
    if lattice and ob is not None and ob.shape != "circle":
        names += [SHAPES] + _shape_case(ob.obstacle)
    names += rectangular
    names += [TRANSPORT] if transport and names else []
    if getattr(scene.filament, "hydrodynamics", "local") == "nonlocal":
        names.append(NONLOCAL)
        names += [f"{NONLOCAL}[pillars]"] if contact else []
    return names


def _shape_case(obstacle) -> list[str]:
    """The shapes validation's case that runs this pillar's code path, where its quick run
    does not (``[]`` where it does)."""
    from .shapes import QUICK_CASES, case_for

    case = case_for(obstacle)
    return [] if case is None or case in QUICK_CASES else [f"{SHAPES}[{case}]"]


@dataclass(frozen=True)
class Stamp:
    """What an output records of the validations it rests on."""

    code_version: str
    record_hash: str
    checks_passed: tuple[str, ...]
    bypassed: bool
    #: The validations the output rests on (passed or not).
    required: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"code_version": self.code_version, "record_hash": self.record_hash,
                "checks_passed": list(self.checks_passed), "bypassed": self.bypassed,
                "required": list(self.required)}


def ensure(names: Iterable[str], unvalidated: bool = False,
           progress: Callable[[str], None] = print) -> Stamp:
    """Make sure validations ``names`` passed for this code version; the stamp for an output.

    A missing one is run in quick mode first (``progress`` says so); a failed one raises
    :class:`GateError` naming its failing checks. ``unvalidated`` runs nothing and stamps
    ``bypassed`` when any of ``names`` had not passed (what had passed is still listed).
    """
    from .registry import run_validation, validations

    names = list(dict.fromkeys(names))
    known = validations()
    for name in names:
        base, case = split(name)
        if base not in known or (case is not None and case not in known[base].cases):
            raise ValueError(f"unknown validation {name!r}; known: {', '.join(known)}")
    rec = load_record()
    if not unvalidated:
        for i, name in enumerate(names, 1):
            if entry_for(rec, name) is not None:
                continue
            progress(f"[validation gate {i}/{len(names)}] {name} has not run for this code "
                     f"version ({rec['code']['code_version']}): running it in quick mode")
            t0 = time.perf_counter()
            base, case = split(name)
            try:
                out = run_validation(base, quick=True, cases=[case] if case else None)
                entry = record(name, True, [c.to_json() for c in out.checks], out.wall_s)
            except Exception as exc:  # noqa: BLE001 -- recorded as failed, then refused below
                entry = record(name, True, [], time.perf_counter() - t0, error=repr(exc))
            progress(f"    {name}: {'passed' if entry.passed else 'FAILED'} in "
                     f"{entry.wall_s:.0f} s")
            rec = load_record()
        failed = [(n, e) for n in names if not (e := entry_for(rec, n)).passed]
        if failed:
            lines = "\n".join(f"  {n}: {e.reason}" for n, e in failed)
            again = " ".join(f"postarray validate {_command(n)} --quick;" for n, _ in failed)
            raise GateError(f"validation failed for this code version, so this output would "
                            f"rest on unvalidated code:\n{lines}\n(after a fix, or if the "
                            f"failure was the machine's, record it again: {again} or pass "
                            "--unvalidated to run anyway; the output is then stamped bypassed)")
    passed = tuple(n for n in names if (e := entry_for(rec, n)) is not None and e.passed)
    # bypassed: the gate was skipped and something it would have checked had not passed
    stamp = Stamp(rec["code"]["code_version"], record_hash(rec), passed,
                  bool(unvalidated) and passed != tuple(names), tuple(names))
    _write_json(record_dir() / "snapshots" / f"{stamp.record_hash}.json", rec)
    return stamp


def _command(name: str) -> str:
    base, case = split(name)
    return base if case is None else f"{base} --case {case}"


def required_for_scenes(scenes: Iterable, transport: bool = False) -> list[str]:
    """The validations ``scenes`` rest on (:func:`required_for`), in order, each once."""
    return list(dict.fromkeys(n for sc in scenes for n in required_for(sc, transport)))


def gate_scenes(scenes: Iterable, transport: bool = False, unvalidated: bool = False,
                progress: Callable[[str], None] = print) -> Stamp | None:
    """:func:`ensure` for the validations ``scenes`` rest on (:func:`required_for_scenes`);
    None if they rest on none."""
    names = required_for_scenes(scenes, transport)
    return ensure(names, unvalidated, progress) if names else None


def stamp_attrs(stamp: Stamp) -> dict[str, Any]:
    """The stamp as NetCDF attributes ``validation.<field>`` (:mod:`flow.stamps`)."""
    from flow import stamps

    return stamps.to_attrs(stamp.to_json())


def snapshot(record_hash_: str) -> dict[str, Any] | None:
    """The record an output was stamped with, if this cache still holds it."""
    path = record_dir() / "snapshots" / f"{record_hash_}.json"
    return json.loads(path.read_text()) if path.exists() else None


__all__ = [
    "CONTACT",
    "FILAMENT",
    "FLOW_TABLE",
    "LATTICES",
    "TRANSPORT",
    "Entry",
    "GateError",
    "Stamp",
    "code_identity",
    "code_key",
    "ensure",
    "entry_for",
    "gate_scenes",
    "load_record",
    "record",
    "record_hash",
    "required_for",
    "required_for_scenes",
    "snapshot",
    "source_hash",
    "split",
    "stamp_attrs",
]
