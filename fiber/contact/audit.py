"""Independent re-check of every accepted state of a contact run (NumPy, no numba kernel).

The adaptive loop (:mod:`fiber.contact.loop`) accepts a step only when its own gap kernel says
every node is outside every pillar, so the loop's statistics (``min_gap``, ``penetrating``)
cannot show a penetration: they read the acceptance test back. :class:`StateAudit` is the
check that can fail. A :class:`~fiber.contact.stepper.ContactStepper` with an audit attached
hands it every accepted state (:attr:`ContactStepper.audit`), and the audit

- rebuilds the node positions from the state's angles with NumPy
  (:func:`fiber.geometry.positions`);
- measures node gaps with the shape's own NumPy signed distance
  (:meth:`flow.shapes.Shape.signed_distance`: closed forms, or boundary sampling polished by
  Newton for the ellipse), folded over the lattice here (home cell; the 8 neighbours as well for
  shapes that are not mirror symmetric);
- checks the straight segments between nodes, which the contact does not constrain: a segment
  whose two end nodes are outside may still cut a pillar. Its depth ``max_t -g(P(t))`` is found
  by golden-section search, exact for the suite's convex pillars (the signed distance of a convex
  set is convex along a line); segments that cannot reach a pillar are skipped by a Lipschitz
  bound (``|grad g| = 1``: along a segment of length ``l`` the gap is at least
  ``(g0 + g1 - l) / 2``).

For a convex pillar whose boundary curvature radius is at least ``rho`` everywhere, a segment of
length ``l`` with both ends outside enters at most the sagitta ``rho - sqrt(rho^2 - l^2 / 4)``
(the disk of radius ``rho`` tangent inside at the deepest point's foot must be crossed by the
segment, whose length is then at least that disk's shortest chord through the point):
:meth:`StateAudit.sagitta_bound`, the reference of the validation's segment check. Polygons
(``rho = 0``, :meth:`flow.shapes.Shape.min_curvature_radius`) have no such bound (a segment
may cut a corner by up to about half its length), so there the hard contact constrains the
segments too (:mod:`fiber.contact.hard`) and the audit's ``segment_depth`` must be 0.
"""
from __future__ import annotations

import math
import time

import numpy as np

from flow.shapes import Shape

from ..geometry import positions

#: Golden-section iterations of the segment search: the bracket shrinks to 0.618^30 = 5e-7 of
#: the segment, so the depth (quadratic at its maximum) is found to ~1e-13 ``l^2 / rho``.
GOLDEN_ITERATIONS = 30
#: Boundary samples seeding the generic (Newton) signed distance: enough for points within the
#: margin of a pillar (agrees with 512 samples to 1e-16 there).
SAMPLES = 64
#: Points per signed-distance call (the generic shape distance holds 512 samples per point).
CHUNK = 8192


