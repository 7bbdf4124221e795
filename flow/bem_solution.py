"""A solved BEM cell problem: velocity anywhere, superficial velocity, drag, residuals."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import bem_quadrature as Q
from .lattice import Lattice
from .solution import CellSolution, signed_distance

#: Nodes of the finest upsampling level (levels ``n 2^k`` up to at least this): it resolves
#: targets down to ``6 ds`` from the curve, 5.8e-4 a on the unit-diameter circle.
FINEST = 32768
#: Distances (units of the finest level's safe distance) of the points that anchor the
#: normal-line interpolation for targets even closer to the curve.
_ANCHORS = np.array([1.0, 1.4, 1.9, 2.5, 3.2, 4.0])


@dataclass
class BEMSolution(CellSolution):
    """BEM flow in one cell: unit solves and derived quantities (cf. :class:`flow.fem.FEMSolution`)."""

    lattice: Lattice
    settings: object
    boundary: object
    proxies: np.ndarray
    fields: list
    wall_s: float
    #: Max ``|u| / U`` on the curve between the nodes (set by :func:`flow.bem.solve`).
    no_slip: float = float("nan")
    _levels: dict = field(default_factory=dict, repr=False)

    @property
    def dofs(self) -> int:
        """Number of unknowns of the linear system."""
        return 2 * self.boundary.t.size + 3 + 2 * self.proxies.shape[0]

    def finish(self) -> None:
        """Build the upsampled levels and the superficial velocities of the unit solves."""
        shape, b = self.lattice.shape, self.boundary
        n = b.t.size
        levels = 1 + max(0, math.ceil(math.log2(FINEST / n)))
        geo = []
        for k in range(levels):
            t = np.linspace(0.0, 2 * np.pi, n << k, endpoint=False)
            x, d1 = shape.boundary(t).T, shape.boundary(t, 1).T
            sp = np.hypot(d1[:, 0], d1[:, 1])
            geo.append((x, np.column_stack([d1[:, 1], -d1[:, 0]]) / sp[:, None],
                        sp * 2 * np.pi / t.size))
        self._levels = {
            "nodes": np.vstack([g[0] for g in geo]), "normals": np.vstack([g[1] for g in geo]),
            "weights": np.concatenate([g[2] for g in geo]),
            "offsets": np.cumsum([0] + [n << k for k in range(levels)]).astype(np.int64),
            "spacing_max": np.array([g[2].max() for g in geo]),
        }
        S = self.lattice.spacing
        self._levels["shifts"] = np.array([[dx * S, dy * S] for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
        for f in self.fields:
            f.level_density = np.vstack([Q.upsample(f.density, 1 << k) for k in range(levels)])
            f.mean_velocity = self._mean_velocity(f)

    def _mean_velocity(self, f) -> np.ndarray:
        """``(1/S) int u_x dy`` over the left wall and ``(1/S) int u_y dx`` over the bottom wall."""
        S = self.lattice.spacing
        s, w = _gauss(S, panels=24, order=16)
        left = np.column_stack([np.full_like(s, -S / 2), s])
        bottom = np.column_stack([s, np.full_like(s, -S / 2)])
        return np.array([w @ self.unit_velocity(f, left)[:, 0],
                         w @ self.unit_velocity(f, bottom)[:, 1]]) / S

    def unit_velocity(self, f, pts: np.ndarray) -> np.ndarray:
        """Velocity of unit solve ``f`` at fluid points of the cell (no wrapping, no checks)."""
        pts = np.ascontiguousarray(pts, dtype=float)
        out = np.empty_like(pts)
        close = np.zeros(pts.shape[0], dtype=np.int64)
        L = self._levels
        Q.evaluate(pts, L["nodes"], L["normals"], L["weights"], f.level_density, L["offsets"],
                   L["spacing_max"], L["shifts"], f.centre, self.proxies, f.proxy, out, close)
        if np.any(close):
            idx = np.nonzero(close)[0]
            out[idx] = self._normal_line(f, pts[idx])
        return out

    def _normal_line(self, f, pts: np.ndarray) -> np.ndarray:
        """Polynomial in the normal distance through ``u = 0`` on the wall and anchors at safe
        distances; used for targets closer than the finest level resolves."""
        foot, normal, g = self.nearest_wall(pts)
        d0 = 1.2 * Q.SAFETY * self._levels["spacing_max"][-1]
        s = np.concatenate([[0.0], d0 * _ANCHORS])
        anchors = (foot[:, None, :] + s[None, 1:, None] * normal[:, None, :]).reshape(-1, 2)
        va = self.unit_velocity(f, anchors).reshape(pts.shape[0], -1, 2)
        vals = np.concatenate([np.zeros((pts.shape[0], 1, 2)), va], axis=1)
        V = np.vander(s / d0, increasing=True)
        coef = np.linalg.solve(V, vals.transpose(1, 0, 2).reshape(s.size, -1))
        basis = np.vander(g / d0, s.size, increasing=True)
        return np.einsum("nk,knd->nd", basis, coef.reshape(s.size, -1, 2))

    def nearest_wall(self, pts: np.ndarray):
        """Foot point, unit normal and distance to the nearest pillar (any of the 9 images)."""
        shape = self.lattice.shape
        best = None
        for c in self._levels["shifts"]:
            g, n = signed_distance(shape, pts - c)
            if best is None:
                best = (g, n, np.tile(c, (pts.shape[0], 1)))
            else:
                m = g < best[0]
                best[0][m], best[1][m], best[2][m] = g[m], n[m], c
        g, n, c = best
        return pts - g[:, None] * n, n, g

    def no_slip_residual(self) -> float:
        """Max ``|u| / U`` on the curve midway between the nodes (x-driven solve).

        Exterior limit of the Nystrom interpolant: ``tau(t)/2`` plus the trapezoid sum of the
        smooth self kernel (which is the principal value there) plus images, centre and proxies.
        """
        from .bem_kernels import pillar_velocity, stokeslet_velocity

        f, b = self.fields[0], self.boundary
        n = b.t.size
        t = b.t + np.pi / n
        x = self.lattice.shape.boundary(t).T
        tau_mid = Q.upsample(f.density, 2)[1::2]
        z = np.concatenate([f.density[:, 0], f.density[:, 1], f.centre])
        u = 0.5 * tau_mid
        for c in self._levels["shifts"]:
            u += (pillar_velocity(x, b, c) @ z).reshape(2, -1).T
        u += (stokeslet_velocity(x, self.proxies) @ f.proxy.T.ravel()).reshape(2, -1).T
        return float(np.max(np.hypot(u[:, 0], u[:, 1])) / np.linalg.norm(f.mean_velocity))


def _gauss(S: float, panels: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    g, gw = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(-S / 2, S / 2, panels + 1)
    half, mid = np.diff(edges) / 2, (edges[:-1] + edges[1:]) / 2
    return (mid[:, None] + half[:, None] * g).ravel(), (half[:, None] * gw).ravel()
