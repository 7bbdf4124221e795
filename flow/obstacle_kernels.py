"""Signed distance and outward normal of one obstacle, as pure numba kernels.

Every shape kernel has the signature ``fn(params float64[:], x, y) -> (g, nx, ny)``: ``g`` is the
signed distance from ``(x, y)`` to the shape's boundary (positive in the fluid, negative inside
the pillar) and ``(nx, ny)`` the unit gradient of ``g`` (the outward normal at the nearest
boundary point). Each has a plain NumPy reference ``*_reference`` of the same signature that
also accepts arrays ``x``, ``y`` (used by the vectorised ``Shape.signed_distance``); a test
asserts they agree. ``params`` layouts:

- circle: ``[r]``                          ``g = |x| - r``
- ellipse: ``[semi_x, semi_y, cos, sin]``  (semi-axes along the body axes, turned by the
  angle whose cosine and sine close the array) nearest point by Eberly's root of
  ``G(s) = (r0 z0 / (s + r0))^2 + (z1 / (s + 1))^2 - 1`` (D. Eberly, *Distance from a point to an
  ellipse*, Geometric Tools 2013), solved for ``u = s + 1`` by safeguarded Newton to machine
  precision (the reference: plain bisection)
- rounded square: ``[half_side, corner_radius, cos, sin]``  (turned like the ellipse) ``g = |max(q, 0)| + min(max(q_x, q_y), 0) - r``
  with ``q = (|x|, |y|) - (half_side - r)`` (exact for a convex rounded box)
- rounded polygon: ``[r, polygon...]`` a convex polygon's corners rounded by ``r``: the
  polygon's ``g`` minus ``r`` (exact: the set within ``r`` of a convex polygon)
- polygon: ``[n, x_0, y_0, ..., x_{n-1}, y_{n-1}, k, corners...]`` (counter-clockwise; from
  :func:`polygon_params`) exact distance to the nearest side; inside a side the sign is the
  side of its line, at a vertex it is + for a convex and - for a reflex vertex (the reference
  uses the even-odd crossing rule instead). The ``k`` convex vertices follow, eight numbers
  each (:data:`CORNER_WIDTH`): the vertex, its outward bisector and the unit directions of its
  two sides, for :func:`segment_corner` (a segment between two outside nodes can cut a corner)

A turned shape is evaluated in its body frame: the point turned back by the angle, the normal
turned forward (:func:`_to_body`, :func:`_from_body`).

Integrators take a shape as an integer kind (:data:`SHAPE_CIRCLE` ...) and its ``params``, and
:func:`shape_gap` dispatches on the kind: a kernel that took the shape's function as an argument
would be typed by that function object, which differs in every process, so numba's on-disk
cache would miss and recompile it (minutes for the contact loop) in every process. A new shape
adds its kernel, a kind and a branch of :func:`shape_gap`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def circle_gap(params, x, y):
    rho = math.hypot(x, y)
    if rho > 0.0:
        return rho - params[0], x / rho, y / rho
    return -params[0], 1.0, 0.0


def circle_gap_reference(params, x, y):
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    rho = np.hypot(x, y)
    safe = np.where(rho > 0, rho, 1.0)
    return rho - params[0], np.where(rho > 0, x / safe, 1.0), np.where(rho > 0, y / safe, 0.0)


@njit(cache=True)
def _ellipse_root(d0, n0, z1, g):
    """Root ``u = s + 1 > 0`` of ``G = (n0 / (u + d0))^2 + (z1 / u)^2 - 1``, ``d0 = r0 - 1 >= 0``.

    Solving for ``u`` rather than ``s`` keeps full relative precision of ``x1 = y1 / u`` when
    ``u`` is small (inside points near the major axis). ``G`` is convex and decreasing on
    ``u > 0``, so Newton from the left bracket end never overshoots; a bisection step per
    iteration bounds the cost where Newton creeps (points near an axis).
    """
    lo = z1
    hi = 1.0 if g < 0.0 else math.hypot(n0, z1)
    for _ in range(200):
        a, b = n0 / (lo + d0), z1 / lo
        f = a * a + b * b - 1.0
        if f <= 0.0:
            return lo
        df = -2.0 * (a * a / (lo + d0) + b * b / lo)
        newton = lo - f / df
        mid = 0.5 * (lo + hi)
        a, b = n0 / (mid + d0), z1 / mid
        if a * a + b * b - 1.0 > 0.0:
            nxt = max(newton, mid)
        else:
            hi = mid
            nxt = newton
        if nxt <= lo:  # converged to rounding
            return lo
        if nxt >= hi:  # root within rounding of hi
            return hi
        lo = nxt
    return lo


@njit(cache=True)
def _ellipse_quadrant(e0, e1, y0, y1):
    """Nearest boundary point ``(x0, x1)`` for ``e0 >= e1 > 0`` and ``y0, y1 >= 0``."""
    if y1 > 0.0:
        if y0 > 0.0:
            z0, z1 = y0 / e0, y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g == 0.0:
                return y0, y1
            r0 = (e0 / e1) ** 2
            d0 = (e0 - e1) * (e0 + e1) / (e1 * e1)
            u = _ellipse_root(d0, r0 * z0, z1, g)
            return r0 * y0 / (u + d0), y1 / u
        return 0.0, e1
    numer, denom = e0 * y0, e0 * e0 - e1 * e1
    if numer < denom:  # inside, off-axis nearest point (beyond the evolute's cusp)
        xde = numer / denom
        return e0 * xde, e1 * math.sqrt(max(0.0, 1.0 - xde * xde))
    return e0, 0.0


@njit(cache=True)
def _to_body(c, s, x, y):
    """Point ``(x, y)`` turned by minus the angle with cosine ``c`` and sine ``s``."""
    return c * x + s * y, -s * x + c * y


@njit(cache=True)
def _from_body(c, s, g, nx, ny):
    """Gap and body-frame normal with the normal turned forward by the angle."""
    return g, c * nx - s * ny, s * nx + c * ny


def _to_body_reference(params, x, y):
    c, s = float(params[2]), float(params[3])
    return c * x + s * y, -s * x + c * y


def _from_body_reference(params, g, nx, ny):
    c, s = float(params[2]), float(params[3])
    return g, c * nx - s * ny, s * nx + c * ny


@njit(cache=True)
def ellipse_gap(params, x, y):
    bx, by = _to_body(params[2], params[3], x, y)
    g, nx, ny = _ellipse_gap_body(params[0], params[1], bx, by)
    return _from_body(params[2], params[3], g, nx, ny)


@njit(cache=True)
def _ellipse_gap_body(sx, sy, x, y):
    swap = sy > sx
    e0, e1 = (sy, sx) if swap else (sx, sy)
    y0, y1 = (abs(y), abs(x)) if swap else (abs(x), abs(y))
    x0, x1 = _ellipse_quadrant(e0, e1, y0, y1)
    d = math.hypot(x0 - y0, x1 - y1)
    inside = (y0 / e0) ** 2 + (y1 / e1) ** 2 < 1.0
    m0, m1 = x0 / (e0 * e0), x1 / (e1 * e1)  # gradient of the implicit function
    norm = math.hypot(m0, m1)
    m0, m1 = m0 / norm, m1 / norm
    if swap:
        m0, m1 = m1, m0
    nx = math.copysign(m0, x)
    ny = math.copysign(m1, y)
    return (-d if inside else d), nx, ny


def ellipse_gap_reference(params, x, y):
    """NumPy reference: the same root by plain bisection, vectorised over points."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    x, y = _to_body_reference(params, x, y)
    return _from_body_reference(params, *_ellipse_body_reference(params, x, y))