class StateAudit:
    """Accumulated node and segment re-check of filament states among the pillars ``shape``
    of a lattice ``spacing`` (one spacing, or the cell's sides ``(S_x, S_y)``; ``inf``: one
    pillar at the origin), segment length ``ds``.

    Attributes after :meth:`add`: ``states`` checked, ``penetrating`` (states with a node at
    ``g <= 0``), ``min_gap`` (smallest node gap; exact below :attr:`margin`, otherwise a lower
    bound), ``segment_depth`` (deepest segment cut, ``>= 0``), ``cutting`` (states with a
    segment cut), ``unchecked`` (accepted states the stepper could not hand over), ``wall_s``.
    """

    def __init__(self, shape: Shape, spacing, ds: float, margin: float = 0.05):
        from flow.obstacle_kernels import as_periods

        self.shape, self.ds = shape, float(ds)
        self.periods = np.array(as_periods(spacing))
        self.spacing = float(self.periods[0])
        # segments reaching the golden search lie within 1.1 ds of a pillar: exact gaps there
        self.margin = max(float(margin), 2.0 * self.ds)
        self.states = self.penetrating = self.cutting = self.unchecked = 0
        self.min_gap, self.segment_depth = math.inf, 0.0
        self.wall_s = 0.0  # time spent checking (kept out of the run's cost)
        self._ext = np.asarray(shape.half_extent(), dtype=float)
        neighbours = math.isfinite(self.spacing) and not getattr(shape, "mirror_symmetric",
                                                                 False)
        self._offsets = [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)] if neighbours \
            else [(0, 0)]

    @property
    def sagitta_bound(self) -> float:
        """Deepest cut a segment of length ``ds`` with outside ends can make (units of ``a``);
        ``inf`` for shapes with corners."""
        rho = self.shape.min_curvature_radius()
        if rho <= 0.0 or self.ds > 2 * rho:
            return math.inf
        return rho - math.sqrt(rho * rho - self.ds * self.ds / 4)

    def summary(self) -> dict:
        return {"states": self.states, "penetrating": self.penetrating,
                "min_gap": self.min_gap, "segment_depth": self.segment_depth,
                "cutting": self.cutting, "unchecked": self.unchecked,
                "sagitta_bound": self.sagitta_bound, "wall_s": self.wall_s}

    def _fold(self, pts: np.ndarray) -> np.ndarray:
        """Positions relative to the pillar of their own cell."""
        if not math.isfinite(self.spacing):
            return pts
        return pts - self.periods * np.round(pts / self.periods)

    def _gap(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance of folded points ``(k, 2)`` to the nearest pillar; points farther than
        :attr:`margin` outside the pillar's bounding box get that box distance (a lower bound)."""
        g = np.empty(len(pts))
        for (i, j) in self._offsets:
            rel = pts - self.periods * np.array([i, j]) if (i, j) != (0, 0) else pts
            out = np.maximum(np.abs(rel) - self._ext, 0.0)
            box = np.hypot(out[:, 0], out[:, 1])
            gij = box.copy()
            near = np.flatnonzero(box < self.margin)
            for k in range(0, near.size, CHUNK):
                idx = near[k:k + CHUNK]
                gij[idx] = self.shape.signed_distance(rel[idx], samples=SAMPLES)[0]
            g = gij if (i, j) == self._offsets[0] else np.minimum(g, gij)
        return g

    def add(self, q: np.ndarray) -> None:
        """Check states ``q (K, N + 1)`` = ``(X0, Y0, theta_0 .. theta_{N-2})``."""
        t0 = time.perf_counter()
        q = np.asarray(q, dtype=float).reshape(-1, np.shape(q)[-1])
        if not len(q):
            return
        nodes = positions(q, self.ds)  # (K, N, 2), NumPy
        g = self._gap(self._fold(nodes.reshape(-1, 2))).reshape(nodes.shape[:2])
        self.states += len(q)
        self.penetrating += int(np.sum(np.any(~(g > 0.0), axis=1)))  # nan counts as inside
        self.min_gap = min(self.min_gap, float(np.nanmin(g)) if np.isfinite(g).any() else -math.inf)
        depth = self._segment_depth(nodes, g)
        self.cutting += int(np.sum(depth.max(axis=1) > 0.0))
        self.segment_depth = max(self.segment_depth, float(depth.max()))
        self.wall_s += time.perf_counter() - t0

    def cut_depth(self, nodes: np.ndarray) -> np.ndarray:
        """Deepest cut of any segment of each chain ``nodes (K, N, 2)`` into a pillar
        (``(K,)``, 0 where none cuts), without accumulating anything."""
        nodes = np.asarray(nodes, dtype=float)
        g = self._gap(self._fold(nodes.reshape(-1, 2))).reshape(nodes.shape[:2])
        return self._segment_depth(nodes, g).max(axis=1)

    def _segment_depth(self, nodes: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``max(0, -min_t g(P(t)))`` of every segment ``(K, N - 1)``."""
        a, b = nodes[:, :-1].reshape(-1, 2), nodes[:, 1:].reshape(-1, 2)
        depth = np.zeros(len(a))
        ell = np.hypot(*(b - a).T)
        # g is 1-Lipschitz: along a segment g >= (g0 + g1 - l) / 2, so only segments with
        # g0 + g1 < l can reach a pillar
        cand = np.flatnonzero((g[:, :-1] + g[:, 1:]).ravel() < ell)
        if cand.size:
            lo, hi = np.zeros(cand.size), np.ones(cand.size)
            r = (math.sqrt(5.0) - 1) / 2
            pa, pb = a[cand], b[cand]
            t1, t2 = hi - r * (hi - lo), lo + r * (hi - lo)
            f1, f2 = self._seg_gap(pa, pb, t1), self._seg_gap(pa, pb, t2)
            for _ in range(GOLDEN_ITERATIONS):
                left = f1 < f2  # the minimum of a convex function lies in [lo, t2]
                hi = np.where(left, t2, hi)
                lo = np.where(left, lo, t1)
                t2n = np.where(left, t1, lo + r * (hi - lo))
                t1n = np.where(left, hi - r * (hi - lo), t2)
                fnew = self._seg_gap(pa, pb, np.where(left, t1n, t2n))
                f2, f1 = np.where(left, f1, fnew), np.where(left, fnew, f2)
                t1, t2 = t1n, t2n
            depth[cand] = np.maximum(0.0, -np.minimum(f1, f2))
        return depth.reshape(g.shape[0], -1)

    def _folded(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segment ends moved to the cell of the segment's midpoint."""
        shift = self._fold(0.5 * (a + b)) - 0.5 * (a + b)
        return a + shift, b + shift

    def _seg_gap(self, a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Gap at ``a + t (b - a)``, one ``t`` per segment."""
        a, b = self._folded(a, b)
        return self._gap(a + t[:, None] * (b - a))
