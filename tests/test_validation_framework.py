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
    table = dict(reg._REGISTRY)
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
