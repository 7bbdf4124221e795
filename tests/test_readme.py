"""The README's scene example is a valid scene (examples are asserted, style.md rule 7)."""
import re
from pathlib import Path

from fiber import Scene

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_scene_parses(tmp_path):
    block = re.search(r"```toml\n(.*?)```", README.read_text(), re.S).group(1)
    path = tmp_path / "scene.toml"
    path.write_text(block)
    scene = Scene.load(path)
    assert scene.flow.kind == "lattice" and scene.obstacles is not None
    assert scene.filament.L_over_a == 0.7 and scene.ensemble.size == 10


def test_readme_opens_with_the_two_commands():
    lines = [ln for ln in README.read_text().splitlines() if ln.startswith("python3 tasks.py")]
    assert [ln.split("#")[0].split()[2] for ln in lines[:2]] == ["report", "test"]


def test_readme_tracer_scene_parses_and_shipped_studies_load(tmp_path):
    from fiber.run import load_scene
    from transport.sweep import load_sweep

    blocks = re.findall(r"```toml\n(.*?)```", README.read_text(), re.S)
    tracer = [b for b in blocks if "[tracer]" in b]
    assert tracer, "the README shows a tracer scene"
    path = tmp_path / "tracer.toml"
    path.write_text(tracer[0])
    scene = load_scene(path)
    assert scene.tracer.peclet == 10.0 and scene.walls
    root = README.parent / "studies"
    for toml in sorted(root.rglob("*.toml")):
        if toml.name.endswith("_sweep.toml"):
            assert load_sweep(toml).tasks()
        else:
            load_scene(toml)


def test_readme_gives_the_pip_route_beside_the_two_commands():
    """The pip route is in the README's opening, and the scene it names is shipped."""
    from validation.scenes import shipped

    head = README.read_text().split("\n## ")[0]
    assert "pip install ." in head
    named = re.search(r"postarray scenes copy (\S+)", head).group(1)
    assert named in shipped()


def test_readme_adds_an_obstacle_shape(tmp_path, monkeypatch):
    """The README's "Adding an obstacle shape" example runs as written: a new shape class
    registered, named in a scene, its FEM flow table built and a lattice run done."""
    from flow import shapes

    text = README.read_text()
    section = text[text.index("## Adding an obstacle shape"):]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    try:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 (the README's own code)
    finally:
        shapes.SHAPES.pop("truncated_triangle", None)  # the registration is this test's only
    traj = namespace["trajectory"]
    assert traj.x.shape[0] == 2 and traj.x.shape[2] == 16
    shape = namespace["scene"].obstacles.obstacle
    assert shape.kind == "truncated_triangle" and not shape.smooth
    assert len(shape.corners()) == 6  # every vertex a convex corner (turning 60 degrees)
