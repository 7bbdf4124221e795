"""The shipped scenes (``studies/`` in a checkout, the package ``validation.studies`` installed),
read through :mod:`importlib.resources` so they are found from any working directory.

A scene's name is its path under ``studies/`` without ``.toml``: ``lattice_point``,
``contact/wrapping``. Its description is the file's leading comment. ``kind`` is ``filament``,
``tracer`` or ``sweep`` (a sweep file of :mod:`transport.sweep`, whose ``base`` is another shipped
scene: :func:`copy` copies it beside the sweep).
"""
from __future__ import annotations

import shutil
import tomllib
from dataclasses import dataclass
from importlib.resources import as_file, files
from importlib.resources.abc import Traversable
from pathlib import Path

PACKAGE = "validation.studies"


@dataclass(frozen=True)
class ShippedScene:
    name: str
    kind: str
    description: str
    resource: Traversable

    def text(self) -> str:
        return self.resource.read_text(encoding="utf-8")

    def data(self) -> dict:
        return tomllib.loads(self.text())


def _walk(node: Traversable, prefix: str = ""):
    for child in sorted(node.iterdir(), key=lambda c: c.name):
        if child.is_dir() and not child.name.startswith(("_", ".")):
            yield from _walk(child, f"{prefix}{child.name}/")
        elif child.is_file() and child.name.endswith(".toml"):
            yield f"{prefix}{child.name[:-5]}", child


def _describe(text: str) -> str:
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return " ".join(lines)


def _kind(data: dict) -> str:
    if "grid" in data:
        return "sweep"
    return "tracer" if "tracer" in data else "filament"


def shipped() -> dict[str, ShippedScene]:
    """Every shipped scene by name, in name order."""
    out = {}
    for name, res in _walk(files(PACKAGE)):
        text = res.read_text(encoding="utf-8")
        out[name] = ShippedScene(name, _kind(tomllib.loads(text)), _describe(text), res)
    return out


def get(name: str) -> ShippedScene:
    """The shipped scene ``name`` (``.toml`` may be given); an error lists the names."""
    scenes = shipped()
    key = name.removesuffix(".toml")
    if key not in scenes:
        raise ValueError(f"no shipped scene {name!r}; the scenes are: {', '.join(scenes)} "
                         "(postarray scenes list)")
    return scenes[key]


def load(name: str):
    """The shipped scene ``name`` as a :class:`fiber.scene.Scene` or tracer scene."""
    from fiber.run import scene_from_dict
    from fiber.scene import resolve_files

    scene = get(name)
    if scene.kind == "sweep":
        raise ValueError(f"{name!r} is a sweep file, not a scene (postarray sweep)")
    with as_file(scene.resource) as path:  # an outline file is read beside the scene
        return scene_from_dict(resolve_files(scene.data(), Path(path).parent))


def _outline(scene: ShippedScene) -> Traversable | None:
    """The pillar outline file a scene names (``[obstacles] file``, beside it), if any."""
    ob = scene.data().get("obstacles", {}) if scene.kind != "sweep" else {}
    name = ob.get("file") if isinstance(ob, dict) else None
    if not isinstance(name, str) or Path(name).is_absolute():
        return None
    return files(PACKAGE).joinpath(*scene.name.split("/")[:-1], name)


def _dependencies(scene: ShippedScene) -> list[ShippedScene]:
    """Shipped scenes a sweep file refers to by its ``base`` (relative to the sweep file)."""
    base = scene.data().get("base") if scene.kind == "sweep" else None
    if not isinstance(base, str):
        return []
    folder = scene.name.rpartition("/")[0]
    return [get(f"{folder}/{base}" if folder else base)]


def copy(name: str, dest: str | Path | None = None, force: bool = False) -> list[Path]:
    """Copy the shipped scene ``name`` to ``dest`` (a file, or a directory to copy into;
    default: the working directory), with the scene a sweep file is based on beside it.
    Refuses to overwrite an existing file unless ``force``. Returns the files written."""
    scene = get(name)
    leaf = scene.name.rpartition("/")[2] + ".toml"
    dest = Path.cwd() if dest is None else Path(dest)
    target = dest / leaf if dest.is_dir() else dest
    if target.suffix != ".toml":
        raise ValueError(f"DEST must be a directory or a .toml file, got {str(dest)!r}")
    plan = [(scene.resource, target)] + [
        (dep.resource, target.parent / (dep.name.rpartition("/")[2] + ".toml"))
        for dep in _dependencies(scene)]
    outline = _outline(scene)
    if outline is not None:
        plan.append((outline, target.parent / scene.data()["obstacles"]["file"]))
    if not force:
        existing = [str(t) for _, t in plan if t.exists()]
        if existing:
            raise ValueError(f"{', '.join(existing)} exists; pass --force to overwrite")
    target.parent.mkdir(parents=True, exist_ok=True)
    for res, t in plan:
        t.parent.mkdir(parents=True, exist_ok=True)
        with as_file(res) as src:
            shutil.copyfile(src, t)
    return [t for _, t in plan]


__all__ = ["PACKAGE", "ShippedScene", "copy", "get", "load", "shipped"]