def _ellipse_body_reference(params, x, y):
    sx, sy = float(params[0]), float(params[1])
    swap = sy > sx
    e0, e1 = (sy, sx) if swap else (sx, sy)
    y0, y1 = (np.abs(y), np.abs(x)) if swap else (np.abs(x), np.abs(y))
    z0, z1 = y0 / e0, y1 / e1
    g = z0**2 + z1**2 - 1.0
    r0 = (e0 / e1) ** 2
    d0 = (e0 - e1) * (e0 + e1) / e1**2
    lo = z1  # bisection on u = s + 1 (see _ellipse_root)
    hi = np.where(g < 0, 1.0, np.hypot(r0 * z0, z1))
    with np.errstate(divide="ignore", invalid="ignore"):  # on the axes: replaced below
        for _ in range(1100):  # halving down to the smallest subnormal spacing
            mid = 0.5 * (lo + hi)
            pos = (r0 * z0 / (mid + d0)) ** 2 + (z1 / mid) ** 2 - 1.0 > 0
            if np.all((mid == lo) | (mid == hi)):
                break
            lo, hi = np.where(pos, mid, lo), np.where(pos, hi, mid)
        u = 0.5 * (lo + hi)
        x0, x1 = r0 * y0 / (u + d0), y1 / u
    axis = y1 == 0.0
    xde = np.clip(e0 * y0 / (e0**2 - e1**2) if e0 > e1 else np.ones_like(y0), 0.0, 1.0)
    x0 = np.where(axis, np.where(xde < 1, e0 * xde, e0), x0)
    x1 = np.where(axis, e1 * np.sqrt(1 - xde**2), x1)
    x0, x1 = np.where((y0 == 0) & (y1 > 0), 0.0, x0), np.where((y0 == 0) & (y1 > 0), e1, x1)
    d = np.hypot(x0 - y0, x1 - y1)
    m0, m1 = x0 / e0**2, x1 / e1**2
    norm = np.hypot(m0, m1)
    m0, m1 = (m1 / norm, m0 / norm) if swap else (m0 / norm, m1 / norm)
    return np.where(g < 0, -d, d), np.copysign(m0, x), np.copysign(m1, y)


