"""Brenner's macrotransport cell problem for point tracers, by periodic P2 finite elements.

Tracers ``dx = v(x) dt + sqrt(2 D0) dW`` in the fluid ``Omega`` of one cell, reflected at the
pillar, ``v = Pe u`` with ``u`` the Stokes flow of superficial velocity ``e_Theta`` (units: ``a``,
``a^2 / D0``; physics.md section 6). With ``chi_k`` periodic and ``Y = x + chi(x)`` a martingale
plus ``U* t`` (Brenner 1980, Phil. Trans. R. Soc. A 297, 81)::

    D0 lap chi_k + v . grad chi_k = U*_k - v_k  in Omega,   n . (e_k + grad chi_k) = 0 on pillar,
    U* = <v>_fluid = Pe e_Theta / eps,   D*_kl = D0 <(e_k + grad chi_k) . (e_l + grad chi_l)>_fluid.

references.md section 2 writes the adjoint field (``b = chi`` of the reversed flow); its ``D*``
is the same. Discrete problem (periodic isoparametric P2, ``a(chi, w)`` skew-symmetric)::

    D0 (grad chi_k, grad w) - a(chi_k, w) + lam_k (1, w) = (v_k - U*_k, w) - D0 (d_k w),
    (chi_k, 1) = 0,     a(chi, w) = [(v . grad chi, w) - (v . grad w, chi)] / 2.

The skew form equals ``(v . grad chi, w)`` for an exactly solenoidal ``v`` and makes the
reversed-flow matrix the transpose, so the discrete ``D*`` of ``v`` and ``-v`` agree to
round-off. Taylor-Hood ``v`` is divergence-free only against P1, so ``lam_k`` (a shift of
``U*_k``) is of the size of that error rather than zero.
"""
from __future__ import annotations

import logging
import math
import numbers
import time
import weakref
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import BilinearForm, ElementTriP2, LinearForm, asm
from skfem.helpers import dot, grad

from flow import fem
from flow.lattice import Lattice

from .tensors import d_max  # noqa: F401  (re-exported: the cell problem's D_max)

log = logging.getLogger(__name__)

#: Default mesh size (units of ``a``), as passed to :func:`flow.fem.solve`.
DEFAULT_H = 0.05


@dataclass(frozen=True)
class CellProblemResult:
    """Long-time transport coefficients of point tracers from one cell solve."""

    #: ``D* / D0``, shape ``(2, 2)``, symmetric positive definite.
    dispersion: np.ndarray
    #: ``U*``, the discrete fluid mean of ``v`` (units ``D0 / a``), shape ``(2,)``.
    mean_velocity: np.ndarray
    peclet: float
    theta: float
    #: ``lambda / a``.
    spacing: float
    h: float
    #: Free scalar unknowns (periodic P2), without the multiplier.
    dofs: int
    #: Seconds spent in the call (a Stokes solve or operator assembly included when done).
    wall_s: float
    #: ``eps = 1 - c`` of the lattice.
    porosity: float


@BilinearForm
def _diffusion(chi, w, _):
    return dot(grad(chi), grad(w))


@BilinearForm
def _advection(chi, w, p):
    return 0.5 * (dot(p.v, grad(chi)) * w - dot(p.v, grad(w)) * chi)


@LinearForm
def _ones(w, _):
    return w


@LinearForm
def _grad_x(w, _):
    return grad(w)[0]


@LinearForm
def _grad_y(w, _):
    return grad(w)[1]


@LinearForm
def _drift_x(w, p):
    return p.v[0] * w


@LinearForm
def _drift_y(w, p):
    return p.v[1] * w


@dataclass(frozen=True)
class _Operators:
    """Reduced (periodic) matrices and loads of one flow solve; ``v`` enters linearly."""

    #: ``(grad chi, grad w)``.
    diffusion: sp.csr_matrix
    #: Skew advection matrix of each unit solve.
    advection: list[sp.csr_matrix]
    #: ``(u_k, w)`` of each unit solve, shape ``(n_fields, 2, n)``.
    drift: np.ndarray
    #: ``(1, w)``.
    mass: np.ndarray
    #: ``(d_k w)``, shape ``(2, n)``.
    grad_load: np.ndarray
    #: Discrete fluid area.
    area: float

    @classmethod
    def assemble(cls, flow: fem.FEMSolution) -> _Operators:
        bs = flow.basis_u.with_element(ElementTriP2())  # same mesh and quadrature points
        master = fem.periodic_map(bs.doflocs, np.zeros(bs.N, dtype=np.int64),
                                  flow.lattice.periods)
        P, _ = fem._restriction(master, np.array([], dtype=np.int64))
        vs = [flow.basis_u.interpolate(f.u) for f in flow.fields]
        mass = P.T @ asm(_ones, bs)
        return cls(
            diffusion=(P.T @ asm(_diffusion, bs) @ P).tocsr(),
            advection=[(P.T @ asm(_advection, bs, v=v) @ P).tocsr() for v in vs],
            drift=np.array([[P.T @ asm(form, bs, v=v) for form in (_drift_x, _drift_y)]
                            for v in vs]),
            mass=mass,
            grad_load=np.array([P.T @ asm(form, bs) for form in (_grad_x, _grad_y)]),
            area=float(mass.sum()),
        )


