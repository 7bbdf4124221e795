import json

import pytest

from flow import Lattice, fem
from validation.cli import main

SOLVE_KEYS = {"spacing", "area_fraction", "method", "drag", "permeability", "dofs", "wall_s", "h"}


def test_help_everywhere(capsys):
    for argv in (["--help"], ["flow", "--help"], ["flow", "solve", "--help"],
                 ["validate", "--help"], ["validate", "flow-drag", "--help"], ["report", "--help"]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 0
    assert "usage" in capsys.readouterr().out


def test_flow_solve_json(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["flow", "solve", "--spacing", "1.2", "--method", "fem", "--h", "0.15",
                 "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert SOLVE_KEYS <= set(data)
    assert data["method"] == "fem" and data["h"] == 0.15 and data["dofs"] > 0
    # the CLI passes spacing and h through: the same drag as a direct solve
    assert data["drag"] == pytest.approx(fem.solve(Lattice(1.2), 0.15).drag, rel=1e-12)
    assert json.loads(capsys.readouterr().out) == data


@pytest.mark.parametrize("argv, word", [
    (["flow", "solve", "--spacing", "0.8"], "spacing"),
    (["flow", "solve", "--spacing", "nan"], "spacing"),
    (["flow", "solve", "--spacing", "1.2", "--h", "-1"], "h"),
    (["flow", "solve", "--spacing", "1.2", "--shape", "ellipse", "--shape-param", "semi_x=0.7"],
     "spacing"),
])
def test_bad_input_exit_code_and_message(argv, word, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "error" in err and word in err


def test_flow_solve_export(tmp_path):
    path = tmp_path / "cell.vtu"
    assert main(["flow", "solve", "--spacing", "1.4", "--h", "0.2", "--export", str(path)]) == 0
    assert path.stat().st_size > 0
