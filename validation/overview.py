"""The report's overview: one row per section (validation, benchmark or study) saying whether it
holds, by how much, and at what cost.

A check's *margin* is the fraction of its tolerance it uses, so that checks of different kinds
compare: ``rel_error / tolerance``; for a bound with no tolerance (``mode`` ``upper`` or
``lower``, tolerance 0) it is ``value / bound`` (upper) or ``bound / value`` (lower) when those
are positive; otherwise 0 for an exact match and infinity for a miss. A passing check has
margin at most 1, a failing one above 1 (or infinity, or ``None`` for a non-finite value).

The rows are built from the sections' JSON records (``summary.json``'s ``sections``), so the
overview of a report written earlier can be rebuilt from its summary alone.
"""
from __future__ import annotations

import math
import re
from typing import Any

#: Keys of an overview row, in order (``summary.json``'s ``overview``).
OVERVIEW_KEYS = ("name", "title", "kind", "passed", "checks", "failed", "worst_check",
                 "worst_margin", "wall_s", "reason", "anchor")

_KIND_ORDER = {"validation": 0, "benchmark": 1, "study": 2}


def check_margin(check: dict[str, Any]) -> float | None:
    """The fraction of its tolerance a check uses (module docstring); ``None`` when its value
    is not finite."""
    value, ref = check.get("value"), check.get("reference")
    err, tol = check.get("rel_error"), check.get("tolerance")
    if value is None or err is None or not math.isfinite(value):
        return None
    if tol is not None and tol > 0:
        return err / tol
    mode = (check.get("params") or {}).get("mode", "rel")
    if mode == "upper" and ref is not None and ref > 0 and value >= 0:
        return value / ref
    if mode == "lower" and ref is not None and ref > 0 and value > 0:
        return ref / value
    return 0.0 if err == 0 else math.inf


def _sort_margin(m: float | None) -> float:
    return math.inf if m is None else m


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


_EXCEPTION_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Exit|Interrupt)\b:?")


def error_reason(error: str) -> str:
    """What a traceback says went wrong, in one line: its exception's message, and for a
    multi-line message (the gate's :class:`~validation.gate.GateError`) its indented lines,
    which name the failing validations and checks, instead of its closing advice."""
    lines = [x.rstrip() for x in error.strip().splitlines() if x.strip()]
    heads = [i for i, x in enumerate(lines) if _EXCEPTION_LINE.match(x)]
    if not heads:
        return lines[-1].strip() if lines else "error"
    head, rest = lines[heads[-1]], lines[heads[-1] + 1:]
    detail = [x.strip() for x in rest if x.startswith((" ", "\t"))]
    return "; ".join(detail) if detail else head.strip()


def reason(section: dict[str, Any]) -> str:
    """One line saying why a section failed ("" when it passed): its error's last line, or its
    worst failing check with value, reference, error and tolerance."""
    if section.get("error"):
        return f"raised: {error_reason(section['error'])}"
    failed = [c for c in section.get("checks", []) if not c.get("passed")]
    if not failed:
        return ""
    c = max(failed, key=lambda c: _sort_margin(check_margin(c)))
    more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
    return (f"{c['name']}: {c['quantity']} = {_fmt(c['value'])}, reference "
            f"{_fmt(c['reference'])}; error {_fmt(c['rel_error'])} > tolerance "
            f"{_fmt(c['tolerance'])}{more}")


def overview_row(section: dict[str, Any]) -> dict[str, Any]:
    """The overview row of one section record."""
    checks = section.get("checks", [])
    worst = max(checks, key=lambda c: _sort_margin(check_margin(c)), default=None)
    passed = section.get("error") is None and all(c.get("passed") for c in checks)
    return {"name": section["name"], "title": section.get("title", section["name"]),
            "kind": section.get("kind", "validation"), "passed": passed,
            "checks": len(checks), "failed": sum(not c.get("passed") for c in checks),
            "worst_check": worst["name"] if worst else None,
            "worst_margin": check_margin(worst) if worst else None,
            "wall_s": section.get("wall_s", 0.0), "reason": "" if passed else reason(section),
            "anchor": f"#{section['name']}"}


def overview(sections: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The overview rows: failures first, then validations, benchmarks and studies, each in
    report order."""
    rows = [overview_row(s) for s in sections]
    order = {r["name"]: i for i, r in enumerate(rows)}
    return sorted(rows, key=lambda r: (r["passed"], _KIND_ORDER.get(r["kind"], 3),
                                       order[r["name"]]))
