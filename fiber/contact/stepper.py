"""Stepper for scenes with ``[obstacles]``: the Python face of :mod:`fiber.contact.loop`.

:class:`ContactStepper` has the interface of :class:`fiber.integrate.Stepper`
(``dt``, ``filament``, ``advance(q, members, step0, n_steps)``), so :func:`fiber.integrate.run_states`
and :func:`fiber.output.run_to_file` drive it unchanged: ``n_steps`` nominal steps are the
simulated time ``n_steps * dt`` and ``dt`` (``integrator.dt``) is the largest step; each member
takes as many accepted steps of its own adaptive size as it needs (physics.md section 4).
Counts (accepted, rejected, rejections attributed to the implicit part), step-size statistics,
per-step minimum gap histograms and attempts/rejections binned by ``dt`` are in :attr:`stats`.
Scenes without obstacles never reach this module.

Reproducibility: a member's trajectory does not depend on the ensemble size, on the other
members or on the thread count (its own random stream, keyed by its attempt counter). It does
depend on where the spans end (``save_every``): the step that reaches a span's end is clipped
there, which changes the later step sequence. :meth:`ContactStepper.checkpoint` and
:meth:`ContactStepper.restore` carry the adaptive state (step sizes, attempt counters,
statistics) across a resumed run file (:func:`fiber.output.run_to_file`), so a resumed run
equals an uninterrupted one.
"""
from __future__ import annotations

import logging

import numba
import numpy as np

from flow.field import VelocityField

from .. import batched as fb
from .. import kernels as fk
from ..integrate import Stepper
from ..nonlocal_step import GAUSS, NonlocalStepper
from ..scene import Filament, Scene
from . import geometry as cg
from . import hard
from . import loop as cs
from .audit import StateAudit
from .params import ObstacleLattice, ObstacleParams, check_same_cell

log = logging.getLogger(__name__)

#: Step-size control: shrink after a rejection, grow after an accepted full step.
SHRINK, GROW = 0.5, 1.25
#: Smallest step relative to ``dt_max`` before a run gives up.
DT_MIN_FRACTION = 1e-9
#: Entries of :meth:`ContactStepper.checkpoint` and the names of their dimensions after
#: ``member`` (run files store them per saved frame).
STATE_DIMS = {"dt": (), "counter": (), "stats": ("contact_stat",), "gap_hist": ("gap_bin",),
              "att_hist": ("dt_bin",), "rej_hist": ("dt_bin",), "ep_hist": ("episode_bin",)}


