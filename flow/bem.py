"""Boundary-integral (BEM) Stokes solve of the doubly periodic cell, for any smooth pillar.

Method: the periodising scheme of Marple, Barnett, Gillman & Veerapaneni (SIAM J. Sci. Comput.
38, 2016) and Barnett, Marple, Veerapaneni & Zhao (CPAM 71, 2018). In the unit cell
``[-S/2, S/2]^2`` the velocity is represented by free-space potentials only::

    u = sum_{d in {-1,0,1}^2} (D[tau] + G F + R T)(x - d S) + sum_j G(x - y_j) xi_j,

a completed double layer (Power & Miranda 1987: the double layer ``D`` with density ``tau``
plus a Stokeslet ``F`` and rotlet ``T`` at the pillar centre) on the pillar and its 8 nearest
images, plus ``P`` proxy Stokeslets ``xi_j`` on a circle of radius ``R_p`` around the cell
that stand in for all farther images. The self interaction of the completed double layer is
smooth, so the periodic trapezoid rule on ``N`` boundary nodes is spectrally accurate without
any singular quadrature. The unknowns satisfy, in least squares,

- no slip at the ``N`` nodes (exterior limit ``u = tau/2 + PV D[tau] + ...``),
- periodicity of velocity and jump ``G S e`` of the traction between opposite cell walls
  (mean pressure gradient ``-G e``), at Gauss-Legendre points on the walls. Near-image
  contributions cancel between opposite walls, so only the far ones are evaluated there.

Why this route: it needs no periodic Green's function (no Ewald split to tune and verify), no
singular quadrature (the completed double layer's self kernel is smooth, with diagonal limit
``-(kappa/2pi) t t``), and nothing shape-specific, so any smooth :class:`flow.shapes.Shape`
works (non-smooth ones are refused; a C1 curve shows up in the no-slip residual). Measured:
drag within 3e-10 of the 10-digit references for ``c <= 0.6`` at ``N = 128 ... 256``, about
0.2-0.5 s per solve on one core; error falls like ``exp(-0.7 N)`` at ``c = 0.4``.
Drag ``D = F / (mu U) = G S^2 / U``, ``U`` the superficial velocity (flux through the left wall
over ``S``); the force balance ``F = G S^2`` on the Stokeslet strength is a built-in check.
Velocities near the pillar are evaluated by :mod:`flow.bem_quadrature` (upsampling).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

from . import bem_kernels as K
from .lattice import Lattice

log = logging.getLogger(__name__)

#: Default number of boundary nodes: drag within 1e-10 of the references for c <= 0.6.
DEFAULT_N = 256
#: No-slip residual (``|u| / U`` between the nodes) above which a solve is reported as
#: under-resolved: a C1-only curve (e.g. a rounded square) never gets below it.
NO_SLIP_WARN = 1e-6


@dataclass(frozen=True)
class BEMSettings:
    """Discretisation of the BEM solve."""

    #: Boundary nodes on the pillar (even).
    n_boundary: int = DEFAULT_N
    #: Proxy Stokeslets on the circle around the cell.
    n_proxy: int = 128
    #: Proxy-circle radius in units of the spacing ``S`` (encloses the cell, whose half-diagonal
    #: is ``0.707 S``, and stays clear of the second ring of images).
    proxy_radius: float = 1.1
    #: Gauss-Legendre panels and points per panel on each cell wall.
    wall_panels: int = 6
    wall_order: int = 16

    def __post_init__(self) -> None:
        if not (isinstance(self.n_boundary, int) and self.n_boundary >= 16 and self.n_boundary % 2 == 0):
            raise ValueError(f"n_boundary must be an even integer >= 16, got {self.n_boundary!r}")
        if not (isinstance(self.n_proxy, int) and self.n_proxy >= 8):
            raise ValueError(f"n_proxy must be an integer >= 8, got {self.n_proxy!r}")
        if not (0.75 < self.proxy_radius < 1.5):
            raise ValueError(f"proxy_radius must lie in (0.75, 1.5) spacings, got {self.proxy_radius!r}")
        for name in ("wall_panels", "wall_order"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")


@dataclass(frozen=True)
class Boundary:
    """Trapezoid-rule discretisation of the pillar curve."""

    t: np.ndarray
    #: Nodes, unit outward normals, unit tangents, ``(N, 2)``.
    x: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    #: Speed ``|x'(t)|`` and signed curvature.
    speed: np.ndarray
    curvature: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        return self.speed * (2 * np.pi / self.t.size)

    @classmethod
    def from_shape(cls, shape, n: int) -> Boundary:
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        x, d1, d2 = (shape.boundary(t, k).T for k in (0, 1, 2))
        speed = np.hypot(d1[:, 0], d1[:, 1])
        tangent = d1 / speed[:, None]
        normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
        curvature = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
        return cls(t, x, normal, tangent, speed, curvature)


def wall_points(spacing: float, settings: BEMSettings) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights on ``[-S/2, S/2]``."""
    g, gw = np.polynomial.legendre.leggauss(settings.wall_order)
    edges = np.linspace(-spacing / 2, spacing / 2, settings.wall_panels + 1)
    half = np.diff(edges) / 2
    mid = (edges[:-1] + edges[1:]) / 2
    return (mid[:, None] + half[:, None] * g).ravel(), (half[:, None] * gw).ravel()