@njit(cache=True)
def rounded_square_gap(params, x, y):
    bx, by = _to_body(params[2], params[3], x, y)
    g, nx, ny = _rounded_square_body(params[0], params[1], bx, by)
    return _from_body(params[2], params[3], g, nx, ny)


@njit(cache=True)
def _rounded_square_body(h, r, x, y):
    c = h - r
    qx, qy = abs(x) - c, abs(y) - c
    if qx > 0.0 and qy > 0.0:
        rho = math.hypot(qx, qy)
        if rho > 0.0:
            return rho - r, math.copysign(qx / rho, x), math.copysign(qy / rho, y)
        return -r, math.copysign(math.sqrt(0.5), x), math.copysign(math.sqrt(0.5), y)
    if qx >= qy:
        return qx - r, math.copysign(1.0, x), 0.0
    return qy - r, 0.0, math.copysign(1.0, y)


def rounded_square_gap_reference(params, x, y):
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    x, y = _to_body_reference(params, x, y)
    return _from_body_reference(params, *_rounded_square_body_reference(params, x, y))


def _rounded_square_body_reference(params, x, y):
    h, r = float(params[0]), float(params[1])
    q = np.stack([np.abs(x), np.abs(y)]) - (h - r)
    outer = np.maximum(q, 0.0)
    rho = np.hypot(outer[0], outer[1])
    g = rho + np.minimum(q.max(axis=0), 0.0) - r
    corner = (q[0] > 0) & (q[1] > 0)
    safe = np.where(rho > 0, rho, 1.0)
    nx = np.where(corner, np.where(rho > 0, q[0] / safe, math.sqrt(0.5)), 1.0 * (q[0] >= q[1]))
    ny = np.where(corner, np.where(rho > 0, q[1] / safe, math.sqrt(0.5)), 1.0 * (q[0] < q[1]))
    return g, np.copysign(nx, x), np.copysign(ny, y)


@njit(cache=True)
def _polygon_vertex(params, n, k):
    """Vertex ``k`` (cyclic) of the polygon in ``params``."""
    k = k % n
    return params[1 + 2 * k], params[2 + 2 * k]