class ContactStepper:
    """Reject-and-retry stepping of an ensemble among obstacles (per-member ``dt``)."""

    def __init__(self, filament: Filament, dt: float, obstacles: ObstacleParams,
                 flow: VelocityField | None = None, mu_bar: float = 1.0, seed: int = 0,
                 implicitness: float | str | None = "auto", ito_drift: bool = True,
                 flow_term: str = "euler", flow_tolerance: float = 0.0,
                 drift: str = "forward"):
        if obstacles.rule not in ("hard", "evans"):
            raise ValueError(f"obstacles.rule = {obstacles.rule!r}: a contact stepper needs "
                             "'hard' or 'evans' ('none' runs the plain stepper)")
        if flow_tolerance > 0 and (flow_term == "euler" or obstacles.rule != "hard"):
            raise ValueError(f"flow_tolerance = {flow_tolerance!r} needs flow_term = "
                             "'trapezoid' or 'heun' and obstacles.rule = 'hard' (got "
                             f"{flow_term!r}, {obstacles.rule!r})")
        #: Non-local hydrodynamics: the dense step (:func:`fiber.contact.hard.hard_step_nonlocal`).
        self.dense = filament.hydrodynamics == "nonlocal"
        if self.dense:
            if obstacles.rule != "hard":
                raise ValueError(f"obstacles.rule = {obstacles.rule!r}: filament.hydrodynamics "
                                 "= 'nonlocal' has the hard contact only ('hard')")
            base = NonlocalStepper(filament, dt, flow, mu_bar, seed, implicitness, ito_drift,
                                   flow_term, drift)
        else:
            base = Stepper(filament, dt, flow, mu_bar, seed, implicitness, ito_drift,
                           flow_term=flow_term)
        self.filament, self.dt, self.seed = filament, base.dt, base.seed
        self.par, self.flags, self.fkind, self.data = base.par, base.flags, base.fkind, base.data
        self.obstacles = ObstacleLattice(obstacles, filament.L_over_a)
        self.okind, self.oparams, self.periods, self.reach = self.obstacles.kernel_args
        rule = cs.RULE_HARD if obstacles.rule == "hard" else cs.RULE_EVANS
        self.ctl = np.array([self.obstacles.eps_c, float(obstacles.m), self.dt, SHRINK, GROW,
                             DT_MIN_FRACTION * self.dt, float(obstacles.push_limit), rule,
                             float(obstacles.delta), float(obstacles.search_radius),
                             float(obstacles.reflects()),
                             float(obstacles.holds(filament.kT > 0, bool(self.flags[0]))),
                             float(flow_tolerance) if self.flags[0] else 0.0])
        #: Whether the member-batched loop (:func:`fiber.contact.loop.advance_contact_b`)
        #: applies: the hard rule without ``hold``, the local step, an Euler or Heun flow term.
        self.batchable = (not self.dense and rule == cs.RULE_HARD
                          and self.ctl[cs.C_HOLD] == 0.0 and fb.supports(self.flags))
        #: When to take it where it applies: ``"auto"`` where the batches are long enough
        #: (:func:`fiber.batched.worth_batching`), ``"always"``, ``"never"`` (the numbers are
        #: the same either way).
        self.batched = "auto"
        self._state: dict[str, np.ndarray] | None = None
        self._next_step = 0
        #: Independent re-check of every accepted state (:mod:`fiber.contact.audit`); ``None``
        #: (default) traces nothing. Attach one with :meth:`attach_audit`.
        self.audit: StateAudit | None = None

    def attach_audit(self) -> StateAudit:
        """Re-check every accepted state from now on with NumPy (:class:`StateAudit`)."""
        self.audit = StateAudit(self.obstacles.params.obstacle, self.obstacles.params.periods,
                                self.filament.ds)
        return self.audit

    def _init_state(self, members: int) -> dict[str, np.ndarray]:
        stats = np.zeros((members, cs.N_STATS))
        stats[:, cs.S_MIN_GAP] = np.inf
        stats[:, cs.S_MIN_DT] = np.inf
        stats[:, cs.S_EP_START] = -1.0
        return {"dt": np.full(members, self.dt), "counter": np.zeros(members, dtype=np.uint64),
                "stats": stats, "gap_hist": np.zeros((members, cs.N_GAP_BINS)),
                "att_hist": np.zeros((members, cs.N_DT_BINS)),
                "rej_hist": np.zeros((members, cs.N_DT_BINS)),
                "ep_hist": np.zeros((members, cs.N_EP_BINS))}

    def advance(self, q: np.ndarray, members: np.ndarray, step0: int, n_steps: int) -> None:
        """Advance ``q (M, N + 1)`` by simulated time ``n_steps * dt``, in place.

        Calls must continue one another (``step0`` = the steps done so far, or the step given
        to :meth:`restore`): the adaptive state is part of the run.
        """
        if step0 != self._next_step:
            raise ValueError(f"step0 = {step0}: an obstacle run continues only from step "
                             f"{self._next_step} (to resume at another step, restore its "
                             "checkpoint first)")
        if self._state is None:
            self._state = self._init_state(len(q))
        s = self._state
        status = np.empty(len(q), dtype=np.int64)
        # the trace holds a few times the nominal steps; accepted states beyond it are counted
        # as unchecked by the audit (the adaptive step rarely shrinks for long)
        cap = 4 * n_steps + 64 if self.audit is not None else 0
        trace = np.empty((len(q), cap, q.shape[1]))
        trace_n = np.zeros(len(q), dtype=np.int64)
        if self.audit is not None and step0 == 0:
            self.audit.add(q)
        args = (q, np.asarray(members, dtype=np.int64), self.seed, float(n_steps * self.dt),
                self.par, self.flags, self.fkind, self.data, self.okind, self.oparams,
                self.periods, self.reach, self.ctl, fk.normals_per_step(self.filament.nodes),
                s["dt"], s["counter"], s["stats"], s["gap_hist"], s["att_hist"], s["rej_hist"],
                s["ep_hist"], status, trace, trace_n)
        if self.dense:
            cs.advance_contact_nonlocal(*args, GAUSS)
        elif self.batchable and self.batched != "never" and (
                self.batched == "always" or fb.worth_batching(len(q), numba.get_num_threads())):
            # the same numbers as advance_contact
            cs.advance_contact_b(*args, fb.lanes_for(len(q), numba.get_num_threads()))
        else:
            cs.advance_contact(*args)
        self._next_step += n_steps
        if self.audit is not None:
            kept = np.minimum(trace_n, cap)
            self.audit.add(np.concatenate([trace[m, :k] for m, k in enumerate(kept)]))
            self.audit.unchecked += int(np.sum(trace_n - kept))
        if np.any(status == 2):
            m = int(np.flatnonzero(status == 2)[0])
            raise ValueError(f"member {int(members[m])} starts inside a pillar (a node at gap "
                             "<= 0): move filament.center or filament.angle")
        if np.any(status == 1):
            m = int(np.flatnonzero(status == 1)[0])
            raise RuntimeError(f"member {int(members[m])}: step size fell below "
                               f"{self.ctl[cs.C_DT_MIN]:.3g} tau (repeated rejections)")

    def hard_step_once(self, q: np.ndarray, z: np.ndarray, zr: np.ndarray | None = None) -> dict:
        """One hard-contact attempt from state ``q`` with normals ``z`` at ``dt`` (inspection
        and validation: :func:`fiber.contact.hard.hard_step` outside the loop, or
        :func:`~fiber.contact.hard.hard_step_nonlocal` with the non-local drift's normals ``zr``
        (default zeros)). Returns the new
        state, the kernel's outputs, the rows ``(node, normal, gap, target)``, the multipliers,
        the old and new node positions and the linearised gaps ``h + dt p . V`` of the rows and
        of every candidate (node within ``search_radius``, a row or left out)."""
        n, nq = len(q) - 1, len(q)
        nr, cap = 3 * n - 1, hard.ROWS_PER_NODE * n
        x, p, g = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        cg.node_positions(q, self.par[1], x)
        cg.node_gaps(self.okind, self.oparams, self.periods, self.reach, x, g, p)
        qn, lam = np.array(q, dtype=float), np.zeros(cap)
        xn, gn, pn = np.empty((n, 2)), np.empty(n), np.empty((n, 2))
        ri, rp, rh, rt = np.empty(cap, np.int64), np.empty((cap, 3)), np.empty(cap), np.empty(cap)
        rows = (ri, rp, rh, rt, np.empty((cap, n, 2)), np.empty((cap, cap)), np.empty((cap, cap)),
                np.empty(cap), lam, np.empty((n, 2)), np.empty((n, 2)),
                self.ctl[cs.C_REFLECT] != 0.0, self.ctl[cs.C_HOLD] != 0.0)
        obst = (self.okind, self.oparams, self.periods, self.reach, self.ctl[cs.C_DELTA],
                self.ctl[cs.C_RADIUS])
        if self.dense:
            zr = np.zeros(n - 1) if zr is None else np.asarray(zr, dtype=float)
            out = hard.hard_step_nonlocal(
                qn, qn.copy(), z, zr, self.par, self.flags, self.fkind, self.data, GAUSS, *obst,
                np.zeros((2 * n, 2 * n)), np.zeros(nr), np.zeros(nq), np.zeros(nq), x, g, p, xn,
                gn, pn, *rows)
        else:
            out = hard.hard_step(
                qn, qn.copy(), z, self.par, self.flags, self.fkind, self.data, *obst,
                np.zeros((fk.N_WORK_ROWS, nq)), np.zeros((nr, 2 * fk.BAND + 1)), np.zeros(nr),
                np.zeros((10, nq)), np.zeros(nq), x, g, p, xn, gn, pn, *rows)
        k = out[1]
        dq = qn - q  # dt times the constrained rate; J dq = the linear nodal displacement
        ds = self.par[1]
        vx = np.r_[dq[0], dq[0] - ds * np.cumsum(dq[2:] * np.sin(q[2:]))]
        vy = np.r_[dq[1], dq[1] + ds * np.cumsum(dq[2:] * np.cos(q[2:]))]
        # a row's point: node ri (weight rp[:, 2] = 0) or (1 - s) x_ri + s x_ri+1 at a corner
        s, nxt = rp[:k, 2], np.minimum(ri[:k] + 1, n - 1)
        h_lin = rh[:k] + rp[:k, 0] * ((1 - s) * vx[ri[:k]] + s * vx[nxt]) \
            + rp[:k, 1] * ((1 - s) * vy[ri[:k]] + s * vy[nxt])
        cand = np.flatnonzero(g < self.ctl[cs.C_RADIUS])
        cand_h_lin = g[cand] + p[cand, 0] * vx[cand] + p[cand, 1] * vy[cand]
        return {"q": qn, "gmin": out[0], "rows": k, "active": out[2], "repairs": out[3],
                "candidates": cand, "cand_h_lin": cand_h_lin,
                "lcp": out[4], "held": out[5], "flow_error": out[6], "node": ri[:k].copy(),
                "normal": rp[:k, :2].copy(), "weight": rp[:k, 2].copy(),
                "gap": rh[:k].copy(), "target": rt[:k].copy(), "lam": lam[:k].copy(),
                "h_lin": h_lin, "x": x, "x_new": xn.copy(), "gaps_new": gn.copy()}

    def checkpoint(self, members: int) -> dict[str, np.ndarray]:
        """Copy of the adaptive state after the steps so far (keys :data:`STATE_DIMS`)."""
        if self._state is None:
            self._state = self._init_state(members)
        return {k: v.copy() for k, v in self._state.items()}

    def restore(self, state: dict[str, np.ndarray], step: int) -> None:
        """Continue from a :meth:`checkpoint` taken after ``step`` nominal steps."""
        if set(state) != set(STATE_DIMS):
            raise ValueError(f"checkpoint must hold {sorted(STATE_DIMS)}, got {sorted(state)}")
        fresh = self._init_state(len(state["dt"]))
        self._state = {k: np.array(state[k], dtype=fresh[k].dtype).reshape(fresh[k].shape)
                       for k in fresh}
        self._next_step = int(step)

    @property
    def stats(self) -> dict[str, np.ndarray]:
        """Per-member arrays (``accepted``, ``rejected``, ``rejected_implicit``,
        ``rejected_nonfinite``, ``rejected_push``, ``rejected_approach``, ``time``, ``min_gap`` (units of ``a``), ``penetrating``,
        ``in_contact``, ``mean_dt``, ``min_dt``, ``time_in_contact``, ``episodes``,
        ``episode_time``: completed contact episodes and their summed duration; hard rule:
        ``repairs``, ``repaired_steps``, ``active_contacts``, ``active_steps``,
        ``rejected_lcp``, ``rejected_inside``, ``rejected_flow``, ``max_rows``, ``held``, see
        :mod:`fiber.contact.loop`) and the
        histograms ``gap_hist`` (edges :func:`gap_edges`), ``att_hist``, ``rej_hist`` (edges
        :func:`dt_edges`), ``ep_hist`` (episode durations, edges :func:`episode_edges`)."""
        if self._state is None:
            raise ValueError("no steps taken yet")
        st = self._state["stats"]
        names = {"accepted": cs.S_ACCEPTED, "rejected": cs.S_REJECTED,
                 "rejected_implicit": cs.S_REJ_IMPLICIT, "rejected_nonfinite": cs.S_REJ_NONFINITE,
                 "rejected_push": cs.S_REJ_PUSH, "rejected_approach": cs.S_REJ_APPROACH,
                 "time": cs.S_TIME, "min_gap": cs.S_MIN_GAP, "penetrating": cs.S_PENETRATING,
                 "in_contact": cs.S_IN_CONTACT, "min_dt": cs.S_MIN_DT,
                 "time_in_contact": cs.S_T_CONTACT, "episodes": cs.S_EPISODES,
                 "episode_time": cs.S_EPISODE_TIME, "repairs": cs.S_REPAIRS,
                 "repaired_steps": cs.S_REPAIRED, "active_contacts": cs.S_ACTIVE,
                 "active_steps": cs.S_ACTIVE_STEPS, "rejected_lcp": cs.S_REJ_LCP,
                 "max_rows": cs.S_MAX_ROWS, "held": cs.S_HELD,
                 "rejected_inside": cs.S_REJ_INSIDE, "rejected_flow": cs.S_REJ_FLOW}
        out = {k: st[:, i].copy() for k, i in names.items()}
        out["mean_dt"] = out["time"] / np.maximum(out["accepted"], 1)
        for k in ("gap_hist", "att_hist", "rej_hist", "ep_hist"):
            out[k] = self._state[k].copy()
        return out

    def gap_edges(self) -> np.ndarray:
        """Edges (units of ``a``) of the gap histogram bins (log-spaced)."""
        return 10.0 ** np.linspace(cs.GAP_LO, cs.GAP_HI, cs.N_GAP_BINS + 1)

    def episode_edges(self) -> np.ndarray:
        """Edges (units of ``tau``) of the contact-episode duration bins (log-spaced)."""
        return 10.0 ** np.linspace(cs.EP_LO, cs.EP_HI, cs.N_EP_BINS + 1)

    def dt_edges(self) -> np.ndarray:
        """Upper edges of the ``dt`` bins: bin ``b`` holds ``dt`` in ``dt_max 2^-(b+1), 2^-b]``."""
        return self.dt * 2.0 ** -np.arange(cs.N_DT_BINS + 1)