def proxy_points(spacing: float, settings: BEMSettings) -> np.ndarray:
    s = np.linspace(0.0, 2 * np.pi, settings.n_proxy, endpoint=False)
    return settings.proxy_radius * spacing * np.column_stack([np.cos(s), np.sin(s)])


def _no_slip_rows(b: Boundary, S: float, proxies: np.ndarray) -> np.ndarray:
    n = b.t.size
    A = np.zeros((2 * n, 2 * n + 3))
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                A += K.pillar_velocity(b.x, b, np.array([dx * S, dy * S]))
    with np.errstate(divide="ignore", invalid="ignore"):  # diagonal replaced by its limit
        self_ = K.double_layer_velocity(b.x, b.x, b.normal, b.weights)
    idx = np.arange(n)
    for i in range(2):
        for k in range(2):
            diag = -b.curvature * b.tangent[:, i] * b.tangent[:, k] * b.weights / (2 * np.pi)
            self_[i * n + idx, k * n + idx] = diag + 0.5 * (i == k)
    A[:, :2 * n] += self_
    A[:, 2 * n:] += np.hstack([K.stokeslet_velocity(b.x, np.zeros((1, 2))),
                               K.rotlet_velocity(b.x, np.zeros(2))])
    return np.hstack([A, K.stokeslet_velocity(b.x, proxies)])


def _wall_rows(b: Boundary, S: float, settings: BEMSettings, proxies: np.ndarray) -> np.ndarray:
    """Velocity and traction discrepancy between opposite walls (x pair, then y pair)."""
    s, _ = wall_points(S, settings)
    rows = []
    for axis in (0, 1):
        lo = np.zeros((s.size, 2))
        lo[:, axis], lo[:, 1 - axis] = -S / 2, s
        hi = lo.copy()
        hi[:, axis] = S / 2
        nu = np.zeros_like(lo)
        nu[:, axis] = 1.0
        far = np.zeros(2)
        for d in (-1, 0, 1):  # images whose contributions do not cancel between the walls
            far[axis], far[1 - axis] = S, d * S
            sv = far * np.where(np.arange(2) == axis, -1, 1)
            vel = K.pillar_velocity(hi, b, sv) - K.pillar_velocity(lo, b, far)
            tra = K.pillar_traction(hi, nu, b, sv) - K.pillar_traction(lo, nu, b, far)
            if d == -1:
                V, T = vel, tra
            else:
                V, T = V + vel, T + tra
        PV = K.stokeslet_velocity(hi, proxies) - K.stokeslet_velocity(lo, proxies)
        PT = K.stokeslet_traction(hi, nu, proxies) - K.stokeslet_traction(lo, nu, proxies)
        rows += [np.hstack([V, PV]), np.hstack([T, PT])]
    return np.vstack(rows)


def _wall_rhs(S: float, settings: BEMSettings, e: np.ndarray) -> np.ndarray:
    """Zero velocity jump; traction jump ``G S (e . nu) nu`` (``G = 1``) across each wall pair."""
    m = wall_points(S, settings)[0].size
    rhs = []
    for axis in (0, 1):
        jump = np.zeros((2, m))
        jump[axis] = S * e[axis]
        rhs += [np.zeros(2 * m), jump.ravel()]
    return np.concatenate(rhs)




