"""Studies: a named piece of physics run end to end, ``postarray study NAME [--quick | --full]
--out DIR``, writing its data (NetCDF), its figures (PNG) and ``DIR/summary.json``.

A study module registers a :class:`Study` with :func:`register`: ``scenes(quick)``, the scenes it
runs (the validation gate, :mod:`validation.gate`, reads from them which validations the
study rests on), and ``run(out, quick, workers, attrs, progress, runs=None)``, which writes the
data with ``attrs`` (the validation stamp) on every NetCDF file and returns the summary
(JSON-ready); its simulations go under ``runs`` (default ``out/runs``), where studies that share
a sweep share its runs.
The command adds ``code_version`` and ``validation`` to the summary and writes it. A new study
only has to register (and be listed in :data:`STUDY_MODULES`).
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: Modules imported to populate the registry.
STUDY_MODULES = ["transport.studies.tracer_dispersion", "transport.studies.figures",
                 "transport.studies.sorting", "transport.studies.hydrodynamics",
                 "transport.studies.shapes"]


@dataclass(frozen=True)
class Study:
    name: str
    title: str
    description: str
    #: The scenes the study runs (quick or full): the gate reads its requirements from them.
    scenes: Callable[[bool], list]
    #: ``run(out, quick, workers, attrs, progress, runs=None) -> summary``.
    run: Callable[..., dict[str, Any]]
    #: Does the study measure transport (then it also rests on the transport validation)?
    transport: bool = True


_REGISTRY: dict[str, Study] = {}


def register(study: Study) -> Study:
    if study.name in _REGISTRY:
        raise ValueError(f"study {study.name!r} registered twice")
    _REGISTRY[study.name] = study
    return study


def studies() -> dict[str, Study]:
    """Every registered study, importing the study modules on first use."""
    for mod in STUDY_MODULES:
        importlib.import_module(mod)
    return dict(_REGISTRY)


def get(name: str) -> Study:
    table = studies()
    if name not in table:
        raise ValueError(f"no study {name!r}; the studies are: {', '.join(sorted(table))}")
    return table[name]


__all__ = ["STUDY_MODULES", "Study", "get", "register", "studies"]
