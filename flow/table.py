"""Tabulated cell flow: build from a cell solve, store, cache, and look up from numba.

The solve is the boundary-integral one (:mod:`flow.bem`, spectrally accurate) for a smooth
pillar, and the Taylor-Hood finite-element one (:mod:`flow.fem`) on a mesh graded toward the
corners and gaps where the BEM does not apply (corners, curvature jumps, user outlines):
:func:`table_method`. Everything after the solve is shared.

A :class:`FlowTable` holds the unit solves (mean pressure gradient along x, and along y unless
the pillar is 4-fold and mirror symmetric, when the y solve is the x solve rotated by 90
degrees). For a pillar with both mirror symmetries they are sampled on one quadrant (``u_x`` of
the x solve is even in x and y and ``u_y`` odd in both; the y solve the other way round) and
unfolded; otherwise on the whole (periodic) cell. The samples are

- a Cartesian grid of ``n`` intervals per quadrant side (``h = S / (2 n)``),
- a boundary-fitted band ``x = (R(theta) + rho) e(theta)``, ``m = 2 n`` angle intervals per
  quadrant, ``rho`` in ``[0, 7 h]`` with spacing ``h/2``; the lookup uses it for ``rho < 5 h``
  (the pillar must be star-shaped about its centre).

:class:`LatticeFlow` combines the unit solves so that the superficial velocity is
``(cos Theta, sin Theta)`` and implements :class:`flow.field.VelocityField`.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from . import table_kernels as TK
from .field import INTERPOLANT_KINDS, VelocityField
from .lattice import Lattice
from .shapes import FILE_KINDS

log = logging.getLogger(__name__)

#: Version of the table file layout (:mod:`flow.table_store`); bump when the arrays or their
#: meaning change.
FORMAT = 1
#: Default grid intervals per quadrant side.
DEFAULT_GRID = 256
#: Default interpolation (see :data:`flow.table_kernels.INTERPOLANTS`).
DEFAULT_INTERPOLATION = "bicubic-band"
#: Band geometry in units of the Cartesian spacing ``h``: lookup threshold, extent, spacing.
#: These are the default; a pillar whose sides meet the rays from its centre at a shallow angle
#: (sharp tips) gets a wider band, the first of :data:`BAND_WIDTHS` whose Cartesian stencils
#: stay in the fluid (:func:`band_for`), with ``extent = w + BAND_EXTENT - BAND_W``.
BAND_W, BAND_EXTENT, BAND_DR = 5.0, 7.0, 0.5
BAND_WIDTHS = (5.0, 6.0, 8.0, 10.0, 12.0, 16.0)
#: Largest BEM no-slip residual (``|u| / U`` on the wall) accepted for building a table.
TABLE_NO_SLIP = 1e-8
#: Samples of the star-shaped radius ``R(theta)`` over a full turn.
N_RADIUS = 4096
#: Cell solvers a table can be built from (:func:`table_method` picks one per pillar).
TABLE_METHODS = ("bem", "fem")


def fem_table_sizes():
    """The FEM mesh of a table built by FEM: ``h = 0.04`` with the corner grading of
    :class:`flow.mesh.MeshSizes` down to 1e-3 of the wall size (measured on the triangle at
    ``lambda/a = 1.2``: drag within 1e-5 of the ``h = 0.02`` solve, against 5e-3 ungraded)."""
    from .mesh import MeshSizes

    return MeshSizes(0.04, corner_ratio=1e-3)


def table_method(lattice: Lattice) -> str:
    """``bem`` for a smooth pillar in a square cell (its trapezoid rule is spectral only on
    smooth curves, its periodic sums are a square cell's), ``fem`` otherwise."""
    return "bem" if lattice.shape.smooth and lattice.square else "fem"


def star_radius(shape, theta: np.ndarray) -> np.ndarray:
    """``R(theta)``: distance from the centre to the boundary along the ray at ``theta``.

    Newton on the boundary parameter, started from the nearest of dense samples; raises if the
    shape is not star-shaped about its centre (the ray meets the curve twice).
    """
    t = np.linspace(0.0, 2 * np.pi, 8192, endpoint=False)
    b = shape.boundary(t)
    angle = np.arctan2(b[1], b[0])
    closed = np.unwrap(np.append(angle, angle[0]))  # once around, back to the first sample
    phi = closed[:-1]
    if np.any(np.diff(closed) <= 0) or not math.isclose(closed[-1] - closed[0], 2 * np.pi,
                                                         rel_tol=1e-9):
        raise ValueError("the flow table needs a pillar that is star-shaped about its centre "
                         "(every ray from the centre crosses the boundary once; the table's "
                         "wall band is x = (R(theta) + rho) e(theta))")
    phi0 = np.arctan2(b[1, 0], b[0, 0])
    target = phi0 + (np.asarray(theta) - phi0) % (2 * np.pi)
    tt = np.interp(target, np.append(phi, phi[0] + 2 * np.pi), np.append(t, 2 * np.pi))
    for _ in range(30):  # solve x(t) sin(theta) - y(t) cos(theta) = 0
        x, d = shape.boundary(tt), shape.boundary(tt, 1)
        f = x[0] * np.sin(target) - x[1] * np.cos(target)
        df = d[0] * np.sin(target) - d[1] * np.cos(target)
        step = f / df
        tt -= step
        if np.max(np.abs(step)) < 1e-15:
            break
    x = shape.boundary(tt)
    return np.hypot(x[0], x[1])


@dataclass
class FlowTable:
    """Sampled unit solves (quadrant or whole cell) plus metadata (see the module docstring)."""

    lattice: Lattice
    #: Grid intervals per quadrant side.
    n: int
    #: ``(k, n+1, n+1, 2)`` (quadrant) or ``(k, 2n, 2n, 2)`` (cell) Cartesian samples of the
    #: ``k`` stored unit solves (0 inside the pillar).
    cart: np.ndarray
    #: ``(k, 2n+1, nrho+1, 2)`` (quadrant) or ``(k, 8n, nrho+1, 2)`` band samples (row
    #: ``rho = 0`` is the wall).
    band: np.ndarray
    #: Superficial velocity of each unit solve (columns), ``(2, 2)``.
    mean_velocity: np.ndarray
    metadata: dict = field(default_factory=dict)

    @property
    def quadrant(self) -> bool:
        """Sampled on one quadrant (pillar with both mirror symmetries)?"""
        return quadrant_domain(self.lattice)

    @property
    def h(self) -> float:
        return self.lattice.spacing / (2 * self.n)

    @property
    def n_y(self) -> int:
        """Grid intervals per quadrant side along y (``n`` in a square cell)."""
        return grid_y(self.lattice, self.n)

    @property
    def h_y(self) -> float:
        return self.lattice.period_y / (2 * self.n_y)

    @property
    def band_geometry(self) -> dict:
        """The band's geometry in units of ``h`` (``w``, ``extent``, ``drho``)."""
        return self.metadata.get("band", {"w": BAND_W, "extent": BAND_EXTENT, "drho": BAND_DR})

    @property
    def nrho(self) -> int:
        return round(self.band_geometry["extent"] / self.band_geometry["drho"])

    @property
    def interpolation(self) -> str:
        return self.metadata.get("interpolation", DEFAULT_INTERPOLATION)

    @property
    def drag(self) -> float:
        return float(self.metadata["drag"])


def quadrant_domain(lattice: Lattice) -> bool:
    return lattice.shape.mirror_symmetric


def grid_y(lattice: Lattice, n: int) -> int:
    """Intervals per quadrant side along y: ``n`` in a square cell; in a rectangular one the
    nearest to the x grid's spacing, ``round(n S_y / S_x)``."""
    return n if lattice.square else max(1, round(n * lattice.period_y / lattice.spacing))


def _rotated_y(lattice: Lattice) -> bool:
    """Is the y solve the x solve turned by 90 degrees (4-fold pillar, square cell)?"""
    return lattice.shape.fourfold and lattice.square


def sample_nodes(lattice: Lattice, n: int, extent: float = BAND_EXTENT
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Cartesian and band nodes: quadrant ``(n+1, m+1, 2)``, ``(2n+1, nrho+1, 2)``, or whole
    cell ``(2n, 2m, 2)``, ``(8n, nrho+1, 2)`` (periodic, no repeated end nodes; ``m`` =
    :func:`grid_y`, ``n`` in a square cell); the band reaches ``extent h`` from the wall."""
    h = lattice.spacing / (2 * n)
    m = grid_y(lattice, n)
    hy = lattice.period_y / (2 * m)
    if quadrant_domain(lattice):
        q, qy = np.arange(n + 1) * h, np.arange(m + 1) * hy
        th = np.linspace(0.0, np.pi / 2, 2 * n + 1)
    else:
        q = -lattice.spacing / 2 + np.arange(2 * n) * h
        qy = -lattice.period_y / 2 + np.arange(2 * m) * hy
        th = np.arange(8 * n) * np.pi / (4 * n)
    cart = np.stack(np.meshgrid(q, qy, indexing="ij"), axis=-1)
    rho = np.arange(round(extent / BAND_DR) + 1) * BAND_DR * h
    R = star_radius(lattice.shape, th)
    r = R[:, None] + rho[None, :]
    band = np.stack([r * np.cos(th)[:, None], r * np.sin(th)[:, None]], axis=-1)
    return cart, band


def build(lattice: Lattice, n: int = DEFAULT_GRID, interpolation: str = DEFAULT_INTERPOLATION,
          bem_settings=None, method: str | None = None, fem_sizes=None,
          solution=None) -> FlowTable:
    """Solve the cell and tabulate the unit solves (see the module docstring).

    ``method`` (default :func:`table_method`) is ``bem`` (``bem_settings``) or ``fem``
    (``fem_sizes``, default :func:`fem_table_sizes`). ``solution``: a FEM solve of this
    lattice on ``fem_sizes`` already at hand (a convergence study tabulates its own solves).
    """
    from .solution import signed_distance

    method = table_method(lattice) if method is None else method
    if method not in TABLE_METHODS:
        raise ValueError(f"method must be one of {TABLE_METHODS}, got {method!r}")
    _check_table_args(lattice, n, interpolation)
    t0 = time.perf_counter()
    if method == "bem":
        from . import bem

        sol = bem.solve(lattice, bem_settings)
        if not sol.no_slip <= TABLE_NO_SLIP:
            raise RuntimeError(f"BEM solve too inaccurate for a table: no-slip residual "
                               f"{sol.no_slip:.1e} > {TABLE_NO_SLIP:g} (increase n_boundary; the "
                               f"pillar curve must be smooth)")
        settings = {"bem": asdict(sol.settings)}
    else:
        from . import fem

        sizes = fem_sizes or fem_table_sizes()
        sol = fem.solve(lattice, sizes=sizes) if solution is None else solution
        if solution is not None and (solution.lattice != lattice or solution.h != sizes.h):
            raise ValueError("solution must be the FEM solve of this lattice on fem_sizes")
        settings = {"fem": asdict(sizes), "dofs": sol.dofs,
                    "divergence_error": sol.divergence_error}
    band_geometry = band_for(lattice, n)
    cart_x, band_x = sample_nodes(lattice, n, band_geometry["extent"])
    g, _ = signed_distance(lattice.shape, cart_x.reshape(-1, 2))
    fluid = g > 0
    if quadrant_domain(lattice) and _rotated_y(lattice):
        stored = sol.fields[:1]
    else:
        stored = sol.unit_fields()
    cart = np.zeros((len(stored),) + cart_x.shape)
    band = np.zeros((len(stored),) + band_x.shape)
    for k, f in enumerate(stored):  # point set by point set (a FEM solve reuses its probe)
        c = np.zeros((fluid.size, 2))
        c[fluid] = sol.field_velocity(f, cart_x.reshape(-1, 2)[fluid])
        cart[k] = c.reshape(cart_x.shape)
    band_pts = band_x[:, 1:].reshape(-1, 2)
    half = 0.5 * np.array(lattice.periods)
    out = np.any(np.abs(band_pts) >= half, axis=1)  # a band may reach past the cell's side:
    band_pts = np.where(out[:, None], sol.wrap(band_pts), band_pts)  # only those move
    for k, f in enumerate(stored):
        band[k, :, 1:] = sol.field_velocity(f, band_pts).reshape(band_x[:, 1:].shape)
    mean = np.column_stack([f.mean_velocity for f in sol.unit_fields()])
    wall = time.perf_counter() - t0
    meta = _metadata(lattice, n, interpolation, sol, wall, method, settings, band_geometry)
    log.info("table spacing=%g n=%d (%s) built in %.1fs", lattice.spacing, n, method, wall)
    return FlowTable(lattice, n, cart, band, mean, meta)


def band_for(lattice: Lattice, n: int) -> dict:
    """The narrowest band of :data:`BAND_WIDTHS` that passes :func:`check_stencils` (and fits
    the gap): ``{"w", "extent", "drho"}`` in units of ``h``; raises with the last failure."""
    h = lattice.spacing / (2 * n)
    err = None
    for w in BAND_WIDTHS:
        extent = w + BAND_EXTENT - BAND_W
        if extent * h >= lattice.min_gap:
            break
        try:
            check_stencils(lattice, n, w)
        except RuntimeError as exc:
            err = exc
            continue
        return {"w": w, "extent": extent, "drho": BAND_DR}
    raise err or RuntimeError(f"no band of {BAND_WIDTHS} h fits the gap {lattice.min_gap:g} "
                              f"at grid n={n}")


def check_stencils(lattice: Lattice, n: int, w: float = BAND_W) -> None:
    """Raise unless every Cartesian cell that may hold a point beyond the band (``rho >= w``,
    ``w`` in units of ``h``) has its whole 4 x 4 cubic stencil in the fluid (corners within
    ``2 h`` of ``w`` count)."""
    from numpy.lib.stride_tricks import sliding_window_view as windows

    S, h = lattice.spacing, lattice.spacing / (2 * n)
    Sy, m = lattice.period_y, grid_y(lattice, n)
    hy = Sy / (2 * m)
    x = -S / 2 + h * np.arange(-1, 2 * n + 2)
    y = -Sy / 2 + hy * np.arange(-1, 2 * m + 2)
    X, Y = np.meshgrid(x, y, indexing="ij")
    X, Y = (X + S / 2) % S - S / 2, (Y + Sy / 2) % Sy - Sy / 2
    thr = np.arange(N_RADIUS + 1) * 2 * np.pi / N_RADIUS
    R = star_radius(lattice.shape, thr[:-1])
    rho = np.hypot(X, Y) - np.interp(np.arctan2(Y, X) % (2 * np.pi), thr, np.append(R, R[0]))
    corner_max = windows(rho[1:-1, 1:-1], (2, 2)).max(axis=(-1, -2))
    stencil_min = windows(rho, (4, 4)).min(axis=(-1, -2))
    suspect = np.argwhere((corner_max >= (w - 2) * h) & (stencil_min <= 0))
    sub = (np.arange(9) + 0.5) / 9 * h  # those cells: do points with rho >= w really occur?
    px = -S / 2 + suspect[:, :1, None] * h + sub[None, :, None] + 0 * sub[None, None, :]
    py = -Sy / 2 + suspect[:, 1:, None] * hy + 0 * sub[None, :, None] + sub[None, None, :] * hy / h
    sr = np.hypot(px, py) - np.interp(np.arctan2(py, px) % (2 * np.pi), thr, np.append(R, R[0]))
    bad = (sr >= w * h).any(axis=(1, 2))
    if np.any(bad):
        raise RuntimeError(f"{int(bad.sum())} grid cell(s) outside the wall band have cubic stencils "
                           f"reaching into the pillar (shape too eccentric for band width "
                           f"{w:g} h)")


def _check_table_args(lattice: Lattice, n: int, interpolation: str) -> None:
    if not (isinstance(n, (int, np.integer)) and 8 <= n <= 4096):
        raise ValueError(f"grid n (intervals per quadrant side) must be an integer in [8, 4096], got {n!r}")
    if interpolation not in TK.INTERPOLANTS:
        raise ValueError(f"interpolation must be one of {sorted(TK.INTERPOLANTS)}, got {interpolation!r}")
    h = lattice.spacing / (2 * n)
    if BAND_EXTENT * h >= lattice.min_gap:
        raise ValueError(f"grid n={n} is too coarse for the gap {lattice.min_gap:g}: the wall band "
                         f"({BAND_EXTENT:g} h) must be narrower than the gap; use n > "
                         f"{math.ceil(BAND_EXTENT * lattice.spacing / (2 * lattice.min_gap))}")


def _metadata(lattice: Lattice, n: int, interpolation: str, sol, wall: float, method: str,
              settings: dict, band: dict) -> dict:
    from datetime import UTC, datetime

    from .version import code_version

    return {
        "format": FORMAT, "code_version": code_version(), "spacing": lattice.spacing,
        **({} if lattice.square else {"spacing_y": lattice.spacing_y,
                                      "resolution_y": grid_y(lattice, n)}),
        "shape": lattice.shape.params(), "shape_digest": lattice.shape.digest(),
        **({"outline": lattice.shape._v.tolist()} if lattice.shape.kind in FILE_KINDS else {}),
        "method": method, **settings,
        "domain": "quadrant" if quadrant_domain(lattice) else "cell",
        "resolution": n, "band": band,
        "interpolation": interpolation, "drag": sol.drag,
        "created": datetime.now(UTC).isoformat(timespec="seconds"), "build_s": wall,
    }


def _unfold_cart(q: np.ndarray, odd: int) -> np.ndarray:
    """Quadrant ``(n+1, m+1, 2)`` -> padded full cell ``(2n+3, 2m+3, 2)``; component ``odd``
    changes sign under each mirror."""
    def mirror(n):
        ix = (np.arange(2 * n + 3) - 1) % (2 * n) - n
        return np.abs(ix), np.where(ix < 0, -1.0, 1.0)

    (a, sgn), (b, sgn_y) = mirror(q.shape[0] - 1), mirror(q.shape[1] - 1)
    full = q[a][:, b].copy()
    full[..., odd] *= sgn[:, None] * sgn_y[None, :]
    return full


def _unfold_band(q: np.ndarray, odd: int) -> np.ndarray:
    """Quadrant band ``(m+1, nr+1, 2)`` -> padded full turn ``(4m+3, nr+1, 2)``."""
    m = q.shape[0] - 1
    j = (np.arange(4 * m + 3) - 1) % (4 * m)
    quad = j // m
    idx = np.select([quad == 0, quad == 1, quad == 2], [j, 2 * m - j, j - 2 * m], 4 * m - j)
    sx = np.where((quad == 1) | (quad == 2), -1.0, 1.0)
    sy = np.where(quad >= 2, -1.0, 1.0)
    full = q[idx].copy()
    full[..., odd] *= (sx * sy)[:, None]
    return full


def _rotate(cart: np.ndarray, band: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """y solve of a 4-fold pillar from the padded x solve: ``u_y(x) = R u_x(R^T x)``."""
    P, Q = np.meshgrid(np.arange(2 * n + 3), np.arange(2 * n + 3), indexing="ij")
    ix, iy = (P - 1) % (2 * n), (Q - 1) % (2 * n)
    src = cart[iy + 1, (2 * n - ix) % (2 * n) + 1]
    rc = np.stack([-src[..., 1], src[..., 0]], axis=-1)
    m4 = band.shape[0] - 3
    j = (np.arange(m4 + 3) - 1) % m4
    sb = band[(j - m4 // 4) % m4 + 1]
    rb = np.stack([-sb[..., 1], sb[..., 0]], axis=-1)
    return rc, rb


def _pad_periodic(a: np.ndarray) -> np.ndarray:
    """Whole-cell samples ``(p, ...)`` -> padded by one node before and two after."""
    return a[(np.arange(a.shape[0] + 3) - 1) % a.shape[0]]


def full_fields(table: FlowTable) -> list[tuple[np.ndarray, np.ndarray]]:
    """Padded full-cell (Cartesian, band) arrays of the x and y unit solves."""
    if not table.quadrant:
        return [(_pad_periodic(_pad_periodic(c).swapaxes(0, 1)).swapaxes(0, 1), _pad_periodic(b))
                for c, b in zip(table.cart, table.band)]
    out = [(_unfold_cart(table.cart[k], 1 - k), _unfold_band(table.band[k], 1 - k))
           for k in range(table.cart.shape[0])]
    if len(out) == 1:
        out.append(_rotate(*out[0], table.n))
    return out


def pack(table: FlowTable, theta: float) -> np.ndarray:
    """Flat ``float64`` data of the flow with superficial velocity ``(cos, sin) theta``."""
    coef = np.linalg.solve(table.mean_velocity, [math.cos(theta), math.sin(theta)])
    (c0, b0), (c1, b1) = full_fields(table)
    cart, band = coef[0] * c0 + coef[1] * c1, coef[0] * b0 + coef[1] * b1
    rad = star_radius(table.lattice.shape, np.arange(N_RADIUS) * 2 * np.pi / N_RADIUS)
    rad = rad[(np.arange(N_RADIUS + 3) - 1) % N_RADIUS]
    h = table.h
    parts = [cart[..., 0].ravel(), cart[..., 1].ravel(), band[..., 0].ravel(),
             band[..., 1].ravel(), rad]
    offsets = np.cumsum([TK.HEADER] + [p.size for p in parts])[:-1]
    head = np.zeros(TK.HEADER)
    head[:TK.H_CUX] = [table.lattice.spacing, table.n, h, 2 * table.n, np.pi / (4 * table.n),
                       table.nrho, table.band_geometry["drho"] * h,
                       table.band_geometry["w"] * h, N_RADIUS,
                       2 * np.pi / N_RADIUS]
    head[TK.H_CUX:TK.H_RAD + 1] = offsets
    head[TK.H_SY:TK.H_HY + 1] = [table.lattice.period_y, table.n_y, table.h_y]
    return np.concatenate([head] + parts)


class LatticeFlow(VelocityField):
    """Tabulated lattice flow at mean-flow angle ``theta`` (radians), normalised by ``u_inf``."""

    def __init__(self, table: FlowTable, theta: float = 0.0, interpolation: str | None = None):
        interpolation = interpolation or table.interpolation
        if interpolation not in TK.INTERPOLANTS:
            raise ValueError(f"interpolation must be one of {sorted(TK.INTERPOLANTS)}, "
                             f"got {interpolation!r}")
        if not math.isfinite(theta):
            raise ValueError(f"theta must be a finite angle in radians, got {theta!r}")
        self.table, self.theta, self.interpolation = table, float(theta), interpolation
        self._data = pack(table, self.theta)

    def kernel(self):
        return INTERPOLANT_KINDS[self.interpolation], self._data
