"""Table files: round trip, metadata, corrupt / tampered / mismatched files rejected, cache reuse."""
import json

import numpy as np
import pytest

from flow import Ellipse, Lattice
from flow import table as T
from flow import table_store as TS
from validation.cli import main

KEYS = {"points", "velocity", "source", "spacing", "theta"}


@pytest.fixture(scope="module")
def small():
    return T.build(Lattice(1.2), 32)


def test_round_trip_keeps_arrays_and_metadata(small, tmp_path):
    path = TS.save(small, tmp_path / "t.npz")
    back = TS.load(path, expect=Lattice(1.2))
    np.testing.assert_array_equal(back.cart, small.cart)
    np.testing.assert_array_equal(back.band, small.band)
    for key in ("spacing", "shape", "method", "resolution", "interpolation", "code_version",
                "drag", "created", "content_sha256"):
        assert key in back.metadata
    assert back.metadata["method"] == "bem" and back.metadata["resolution"] == 32
    p = np.array([[0.55, 0.2]])
    np.testing.assert_array_equal(T.LatticeFlow(back, 0.2).velocity(p),
                                  T.LatticeFlow(small, 0.2).velocity(p))


def test_corrupt_file_rejected(small, tmp_path):
    path = TS.save(small, tmp_path / "t.npz")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2: len(raw) // 2 + 16] = b"\x00" * 16
    path.write_bytes(bytes(raw))
    with pytest.raises(TS.TableFileError, match="t.npz"):
        TS.load(path)
    path.write_bytes(b"not a zip")
    with pytest.raises(TS.TableFileError, match="not a readable"):
        TS.load(path)


def test_edited_arrays_fail_the_content_hash(small, tmp_path):
    path = TS.save(small, tmp_path / "t.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["cart"] = arrays["cart"] * (1 + 1e-12)
    np.savez(path, **arrays)
    with pytest.raises(TS.TableFileError, match="hash"):
        TS.load(path)


def test_geometry_mismatch_rejected(small, tmp_path):
    path = TS.save(small, tmp_path / "t.npz")
    with pytest.raises(TS.TableFileError, match="built for"):
        TS.load(path, expect=Lattice(1.3))


def test_cache_builds_once_then_reuses(tmp_path, monkeypatch):
    monkeypatch.setenv("POSTARRAY_CACHE", str(tmp_path))
    lattice = Lattice(1.7, Ellipse(0.5, 0.4))
    first = TS.cached_table(lattice, 24)
    monkeypatch.setattr(T, "build", lambda *a, **k: pytest.fail("rebuilt a cached table"))
    again = TS.cached_table(lattice, 24)
    assert again.metadata["content_sha256"] == first.metadata["content_sha256"]
    assert len(list((tmp_path / "tables").glob("*.npz"))) == 1


def _csv(tmp_path, rows):
    p = tmp_path / "pts.csv"
    p.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in rows))
    return str(p)


@pytest.mark.parametrize("source", ["bem", "table"])
def test_probe_cli_schema(tmp_path, monkeypatch, source):
    monkeypatch.setenv("POSTARRAY_CACHE", str(tmp_path / "cache"))
    pts = _csv(tmp_path, [(0.0, 0.6), (1.9, -2.3), (0.55, 0.0)])
    out = tmp_path / "p.json"
    argv = ["flow", "probe", "--spacing", "1.2", "--theta", "0.5", "--points", pts,
            "--source", source, "--json", str(out)] + (["--grid", "32"] if source == "table" else [])
    assert main(argv) == 0
    d = json.loads(out.read_text())
    assert set(d) == KEYS and d["source"] == source and d["theta"] == 0.5 and d["spacing"] == 1.2
    assert np.shape(d["velocity"]) == (3, 2) and d["points"][1] == [1.9, -2.3]
    assert d["velocity"][0][0] > 2.0  # the gap between vertical neighbours carries the x flow


def test_probe_cli_inside_points(tmp_path, capsys):
    pts = _csv(tmp_path, [(0.1, 0.1), (0.6, 0.0)])
    out = tmp_path / "p.json"
    assert main(["flow", "probe", "--spacing", "1.2", "--points", pts, "--json", str(out)]) == 2
    assert "inside" in capsys.readouterr().err
    assert main(["flow", "probe", "--spacing", "1.2", "--points", pts, "--json", str(out),
                 "--allow-inside"]) == 0
    assert json.loads(out.read_text())["velocity"][0] == [0.0, 0.0]


def test_solve_bem_and_table_cli(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("POSTARRAY_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "s.json"
    assert main(["flow", "solve", "--spacing", "1.2", "--method", "bem", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert {"spacing", "area_fraction", "method", "drag", "permeability", "dofs", "wall_s",
            "h"} <= set(d) and d["method"] == "bem" and d["h"] is None and d["dofs"] > 512
    table = tmp_path / "t.npz"
    assert main(["flow", "table", "build", "--spacing", "1.2", "--grid", "32", "--out",
                 str(table)]) == 0
    capsys.readouterr()
    assert main(["flow", "table", "info", str(table)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["verified"] and info["resolution"] == 32


def test_cache_key_holds_the_code_that_computes_tables(monkeypatch):
    """Every flow module flow.table imports (directly or through others) is in the key's
    sources, and a change of one of them changes the key."""
    import ast
    from pathlib import Path

    flow_dir = Path(TS.__file__).parent
    seen, todo = set(), ["table"]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for node in ast.walk(ast.parse((flow_dir / f"{name}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                mods = [node.module] if node.module else [a.name for a in node.names]
                todo += [m for m in mods if (flow_dir / f"{m}.py").exists()]
    seen -= {"version"}  # only labels the file: a new version with the same code computes alike
    assert seen <= set(TS.TABLE_SOURCES), seen - set(TS.TABLE_SOURCES)
    lat = Lattice(1.2)
    key = TS.cache_key(lat, 16, None)
    monkeypatch.setattr(TS, "sources_hash", lambda: "0" * 16)
    assert TS.cache_key(lat, 16, None) != key
