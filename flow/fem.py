"""Taylor-Hood (P2/P1, isoparametric) finite-element Stokes solve of the periodic unit cell.

Discrete problem (Brezzi & Fortin; skfem's Stokes examples): find ``u`` in periodic P2 with
``u = 0`` on the pillar and periodic P1 ``p`` such that::

    mu (grad u, grad v) - (p, div v) = (G e, v),     (div u, q) = 0,

with ``G e`` the mean pressure gradient (body force) and the pressure gauge fixed at one node.
Periodicity is imposed exactly by identifying the degrees of freedom of opposite sides (gmsh
makes their nodes coincide); midside nodes of pillar edges are moved onto the true curve, so
the quadratic geometry does not cap the convergence at O(h^2).

Drag per pillar ``D = F / (mu U) = G S^2 / (mu U)`` with ``U`` the superficial velocity
``(1/S^2) int_fluid u . e``; permeability ``K = mu U / G`` (``K / S^2 = 1/D``).
"""
from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import (
    Basis,
    BilinearForm,
    ElementTriP1,
    ElementTriP2,
    ElementVector,
    Functional,
    LinearForm,
    MeshTri1,
    MeshTri2,
    asm,
)
from skfem.helpers import ddot, div, grad

from .fem_probe import probe_matrix
from .lattice import Lattice
from .mesh import CellMesh, MeshSizes, build_cell_mesh
from .obstacle_kernels import as_periods
from .solution import CellSolution

log = logging.getLogger(__name__)

#: Default mesh size (units of ``a``): drag within 1e-5 of the references for c in [0.05, 0.6].
DEFAULT_H = 0.08


@BilinearForm
def _viscous(u, v, _):
    return ddot(grad(u), grad(v))


@BilinearForm
def _pressure_div(u, q, _):
    return -div(u) * q


@Functional
def _mean_velocity(w):
    return w["u"]


@dataclass
class FEMField:
    """One unit solve: velocity and pressure for a unit mean pressure gradient along ``e``."""

    #: Direction of the driving pressure gradient.
    direction: np.ndarray
    u: np.ndarray
    p: np.ndarray
    #: Cell-averaged (superficial) velocity vector.
    mean_velocity: np.ndarray
    #: ``|| div u ||_L2 / || grad u ||_L2`` over the fluid (dimensionless divergence error).
    divergence_error: float


@dataclass
class FEMSolution(CellSolution):
    """FEM flow in one cell: unit solves; drag, Theta combination and velocity from
    :class:`flow.solution.CellSolution`."""

    lattice: Lattice
    basis_u: Basis
    basis_p: Basis
    fields: list[FEMField]
    dofs: int
    wall_s: float
    h: float

    @property
    def divergence_error(self) -> float:
        return max(f.divergence_error for f in self.fields)

    def unit_velocity(self, f: FEMField, pts: np.ndarray) -> np.ndarray:
        """Stored unit field ``f`` at fluid points ``pts`` ``(n, 2)`` of the centre cell (the
        probe matrix of the last point set is kept: the unit solves share it)."""
        pts = np.ascontiguousarray(pts, dtype=float)
        key = hashlib.sha1(pts.tobytes()).hexdigest() + str(pts.shape)
        if getattr(self, "_probe_key", None) != key:
            self._probe = probe_matrix(self.basis_u, pts)
            self._probe_key = key
        return (self._probe @ f.u).reshape(2, pts.shape[0]).T


def solve(lattice: Lattice, h: float = DEFAULT_H, sizes: MeshSizes | None = None,
          use_symmetry: bool = True) -> FEMSolution:
    """Solve the x-driven and y-driven cell problems.

    For a 4-fold symmetric pillar the y-driven solve is the x-driven one rotated, unless
    ``use_symmetry=False`` (then both are solved, which is what the Theta-independence check
    needs: the mesh itself is not exactly symmetric).
    """
    t0 = time.perf_counter()
    sizes = sizes or MeshSizes(h)
    cell = build_cell_mesh(lattice, sizes)
    mesh = _quadratic_mesh(cell)
    bu = Basis(mesh, ElementVector(ElementTriP2()), intorder=5)
    bp = bu.with_element(ElementTriP1())
    system = _System.assemble(bu, bp, lattice)
    rotate = lattice.shape.fourfold and lattice.square and use_symmetry
    directions = [np.array([1.0, 0.0])] + ([] if rotate else [np.array([0.0, 1.0])])
    fields = [system.solve(d) for d in directions]
    wall = time.perf_counter() - t0
    sol = FEMSolution(lattice, bu, bp, fields, system.n_free, wall, sizes.h)
    log.info("FEM spacing=%g h=%g: drag=%.10g dofs=%d (%.2fs)", lattice.spacing, sizes.h,
             sol.drag, sol.dofs, wall)
    return sol