def obstacle_flow(scene: Scene) -> VelocityField | None:
    """The scene's flow; ``lattice`` flow through the obstacles' own lattice (any smooth shape)."""
    fl, ob = scene.flow, scene.obstacles
    if not fl.active:
        return None
    if fl.kind != "lattice":
        return fl.field()
    check_same_cell(fl, ob)
    return fl.field(ob.lattice())



def contact_stepper_for(scene: Scene) -> ContactStepper:
    """The :class:`ContactStepper` of a scene with ``[obstacles]`` (rule hard or evans)."""
    if scene.obstacles is None:
        raise ValueError("scene has no [obstacles] section")
    i = scene.integrator
    return ContactStepper(scene.filament, i.dt, scene.obstacles, obstacle_flow(scene),
                          scene.flow.mu_bar, i.seed, i.implicitness, i.ito_drift,
                          i.flow_term, i.flow_tolerance)


def write_stats(stepper: ContactStepper, path) -> None:
    """Append the contact statistics to a run file (variables ``contact_*`` per member)."""
    import h5netcdf

    st = stepper.stats
    with h5netcdf.File(path, "a") as f:
        for d, size in (("gap_bin", cs.N_GAP_BINS), ("gap_edge", cs.N_GAP_BINS + 1),
                        ("episode_bin", cs.N_EP_BINS),
                        ("dt_bin", cs.N_DT_BINS), ("dt_edge", cs.N_DT_BINS + 1)):
            if d not in f.dimensions:
                f.dimensions[d] = size

        def put(name, dims, value):  # a resumed finished run writes them again
            var = f[name] if name in f.variables else f.create_variable(name, dims, float)
            var[...] = value

        for k, v in st.items():
            dims = {"gap_hist": ("member", "gap_bin"), "att_hist": ("member", "dt_bin"),
                    "rej_hist": ("member", "dt_bin"),
                    "ep_hist": ("member", "episode_bin")}.get(k, ("member",))
            put(f"contact_{k}", dims, v)
        put("contact_gap_edges", ("gap_edge",), stepper.gap_edges())
        put("contact_dt_edges", ("dt_edge",), stepper.dt_edges())
        f.attrs["contact_rejection_rate"] = float(
            st["rejected"].sum() / max(st["rejected"].sum() + st["accepted"].sum(), 1))
        f.attrs["contact_mean_accepted_dt"] = float(st["time"].sum() /
                                                    max(st["accepted"].sum(), 1))
