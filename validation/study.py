"""Run a study behind the validation gate (``postarray study``, the report's lattice studies)."""
from __future__ import annotations

import json
import time
from pathlib import Path


def run_study(study, out: Path, quick: bool, workers: int | None = None,
              unvalidated: bool = False, progress: bool = True, runs=None) -> dict:
    """The gate, then the study; writes and returns ``out/summary.json``."""
    from flow.version import code_version

    from .check import _jsonable
    from .cli.provenance import read_stamp
    from .gate import gate_scenes, stamp_attrs

    stamp = gate_scenes(study.scenes(quick), transport=study.transport,
                        unvalidated=unvalidated)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = study.run(out, quick, workers, stamp_attrs(stamp) if stamp else None, progress,
                        runs=Path(runs) if runs else None)
    # the stamp of the data (chunks run now and earlier, combined), not of this call alone
    validation = read_stamp(out / summary["data"])[1] if summary.get("data") else None
    validation = validation or (stamp.to_json() if stamp else {
        "code_version": code_version(), "record_hash": None, "checks_passed": [],
        "bypassed": False, "required": []})
    summary = {**summary, "title": study.title, "code_version": code_version(),
               "validation": validation, "wall_s": time.perf_counter() - t0}
    (out / "summary.json").write_text(json.dumps(_jsonable(summary), indent=1) + "\n")
    return summary