_OPERATORS: dict[int, _Operators] = {}


def _operators(flow: fem.FEMSolution) -> _Operators:
    """Operators of ``flow``, assembled once per flow object (dropped when it is)."""
    key = id(flow)
    if key not in _OPERATORS:
        _OPERATORS[key] = _Operators.assemble(flow)
        weakref.finalize(flow, _OPERATORS.pop, key, None)
    return _OPERATORS[key]


def solve_cell_problem(lattice: Lattice, peclet: float, theta: float = 0.0,
                       h: float = DEFAULT_H, flow: fem.FEMSolution | None = None
                       ) -> CellProblemResult:
    """Dispersion tensor and mean velocity of point tracers (module docstring; ``D0 = 1``).

    Parameters
    ----------
    lattice : the pillar array.
    peclet : ``Pe = U a / D0`` with ``U`` the superficial speed, ``>= 0``.
    theta : flow direction (radians from the x axis).
    h : mesh size of :func:`flow.fem.solve` (units of ``a``).
    flow : a :func:`flow.fem.solve` result of the same ``lattice`` and ``h`` with both unit
        solves (``use_symmetry=False``), so that a sweep over ``Pe`` and ``Theta`` shares one
        Stokes solve and one assembly; solved here when omitted.
    """
    t0 = time.perf_counter()
    _check_arguments(lattice, peclet, theta, h, flow)
    if flow is None:
        flow = fem.solve(lattice, h, use_symmetry=False)
    ops = _operators(flow)
    coef = peclet * flow.forcing_for(theta)
    A = ops.diffusion - sum(c * C for c, C in zip(coef, ops.advection))
    drift = np.tensordot(coef, ops.drift, axes=1)  # (v_k, w), shape (2, n)
    mean_velocity = drift.sum(axis=1) / ops.area
    rhs = drift - mean_velocity[:, None] * ops.mass - ops.grad_load
    chi, lam = _bordered_solve(A, ops.mass, rhs)
    G, X = ops.grad_load, chi
    D = np.eye(2) + (G @ X.T + X @ G.T + X @ (ops.diffusion @ X.T)) / ops.area
    wall = time.perf_counter() - t0
    log.info("cell problem spacing=%g Pe=%g theta=%g h=%g: D*/D0=%s U*=%s |lam|=%.2g dofs=%d "
             "(%.2fs)", lattice.spacing, peclet, theta, h, D.tolist(), mean_velocity.tolist(),
             np.abs(lam).max(), X.shape[1], wall)
    return CellProblemResult(0.5 * (D + D.T), mean_velocity, float(peclet), float(theta),
                             lattice.spacing, float(h), X.shape[1], wall, lattice.porosity)


def _bordered_solve(A: sp.csr_matrix, m: np.ndarray, rhs: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``A x + lam m = b``, ``m . x = 0`` for each row ``b`` of ``rhs``.

    Nonsingular because the symmetric part of ``A`` is the (semi-definite) diffusion matrix,
    whose kernel, the constants, the mean constraint removes.
    """
    K = sp.bmat([[A, m[:, None]], [m[None, :], None]], format="csc")
    sol = splu(K).solve(np.vstack([rhs.T, np.zeros((1, rhs.shape[0]))]))
    return sol[:-1].T, sol[-1]


def _check_arguments(lattice, peclet, theta, h, flow) -> None:
    if not isinstance(lattice, Lattice):
        raise TypeError(f"lattice must be a flow.lattice.Lattice, got {type(lattice).__name__}")
    if not (_is_finite(peclet) and peclet >= 0):
        raise ValueError(f"peclet must be a finite number >= 0, got {peclet!r}")
    if not _is_finite(theta):
        raise ValueError(f"theta must be a finite number (radians), got {theta!r}")
    if not (_is_finite(h) and h > 0):
        raise ValueError(f"h (mesh size) must be a finite number > 0, got {h!r}")
    if flow is None:
        return
    if not isinstance(flow, fem.FEMSolution):
        raise TypeError(f"flow must be a flow.fem.FEMSolution, got {type(flow).__name__}")
    if flow.lattice != lattice or flow.h != h:
        raise ValueError(f"flow must be solved for the same lattice and h (got spacing "
                         f"{flow.lattice.spacing:g}, h={flow.h:g}; want spacing "
                         f"{lattice.spacing:g}, h={h:g})")
    if len(flow.fields) != 2:
        raise ValueError("flow must hold both unit solves: call flow.fem.solve(lattice, h, "
                         "use_symmetry=False) (the rotated y solve is not on the mesh)")


def _is_finite(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
