"""The validation registry: every validation module registers itself here once.

A validation is a named function ``run(quick: bool) -> Outcome`` plus an optional
``plot(outcome, outdir) -> list[Figure]``. One made of named cases registers them
(``cases=``) and takes ``run(quick, cases=None)``: ``postarray validate NAME --case CASE`` runs
the checks of those cases alone. ``postarray validate NAME`` and ``postarray report``
iterate over this table, so a new validation only has to register.
"""
from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import seeds
from .check import Check

#: Modules imported to populate the registry (each calls :func:`register` at import).
VALIDATION_MODULES = [
    "validation.flow_drag",
    "validation.buckling",
    "validation.flow_crosscheck",
    "validation.equilibrium",
    "validation.relaxation",
    "validation.contact",
    "validation.transport",
    "validation.nonlocal_sbt",
    "validation.shapes",
    "validation.lattices",
]


@dataclass
class Figure:
    """A figure written by a validation's plot function."""

    path: Path
    caption: str


@dataclass
class Outcome:
    """What a validation returns: its checks and any data its plots need."""

    checks: list[Check]
    data: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_json(self) -> dict[str, Any]:
        return {"checks": [c.to_json() for c in self.checks]}


@dataclass(frozen=True)
class Validation:
    """A registered validation module."""

    name: str
    title: str
    run: Callable[[bool], Outcome]
    plot: Callable[[Outcome, Path], list[Figure]] | None = None
    #: One paragraph for the report: what is compared with what.
    description: str = ""
    #: Named cases that can run alone (``run(quick, cases=...)``); empty if none.
    cases: tuple[str, ...] = ()
    #: Rough quick-mode wall time (s, 2 cores, warm kernel cache): the report starts the
    #: longest first when it runs validations side by side (:func:`validation.report.build_report`).
    quick_s: float = 0.0


_REGISTRY: dict[str, Validation] = {}


def register(name: str, title: str, description: str = "",
             plot: Callable[[Outcome, Path], list[Figure]] | None = None,
             cases: tuple[str, ...] = (), quick_s: float = 0.0):
    """Decorator registering ``run(quick) -> Outcome`` under ``name`` (``run(quick, cases)``
    when ``cases`` are given); ``quick_s``: its rough quick-mode wall time (scheduling only)."""

    def deco(run: Callable[[bool], Outcome]) -> Callable[[bool], Outcome]:
        if name in _REGISTRY:
            raise ValueError(f"validation {name!r} registered twice")
        _REGISTRY[name] = Validation(name, title, run, plot, description, tuple(cases), quick_s)
        return run

    return deco


def validations() -> dict[str, Validation]:
    """All validations, importing the validation modules on first use."""
    for mod in VALIDATION_MODULES:
        importlib.import_module(mod)
    return dict(_REGISTRY)


def run_validation(name: str, quick: bool, cases: list[str] | None = None,
                   seed_offset: int = 0) -> Outcome:
    """Run one validation (only ``cases`` of it, when given) and time it; ``seed_offset``: on
    random streams independent of every other offset's (:mod:`validation.seeds`)."""
    table = validations()
    if name not in table:
        raise KeyError(f"unknown validation {name!r}; known: {', '.join(sorted(table))}")
    val = table[name]
    with seeds.seed_offset(seed_offset):
        return _timed(val, quick, cases)


def _timed(val: Validation, quick: bool, cases: list[str] | None) -> Outcome:
    name = val.name
    t0 = time.perf_counter()
    if cases:
        bad = [c for c in cases if c not in val.cases]
        if bad:
            allowed = ", ".join(val.cases) if val.cases else "none (it has no named cases)"
            raise ValueError(f"--case {', '.join(bad)}: validation {name!r} has cases {allowed}")
        out = val.run(quick, cases=list(cases))
    else:
        out = val.run(quick)
    out.wall_s = time.perf_counter() - t0
    return out