def _quadratic_mesh(cell: CellMesh) -> MeshTri2:
    """P2 geometry: the nodes of pillar edges (midside ones especially) put on the exact curve."""
    m2 = MeshTri2.from_mesh(MeshTri1(cell.p, cell.t))
    dofs = m2.dofs.get_facet_dofs(_pillar_facets(m2, cell.lattice.periods)).flatten()
    doflocs = m2.doflocs.copy()
    g, n = cell.lattice.shape.signed_distance(doflocs[:, dofs].T)
    doflocs[:, dofs] -= (g[:, None] * n).T
    return replace(m2, doflocs=doflocs)


def _pillar_facets(mesh, periods) -> np.ndarray:
    """Boundary facets that are not on the cell sides (``periods``: the sides, or one side of
    a square cell)."""
    sx, sy = as_periods(periods)
    facets = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, facets]].mean(axis=1)
    tol = 1e-9 * sx
    on_side = (np.abs(np.abs(mid[0]) - sx / 2) < tol) | (np.abs(np.abs(mid[1]) - sy / 2) < tol)
    return facets[~on_side]


def periodic_map(doflocs: np.ndarray, component: np.ndarray, periods) -> np.ndarray:
    """Master index of every degree of freedom after identifying opposite cell sides.

    Right-side dofs map to the left-side dof with the same ``y`` and component, top to bottom;
    corners end on the bottom-left corner. Raises if a side dof has no partner (a mesh whose
    sides are not periodic).
    """
    sides = as_periods(periods)
    master = np.arange(doflocs.shape[1])
    tol = 1e-9 * sides[0]
    for axis in (0, 1):
        other = 1 - axis
        x = doflocs[:, master]  # positions of current masters
        lo = np.nonzero(np.abs(x[axis] + sides[axis] / 2) < tol)[0]
        hi = np.nonzero(np.abs(x[axis] - sides[axis] / 2) < tol)[0]
        keys = list(zip(component.tolist(), np.rint(x[other] / tol).astype(np.int64).tolist()))
        partner = {keys[i]: master[i] for i in lo}
        try:
            target = np.array([partner[keys[i]] for i in hi], dtype=master.dtype)
        except KeyError as exc:
            raise RuntimeError(f"mesh is not periodic along axis {axis}: no partner for {exc}")
        master = master.copy()
        master[hi] = target
    return master