@njit(cache=True)
def polygon_gap(params, x, y):
    n = int(params[0])
    best, edge, at = np.inf, 0, 0.5
    for i in range(n):
        ax, ay = _polygon_vertex(params, n, i)
        bx, by = _polygon_vertex(params, n, i + 1)
        ex, ey = bx - ax, by - ay
        t = min(1.0, max(0.0, ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)))
        dx, dy = x - (ax + t * ex), y - (ay + t * ey)
        d2 = dx * dx + dy * dy
        if d2 < best:
            best, edge, at = d2, i, t
    ax, ay = _polygon_vertex(params, n, edge)
    bx, by = _polygon_vertex(params, n, edge + 1)
    le = math.hypot(bx - ax, by - ay)
    ox, oy = (by - ay) / le, -(bx - ax) / le  # outward normal of a counter-clockwise side
    if 0.0 < at < 1.0:  # nearest point inside a side: signed distance to its line
        return (x - ax) * ox + (y - ay) * oy, ox, oy
    k = edge if at == 0.0 else edge + 1  # nearest point is vertex k
    vx, vy = _polygon_vertex(params, n, k)
    px, py = _polygon_vertex(params, n, k - 1)
    qx, qy = _polygon_vertex(params, n, k + 1)
    convex = (vx - px) * (qy - vy) - (vy - py) * (qx - vx) > 0.0
    sign = 1.0 if convex else -1.0  # the region nearest a vertex is outside iff it is convex
    d = math.sqrt(best)
    if d > 0.0:
        return sign * d, sign * (x - vx) / d, sign * (y - vy) / d
    mx, my = (qy - vy) / math.hypot(qx - vx, qy - vy) + (vy - py) / math.hypot(vx - px, vy - py), \
        -(qx - vx) / math.hypot(qx - vx, qy - vy) - (vx - px) / math.hypot(vx - px, vy - py)
    mm = math.hypot(mx, my)
    return 0.0, mx / mm, my / mm


