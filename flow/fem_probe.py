"""Point evaluation of fields on quadratic (isoparametric) triangle meshes.

skfem has no element finder for ``MeshTri2``; here candidates are the elements with the
nearest centroids and the quadratic element map is inverted by Newton in each, so points in
the sliver between a curved pillar edge and its chord are located too.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from skfem import Basis


def probe_matrix(basis: Basis, pts: np.ndarray, candidates: int = 8) -> sp.csr_matrix:
    """Sparse matrix evaluating a (vector) field of ``basis`` at ``pts`` ``(n, 2)``.

    skfem has no element finder for quadratic meshes; candidates are the elements with the
    nearest centroids and the isoparametric map is inverted (Newton) in each, so points in the
    sliver between a curved pillar edge and its chord are found too.
    """
    mesh = basis.mesh
    if not hasattr(mesh, "_postarray_tree"):
        from scipy.spatial import cKDTree
        object.__setattr__(mesh, "_postarray_tree",
                           cKDTree(mesh.doflocs[:, mesh.t].mean(axis=1).T))
    nodes = mesh.doflocs[:, mesh.dofs.element_dofs]  # (2, 6, nt): vertices, then edges
    best = np.full(pts.shape[0], -1)
    best_out = np.full(pts.shape[0], np.inf)
    best_X = np.zeros((2, pts.shape[0]))
    done = 0
    for k in (candidates, 8 * candidates, 64 * candidates):  # more for points not yet found
        k = min(k, mesh.t.shape[1])  # (beside a large element, many small ones may be nearer)
        left = np.nonzero(best_out > 1e-9)[0]
        if left.size == 0 or done >= k:
            break
        _, cand = mesh._postarray_tree.query(pts[left], k=k)
        cand = np.atleast_2d(cand)
        for j in range(done, k):
            sub = np.nonzero(best_out[left] > 0)[0]  # points not yet inside an element
            if sub.size == 0:
                break
            todo = left[sub]
            X, outside = _inverse_p2(nodes[:, :, cand[sub, j]], pts[todo].T)
            better = outside < best_out[todo] - 1e-14
            sel = todo[better]
            best[sel], best_out[sel] = cand[sub[better], j], outside[better]
            best_X[:, sel] = X[:, better]
        done = k
    if np.any(best_out > 1e-9):
        raise ValueError(f"{int(np.sum(best_out > 1e-9))} point(s) are outside the mesh")
    X = best_X[:, :, None]
    phis = np.array([basis.elem.gbasis(basis.mapping, X, k, tind=best)[0]
                     for k in range(basis.Nbfun)]).flatten()
    comp = int(np.prod(basis._base_tensor_order))
    rows = np.tile(np.arange(comp * pts.shape[0]), basis.Nbfun)
    cols = basis.element_dofs[:, np.tile(best, comp)].flatten()
    return sp.coo_matrix((phis, (rows, cols)), shape=(comp * pts.shape[0], basis.N)).tocsr()


def _p2_shape(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """P2 Lagrange shape functions (vertices, then edges 01, 12, 02) and their gradients."""
    l1, l2, l3 = 1 - X[0] - X[1], X[0], X[1]
    phi = np.array([l1 * (2 * l1 - 1), l2 * (2 * l2 - 1), l3 * (2 * l3 - 1),
                    4 * l1 * l2, 4 * l2 * l3, 4 * l1 * l3])
    dX = np.array([1 - 4 * l1, 4 * l2 - 1, 0 * l1, 4 * (l1 - l2), 4 * l3, -4 * l3])
    dY = np.array([1 - 4 * l1, 0 * l1, 4 * l3 - 1, -4 * l2, 4 * l2, 4 * (l1 - l3)])
    return phi, np.stack([dX, dY])


def _inverse_p2(nodes: np.ndarray, x: np.ndarray, iters: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Invert the quadratic element maps ``nodes`` (2, 6, n) at ``x`` (2, n) by Newton.

    Returns local coordinates and how far outside the reference triangle they lie (0 inside);
    a map that does not converge reports ``inf``.
    """
    v = nodes[:, :3]
    J = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]], axis=1)  # affine start (2, 2, n)
    X = np.linalg.solve(J.transpose(2, 0, 1), (x - v[:, 0]).T[:, :, None])[:, :, 0].T
    for _ in range(iters):
        phi, dphi = _p2_shape(X)
        r = np.einsum("dkn,kn->dn", nodes, phi) - x
        Jn = np.einsum("dkn,ekn->nde", nodes, dphi)
        det = Jn[:, 0, 0] * Jn[:, 1, 1] - Jn[:, 0, 1] * Jn[:, 1, 0]
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        dx = (Jn[:, 1, 1] * r[0] - Jn[:, 0, 1] * r[1]) / det
        dy = (-Jn[:, 1, 0] * r[0] + Jn[:, 0, 0] * r[1]) / det
        X = X - np.clip(np.stack([dx, dy]), -1.0, 1.0)
        if np.max(np.abs(dx), initial=0.0) < 1e-15 and np.max(np.abs(dy), initial=0.0) < 1e-15:
            break  # affine elements: exact after the first step
    phi, _ = _p2_shape(X)
    res = np.hypot(*(np.einsum("dkn,kn->dn", nodes, phi) - x))
    scale = np.hypot(*(v[:, 1] - v[:, 0]))
    outside = np.maximum.reduce([-X[0], -X[1], X[0] + X[1] - 1, np.zeros(X.shape[1])])
    return X, np.where(res <= 1e-10 * scale, outside, np.inf)
