import json
import math
from pathlib import Path

import pytest

from validation import Outcome, compare, run_validation, validations
from validation import registry as reg
from validation.report import build_report


@pytest.mark.parametrize("mode, value, ref, tol, passed", [
    ("rel", 1.0 + 1e-6, 1.0, 1e-5, True),
    ("rel", 1.0 + 1e-4, 1.0, 1e-5, False),
    ("abs", 0.0, 0.0, 0.0, True),
    ("abs", 1.0, 0.0, 0.5, False),
    ("upper", 0.9, 1.0, 0.0, True),
    ("upper", 1.1, 1.0, 0.05, False),
    ("lower", 1.1, 1.0, 0.0, True),
    ("rel", math.nan, 1.0, 1.0, False),
])
def test_compare_modes(mode, value, ref, tol, passed):
    c = compare("x", "q", value, ref, "src", tol, 0.1, mode=mode, k=1)
    assert c.passed is passed
    d = c.to_json()
    assert list(d) == ["name", "quantity", "value", "reference", "reference_source",
                       "rel_error", "tolerance", "passed", "wall_s", "params"]
    json.dumps(d)  # JSON-safe even for nan
    assert d["params"]["k"] == 1


def test_compare_rejects_unknown_mode():
    with pytest.raises(ValueError, match="mode"):
        compare("x", "q", 1, 1, "s", 0, 0, mode="relative")


def test_registry_has_flow_drag_and_refuses_duplicates():
    assert "flow-drag" in validations()
    with pytest.raises(ValueError, match="twice"):
        reg.register("flow-drag", "dup")(lambda quick: Outcome([]))
    with pytest.raises(KeyError, match="unknown validation"):
        run_validation("no-such-thing", quick=True)


@pytest.fixture
def fake_validations(monkeypatch):
    # populate first: modules imported while the copy is in place would register into it
    # alone and, once imported, never register again
    table = dict(reg.validations())
    monkeypatch.setattr(reg, "_REGISTRY", table)

    def good(quick):
        return Outcome([compare("ok.one", "q", 1.0, 1.0, "s", 1e-9, 0.0)], {"v": 1})

    def bad(quick):
        raise RuntimeError("boom")

    def plot(out, outdir):
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots()
        ax.plot([0, 1], [0, out.data["v"]])
        path = outdir / "ok.png"
        fig.savefig(path)
        plt.close(fig)
        return [reg.Figure(path, "a line")]

    reg.register("test-ok", "OK validation", plot=plot)(good)
    reg.register("test-raises", "Raising validation")(bad)


def test_report_writes_html_and_summary(fake_validations, tmp_path):
    sections = build_report(tmp_path, only=["test-ok", "test-raises"], benchmarks=False,
                            progress=lambda s: None)
    assert [s.passed for s in sections] == [True, False]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["passed"] is False
    ok, raised = summary["sections"]
    assert ok["checks"][0]["name"] == "ok.one" and ok["figures"] == ["ok.png"]
    assert "boom" in raised["error"]
    html = (tmp_path / "index.html").read_text()
    assert "ok.png" in html and "boom" in html


@pytest.fixture
def toy_benchmark(monkeypatch):
    """A benchmark module ``toy`` under validation.benchmarks, writing through write_result;
    with ``--fail`` semantics taken from the module attribute ``FAIL``."""
    import sys
    import types

    import numpy as np

    import validation.benchmarks as vb
    from validation.plotting import pyplot, save_figure

    mod = types.ModuleType("validation.benchmarks.toy")
    mod.FAIL = False

    def main(argv=None):
        import argparse

        ap = argparse.ArgumentParser()
        ap.add_argument("--out", type=Path)
        ap.add_argument("--quick", action="store_true")
        a = ap.parse_args(argv)
        if mod.FAIL:
            raise SystemExit(3)
        fig, _ = pyplot().subplots()
        f = save_figure(fig, a.out / "toy.png", "a toy")
        vb.write_result(a.out, "Toy", "desc", [{"t": np.float64(1.5), "quick": a.quick}], [f])

    mod.main = main
    monkeypatch.setitem(sys.modules, "validation.benchmarks.toy", mod)
    monkeypatch.setattr(vb, "BENCHMARKS", (*vb.BENCHMARKS, "toy"))
    return mod


def test_benchmark_result_round_trip(toy_benchmark, tmp_path):
    """A benchmark writing through write_result is read back by run_benchmark."""
    from validation.report import run_benchmark

    sec = run_benchmark("toy", quick=True, outdir=tmp_path / "report")
    assert sec.error is None, sec.error
    assert (sec.title, sec.table) == ("Toy", [{"t": 1.5, "quick": True}])
    assert [f.caption for f in sec.figures] == ["a toy"] and sec.figures[0].path.exists()
    toy_benchmark.FAIL = True
    sec = run_benchmark("toy", quick=False, outdir=tmp_path / "report2")
    assert "exited 3" in sec.error and not sec.passed


