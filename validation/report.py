"""The validation report: every registered validation, then the benchmarks, then the lattice
studies, as HTML + JSON.

``report/index.html`` has one section per validation (its description, table of checks with
pass/fail and wall times, and figures), one per benchmark and one per lattice study
(:data:`REPORT_STUDIES`, run behind the validation gate with the report's speed, their runs kept
in ``report/lattice-runs`` so that a second report reuses them); ``report/summary.json`` holds the
same checks in the schema of :mod:`validation.check` (a study's section has no checks: it
passes when it ran). A validation or study that raises is reported as an error and the report
goes on.
"""
from __future__ import annotations

import html
import json
import logging
import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flow.version import code_version

from . import calibration
from .check import _jsonable, compare
from .error_model import MDE_TARGET, family, is_statistical
from .overview import overview
from .registry import Figure, Outcome, run_validation, validations

log = logging.getLogger(__name__)


@dataclass
class Section:
    name: str
    title: str
    description: str
    checks: list[dict[str, Any]] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    table: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0
    error: str | None = None
    #: ``validation``, ``benchmark`` or ``study``.
    kind: str = "validation"

    @property
    def passed(self) -> bool:
        return self.error is None and all(c["passed"] for c in self.checks)


def run_section(name: str, quick: bool, outdir: Path) -> Section:
    val = validations()[name]
    sec = Section(name, val.title, val.description)
    t0 = time.perf_counter()
    val_error = None
    try:
        out: Outcome = run_validation(name, quick)
        sec.checks = [c.to_json() for c in out.checks]
        sec.table = out.data.get("report_table", [])
        if val.plot is not None:
            sec.figures = val.plot(out, outdir)
    except Exception:  # noqa: BLE001 -- a broken validation is reported, not fatal
        sec.error = traceback.format_exc()
        val_error = None if sec.checks else sec.error
        log.error("validation %s raised:\n%s", name, sec.error)
    sec.wall_s = time.perf_counter() - t0
    from .gate import record

    # the validation's outcome: a figure that fails to draw is the report's error, not its own
    record(name, quick, sec.checks, sec.wall_s, error=val_error)
    return sec


def run_benchmark(name: str, quick: bool, outdir: Path) -> Section:
    """Run benchmark ``name`` (:mod:`validation.benchmarks`) in this process, so the kernels the
    validations compiled are reused. numba's thread count is restored after it; a failure (an exception or a non-zero exit) is reported in the section."""
    import contextlib
    import io

    import numba

    from .benchmarks import run

    bdir = outdir / name
    bdir.mkdir(parents=True, exist_ok=True)
    sec = Section(name, name, "", kind="benchmark")
    t0 = time.perf_counter()
    threads = numba.get_num_threads()
    err = io.StringIO()
    res = None
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            res = run(name, bdir, quick)
    except SystemExit as exc:
        if exc.code not in (0, None):
            sec.error = f"benchmark {name} exited {exc.code}\n{err.getvalue()[-4000:]}"
    except Exception:  # noqa: BLE001 -- a broken benchmark is reported, not fatal
        sec.error = f"benchmark {name} raised\n{traceback.format_exc()[-4000:]}"
    finally:
        numba.set_num_threads(threads)
    sec.wall_s = time.perf_counter() - t0
    if res is None:
        sec.error = sec.error or f"benchmark {name} wrote no result"
        return sec
    sec.title, sec.description = res["title"], res.get("description", "")
    sec.table = res.get("table", [])
    sec.figures = res["figures"]
    return sec


