"""Initial states of a scene: the given shape, or draws from the discrete chain's Gibbs measure.

``[filament] initial = "equilibrium"``: each member is drawn from ``p(q) ~ exp(-E(q)/kT)``
with ``E = (B/2) sum_j (theta_{j+1} - theta_j)^2 / ds``, i.e. ``theta_0`` uniform on
``[0, 2 pi)`` and ``Delta theta_j ~ N(0, ds / l_p)`` independent (``l_p`` in units of ``a``),
the centre of mass (mean of the nodes, as :func:`fiber.geometry.bent_state`) uniform over one
lattice cell ``[0, lambda)^2`` when the scene has a pillar lattice, else at
``filament.center``. Among pillars the draw is restricted to configurations with every node
outside every pillar (physics.md s.4a) by rejection, using the numba gap kernels of the scene's
obstacles. Member ``m`` draws from its own stream ``(seed, m)``, so its state does not depend
on the ensemble size.
"""
from __future__ import annotations

import math

import numpy as np

from .contact.params import ObstacleLattice
from .geometry import bent_state, positions
from .scene import Scene

#: Stream tag of the initial draw (keeps it apart from any other use of the scene's seed).
INITIAL_TAG = 0x1A17
#: Draws per member before an equilibrium start gives up (the admissible set is too small).
MAX_TRIES = 1_000_000
#: Draws made at once per member.
BATCH = 256


def member_rng(seed: int, member: int) -> np.random.Generator:
    """The initial-draw generator of ensemble member ``member``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(member), INITIAL_TAG]))


def free_chain(rng: np.random.Generator, count: int, nodes: int, ell: float, lp: float,
               cell, center) -> np.ndarray:
    """``count`` states of the free discrete chain (``lp`` persistence length, units of ``a``;
    ``inf``: straight), centre of mass uniform over ``[0, cell)^2`` (``cell`` a side, or the
    sides ``(S_x, S_y)`` of a rectangular cell) or, ``cell = None``, at ``center``."""
    ns = nodes - 1
    ds = ell / ns
    theta = np.empty((count, ns))
    theta[:, 0] = rng.uniform(0.0, 2.0 * math.pi, count)
    sd = 0.0 if math.isinf(lp) else math.sqrt(ds / lp)
    theta[:, 1:] = sd * rng.standard_normal((count, ns - 1))
    theta = np.cumsum(theta, axis=1)
    q = np.concatenate([np.zeros((count, 2)), theta], axis=1)
    com = positions(q, ds).mean(axis=1)
    target = (rng.uniform(0.0, cell, (count, 2)) if cell is not None
              else np.broadcast_to(np.asarray(center, dtype=float), (count, 2)))
    q[:, :2] = target - com
    return q


def equilibrium_states(scene: Scene, members: np.ndarray) -> np.ndarray:
    """Gibbs draws ``(len(members), N + 1)`` for the scene (restricted among its pillars)."""
    f, ob = scene.filament, scene.obstacles
    lp = f.lp_over_L * f.L_over_a
    lattice = ob is not None and ob.rule != "none"
    cell = np.array(ob.periods) if ob is not None and math.isfinite(ob.spacing) else None
    geo = ObstacleLattice(ob, f.L_over_a) if lattice else None
    out = np.empty((len(members), f.nodes + 1))
    for k, m in enumerate(members):
        rng = member_rng(scene.integrator.seed, m)
        for _ in range(0, MAX_TRIES, BATCH):
            q = free_chain(rng, BATCH, f.nodes, f.L_over_a, lp, cell, f.center)
            if geo is None:
                out[k] = q[0]
                break
            ok = geo.min_gap(positions(q, f.ds)) > 0.0
            if ok.any():
                out[k] = q[np.argmax(ok)]
                break
        else:
            raise ValueError(f"filament.initial = 'equilibrium': no admissible draw in "
                             f"{MAX_TRIES} tries (L_over_a = {f.L_over_a}, obstacles.spacing = "
                             f"{ob.spacing}); the free space is too small for this filament")
    return out


def initial_states(scene: Scene, members: np.ndarray | None = None) -> np.ndarray:
    """Initial states ``(len(members), N + 1)`` of a scene (default members ``0..size-1``):
    ``filament.initial`` = ``shape`` (every member the same bent shape) or ``equilibrium``
    (:func:`equilibrium_states`, member ``m`` from its own stream)."""
    f = scene.filament
    members = np.arange(scene.ensemble.size) if members is None else np.asarray(members)
    if f.initial == "equilibrium":
        return equilibrium_states(scene, members)
    q = bent_state(f.nodes, f.L_over_a, f.angle, f.mode, f.amplitude, f.center)
    return np.repeat(q[None], len(members), axis=0)
