"""The validation registry: every validation module registers itself here once.

A validation is a named function ``run(quick: bool) -> Outcome`` plus an optional
``plot(outcome, outdir) -> list[Figure]``. ``postarray validate NAME`` and ``postarray report``
iterate over this table, so a new validation only has to register.
"""
from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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


_REGISTRY: dict[str, Validation] = {}


def register(name: str, title: str, description: str = "",
             plot: Callable[[Outcome, Path], list[Figure]] | None = None):
    """Decorator registering ``run(quick) -> Outcome`` under ``name``."""

    def deco(run: Callable[[bool], Outcome]) -> Callable[[bool], Outcome]:
        if name in _REGISTRY:
            raise ValueError(f"validation {name!r} registered twice")
        _REGISTRY[name] = Validation(name, title, run, plot, description)
        return run

    return deco


def validations() -> dict[str, Validation]:
    """All validations, importing the validation modules on first use."""
    for mod in VALIDATION_MODULES:
        importlib.import_module(mod)
    return dict(_REGISTRY)


def run_validation(name: str, quick: bool) -> Outcome:
    """Run one validation and time it."""
    table = validations()
    if name not in table:
        raise KeyError(f"unknown validation {name!r}; known: {', '.join(sorted(table))}")
    t0 = time.perf_counter()
    out = table[name].run(quick)
    out.wall_s = time.perf_counter() - t0
    return out