def _assemble(lattice: Lattice, settings: BEMSettings):
    b = Boundary.from_shape(lattice.shape, settings.n_boundary)
    proxies = proxy_points(lattice.spacing, settings)
    A = _no_slip_rows(b, lattice.spacing, proxies)
    W = _wall_rows(b, lattice.spacing, settings, proxies)
    rhs = [np.concatenate([np.zeros(A.shape[0]), _wall_rhs(lattice.spacing, settings, e)])
           for e in np.eye(2)]
    return b, proxies, np.vstack([A, W]), rhs


@dataclass
class BEMField:
    """One unit solve (mean pressure gradient ``-e``, viscosity 1)."""

    direction: np.ndarray
    #: Double-layer density at the nodes ``(N, 2)``, centre Stokeslet and rotlet ``(3,)``,
    #: proxy strengths ``(P, 2)``.
    density: np.ndarray
    centre: np.ndarray
    proxy: np.ndarray
    #: Superficial velocity vector (flux through a cell side over the spacing).
    mean_velocity: np.ndarray = None
    #: Least-squares residual of the discrete system, relative to the right-hand side.
    residual: float = 0.0
    #: Density on every upsampling level, concatenated (set by the solution).
    level_density: np.ndarray = None


def solve(lattice: Lattice, settings: BEMSettings | None = None):
    """Solve the x-driven (and, without 4-fold symmetry, y-driven) cell problem by BEM.

    Returns a :class:`flow.bem_solution.BEMSolution`.
    """
    from .bem_solution import BEMSolution

    if not lattice.shape.smooth:
        raise ValueError(f"shape {lattice.shape.kind!r} is not smooth: the BEM solve needs a smooth "
                         "pillar curve (its trapezoid rule is spectral only then); use the FEM solve")
    if not lattice.square:
        raise ValueError(f"spacing_y = {lattice.spacing_y!r}: the BEM solve's periodic sums are "
                         "those of a square cell (spacing_y unset); use the FEM solve "
                         "(a flow table picks it for rectangular cells)")
    settings = settings or BEMSettings()
    t0 = time.perf_counter()
    b, proxies, M, rhs = _assemble(lattice, settings)
    n, P = b.t.size, proxies.shape[0]
    scale = np.linalg.norm(M, axis=0)  # column equilibration for the rank-revealing QR
    ndir = 1 if lattice.shape.fourfold else 2
    B = np.column_stack(rhs[:ndir])
    with threadpool_limits(1):  # threaded BLAS on a loaded 2-core machine is 30x slower here
        z, *_ = scipy.linalg.lstsq(M / scale, B, cond=1e-14, lapack_driver="gelsy",
                                   check_finite=False)
    z /= scale[:, None]
    res = np.linalg.norm(M @ z - B, axis=0) / np.linalg.norm(B, axis=0)
    fields = [BEMField(e, np.column_stack([zi[:n], zi[n:2 * n]]), zi[2 * n:2 * n + 3],
                       np.column_stack([zi[2 * n + 3:2 * n + 3 + P], zi[2 * n + 3 + P:]]),
                       residual=float(r))
              for e, zi, r in zip(np.eye(2), z.T, res)]
    sol = BEMSolution(lattice, settings, b, proxies, fields, wall_s=0.0)
    sol.finish()
    sol.wall_s = time.perf_counter() - t0
    sol.no_slip = sol.no_slip_residual()
    if sol.no_slip > NO_SLIP_WARN:  # under-resolved, or a curve that is not smooth (C1 only)
        log.warning("BEM spacing=%g N=%d: no-slip residual %.1e between nodes exceeds %g; "
                    "increase n_boundary (or use the FEM solve for a non-smooth pillar)",
                    lattice.spacing, n, sol.no_slip, NO_SLIP_WARN)
    log.info("BEM spacing=%g N=%d: drag=%.12g residual=%.1e (%.2fs)", lattice.spacing, n,
             sol.drag, max(res), sol.wall_s)
    return sol
