"""The validation stamp of an output file: its format as attributes, and how stamps combine.

A stamp (written by :mod:`validation.gate`) says which code an output was made by and which
validations it rests on: ``{"code_version", "record_hash", "checks_passed", "bypassed",
"required"}``. In a NetCDF file it is the attributes ``validation.<field>``: text, lists as
comma-separated names, ``bypassed`` as 0/1. It lives here, below every package that writes
files, because files made of parts combine their stamps: a run resumed by other code, a sweep
collected from chunks run at different times. Combining keeps what every part rests on:
``code_version`` and ``record_hash`` list every distinct value (``;``-separated), ``checks_passed``
the validations every part passed, ``required`` those any part rests on, and ``bypassed`` is set
if any part was bypassed or carries no stamp.
"""
from __future__ import annotations

from typing import Any

PREFIX = "validation."


def to_attrs(stamp: dict[str, Any]) -> dict[str, Any]:
    """A stamp (its JSON form) as NetCDF attributes."""
    return {f"{PREFIX}code_version": str(stamp["code_version"]),
            f"{PREFIX}record_hash": str(stamp["record_hash"]),
            f"{PREFIX}checks_passed": ",".join(stamp["checks_passed"]),
            f"{PREFIX}bypassed": int(bool(stamp["bypassed"])),
            f"{PREFIX}required": ",".join(stamp.get("required", ()))}


def _names(value: Any) -> list[str]:
    return [n for n in str(value).split(",") if n]


def from_attrs(attrs: dict[str, Any]) -> dict[str, Any] | None:
    """The stamp held by NetCDF attributes, or None if they hold none."""
    if f"{PREFIX}record_hash" not in attrs:
        return None
    return {"code_version": str(attrs.get(f"{PREFIX}code_version", "")),
            "record_hash": str(attrs[f"{PREFIX}record_hash"]),
            "checks_passed": _names(attrs.get(f"{PREFIX}checks_passed", "")),
            "bypassed": bool(int(attrs.get(f"{PREFIX}bypassed", 1))),
            "required": _names(attrs.get(f"{PREFIX}required", ""))}


def _distinct(values) -> str:
    out: list[str] = []
    for v in values:
        for part in str(v).split(";"):
            if part and part not in out:
                out.append(part)
    return ";".join(out)


def combine(parts: list[dict[str, Any] | None]) -> dict[str, Any] | None:
    """The stamp of an output made of ``parts`` (stamps, None for a part without one); None
    if no part has a stamp."""
    stamped = [p for p in parts if p is not None]
    if not stamped:
        return None
    passed = [n for n in stamped[0]["checks_passed"]
              if all(n in p["checks_passed"] for p in stamped)]
    required = list(dict.fromkeys(n for p in stamped for n in p.get("required", ())))
    return {"code_version": _distinct(p["code_version"] for p in stamped),
            "record_hash": _distinct(p["record_hash"] for p in stamped),
            "checks_passed": passed, "required": required,
            "bypassed": len(stamped) < len(parts) or any(p["bypassed"] for p in stamped)}


def resumed(old_attrs: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """The stamp attributes of a file started under ``old_attrs`` and continued under the
    stamp attributes ``new`` (an unstamped start counts as bypassed)."""
    stamp = combine([from_attrs(old_attrs), from_attrs(new)])
    return to_attrs(stamp) if stamp is not None else {}


def is_mixed(stamp: dict[str, Any]) -> bool:
    """Was the output made by more than one code version or record?"""
    return ";" in stamp["record_hash"] or ";" in stamp["code_version"]


__all__ = ["PREFIX", "combine", "from_attrs", "is_mixed", "resumed", "to_attrs"]