#: The lattice studies of the report, in order: the numerical uncertainty first, so that the
#: figures' captions can say whether a numerical error exceeds the statistical one.
REPORT_STUDIES = ("uncertainty", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9a", "fig9b")
#: Studies the full report adds, and a quick one runs only when named (``--only``): the
#: sorting studies and the non-local one, whose quick runs (2, 3 and about 6 min on 2 cores,
#: 4 and 6 min for the first two in the report's one process) the quick report's 10 minutes do
#: not hold.
FULL_STUDIES = REPORT_STUDIES + ("fig10", "bandpass", "fig11", "shapes")
#: The report's runs of the lattice studies, under its output folder.
STUDY_RUNS = "lattice-runs"


def select(only: list[str] | None, benchmarks: bool, studies: bool = True, quick: bool = True
           ) -> tuple[list[str], list[str], list[str]]:
    """The validations, benchmarks and lattice studies a report runs: every one (benchmarks
    and studies unless ``benchmarks`` / ``studies`` is false; the studies
    :data:`REPORT_STUDIES`, or :data:`FULL_STUDIES` when not ``quick``), or those named in
    ``only`` (any of :data:`FULL_STUDIES`)."""
    from .benchmarks import BENCHMARKS

    known = list(validations())
    if not only:
        return (known, list(BENCHMARKS) if benchmarks else [],
                list(REPORT_STUDIES if quick else FULL_STUDIES) if studies else [])
    bad = [n for n in only if n not in known and n not in BENCHMARKS and n not in FULL_STUDIES]
    if bad:
        raise ValueError(f"--only {', '.join(bad)}: not a validation ({', '.join(known)}), "
                         f"a benchmark ({', '.join(BENCHMARKS)}) or a study "
                         f"({', '.join(FULL_STUDIES)})")
    chosen = ([n for n in known if n in only],
              [n for n in BENCHMARKS if n in only] if benchmarks else [],
              [n for n in FULL_STUDIES if n in only] if studies else [])
    if not any(chosen):
        raise ValueError(f"--only {', '.join(only)} with --no-benchmarks/--no-studies selects "
                         "nothing")
    return chosen


def run_study_section(name: str, quick: bool, outdir: Path) -> Section:
    """Run lattice study ``name`` (:mod:`transport.studies`) behind the gate into
    ``outdir/NAME``, its runs under ``outdir/lattice-runs``; its points as the table."""
    from transport.studies import get

    from .registry import Figure
    from .study import run_study

    study = get(name)
    sec = Section(name, study.title, study.description + (
        "" if name == "uncertainty" else " Table: one row per point; mode columns: the fraction "
        "of encounters by count (by time)."), kind="study")
    t0 = time.perf_counter()
    try:
        summary = run_study(study, outdir / name, quick, workers=0, progress=False,
                            runs=outdir / STUDY_RUNS)
        sec.table = summary.get("table") or [_point_row(p) for p in summary.get("points", [])]
        sec.checks = study_checks(name, summary)
        captions = summary.get("captions", {})
        sec.figures = [Figure(outdir / name / f, captions.get(f, "")) for f in summary["figures"]]
    except Exception:  # noqa: BLE001 -- a broken study is reported, not fatal
        sec.error = traceback.format_exc()
        log.error("study %s raised:\n%s", name, sec.error)
    sec.wall_s = time.perf_counter() - t0
    return sec


def study_checks(name: str, summary: dict[str, Any]) -> list[dict[str, Any]]:
    """A study passes on its own numbers, not because it ran: every point's dispersion fit
    found a window that passed its plateau and linearity tests (a fit that fell back to the
    last candidate says so in its note, and fails here)."""
    out = []
    points = summary.get("points", [])
    for k, p in points.items() if isinstance(points, dict) else enumerate(points):
        if not isinstance(p, dict) or "fit_linear" not in p:
            continue
        label = (f"Theta {p['theta']:.4g}, mu_bar {p['mu_bar']:g}, lambda/a {p['spacing']:g}, "
                 f"L/a {p['L_over_a']:g}")
        tag = k if isinstance(k, str) else f"point{k}"
        out.append(compare(f"{name}.{tag}.fit_window", f"dispersion fit window passed "
                           f"its plateau and linearity tests (1/0): {label}",
                           float(bool(p["fit_linear"])), 1.0, "transport.observables: the "
                           "automatic window", 0.0, 0.0, mode="abs",
                           fit_window=p.get("fit_window"), note=p.get("fit_note", "")).to_json())
    return out


def _point_row(p: dict[str, Any]) -> dict[str, Any]:
    """One study point as a report row."""
    import math

    u = p.get("mean_velocity") or [math.nan, math.nan]
    uc = p.get("mean_velocity_ci95") or [math.nan, math.nan]
    row = {"Θ [deg]": round(math.degrees(p["theta"]), 2), "μ̄": p["mu_bar"],
           "λ/a": p["spacing"], "L/a": p["L_over_a"], "filaments": p["members"],
           "cells": round(p["cells_traversed"], 1),
           "D_max [a u_inf]": f"{p['d_max_a_uinf']:.3g} ± {p['d_max_a_uinf_ci95']:.2g}",
           "|U| [u_inf]": f"{math.hypot(*u):.3f} ± {math.hypot(*uc):.2g}"}
    for m, v in p.get("modes", {}).items():
        if m != "encounters":
            row[m] = f"{v['fraction']:.2f} ({v['time_fraction']:.2f})"
    row["encounters"] = p.get("modes", {}).get("encounters", {}).get("count")
    return row


def run_validations(names: list[str], quick: bool, outdir: Path, jobs: int = 1,
                    progress=print) -> list[Section]:
    """The validations ``names`` as report sections, in that order.

    ``jobs > 1``: up to ``jobs`` validations run side by side in worker processes (spawned:
    numba's threads do not survive a fork), the longest first by the registry's ``quick_s``.
    A validation is not all parallel work: kernel compilation on a fresh cache, the
    finite-element solves, the NumPy reference samplers, file output and plotting run on one
    core, so a second process fills the other. Checks' wall times then include the sharing.
    A worker that dies is reported as that section's error."""
    return run_side_by_side(names, [], quick, outdir, jobs, progress)[0]


def run_benchmarks(names: list[str], quick: bool, outdir: Path, progress=None) -> list[Section]:
    """The benchmarks ``names`` one after another (:func:`run_benchmark`)."""
    out = []
    for name in names:
        if progress:
            progress(f"benchmark {name} ...")
        out.append(run_benchmark(name, quick, outdir))
    return out


def run_side_by_side(names: list[str], studies: list[str], quick: bool, outdir: Path,
                     jobs: int, progress=print, benches: list[str] | None = None
                     ) -> tuple[list[Section], list[Section], list[Section]]:
    """:func:`run_validations`, and the lattice ``studies`` after them: with ``jobs > 1`` the
    studies run one after another in one worker (they share runs, so never beside each
    other), started as soon as the validations they rest on (:func:`_needed_by`) are
    recorded, which go first, while the other workers run the rest of the validations; the
    ``benches`` then run in a worker the validations have left (beside the studies' one
    thread, each on a core of its own), and the studies take every core once they are done.
    Returns the validation, the study and the benchmark sections, each in the order asked."""
    benches = list(benches or [])
    bench_names = list(benches)
    if jobs <= 1 or len(names) + bool(studies) <= 1:
        out = []
        for i, name in enumerate(names, 1):
            progress(f"[{i}/{len(names)}] validation {name} ...")
            out.append(run_section(name, quick, outdir))
            progress(f"    {'passed' if out[-1].passed else 'FAILED'} in {out[-1].wall_s:.1f}s")
        studied = run_studies(studies, quick, outdir, progress)
        # last and alone, so their timings see an idle machine
        return out, studied, run_benchmarks(benches, quick, outdir, progress)
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    table = validations()
    need = _needed_by(studies, quick) & set(names)
    order = sorted(names, key=lambda n: (n not in need, -table[n].quick_s))
    progress(f"{len(names)} validations, {min(jobs, len(names))} at a time: {', '.join(order)}"
             + (f"; then the studies in a worker once {', '.join(sorted(need))} passed"
                if studies and need else ""))
    done: dict[str, Section] = {}
    study_secs: list[Section] = []
    bench_secs: list[Section] = []
    bench_key = object()            # the benchmarks' future (no validation's name)
    pending, waiting = list(order), list(studies)
    running: dict = {}
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        alone = manager.Event()      # set once the studies' worker has the machine to itself
        while pending or running or waiting or benches:
            if waiting and need <= set(done):
                running[pool.submit(run_studies, waiting, quick, outdir, None, 1,
                                    (alone, jobs))] = None
                progress(f"studies {', '.join(waiting)} ... (one worker)")
                waiting = []
            while pending and len(running) < jobs:
                name = pending.pop(0)
                running[pool.submit(run_section, name, quick, outdir)] = name
            if benches and not pending and not waiting and len(running) < jobs:
                running[pool.submit(run_benchmarks, benches, quick, outdir)] = bench_key
                progress(f"benchmarks {', '.join(benches)} ... (one worker)")
                benches = []
            if (not pending and not waiting and not benches
                    and set(running.values()) == {None}):
                alone.set()
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                name = running.pop(fut)
                if name is bench_key or name is None:
                    secs = (_bench_results(fut, bench_names) if name is bench_key
                            else _study_results(fut, studies))
                    for sec in secs:
                        progress(f"    {sec.kind} {sec.name} "
                                 f"{'done' if sec.passed else 'FAILED'} in {sec.wall_s:.1f}s")
                    if name is None:
                        study_secs = secs
                    else:
                        bench_secs = secs
                    continue
                try:
                    done[name] = fut.result()
                except Exception:  # noqa: BLE001 -- a worker that died: the section's error
                    val = table[name]
                    done[name] = Section(name, val.title, val.description,
                                         error=f"worker process failed:\n{traceback.format_exc()}")
                sec = done[name]
                progress(f"[{len(done)}/{len(names)}] validation {name} "
                         f"{'passed' if sec.passed else 'FAILED'} in {sec.wall_s:.1f}s")
    return [done[n] for n in names], study_secs, bench_secs


def _bench_results(fut, names: list[str]) -> list[Section]:
    """The benchmark sections of a worker's :func:`run_benchmarks`, or each one's error if the
    worker died."""
    try:
        return fut.result()
    except Exception:  # noqa: BLE001 -- a worker that died: each benchmark's error
        err = f"worker process failed:\n{traceback.format_exc()}"
        return [Section(n, n, "", error=err, kind="benchmark") for n in names]


def _needed_by(studies: list[str], quick: bool) -> set[str]:
    """The validations the ``studies`` rest on (what their gate asks for)."""
    from transport.studies import get

    from .gate import required_for_scenes

    return {n for name in studies
            for n in required_for_scenes(get(name).scenes(quick), get(name).transport)}


def run_studies(names: list[str], quick: bool, outdir: Path, progress=print,
                threads: int | None = None, grow=None) -> list[Section]:
    """The lattice studies ``names`` one after another (:func:`run_study_section`);
    ``threads``: numba's threads for their kernels (a worker beside another busy one takes
    1: two threads on the one core left to it ran the studies 3 to 5 times slower, measured).
    ``grow``: ``(event, n)``: once ``event`` is set (the other workers are done), the next
    study runs on ``n`` threads (numba's thread count is per thread, so it is read between
    studies, in the thread that runs them)."""
    import numba

    if threads is not None:
        numba.set_num_threads(threads)
    out = []
    for name in names:
        if grow is not None and grow[0].is_set():
            numba.set_num_threads(min(int(grow[1]), numba.config.NUMBA_NUM_THREADS))
        if progress:
            progress(f"study {name} ...")
        out.append(run_study_section(name, quick, outdir))
        if progress:
            progress(f"    {'done' if out[-1].passed else 'FAILED'} in {out[-1].wall_s:.1f}s")
    return out


def _study_results(fut, names: list[str]) -> list[Section]:
    """The study sections of a worker's :func:`run_studies`, or each study's error if it
    died."""
    from transport.studies import get

    try:
        return fut.result()
    except Exception:  # noqa: BLE001 -- a worker that died: each study's error
        err = f"worker process failed:\n{traceback.format_exc()}"
        return [Section(n, get(n).title, get(n).description, error=err, kind="study")
                for n in names]


def build_report(outdir: Path, quick: bool = True, only: list[str] | None = None,
                 benchmarks: bool = True, progress=print, studies: bool = True,
                 jobs: int = 1) -> list[Section]:
    """Run validations, benchmarks and lattice studies (:func:`select`) and write
    ``index.html`` and ``summary.json``. With ``jobs > 1`` the validations run that many at
    a time in worker processes, and the studies in one of them once the validations they
    rest on are recorded (:func:`run_side_by_side`; each study with ``workers = 0``, loading
    the kernels the validations compiled from the on-disk cache); the benchmarks in a worker
    once the validations are done, beside the studies' single thread (a benchmark's figures
    are ratios within one run, measured under one load; at ``jobs = 1`` they run last,
    alone)."""
    names, bench, chosen = select(only, benchmarks, studies, quick)
    outdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections, studied, benched = run_side_by_side(names, chosen, quick, outdir, jobs, progress,
                                                  bench)
    sections += benched + studied
    wall = time.perf_counter() - t0
    records = [{"name": s.name, "title": s.title, "passed": s.passed, "wall_s": s.wall_s,
                "error": s.error, "checks": s.checks, "table": s.table,
                "figures": [str(f.path.relative_to(outdir)) for f in s.figures],
                "kind": s.kind}
               for s in sections]
    rows = overview(_jsonable(records))
    stat = statistical_family(_jsonable(records), quick)
    summary = {
        "passed": all(s.passed for s in sections),
        "quick": quick,
        "code_version": code_version(),
        "wall_s": wall,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "sections": records,
        "overview": rows,
        "statistical_family": {k: stat[k] for k in ("count", "z", "false_alarm")},
        "statistical_power": stat,
    }
    (outdir / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    (outdir / "index.html").write_text(_html(sections, rows, outdir, wall, quick, stat))
    return sections


_CSS = """body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:3px 6px}
.pass{color:#070}.fail{color:#b00;font-weight:bold}img{width:100%}
figure{display:inline-block;max-width:100%;margin:0.5em;vertical-align:top}pre{background:#f4f4f4}
figcaption{font-size:90%;color:#444}
#overview td.reason{max-width:420px;font-size:90%}#overview tr.failed{background:#fdecea}
td.margin{min-width:70px}.bar{background:#eee;height:4px;margin-top:2px}
.bar div{background:#4a4;height:4px}td.fail .bar div{background:#c33}
.note{font-size:85%;color:#555}"""


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}={_fmt(x)}" for k, x in v.items() if k != "mode")
    return html.escape(str(v))


#: Characters of a check's parameters shown in its table row; the rest folds away.
PARAMS_SHOWN = 160


def _params(params: dict[str, Any]) -> str:
    """A check's parameters for its table cell: short ones in full, long ones (lists of
    values) cut at :data:`PARAMS_SHOWN` characters with the whole in a fold."""
    text = _fmt(params)
    if len(text) <= PARAMS_SHOWN:
        return text
    cut = text[:PARAMS_SHOWN].rsplit(", ", 1)[0]
    return f"<details><summary>{cut}, …</summary>{text}</details>"


def _prose(text: str) -> str:
    """A description as HTML: escaped, reST ``literals`` (from module docstrings) as code."""
    import re

    return re.sub(r"``(.+?)``", r"<code>\1</code>", html.escape(text))


def _png_width(path: Path) -> int | None:
    """Pixel width of a figure (``None`` for a file that is missing or not an image): a figure
    is shown at its own width, so its caption wraps under it, not across the page. Pillow
    reads the header only."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            return im.size[0]
    except OSError:  # missing, or not an image (UnidentifiedImageError is an OSError)
        return None


def _margin_cell(m: float | None) -> str:
    """A margin (:func:`validation.overview.check_margin`) as a number over a bar, full at
    the tolerance."""
    if m is None:
        return "<td class='fail'>not finite</td>"
    cls = "pass" if m <= 1.0 else "fail"
    width = 100.0 * min(m, 1.0) if math.isfinite(m) else 100.0
    text = f"{m:.3g}" if math.isfinite(m) else "∞"
    return (f"<td class='margin {cls}' title='fraction of the tolerance used'>{text}"
            f"<div class='bar'><div style='width:{width:.0f}%'></div></div></td>")


def statistical_family(records: list[dict[str, Any]], quick: bool) -> dict[str, Any]:
    """The validations' statistical checks as one family (:func:`validation.error_model.family`:
    count, z, false-alarm probability, budget) and each check's power: its minimum detectable
    error against :data:`validation.error_model.MDE_TARGET`."""
    checks = [c for r in records if r.get("kind", "validation") == "validation"
              for c in r.get("checks", []) if is_statistical(c)]
    target = MDE_TARGET[bool(quick)]
    power = [{"name": c["name"], "stderr": c["params"].get("stderr"),
              "bias_bound": c["params"].get("bias_bound"),
              "bias_source": c["params"].get("bias_source"),
              "z": c["params"].get("z"),
              "min_detectable_error": c["params"].get("min_detectable_error"),
              "target": target} for c in checks]
    for p in power:  # a test statistic (a histogram's p-value) has no single MDE: None
        mde = p["min_detectable_error"]
        p["meets_target"] = None if mde is None else bool(mde <= target)
    return {**family(checks), "mde_target": target, "checks": power,
            "with_mde": sum(p["meets_target"] is not None for p in power),
            "meeting_target": sum(bool(p["meets_target"]) for p in power),
            "calibration": calibration.load()}


def _family_html(stat: dict[str, Any]) -> list[str]:
    """The statistical family's line and its power table (folded)."""
    ok = stat["false_alarm"] <= stat["target"]
    line = (f"<p id='statistical-family' class='{'pass' if ok else 'fail'}'>Statistical family: "
            f"{stat['count']} checks at z = {stat['z']:.3f} (Sidak over a budget of "
            f"{stat['budget']}); probability that a correct code fails one by chance "
            f"{stat['false_alarm']:.2g} (target at most {stat['target']:.0e}). Power: "
            f"{stat['meeting_target']} of the {stat['with_mde']} checks with a minimum "
            "detectable error detect a "
            f"{100 * stat['mde_target']:g} % error with 90 % probability.</p>")
    cals = stat.get("calibration") or []
    if not cals:
        line += ("<p class='note'>Calibration over independent seeds: not run for this code "
                 "version (<code>postarray calibrate NAME ...</code>).</p>")
    for cal in cals:
        ks = cal["ks"]
        line += (f"<p class='{'pass' if cal['passed'] else 'fail'}'>Calibration over "
                 f"{cal['offsets']} independent seed offsets ({', '.join(cal['validations'])}): "
                 f"{cal['checks']} statistical checks, {cal['false_failures']} false failures; "
                 f"pooled z against N(0, 1): KS p = {ks['p']:.3g} (n = {ks['n']}, must exceed "
                 f"{ks['p_min']}).</p>")
    cols = ("name", "stderr", "bias_bound", "z", "min_detectable_error", "meets_target",
            "bias_source")
    rows = ["<details><summary>minimum detectable error of every statistical check</summary>"
            "<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>"]
    def mark(v) -> str:
        return "<td>n/a</td>" if v is None else (
            f"<td class='{'pass' if v else 'fail'}'>{'yes' if v else 'no'}</td>")

    order = sorted(stat["checks"], key=lambda p: -(p["min_detectable_error"] or 0.0))
    for p in order:
        rows.append("<tr>" + "".join(mark(p[c]) if c == "meets_target" else
                                     f"<td>{_fmt(p[c])}</td>" for c in cols) + "</tr>")
    rows.append("</table><p class='note'>minimum detectable error: the smallest relative "
                "deviation a check flags with 90 % probability, ((z + 1.28) stderr + 2 bias "
                "bound) / scale (validation.error_model).</p></details>")
    return [line, *rows]