def test_report_only_selects_validations_and_benchmarks(fake_validations, toy_benchmark,
                                                        tmp_path):
    from validation.report import select

    names, bench, studies = select(["toy", "test-ok"], benchmarks=True)
    assert (names, bench, studies) == (["test-ok"], ["toy"], [])
    assert select(["fig9b"], benchmarks=True) == ([], [], ["fig9b"])
    assert select(["test-ok"], benchmarks=True)[1] == []
    with pytest.raises(ValueError, match="--only toy with --no-benchmarks/--no-studies selects"):
        select(["toy"], benchmarks=False)
    with pytest.raises(ValueError, match="nosuch.*not a validation"):
        select(["nosuch"], benchmarks=True)
    sections = build_report(tmp_path, only=["test-ok", "toy"], progress=lambda s: None)
    assert [s.name for s in sections] == ["test-ok", "toy"] and all(s.passed for s in sections)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["code_version"] and [s["name"] for s in summary["sections"]] == [
        "test-ok", "toy"]


@pytest.mark.parametrize("mode, value, ref, tol, margin", [
    ("rel", 1.0 + 5e-6, 1.0, 1e-5, 0.5),
    ("rel", 1.0 + 2e-5, 1.0, 1e-5, 2.0),
    ("upper", 0.25, 1.0, 0.0, 0.25),     # a bound with no tolerance: value over bound
    ("lower", 4.0, 1.0, 0.0, 0.25),      # bound over value
    ("lower", 0.5, 1.0, 0.0, 2.0),
    ("abs", 0.0, 0.0, 0.0, 0.0),         # an exact count
    ("abs", 1.0, 0.0, 0.0, math.inf),
])
def test_check_margin_is_at_most_one_exactly_when_the_check_passes(mode, value, ref, tol,
                                                                    margin):
    from validation.overview import check_margin

    c = compare("x", "q", value, ref, "s", tol, 0.0, mode=mode).to_json()
    assert check_margin(c) == pytest.approx(margin, rel=1e-6)
    assert (check_margin(c) <= 1.0) is c["passed"]
    assert check_margin(compare("x", "q", math.nan, 1.0, "s", 1.0, 0.0).to_json()) is None


def test_overview_lists_every_section_failures_first_with_the_reason(fake_validations,
                                                                     toy_benchmark, tmp_path):
    def worse(quick):
        return Outcome([compare("w.fine", "q", 1.0, 1.0, "s", 1e-9, 0.0),
                        compare("w.off", "ratio", 1.2, 1.0, "src", 0.1, 0.0),
                        compare("w.way_off", "ratio", 1.5, 1.0, "src", 0.1, 0.0)])

    reg.register("test-fails", "Failing validation")(worse)
    build_report(tmp_path, only=["test-ok", "test-raises", "test-fails", "toy"],
                 progress=lambda s: None)
    summary = json.loads((tmp_path / "summary.json").read_text())
    rows = summary["overview"]
    from validation.overview import OVERVIEW_KEYS

    assert all(tuple(r) == OVERVIEW_KEYS for r in rows)  # the schema tools outside read
    assert [r["name"] for r in rows] == ["test-raises", "test-fails", "test-ok", "toy"]
    assert sorted(r["name"] for r in rows) == sorted(s["name"] for s in summary["sections"])
    raised, fails, ok, toy = rows
    assert raised["reason"] == "raised: RuntimeError: boom" and not raised["passed"]
    assert (fails["checks"], fails["failed"], fails["worst_check"]) == (3, 2, "w.way_off")
    assert fails["worst_margin"] == pytest.approx(5.0)
    assert fails["reason"].startswith("w.way_off: ratio = 1.5, reference 1; error 0.5 > "
                                      "tolerance 0.1") and "1 more" in fails["reason"]
    assert ok["passed"] and ok["reason"] == "" and ok["worst_margin"] == 0.0
    assert (toy["kind"], toy["checks"], toy["worst_check"]) == ("benchmark", 0, None)
    page = (tmp_path / "index.html").read_text()
    assert page.index("id='overview'") < page.index("<h2 id='test-ok'>")
    assert "w.way_off: ratio = 1.5" in page.split("<h2 id='test-fails'>")[1]


def test_validations_side_by_side_keep_their_order_and_outcomes(tmp_path):
    """Two real validations in two spawned workers: the sections come back in the order
    asked (not the longest-first start order), passed, with their checks and figures."""
    from validation.report import run_validations

    lines = []
    secs = run_validations(["relaxation", "flow-drag"], True, tmp_path, jobs=2,
                           progress=lines.append)
    assert [s.name for s in secs] == ["relaxation", "flow-drag"]
    assert all(s.passed and s.checks and s.figures for s in secs), [s.error for s in secs]
    assert all(f.path.exists() for s in secs for f in s.figures)
    assert lines[0].startswith("2 validations, 2 at a time: flow-drag, relaxation")


def test_the_studies_wait_for_what_their_gate_asks():
    """The report starts its lattice studies beside the validations once those they rest on
    are recorded: exactly what the gate would ask of their scenes."""
    from validation.report import _needed_by

    assert _needed_by(["fig4"], True) == {"flow-crosscheck", "equilibrium", "contact",
                                          "transport"}
    assert _needed_by([], True) == set()
