"""``postarray provenance FILE``: the code and the validations an output rests on."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .common import add_json_output, emit_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("provenance", help="the code version and validation record an output "
                                          "(run or sweep NetCDF, summary.json) rests on, and "
                                          "whether the current code still matches it")
    p.add_argument("file", metavar="FILE", help="a .nc run or sweep file, or a summary.json")
    add_json_output(p)
    p.set_defaults(func=_provenance)


def read_stamp(path: Path) -> tuple[str | None, dict | None]:
    """(code_version, validation stamp) of an output file; the stamp is None if it has none."""
    from flow.stamps import from_attrs

    if path.suffix == ".json":
        data = json.loads(path.read_text())
        stamp = data.get("validation")
        return data.get("code_version") or (stamp or {}).get("code_version"), stamp
    if path.suffix == ".nc":
        import h5netcdf

        with h5netcdf.File(path, "r") as f:
            attrs = dict(f.attrs)
        return attrs.get("code_version"), from_attrs(attrs)
    raise ValueError(f"FILE must be a .nc or .json output, got {str(path)!r}")


def provenance(path: Path) -> dict:
    """What :func:`read_stamp` finds, the record it names (if this cache holds it), and
    whether the running code is the code that record is for."""
    from flow.stamps import is_mixed
    from validation.gate import code_identity, code_key, snapshot

    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    version, stamp = read_stamp(path)
    mixed = bool(stamp) and is_mixed({**stamp, "record_hash": str(stamp.get("record_hash"))})
    rec = snapshot(stamp["record_hash"]) if stamp and stamp.get("record_hash") and not mixed \
        else None
    current = code_identity()
    if rec is not None:
        matches = rec["key"] == code_key(current)
    else:  # no record to compare: the version string, and only for a clean tree
        matches = (not mixed and version is not None and version == current["code_version"]
                   and not current["dirty"])
    return {"file": str(path), "code_version": version, "validation": stamp, "record": rec,
            "current_code_version": current["code_version"], "current_code_matches": matches,
            "how": ("record key (commit, sources, dependencies)" if rec is not None else
                    "made by several code versions" if mixed else
                    "version string only (the record is not in this cache)")}


def _provenance(args: argparse.Namespace) -> int:
    out = provenance(Path(args.file))
    if emit_json(out, args.json):
        return 0
    stamp, rec = out["validation"], out["record"]
    print(f"{out['file']}\n  code version: {out['code_version']}")
    if stamp is None:
        print("  validation: none recorded (written without the validation gate)")
    else:
        print(f"  validation record: {stamp['record_hash']}"
              f"{'  BYPASSED (--unvalidated)' if stamp['bypassed'] else ''}")
        print(f"  rests on: {', '.join(stamp.get('required') or []) or '-'}; passed: "
              f"{', '.join(stamp['checks_passed']) or 'none'}")
    if rec is not None:
        code = rec["code"]
        print(f"  record: commit {code['commit']}, dirty {code['dirty']}, sources "
              f"{code['source_hash']}, " + ", ".join(f"{k} {v}" for k, v in
                                                      code["versions"].items()))
        for name, modes in sorted(rec["validations"].items()):
            for mode, e in sorted(modes.items()):
                print(f"    {name:<16} {mode:<5} {'passed' if e['passed'] else 'FAILED':<6} "
                      f"{e['n_checks']:>3} checks  {e['created']}  checks hash "
                      f"{e['summary_hash']}")
    elif stamp is not None:
        print("  record: not in this cache (written on another machine, or cleared)")
    print(f"  current code: {out['current_code_version']} -> "
          f"{'matches' if out['current_code_matches'] else 'DIFFERS'} ({out['how']})")
    return 0