def _overview_html(rows: list[dict[str, Any]], wall: float, quick: bool) -> list[str]:
    """The overview table (:func:`validation.overview.overview`) and a line above it."""
    n_checks = sum(r["checks"] for r in rows)
    n_failed = sum(r["failed"] for r in rows)
    bad = [r for r in rows if not r["passed"]]
    kinds = {k: sum(r["kind"] == k for r in rows) for k in ("validation", "benchmark", "study")}
    ok = not bad
    head = (f"<p class='{'pass' if ok else 'fail'}'>"
            f"{'All sections passed' if ok else f'{len(bad)} of {len(rows)} sections FAILED'}"
            "</p>"
            f"<p>{kinds['validation']} validations ({n_checks} checks, {n_failed} failed), "
            f"{kinds['benchmark']} benchmarks, {kinds['study']} lattice studies; "
            f"{'quick' if quick else 'full'} run, {wall / 60:.1f} min, postarray "
            f"{html.escape(code_version())}.</p>")
    parts = [head, ("<table id='overview'><tr><th></th><th>section</th><th>kind</th>"
                    "<th>checks passed</th><th>worst check</th><th>margin</th>"
                    "<th>wall time</th><th>reason</th></tr>")]
    for r in rows:
        cls = "pass" if r["passed"] else "fail"
        checks = f"{r['checks'] - r['failed']} / {r['checks']}" if r["checks"] else "–"
        margin = _margin_cell(r["worst_margin"]) if r["checks"] else "<td>–</td>"
        parts.append(
            f"<tr{'' if r['passed'] else ' class=failed'}><td class='{cls}'>"
            f"{'pass' if r['passed'] else 'FAIL'}</td>"
            f"<td><a href='{r['anchor']}'>{html.escape(r['title'])}</a></td>"
            f"<td>{r['kind']}</td><td>{checks}</td>"
            f"<td><code>{html.escape(r['worst_check'] or '–')}</code></td>{margin}"
            f"<td>{r['wall_s']:.1f} s</td><td class='reason'>{html.escape(r['reason'])}</td>"
            "</tr>")
    parts.append("</table><p class='note'>Margin: the fraction of its tolerance the worst check "
                 "uses (rel_error / tolerance; for a bound, value over bound); above 1 fails. "
                 "Failures first, then validations, benchmarks and studies in report order.</p>")
    return parts