def _restriction(master: np.ndarray, remove: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """Prolongation ``P`` (full <- free) for a periodic map with the ``remove`` masters zero."""
    masters = np.unique(master)
    keep = np.setdiff1d(masters, remove)
    col = np.full(master.size, -1)
    col[keep] = np.arange(keep.size)
    c = col[master]
    rows = np.nonzero(c >= 0)[0]
    P = sp.csr_matrix((np.ones(rows.size), (rows, c[rows])), shape=(master.size, keep.size))
    return P, keep


def _factorise(K: sp.csc_matrix, symmetric: bool):
    """Sparse LU of the saddle-point matrix.

    The symmetric mode (minimum degree on ``A^T + A``, diagonal pivots) is about 5x faster
    than SuperLU's default here; :meth:`_System.solve` checks the residual and falls back to
    partial pivoting if it is ever inaccurate.
    """
    opts = ({"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.0,
             "options": {"SymmetricMode": True}} if symmetric else {"permc_spec": "COLAMD"})
    try:
        return splu(K, **opts)
    except RuntimeError as exc:
        if symmetric:
            return _factorise(K, symmetric=False)
        raise RuntimeError(f"FEM system ({K.shape[0]} dofs) is singular: {exc}") from exc


@dataclass
class _System:
    """Factorised saddle-point system of the periodic cell with no slip on the pillar."""

    bu: Basis
    bp: Basis
    Pu: sp.csr_matrix
    Pp: sp.csr_matrix
    lu: object
    #: The cell's area (the mean velocity's denominator).
    area: float
    K: sp.csc_matrix

    @property
    def n_free(self) -> int:
        return self.Pu.shape[1] + self.Pp.shape[1]

    @classmethod
    def assemble(cls, bu: Basis, bp: Basis, lattice: Lattice) -> _System:
        S = lattice.periods
        comp = np.zeros(bu.N, dtype=np.int64)
        comp[bu.split_indices()[1]] = 1
        wall = bu.get_dofs(_pillar_facets(bu.mesh, S)).flatten()
        mu = periodic_map(bu.doflocs, comp, S)
        Pu, _ = _restriction(mu, np.unique(mu[wall]))
        mp = periodic_map(bp.doflocs, np.zeros(bp.N, dtype=np.int64), S)
        Pp, _ = _restriction(mp, np.array([mp[0]]))  # pressure gauge: p = 0 at one node
        A = Pu.T @ asm(_viscous, bu) @ Pu
        B = Pp.T @ asm(_pressure_div, bu, bp) @ Pu
        K = sp.bmat([[A, B.T], [B, None]], format="csc")
        return cls(bu, bp, Pu, Pp, _factorise(K, symmetric=True), lattice.cell_area, K)

    def solve(self, direction: np.ndarray) -> FEMField:
        e = np.asarray(direction, dtype=float)
        f = asm(LinearForm(lambda v, _: e[0] * v[0] + e[1] * v[1]), self.bu)
        rhs = np.concatenate([self.Pu.T @ f, np.zeros(self.Pp.shape[1])])
        x = self.lu.solve(rhs)
        if np.linalg.norm(self.K @ x - rhs) > 1e-10 * np.linalg.norm(rhs):
            log.warning("symmetric-mode LU inaccurate; refactorising with partial pivoting")
            self.lu = _factorise(self.K, symmetric=False)
            x = self.lu.solve(rhs)
        nu = self.Pu.shape[1]
        u, p = self.Pu @ x[:nu], self.Pp @ x[nu:]
        uh = self.bu.interpolate(u)
        mean = asm(_mean_velocity, self.bu, u=uh) / self.area
        div2 = asm(Functional(lambda w: div(w["u"]) ** 2), self.bu, u=uh)
        grad2 = asm(Functional(lambda w: ddot(grad(w["u"]), grad(w["u"]))), self.bu, u=uh)
        return FEMField(e, u, p, mean, float(np.sqrt(div2 / grad2)))


def export(sol: FEMSolution, path: str) -> None:
    """Write the unit solves as a quadratic-triangle VTU/XDMF file (meshio) for ParaView.

    Point data, normalised by the superficial speed (3 components, as ParaView expects):
    ``velocity_x_driven`` and, where it was solved rather than rotated, ``velocity_y_driven``;
    ``pressure_x_driven`` likewise normalised.
    """
    import meshio

    bu, mesh = sol.basis_u, sol.basis_u.mesh
    nodes = mesh.doflocs.T  # vertices, then edge nodes
    cells = mesh.dofs.element_dofs.T  # vertices then edges 01, 12, 02 = VTK triangle6 order
    data = {}
    for name, f in zip(("x_driven", "y_driven"), sol.fields):
        scale = 1.0 / float(np.linalg.norm(f.mean_velocity))
        u = np.zeros((nodes.shape[0], 3))
        u[:, :2] = np.concatenate([f.u[bu.nodal_dofs].T, f.u[bu.facet_dofs].T]) * scale
        data[f"velocity_{name}"] = u
        pv = f.p[sol.basis_p.nodal_dofs[0]] * scale
        edges = mesh.facets
        data[f"pressure_{name}"] = np.concatenate([pv, 0.5 * (pv[edges[0]] + pv[edges[1]])])
    meshio.write(path, meshio.Mesh(np.column_stack([nodes, np.zeros(len(nodes))]),
                                   [("triangle6", cells)], point_data=data))