def polygon_gap_reference(params, x, y):
    """NumPy reference: the same nearest feature, sign by the even-odd crossing rule."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    n = int(params[0])
    a = np.asarray(params[1:1 + 2 * n], dtype=float).reshape(n, 2)
    e = np.roll(a, -1, axis=0) - a
    p = np.stack([x, y], axis=-1)[..., None, :]  # (..., 1, 2)
    t = np.clip(np.sum((p - a) * e, axis=-1) / np.sum(e * e, axis=-1), 0.0, 1.0)
    r = p - (a + t[..., None] * e)  # (..., n, 2)
    d2 = np.sum(r * r, axis=-1)
    k = np.argmin(d2, axis=-1)
    rk = np.take_along_axis(r, k[..., None, None], axis=-2)[..., 0, :]
    tk = np.take_along_axis(t, k[..., None], axis=-1)[..., 0]
    d = np.sqrt(np.take_along_axis(d2, k[..., None], axis=-1)[..., 0])
    b = np.roll(a, -1, axis=0)  # not a + e: its rounding can miscount a ray through a vertex
    crosses = (a[:, 1] > p[..., 1]) != (b[:, 1] > p[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (p[..., 1] - a[:, 1]) * e[:, 0] / e[:, 1]
    inside = np.sum(crosses & (p[..., 0] < xc), axis=-1) % 2 == 1
    sign = np.where(inside, -1.0, 1.0)
    ek = e[k]
    le = np.hypot(ek[..., 0], ek[..., 1])
    side = (tk > 0) & (tk < 1)
    safe = np.where(d > 0, d, 1.0)
    nx = np.where(side, ek[..., 1] / le, sign * rk[..., 0] / safe)
    ny = np.where(side, -ek[..., 0] / le, sign * rk[..., 1] / safe)
    return sign * d, nx, ny


@njit(cache=True)
def rounded_polygon_gap(params, x, y):
    """A convex polygon with its corners rounded by radius ``r``: the set within ``r`` of the
    polygon ``params[1:]`` (a Minkowski sum with a disk), so ``g`` is the polygon's minus ``r``
    and the normal is the polygon's (at a corner: from the corner, the arc's centre)."""
    g, nx, ny = polygon_gap(params[1:], x, y)
    return g - params[0], nx, ny


def rounded_polygon_gap_reference(params, x, y):
    g, nx, ny = polygon_gap_reference(params[1:], x, y)
    return g - params[0], nx, ny


#: Shape kinds of :func:`shape_gap` (``SHAPE_NONE``: no pillar, ``g = inf``).
SHAPE_NONE, SHAPE_CIRCLE, SHAPE_ELLIPSE, SHAPE_ROUNDED, SHAPE_POLYGON, SHAPE_ROUNDED_POLYGON = \
    0, 1, 2, 3, 4, 5
#: Kind of each shape name (``[obstacles] shape``).
SHAPE_KINDS = {"circle": SHAPE_CIRCLE, "ellipse": SHAPE_ELLIPSE,
               "rounded_square": SHAPE_ROUNDED, "polygon": SHAPE_POLYGON,
               "rounded_polygon": SHAPE_ROUNDED_POLYGON}


@njit(cache=True)
def shape_gap(kind, params, x, y):
    """``(g, nx, ny)`` of the shape of kind ``kind`` (:data:`SHAPE_KINDS`) at ``(x, y)``."""
    if kind == SHAPE_CIRCLE:
        return circle_gap(params, x, y)
    if kind == SHAPE_ELLIPSE:
        return ellipse_gap(params, x, y)
    if kind == SHAPE_ROUNDED:
        return rounded_square_gap(params, x, y)
    if kind == SHAPE_POLYGON:
        return polygon_gap(params, x, y)
    if kind == SHAPE_ROUNDED_POLYGON:
        return rounded_polygon_gap(params, x, y)
    return np.inf, 0.0, 0.0


@njit(cache=True)
def gaps(kind, params, pts, g, normal):
    """Signed distance and normal of every row of ``pts`` ``(n, 2)`` into ``g``, ``normal``."""
    for i in range(pts.shape[0]):
        g[i], normal[i, 0], normal[i, 1] = shape_gap(kind, params, pts[i, 0], pts[i, 1])


#: Numbers per convex corner in the polygon's params (:func:`polygon_params`).
CORNER_WIDTH = 8
#: A corner row needs the segment's normal this far (sine) inside the corner's normal cone, and
#: its foot this far (fraction of the segment) from either end: a segment along a side, or with
#: its end at the corner, is the node rows' (a row that repeats them would make the Delassus
#: matrix singular). A cut is found whatever the margins (:func:`segment_corner`).
CONE_MARGIN, FOOT_MARGIN = 1e-3, 1e-3


def polygon_params(vertices: np.ndarray) -> np.ndarray:
    """The polygon's kernel params (module docstring) from its counter-clockwise vertices
    ``(n, 2)``: the vertices, then every convex vertex with its outward bisector and the unit
    directions from it to the previous and the next vertex."""
    v = np.asarray(vertices, dtype=float)
    n = len(v)
    prev, nxt = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
    u = prev / np.hypot(prev[:, 0], prev[:, 1])[:, None]
    w = nxt / np.hypot(nxt[:, 0], nxt[:, 1])[:, None]
    convex = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0] < 0.0  # counter-clockwise: left turn
    v, u, w = v[convex], u[convex], w[convex]
    m = -(u + w)
    m /= np.hypot(m[:, 0], m[:, 1])[:, None]
    corners = np.hstack([v, m, u, w])
    return np.concatenate([[n], np.asarray(vertices, dtype=float).ravel(), [len(corners)],
                           corners.ravel()])


@njit(cache=True)
def segment_corner(params, ax, ay, bx, by, radius):
    """The polygon ``params``'s corner that constrains the segment ``a -> b``.

    Returns ``(h, nx, ny, s)``: a unit normal ``n`` of the segment, the signed distance
    ``h = n . (a - v)`` of the segment's line from a vertex ``v`` along it, and the point
    ``P = (1 - s) a + s b`` of the segment the constraint acts on; ``h = inf`` if nothing
    constrains the segment.

    - The segment cuts the pillar (it crosses a side inside its length; exact for any polygon):
      ``h < 0`` is the shorter of the two ways out along the segment's normals, ``v`` the
      vertex farthest across on that side and ``s`` its foot, kept inside the segment.
    - Else the convex corner nearest across the segment among those within ``radius`` of it,
      with its foot inside the segment and ``n`` (pointing away from it) inside its normal
      cone: the pillar lies in ``n . (x - v) <= 0``, so a segment point with
      ``n . (P - v) > 0`` is outside it. A corner whose foot lies beyond an end is the end
      node's (the node's row keeps it away). A cut begins with a corner touching the
      segment (``h = 0``, the segment a supporting line there) or a node touching a side, so
      these ``h >= 0`` and the nodes' rows keep the segment out.
    """
    n = int(params[0])
    base = 1 + 2 * n
    best, bnx, bny, bs = np.inf, 0.0, 0.0, 0.0
    tx, ty = bx - ax, by - ay
    ell = math.hypot(tx, ty)
    if not ell > 0.0:
        return best, bnx, bny, bs
    tx, ty = tx / ell, ty / ell
    nx0, ny0 = -ty, tx
    cx, cy = 0.5 * (ax + bx), 0.5 * (ay + by)
    lim = (0.5 * ell + radius) ** 2
    # 1. does the segment cross a side? (d: the vertices' signed distances from its line)
    dmin, dmax, imin, imax, cut = np.inf, -np.inf, 0, 0, False
    px, py = params[1 + 2 * (n - 1)], params[2 + 2 * (n - 1)]
    dp = nx0 * (px - ax) + ny0 * (py - ay)
    for i in range(n):
        qx, qy = params[1 + 2 * i], params[2 + 2 * i]
        dq = nx0 * (qx - ax) + ny0 * (qy - ay)
        if dq < dmin:
            dmin, imin = dq, i
        if dq > dmax:
            dmax, imax = dq, i
        if (dp > 0.0) != (dq > 0.0):
            f = dp / (dp - dq)
            se = (tx * (px + f * (qx - px) - ax) + ty * (py + f * (qy - py) - ay)) / ell
            if 0.0 < se < 1.0:
                cut = True
        px, py, dp = qx, qy, dq
    if cut:
        if dmax < -dmin:  # the part of the pillar on the +n0 side is the shallower
            i, best, bnx, bny = imax, -dmax, nx0, ny0
        else:
            i, best, bnx, bny = imin, dmin, -nx0, -ny0
        vx, vy = params[1 + 2 * i], params[2 + 2 * i]
        s = (tx * (vx - ax) + ty * (vy - ay)) / ell
        return best, bnx, bny, min(1.0 - FOOT_MARGIN, max(FOOT_MARGIN, s))
    # 2. the convex corners near the segment, on its outer side
    if params.shape[0] <= base:
        return best, bnx, bny, bs
    for c in range(int(params[base])):
        o = base + 1 + CORNER_WIDTH * c
        vx, vy = params[o], params[o + 1]
        if (vx - cx) ** 2 + (vy - cy) ** 2 > lim:
            continue
        s = ((vx - ax) * tx + (vy - ay) * ty) / ell
        if not FOOT_MARGIN < s < 1.0 - FOOT_MARGIN:
            continue
        nx, ny = nx0, ny0
        if nx * params[o + 2] + ny * params[o + 3] < 0.0:
            nx, ny = -nx0, -ny0
        if (nx * params[o + 4] + ny * params[o + 5] > -CONE_MARGIN
                or nx * params[o + 6] + ny * params[o + 7] > -CONE_MARGIN):
            continue
        h = nx * (ax - vx) + ny * (ay - vy)
        if 0.0 <= h < best:  # h < 0 without a crossing: the corner is beside the segment
            best, bnx, bny, bs = h, nx, ny, s
    return best, bnx, bny, bs


@njit(cache=True)
def _neighbour_within(di, dj, lx, ly, periods, lim):
    """Whether the neighbouring cell ``(di, dj) != (0, 0)`` of a point at ``(lx, ly)`` from its
    home pillar comes nearer than ``lim`` (its pillar lies inside it, so a farther cell's
    pillar is farther still)."""
    if di == 0 and dj == 0:
        return False
    bx = 0.0 if di == 0 else max(0.0, 0.5 * periods[0] - di * lx)
    by = 0.0 if dj == 0 else max(0.0, 0.5 * periods[1] - dj * ly)
    return math.hypot(bx, by) < lim


@njit(cache=True)
def lattice_segment_corner(kind, params, periods, reach, radius, ax, ay, bx, by):
    """:func:`segment_corner` over the lattice of :func:`lattice_gap` (the pillars of the cell
    of the segment's middle and, ``reach = 1``, of the 8 around it that lie within ``radius``
    plus half the segment); ``h = inf`` for shapes without corners."""
    if kind != SHAPE_POLYGON:
        return np.inf, 0.0, 0.0, 0.0
    px, py = periods
    if not math.isfinite(px):
        return segment_corner(params, ax, ay, bx, by, radius)
    cx, cy = 0.5 * (ax + bx), 0.5 * (ay + by)
    i, j = math.floor(cx / px + 0.5), math.floor(cy / py + 0.5)
    sx, sy = i * px, j * py
    best = segment_corner(params, ax - sx, ay - sy, bx - sx, by - sy, radius)
    if reach > 0:
        lim = radius + 0.5 * math.hypot(bx - ax, by - ay)
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if _neighbour_within(di, dj, cx - sx, cy - sy, periods, lim):
                    ox, oy = sx + di * px, sy + dj * py
                    cand = segment_corner(params, ax - ox, ay - oy, bx - ox, by - oy, radius)
                    if cand[0] < best[0]:
                        best = cand
    return best


@njit(cache=True)
def lattice_gap(kind, params, periods, reach, x, y):
    """Gap to the nearest pillar of the lattice of cell sides ``periods = (S_x, S_y)`` (pillars
    at ``(i S_x, j S_y)``; a square lattice ``spacing``: ``(spacing, spacing)``).

    The home pillar is that of cell ``(round(x / S_x), round(y / S_y))``; ``reach = 1`` also
    checks the 8 neighbouring cells, ``reach = 0`` only the home pillar. ``reach = 0`` is exact
    for shapes mirror symmetric about both axes that lie inside their cell: the neighbour at
    ``(S_x, 0)`` is the mirror image of the home pillar in the line ``x = S_x/2``, and a point
    with ``x <= S_x/2`` is nearer to every mirrored point than to its image; the diagonal
    neighbour is the image of an edge neighbour in ``y = S_y/2``. ``reach = 1`` is exact for any
    shape inside its cell that contains its centre, in a cell no longer than ``sqrt(3)`` times
    its width (:data:`fiber.contact.params.MAX_ASPECT`): the home gap is at most the half
    diagonal ``sqrt(S_x^2 + S_y^2) / 2``, and pillars two cells away are at least ``min(S_x,
    S_y)`` away. An infinite ``S_x`` is one pillar.
    """
    px, py = periods
    if not math.isfinite(px):
        return shape_gap(kind, params, x, y)
    i, j = math.floor(x / px + 0.5), math.floor(y / py + 0.5)
    lx, ly = x - i * px, y - j * py
    g, nx, ny = shape_gap(kind, params, lx, ly)
    if reach > 0:
        for di in range(-1, 2):
            for dj in range(-1, 2):
                # a neighbour's pillar lies in its cell: skip cells farther than the best gap
                if _neighbour_within(di, dj, lx, ly, periods, g):
                    gg, mx, my = shape_gap(kind, params, lx - di * px, ly - dj * py)
                    if gg < g:
                        g, nx, ny = gg, mx, my
    return g, nx, ny


def as_periods(spacing) -> tuple[float, float]:
    """``(S_x, S_y)`` from one spacing (a square lattice) or a pair."""
    if np.isscalar(spacing):
        return float(spacing), float(spacing)
    sx, sy = spacing
    return float(sx), float(sy)


def lattice_gap_reference(fn, params, spacing, reach, x, y):
    """NumPy reference of :func:`lattice_gap`: ``fn`` is a vectorised ``*_reference`` kernel;
    ``spacing`` one spacing (square) or the periods ``(S_x, S_y)``."""
    px, py = as_periods(spacing)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    if not math.isfinite(px):
        return fn(params, x, y)
    lx = x - np.floor(x / px + 0.5) * px
    ly = y - np.floor(y / py + 0.5) * py
    g, nx, ny = fn(params, lx, ly)
    offsets = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)]
    for di, dj in offsets if reach > 0 else []:
        gg, mx, my = fn(params, lx - di * px, ly - dj * py)
        better = gg < g
        g, nx, ny = np.where(better, gg, g), np.where(better, mx, nx), np.where(better, my, ny)
    return g, nx, ny


@njit(cache=True)
def lattice_gaps(kind, params, periods, reach, pts, g, normal):
    """:func:`lattice_gap` of every row of ``pts`` ``(n, 2)`` into ``g`` ``(n,)``, ``normal``."""
    for i in range(pts.shape[0]):
        g[i], normal[i, 0], normal[i, 1] = lattice_gap(kind, params, periods, reach,
                                                       pts[i, 0], pts[i, 1])


#: NumPy reference kernel of each shape kind (vectorised, for :func:`lattice_gap_reference`).
SHAPE_REFERENCES = {SHAPE_CIRCLE: circle_gap_reference, SHAPE_ELLIPSE: ellipse_gap_reference,
                    SHAPE_ROUNDED: rounded_square_gap_reference,
                    SHAPE_POLYGON: polygon_gap_reference,
                    SHAPE_ROUNDED_POLYGON: rounded_polygon_gap_reference}
