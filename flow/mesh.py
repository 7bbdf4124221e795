"""gmsh mesh of the periodic unit cell: a square of side ``spacing`` (a rectangle ``spacing`` x
``spacing_y``) minus the pillar.

The cell is ``[-S/2, S/2]^2`` with the pillar centred at the origin. Opposite sides carry
periodic mesh constraints (``setPeriodic``), so their nodes coincide after translation; the size
field refines toward the pillar and resolves the narrowest gap. Physical groups: ``fluid``,
``pillar``, ``left``, ``right``, ``bottom``, ``top``.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .gmsh_lock import GMSH_LOCK as _GMSH_LOCK
from .lattice import Lattice

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MeshSizes:
    """Mesh size control (units of ``a``) derived from one resolution parameter ``h``.

    Near the pillar the size is ``h * wall_ratio``, reduced where needed so that at ``h = 0.1``
    the narrowest gap holds ``gap_cells`` elements; it grows linearly with the distance from
    the surface to ``h * max(1, S / 3)`` at distance ``max(grade, S / 3)`` (dilute cells are
    large and smooth far from the pillar). At the pillar's convex corners
    (:meth:`flow.shapes.Shape.corners`), where the velocity gradient is singular, the size falls
    further (and at the points where the curvature jumps, :meth:`Shape.grading_points`): at
    distance ``d`` from such a point it is ``near (d / corner_reach)^(1 - corner_beta)``,
    at least ``corner_ratio`` times the wall size ``near`` (``corner_ratio = 1``: no corner
    grading). This is the classical grading toward a singularity ``u ~ r^lambda`` (Babuska,
    Kellogg & Pitkaranta, Numer. Math. 33, 1979): with ``beta < lambda / p`` a P``p`` solve keeps
    its rate; the corners of a pillar have ``lambda`` from 0.54 (a 60-degree tip) up. All sizes scale with ``h``: a
    sequence of ``h`` is a self-similar mesh family, as a convergence-order fit needs.
    """

    h: float
    wall_ratio: float = 0.3
    gap_cells: float = 10.0
    grade: float = 0.5
    corner_ratio: float = 1.0
    corner_reach: float = 0.15
    corner_beta: float = 0.25

    def __post_init__(self) -> None:
        if not (isinstance(self.corner_ratio, (int, float)) and 0 < self.corner_ratio <= 1):
            raise ValueError(f"corner_ratio must be a number in (0, 1] (1: no corner grading), "
                             f"got {self.corner_ratio!r}")
        if not (isinstance(self.corner_reach, (int, float)) and self.corner_reach > 0):
            raise ValueError(f"corner_reach must be a number > 0 (units of a), "
                             f"got {self.corner_reach!r}")

    def near(self, lattice: Lattice) -> float:
        return self.h * min(self.wall_ratio, lattice.min_gap / (self.gap_cells * 0.1))

    def far(self, lattice: Lattice) -> tuple[float, float]:
        """Largest size and the distance from the pillar where it is reached."""
        side = max(lattice.periods)
        return self.h * max(1.0, side / 3), max(self.grade, side / 3)


@dataclass(frozen=True)
class CellMesh:
    """Linear triangulation of the fluid part of the unit cell."""

    #: Vertex coordinates, shape ``(2, n_vertices)``.
    p: np.ndarray
    #: Triangles, shape ``(3, n_triangles)``.
    t: np.ndarray
    lattice: Lattice
    sizes: MeshSizes


def build_cell_mesh(lattice: Lattice, sizes: MeshSizes) -> CellMesh:
    """Mesh the fluid region of one cell with gmsh; errors say what was being meshed."""
    if not (math.isfinite(sizes.h) and sizes.h > 0):
        raise ValueError(f"h (mesh size) must be a finite number > 0, got {sizes.h!r}")
    if sizes.h > min(lattice.periods):
        raise ValueError(f"h (mesh size) must not exceed the cell side {min(lattice.periods):g} "
                         f"(allowed: 0 < h <= spacing), got {sizes.h!r}")
    import gmsh

    cell = f"{lattice.spacing:g}" + ("" if lattice.square else f" x {lattice.period_y:g}")
    what = f"unit cell spacing={cell}, shape={lattice.shape.params()}, h={sizes.h:g}"
    with _GMSH_LOCK:
        gmsh.initialize(interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add("cell")
            _geometry(gmsh, lattice, sizes)
            gmsh.model.mesh.generate(2)
            p, t = _extract(gmsh)
        except Exception as exc:  # gmsh raises bare Exception
            raise RuntimeError(f"gmsh failed while meshing the {what}: {exc}") from exc
        finally:
            gmsh.finalize()
    log.info("meshed %s: %d vertices, %d triangles", what, p.shape[1], t.shape[1])
    return CellMesh(p, t, lattice, sizes)


def _geometry(gmsh, lattice: Lattice, sizes: MeshSizes) -> None:
    occ, (S, Sy) = gmsh.model.occ, lattice.periods
    rect = occ.addRectangle(-S / 2, -Sy / 2, 0.0, S, Sy)
    loop = lattice.shape.gmsh_curve_loop(occ, 0.0, 0.0, sizes.near(lattice))
    hole = occ.addPlaneSurface([loop])
    fluid, _ = occ.cut([(2, rect)], [(2, hole)])
    occ.synchronize()
    surf = fluid[0][1]
    sides = {"left": [], "right": [], "bottom": [], "top": []}
    pillar = []
    eps = 1e-5 * S  # OCC bounding boxes are padded by its tolerance
    for dim, tag in gmsh.model.getBoundary([(2, surf)], oriented=False):
        xmin, ymin, _, xmax, ymax, _ = gmsh.model.getBoundingBox(dim, tag)
        if abs(xmin + S / 2) < eps and abs(xmax + S / 2) < eps:
            sides["left"].append(tag)
        elif abs(xmin - S / 2) < eps and abs(xmax - S / 2) < eps:
            sides["right"].append(tag)
        elif abs(ymin + Sy / 2) < eps and abs(ymax + Sy / 2) < eps:
            sides["bottom"].append(tag)
        elif abs(ymin - Sy / 2) < eps and abs(ymax - Sy / 2) < eps:
            sides["top"].append(tag)
        else:
            pillar.append(tag)
    if any(len(v) != 1 for v in sides.values()) or not pillar:
        raise RuntimeError(f"unexpected cell topology: sides={sides}, pillar={pillar}")
    gmsh.model.mesh.setPeriodic(1, sides["right"], sides["left"],
                                [1, 0, 0, S, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
    gmsh.model.mesh.setPeriodic(1, sides["top"], sides["bottom"],
                                [1, 0, 0, 0, 0, 1, 0, Sy, 0, 0, 1, 0, 0, 0, 0, 1])
    gmsh.model.addPhysicalGroup(2, [surf], name="fluid")
    gmsh.model.addPhysicalGroup(1, pillar, name="pillar")
    for name, tags in sides.items():
        gmsh.model.addPhysicalGroup(1, tags, name=name)
    _size_field(gmsh, pillar, lattice, sizes)


def _size_field(gmsh, pillar: list[int], lattice: Lattice, sizes: MeshSizes) -> None:
    f = gmsh.model.mesh.field
    dist = f.add("Distance")
    f.setNumbers(dist, "CurvesList", pillar)
    f.setNumber(dist, "Sampling", 400)
    thr = f.add("Threshold")
    f.setNumber(thr, "InField", dist)
    f.setNumber(thr, "SizeMin", sizes.near(lattice))
    size_max, dist_max = sizes.far(lattice)
    f.setNumber(thr, "SizeMax", size_max)
    f.setNumber(thr, "DistMin", 0.0)
    f.setNumber(thr, "DistMax", dist_max)
    corners = (_corner_points(gmsh, lattice)
               if sizes.corner_ratio < 1 and len(lattice.shape.grading_points()) else [])
    if corners:
        cdist = f.add("Distance")
        f.setNumbers(cdist, "PointsList", corners)
        near, reach = sizes.near(lattice), sizes.corner_reach
        floor = near * sizes.corner_ratio
        grade = f.add("MathEval")  # near (d / reach)^(1 - beta), at least the floor
        f.setString(grade, "F", f"Max({floor!r}, {near!r} * (F{cdist} / {reach!r})^"
                                f"{1 - sizes.corner_beta!r})")
        both = f.add("Min")
        f.setNumbers(both, "FieldsList", [thr, grade])
        thr = both
    f.setAsBackgroundMesh(thr)
    for opt in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
        gmsh.option.setNumber(f"Mesh.{opt}", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay: well-shaped triangles


def _corner_points(gmsh, lattice: Lattice) -> list[int]:
    """gmsh point tags at the pillar's grading points (corners, curvature jumps; after the
    boolean cut)."""
    corners = lattice.shape.grading_points()
    tags = []
    tol = 1e-7 * lattice.spacing
    for _, tag in gmsh.model.getEntities(0):
        x, y, _ = gmsh.model.getValue(0, tag, [])
        if corners.size and np.min(np.hypot(corners[:, 0] - x, corners[:, 1] - y)) < tol:
            tags.append(tag)
    if len(tags) != len(corners):
        raise RuntimeError(f"found {len(tags)} of the pillar's {len(corners)} grading points "
                           f"(corners, curvature jumps) in the model")
    return tags


def _extract(gmsh) -> tuple[np.ndarray, np.ndarray]:
    tags, coords, _ = gmsh.model.mesh.getNodes()
    order = np.argsort(tags)
    tags, xyz = tags[order], coords.reshape(-1, 3)[order]
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags] = np.arange(len(tags))
    types, _, nodes = gmsh.model.mesh.getElements(2)
    if list(types) != [2]:
        raise RuntimeError(f"expected only 3-node triangles, got gmsh element types {list(types)}")
    tri = index[np.asarray(nodes[0], dtype=np.int64)].reshape(-1, 3).T
    used = np.unique(tri)
    remap = np.full(len(tags), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return np.ascontiguousarray(xyz[used, :2].T), np.ascontiguousarray(remap[tri])