def _html(sections: list[Section], rows: list[dict[str, Any]], outdir: Path, wall: float,
          quick: bool, stat: dict[str, Any]) -> str:
    parts = [("<!doctype html><html><head><meta charset='utf-8'><title>postarray report</title>"
              f"<style>{_CSS}</style></head><body><h1>postarray validation report</h1>"),
             *_overview_html(rows, wall, quick), *_family_html(stat)]
    by_name = {r["name"]: r for r in rows}
    headings = {"benchmark": "Benchmarks", "study": f"Lattice studies ({'quick' if quick else 'full'})"}
    kind = "validation"
    for s in sections:
        if s.kind != kind and s.kind in headings:
            parts.append(f"<h1>{headings[s.kind]}</h1>")
        kind = s.kind
        row = by_name[s.name]
        status = ("<span class='pass'>passed</span>" if s.passed else
                  f"<span class='fail'>FAILED</span>: {html.escape(row['reason'])}")
        parts.append(f"<h2 id='{s.name}'>{html.escape(s.title)}</h2>"
                     f"<p>{status} · wall time {s.wall_s:.1f} s · "
                     "<a href='#overview'>overview</a></p>"
                     f"<p>{_prose(s.description)}</p>")
        if s.error:
            parts.append(f"<pre class='fail'>{html.escape(s.error)}</pre>")
        if s.checks:
            cols = ["name", "quantity", "value", "reference", "reference_source", "rel_error",
                    "tolerance", "passed", "wall_s", "params"]
            parts.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>")
            for c in s.checks:
                cls = "pass" if c["passed"] else "fail"
                parts.append("<tr>" + "".join(
                    f"<td class='{cls}'>{'pass' if c['passed'] else 'FAIL'}</td>" if k == "passed"
                    else f"<td>{_params(c[k]) if k == 'params' else _fmt(c[k])}</td>"
                    for k in cols) + "</tr>")
            parts.append("</table>")
        if s.table:
            cols = list(dict.fromkeys(k for r in s.table for k in r))  # every row's keys
            parts.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{_fmt(r.get(k))}</td>" for k in cols) + "</tr>"
                      for r in s.table]
            parts.append("</table>")
        for f in s.figures:
            rel = f.path.relative_to(outdir)
            width = _png_width(f.path)
            size = f" style='width:{width}px'" if width else ""
            parts.append(f"<figure{size}><img src='{rel}' alt='{html.escape(f.path.name)}'>"
                         f"<figcaption>{html.escape(f.caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)
