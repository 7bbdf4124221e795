import json
import math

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


def test_benchmark_result_round_trip(tmp_path):
    """A script writing through write_benchmark_result is read back by run_benchmark."""
    from validation.report import run_benchmark

    script = tmp_path / "bench_toy.py"
    script.write_text(
        "import argparse\nfrom pathlib import Path\nimport numpy as np\n"
        "from validation.plotting import pyplot, save_figure\n"
        "from validation.report import write_benchmark_result\n"
        "ap = argparse.ArgumentParser(); ap.add_argument('--out', type=Path)\n"
        "ap.add_argument('--quick', action='store_true'); a = ap.parse_args()\n"
        "fig, _ = pyplot().subplots()\n"
        "f = save_figure(fig, a.out / 'toy.png', 'a toy')\n"
        "write_benchmark_result(a.out, 'Toy', 'desc', [{'t': np.float64(1.5)}], [f])\n")
    sec = run_benchmark(str(script), quick=True, outdir=tmp_path / "report")
    assert sec.error is None, sec.error
    assert (sec.title, sec.table) == ("Toy", [{"t": 1.5}])
    assert [f.caption for f in sec.figures] == ["a toy"] and sec.figures[0].path.exists()
