"""Equilibrium among pillars: hard contact with noise keeps the restricted Gibbs measure.

Reference (physics.md s.4a): with noise and hard, frictionless contact the dynamics is a
reflected diffusion whose stationary density is the discrete chain's Gibbs measure restricted
to configurations with every node outside every pillar. Exact samples of it come from an
independent rejection sampler written here in NumPy (it shares no code with
:mod:`fiber.initial`): free-chain draws -- ``theta_0`` uniform on ``[0, 2 pi)``, increments
``Delta theta_j ~ N(0, ds / l_p)`` i.i.d. (``ds = (L/a) / (N - 1)``, ``l_p`` in units of ``a``),
nodes by cumulative sums, centre of mass (mean of the nodes) uniform over one cell
``[0, lambda)^2`` -- kept when every node has a positive gap by the NumPy signed distance of
:mod:`flow.shapes` (nodes folded into the cell around their nearest pillar). Among pillars
with corners the hard contact also keeps every segment off the corners
(:mod:`fiber.contact.hard`), and the sampler keeps only draws with no segment across a pillar
(:meth:`fiber.contact.audit.StateAudit.cut_depth`, golden-section search on the same NumPy
distance).

Cases: no flow, circular pillars of diameter ``a`` on a square lattice ``lambda/a = 1.2``;
``long``: ``L/a = 1.7``, ``l_p/L = 5``, ``N = 24``; ``short``: ``L/a = 0.7``, ``l_p/L = 1``,
``N = 16``. Simulation: an ensemble (256 members; quick: 64) started from exact draws of the
restricted measure (``filament.initial = "equilibrium"``), advanced with the hard rule (its
default scheme with noise, ``hold``) at ``dt = DT`` (the largest step; the contact stepper
adapts it per member) for ``T_END`` (12.5 slowest bending-mode relaxation times
``tau_1 = 1 / (4.730041^4 (1 + 2/c))``). Only frames at
``t >= tau_1`` are used, so the statistics test that the dynamics keep the measure, not just
that the start is exact (the start itself is compared with the reference in ``data``).

Quantities (per case, simulation and reference): ``ree2`` ``<R^2>/L^2`` (``R`` the end-to-end
vector), ``p_gap_001`` and ``p_gap_005`` the probabilities that the smallest node gap is below
``0.01 a`` and ``0.05 a``, ``mean_min_gap`` the mean smallest node gap (units of ``a``), and
``min_gap_hist`` the histogram of the smallest node gap (``HIST_BINS`` bins from 0 to the
reference's 95th percentile, plus an overflow bin).

Errors and tolerance: the members are independent, each member's frames are time-correlated, so
each member's time series is averaged first and the simulation's standard error is the spread of
those averages over ``sqrt(M)``; the reference's own standard error (independent draws) is added
in quadrature. A scalar check passes when ``|sim - ref| <= z se + b``: the family-wise ``z`` and the measured
bias bound ``b`` of :mod:`validation.error_model` (:data:`BIAS`).

Histogram check (time-correlated frames, "effective counts"): the reference has independent
counts; the simulation's bin fractions are averaged per member first, and their covariance is
estimated from the spread over the independent members -- this is the effective count of every
bin *and* of the correlations between bins. The test statistic is the chi-square form
``T^2 = d^T (S/M + C_ref)^-1 d`` of the difference ``d`` of the bin fractions (last bin dropped:
fractions sum to 1), ``S`` the member covariance, ``C_ref`` the reference's multinomial
covariance; its p-value uses Hotelling's ``F(k, M - k)`` form (the covariance is estimated from
``M`` members). Passes when the p-value exceeds the family's per-check false-alarm probability
(:data:`validation.error_model.ALPHA`, mode ``lower``). A plain contingency
chi-square with one effective count for every bin cannot be right here: the per-bin effective
counts ``n_eff,b = p_b (1 - p_b) / se_b^2`` differ by up to 6x between bins (near-wall and
overflow bins are the most correlated); the median one over-weights those bins, the smallest one
washes out a 5-sigma single-bin excess (measured, quick mode, short case: p = 0.17 with the
smallest, 1e-4 with the covariance form). Both single-scale p-values are kept in ``params``
(``p_single_median``, ``p_single_min``) for comparison.

Caveat (physics.md s.4a): only nodes are constrained; a segment between two outside nodes can
cut a pillar's edge by at most about ``ds^2 / (4 a)`` (1.4e-3 a long, 5.4e-4 a short). Both the
reference and the simulation constrain nodes only (on smooth pillars), so this does not
enter the comparison.

Measured (quick: 64 members, 5e4 reference draws, ``T_END = 0.016``; 2 cores). Projection (the
LCP's forces put an overshooting node on the wall) over-weights the wall, and the excess shrinks
only slowly with ``dt`` (long case, ``p_gap_001`` 0.271, 0.259, 0.252 against 0.203 at ``dt`` =
1e-5, 2.5e-6, 6.25e-7; z = +4.7, +4.7, +3.6): the grid modes that ``dt`` leaves unresolved are
redrawn every step, and a redraw that would enter a pillar is moved onto it. Symmetric
reflection (twice the forces) under-weights it (``dt`` = 1e-5: z = -3.9 long, -5.4 short).
Holding the steps whose penetration is their noise's (``scheme = "hold"``, the default with
noise; :func:`fiber.contact.hard._hold_verdict`) is a Metropolis step with the indicator of the
admissible set as acceptance, exact for a step reversible with respect to the free Gibbs
measure: long case at ``dt = 1e-5`` all ``|z| <= 1.2`` (histogram p = 0.54); short case
(``l_p/L = 1``, where the configuration-dependent mobility breaks reversibility most)
``p_gap_001`` z = -3.1, -0.44, +0.49 at ``dt`` = 1e-5, 2.5e-6, 6.25e-7 (64 members). In full
mode its ``<R^2>/L^2`` is low by a first-order-in-``dt`` bias: four independent ensembles of 256
(seeds 42-45) give z = -3.0, -0.2, -0.9, -2.1 (pooled -3.1, i.e. -0.45 %) at ``dt = 2.5e-6`` and
-1.3, +0.9, -1.0, -0.2 (pooled -0.8) at ``6.25e-7``; the free chain at ``2.5e-6`` is unbiased
(z = -0.3), so the residue is the hold step's (its free step is reversible only up to the
configuration dependence of the mobility). The checks run at ``DT = 6.25e-7``; in full mode ``data`` holds
each case at ``4 DT`` and ``16 DT`` and with the other two schemes (``variants``).

``data["evans"]``: the same cases with the paper's rule (physics.md s.4b; ``eps_c = 0.005 L``),
its departure from the reference (values and z-scores) -- a measurement, not a check; a run
whose ``dt`` collapses (``RuntimeError``) is recorded as its failure string. It and the
variants run in full mode only: in quick mode they took 133 s of the 182 s of this part
(2 cores, measured), for no check.
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.stats import chi2
from scipy.stats import f as f_dist

from fiber.contact.audit import StateAudit
from fiber.integrate import run_states
from fiber.run import initial_states, stepper_for
from fiber.scene import Scene
from flow.shapes import make_shape

from . import seeds
from .contact_cases import homogeneity_p
from .error_model import p_compare, stat_compare

#: Lattice spacing ``lambda/a`` and pillar diameter (units of ``a``).
SPACING, DIAMETER = 1.2, 1.0
#: Slenderness (default of :class:`fiber.scene.Filament`).
C = 8.2103
#: Slowest free-free bending-mode relaxation time, units of ``tau`` (physics.md s.3).
TAU1 = 1.0 / (4.730041 ** 4 * (1.0 + 2.0 / C))
#: The cases: ``L/a``, ``l_p/L``, nodes; seeds of the simulation and the reference.
CASES = {
    "long": {"L_over_a": 1.7, "lp_over_L": 5.0, "nodes": 24, "seed": 41, "ref_seed": 4141},
    "short": {"L_over_a": 0.7, "lp_over_L": 1.0, "nodes": 16, "seed": 42, "ref_seed": 4242},
}
#: Largest step and run length (units of ``tau``), steps between frames.
DT = 6.25e-7
T_END = 0.02
SAVE_EVERY = 20
#: Hard-rule variants measured beside the checked run (data only): scheme and dt.
VARIANTS = {"hold_dt_x4": ("hold", 4 * DT), "hold_dt_x16": ("hold", 16 * DT),
            "projection": ("projection", DT), "reflection": ("reflection", DT)}
#: Ensemble sizes and accepted reference draws (full, quick).
MEMBERS = {False: 256, True: 64}
REF_ACCEPTED = {False: 200_000, True: 50_000}
#: Free-chain draws per batch of the rejection sampler.
REF_BATCH = 100_000
#: Gap thresholds of the probabilities (units of ``a``) and the histogram's bins.
THRESHOLDS = {"p_gap_001": 0.01, "p_gap_005": 0.05}
HIST_BINS = 12
#: Bias bounds of the scalar quantities at ``DT`` (relative to the reference), per case:
#: ``|k DT| + 2 se(k) DT`` from the sequence at ``DT, 2 DT, 4 DT, 8 DT`` over 8 seeds
#: (:func:`case_sequence`, ``python -m validation.contact_bias``, measured 2026-12-25, 15 min
#: on one core; paired slopes: the seeds' and the reference's common offsets cancel). No slope
#: is resolved (all ``|k| < 2 se(k)``). For the short case's ``<R^2>/L^2`` the larger bound of an
#: earlier measurement stands: -0.45 % +- 0.145 % at ``2.5e-6`` pooled over four ensembles of
#: 256, read as first order, 0.19 % at ``DT``. (The new sequence finds that case's ``<R^2>`` at
#: -0.58 % +- 0.25 % at every step, a common offset of the 8 seeds, 1.9 standard errors with
#: the reference's: not resolved, and not a step bias; the calibration over 20 offsets puts its
#: mean z at -0.34.)
BIAS = {("long", "ree2"): 2.4e-4, ("long", "p_gap_001"): 8.5e-3, ("long", "p_gap_005"): 2.9e-3,
        ("long", "mean_min_gap"): 4.6e-3, ("short", "ree2"): 1.9e-3,
        ("short", "p_gap_001"): 9.2e-3, ("short", "p_gap_005"): 4.0e-3,
        ("short", "mean_min_gap"): 4.1e-3}
BIAS_SOURCE = ("hold step's bias in dt, bounded by a sequence at DT..8 DT over 8 seeds "
               "(validation.contact_bias; none resolved)")
NO_BIAS = "no bias bound measured for this case (the sequence ran the long and short cases)"
HIST_BIAS = ("the gap quantities' sequences resolve no step bias (validation.contact_bias); a "
             "histogram test has no bias term")
SRC = ("exact rejection sampler of the restricted Gibbs measure (physics.md s.4a; "
       "validation.contact_equilibrium, independent of fiber.initial)")
QUANTITIES = {
    "ree2": "<R^2>/L^2 (R end-to-end)",
    "p_gap_001": "P(min node gap < 0.01 a)",
    "p_gap_005": "P(min node gap < 0.05 a)",
    "mean_min_gap": "mean of the min node gap (a)",
}


def _node_gaps(x: np.ndarray, shape, spacing: float) -> np.ndarray:
    """Gaps of nodes ``x (..., 2)`` from the shape's NumPy signed distance, each node folded
    into the cell around its nearest lattice point: that pillar alone for a shape with both
    mirror symmetries (it is then the nearest), else the least over it and its eight
    neighbours (a pillar inside its cell is nearer than any two cells away)."""
    pts = np.asarray(x, dtype=float).reshape(-1, 2)
    if math.isfinite(spacing):
        pts = pts - spacing * np.round(pts / spacing)
    g, _ = shape.signed_distance(pts)
    if math.isfinite(spacing) and not shape.mirror_symmetric:
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                if i or j:
                    g = np.minimum(g, shape.signed_distance(pts - spacing * np.array([i, j]))[0])
    return g.reshape(np.shape(x)[:-1])


def case_obstacles(case: dict) -> dict:
    """The ``[obstacles]`` pillars of a case (its ``obstacles`` entry; default the circles of
    diameter ``a`` at ``lambda/a = 1.2``)."""
    return case.get("obstacles", {"shape": "circle", "diameter": DIAMETER, "spacing": SPACING})


def _case_shape(case: dict):
    ob = dict(case_obstacles(case))
    spacing = float(ob.pop("spacing"))
    return make_shape(ob.pop("shape"), **ob), spacing


def _free_chain(rng: np.random.Generator, count: int, nodes: int, ell: float, lp: float,
                cell: float | None) -> np.ndarray:
    """``count`` free discrete chains, node positions ``(count, nodes, 2)`` (units of ``a``):
    ``theta_0`` uniform, ``Delta theta_j ~ N(0, ds / lp)``, centre of mass uniform over
    ``[0, cell)^2`` (``cell = None``: at the origin)."""
    ns = nodes - 1
    ds = ell / ns
    theta = np.empty((count, ns))
    theta[:, 0] = rng.uniform(0.0, 2.0 * math.pi, count)
    theta[:, 1:] = rng.normal(0.0, math.sqrt(ds / lp), (count, ns - 1))
    np.cumsum(theta, axis=1, out=theta)
    x = np.zeros((count, nodes, 2))
    x[:, 1:, 0] = np.cumsum(ds * np.cos(theta), axis=1)
    x[:, 1:, 1] = np.cumsum(ds * np.sin(theta), axis=1)
    com = rng.uniform(0.0, cell, (count, 1, 2)) if cell is not None else np.zeros((count, 1, 2))
    x += com - x.mean(axis=1, keepdims=True)
    return x


def _restricted_draws(rng: np.random.Generator, count: int, nodes: int, ell: float, lp: float,
                      shape, spacing: float) -> np.ndarray:
    """The draws among ``count`` free chains with every node outside every pillar and, among
    pillars with corners, no segment across one (the hard contact's admissible set there,
    :mod:`fiber.contact.hard`; the cut measured by the audit's golden-section search on the
    shape's NumPy signed distance)."""
    x = _free_chain(rng, count, nodes, ell, lp, spacing)
    x = x[_node_gaps(x, shape, spacing).min(axis=1) > 0.0]
    if shape.min_curvature_radius() == 0.0 and len(x):  # a polygon: segments are constrained
        audit = StateAudit(shape, spacing, ell / (nodes - 1))
        x = x[audit.cut_depth(x) == 0.0]
    return x


def _frame_stats(x: np.ndarray, ell: float, shape, spacing: float) -> dict[str, np.ndarray]:
    """Per configuration of ``x (..., N, 2)``: ``R^2 / L^2`` and the smallest node gap."""
    r = x[..., -1, :] - x[..., 0, :]
    return {"ree2": (r ** 2).sum(-1) / ell ** 2,
            "min_gap": _node_gaps(x, shape, spacing).min(axis=-1)}


def _reference(case: dict, n_accept: int, seed: int) -> dict:
    """``n_accept`` exact draws of the restricted measure: their ``R^2/L^2`` and smallest gap,
    the number of free-chain draws it took and the wall time."""
    t0 = time.perf_counter()
    shape, spacing = _case_shape(case)
    ell, nodes = case["L_over_a"], case["nodes"]
    lp = case["lp_over_L"] * ell
    rng = np.random.default_rng(seed)
    ree2, gaps, tries = [], [], 0
    kept = 0
    while kept < n_accept:
        x = _restricted_draws(rng, REF_BATCH, nodes, ell, lp, shape, spacing)
        tries += REF_BATCH
        s = _frame_stats(x, ell, shape, spacing)
        ree2.append(s["ree2"])
        gaps.append(s["min_gap"])
        kept += len(x)
    ree2, gaps = np.concatenate(ree2)[:n_accept], np.concatenate(gaps)[:n_accept]
    return {"ree2": ree2, "min_gap": gaps, "tries": tries, "accepted": kept,
            "acceptance": kept / tries, "wall_s": time.perf_counter() - t0}


def _scene(case: dict, members: int, rule: str, scheme: str = "auto", dt: float = DT,
           t_end: float = T_END) -> Scene:
    extra = {"hydrodynamics": case["hydrodynamics"]} if "hydrodynamics" in case else {}
    return Scene.from_dict({
        "filament": {"L_over_a": case["L_over_a"], "lp_over_L": case["lp_over_L"],
                     "nodes": case["nodes"], "c": C, "initial": "equilibrium", **extra},
        "flow": {"kind": "none"},
        "integrator": {"dt": dt, "t_end": t_end,
                       "save_every": max(1, round(SAVE_EVERY * DT / dt)),
                       "seed": seeds.seed(case["seed"])},
        "ensemble": {"size": members},
        "obstacles": {**case_obstacles(case), "rule": rule, "scheme": scheme},
    })


def _simulate(case: dict, members: int, rule: str, scheme: str = "auto",
              dt: float = DT, t_end: float = T_END) -> dict:
    """Run the case's ensemble; per-frame ``R^2/L^2`` and smallest gap ``(M, T)``, the frame
    times, the wall time and the stepper's counts."""
    scene = _scene(case, members, rule, scheme, dt, t_end)
    i = scene.integrator
    q0 = initial_states(scene)
    m = np.arange(members)
    stepper_for(scene).advance(q0[:1].copy(), m[:1], 0, 1)  # compile outside the timing
    stepper = stepper_for(scene)
    t0 = time.perf_counter()
    traj = run_states(stepper, q0, m, i.n_steps, i.save_every)
    wall = time.perf_counter() - t0
    shape, spacing = _case_shape(case)
    s = _frame_stats(traj.x, case["L_over_a"], shape, spacing)
    st = stepper.stats
    acc, rej = float(st["accepted"].sum()), float(st["rejected"].sum())
    info = {"rule": rule, "scheme": scheme, "members": members, "dt_max": dt, "t_end": t_end,
            "held_steps": int(st["held"].sum()), "active_steps": int(st["active_steps"].sum()),
            "frames": int(traj.time.size), "wall_s": wall,
            "accepted_steps": int(acc), "rejected_steps": int(rej),
            "rejection_rate": rej / max(acc + rej, 1.0),
            "mean_dt": float(st["time"].sum() / max(acc, 1.0)),
            "min_dt": float(st["min_dt"].min()),
            "min_gap_accepted": float(st["min_gap"].min()),
            "penetrating_accepted": int(st["penetrating"].sum()),
            "frames_penetrating": int(np.sum(s["min_gap"] <= 0.0)),
            "us_per_member_step": 1e6 * wall / (members * i.n_steps),
            "in_contact_fraction": float(st["in_contact"].sum() / max(acc, 1.0))}
    return {"time": traj.time, "ree2": s["ree2"], "min_gap": s["min_gap"], "info": info}


def _series(ree2: np.ndarray, gap: np.ndarray) -> dict[str, np.ndarray]:
    """The per-sample values of each scalar quantity (any leading shape)."""
    out = {"ree2": ree2, "mean_min_gap": gap}
    out.update({k: (gap < v).astype(float) for k, v in THRESHOLDS.items()})
    return out


def _member_mean(v: np.ndarray) -> tuple[float, float]:
    """Mean and standard error of ``v (M, T)`` from the spread of the member averages."""
    per = v.mean(axis=1)
    return float(per.mean()), float(per.std(ddof=1) / math.sqrt(per.size))


def _iid_mean(v: np.ndarray) -> tuple[float, float]:
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size))


def _histogram(sim_gap: np.ndarray, ref_gap: np.ndarray) -> dict:
    """Smallest-gap histogram test (see the module docstring): ``sim_gap (M, T)`` frames,
    ``ref_gap (n,)`` independent draws."""
    edges = np.linspace(0.0, float(np.quantile(ref_gap, 0.95)), HIST_BINS + 1)
    bins = np.append(edges, np.inf)  # overflow bin: every sample counted
    ref = np.histogram(ref_gap, bins)[0].astype(float)
    idx = np.clip(np.searchsorted(bins, sim_gap, side="right") - 1, 0, len(bins) - 2)
    M, T = sim_gap.shape
    frac = np.stack([(idx == b).mean(axis=1) for b in range(len(bins) - 1)], axis=1)  # (M, K)
    p = frac.mean(axis=0)
    se = frac.std(axis=0, ddof=1) / math.sqrt(M)
    pr = ref / ref.sum()
    # Chi-square with the full covariance of the member-averaged fractions (the effective
    # counts of every bin and their correlations) plus the reference's multinomial covariance;
    # the last bin is dropped (fractions sum to 1). Hotelling's F form for the estimated
    # covariance (M members, k bins), chi-square where M <= k.
    d = (p - pr)[:-1]
    k = d.size
    cov = (np.cov(frac.T, ddof=1) / M)[:-1, :-1]
    cov += (np.diag(pr) - np.outer(pr, pr))[:-1, :-1] / ref.sum()
    try:
        t2 = float(d @ np.linalg.solve(cov, d))
    except np.linalg.LinAlgError:
        t2 = float("nan")
    if not math.isfinite(t2):
        p_val = float("nan")
    elif M > k:
        p_val = float(f_dist.sf(t2 * (M - k) / (k * (M - 1)), k, M - k))
    else:
        p_val = float(chi2.sf(t2, k))
    # Single-scale effective counts (for comparison only): p_b * n_eff with n_eff the median or
    # the smallest per-bin n_eff,b = p_b (1 - p_b) / se_b^2.
    occupied = (se > 0) & (p > 0) & (p < 1)
    ess = np.full(p.size, np.nan)
    ess[occupied] = p[occupied] * (1 - p[occupied]) / se[occupied] ** 2
    single = {}
    for label, fn in (("median", np.median), ("min", np.min)):
        n_eff = float(min(fn(ess[occupied]), M * T)) if occupied.any() else float(M)
        single[label] = {"n_eff": n_eff, "p": homogeneity_p(ref, p * n_eff, correction=False)}
    return {"edges": edges.tolist(), "ref_fraction": pr.tolist(), "sim_fraction": p.tolist(),
            "sim_stderr": se.tolist(), "z_per_bin": ((p - pr) / np.hypot(
                se, np.sqrt(pr * (1 - pr) / ref.sum()))).tolist(),
            "ess_per_bin": ess.tolist(), "frames": M * T, "members": M,
            "ref_count": int(ref.sum()), "t2": t2, "dof": k, "p": p_val,
            "p_single_median": single["median"]["p"], "n_eff_median": single["median"]["n_eff"],
            "p_single_min": single["min"]["p"], "n_eff_min": single["min"]["n_eff"]}


def _compare(sim: dict, ref: dict, use: np.ndarray) -> dict:
    """Simulation frames ``use`` (a time mask) against the reference: per scalar quantity the
    means, standard errors, combined standard error and ``z``; and the histogram test."""
    s = _series(sim["ree2"][:, use], sim["min_gap"][:, use])
    r = _series(ref["ree2"], ref["min_gap"])
    out = {}
    for k in QUANTITIES:
        ms, es = _member_mean(s[k])
        mr, er = _iid_mean(r[k])
        se = math.hypot(es, er)
        out[k] = {"sim": ms, "sim_stderr": es, "ref": mr, "ref_stderr": er, "stderr": se,
                  "z": (ms - mr) / se if se > 0 else (0.0 if ms == mr else math.inf)}
    out["min_gap_hist"] = _histogram(sim["min_gap"][:, use], ref["min_gap"])
    return out


def _case_checks(name: str, cmp: dict, sim_info: dict, ref: dict, wall: float,
                 case: dict | None = None, prefix: str = "contact.equilibrium") -> list:
    case = CASES[name] if case is None else case
    common = {"case": name, **{k: case[k] for k in ("L_over_a", "lp_over_L", "nodes")},
              "obstacles": case_obstacles(case), "rule": "hard", "members": sim_info["members"],
              "dt_max": sim_info["dt_max"], "t_end": sim_info["t_end"], "frames_from_t": TAU1,
              "ref_accepted": int(ref["ree2"].size), "ref_acceptance": ref["acceptance"],
              "ref_wall_s": ref["wall_s"], "sim_wall_s": sim_info["wall_s"],
              "rejection_rate": sim_info["rejection_rate"], "mean_dt": sim_info["mean_dt"]}
    checks = []
    for k, label in QUANTITIES.items():
        c = cmp[k]
        bias = BIAS.get((name, k), 0.0)
        source = BIAS_SOURCE if (name, k) in BIAS else NO_BIAS
        checks.append(stat_compare(
            f"{prefix}.{name}.{k}", label, c["sim"], c["ref"], SRC, c["stderr"], wall,
            bias_bound=bias * abs(c["ref"]), bias_source=source, sim_stderr=c["sim_stderr"],
            ref_stderr=c["ref_stderr"], **common))
    h = cmp["min_gap_hist"]
    checks.append(p_compare(
        f"{prefix}.{name}.min_gap_hist",
        "chi-square p-value, min node gap histogram vs reference (member covariance)",
        h["p"], SRC, wall, bias_source=HIST_BIAS, t2=h["t2"], dof=h["dof"],
        frames=h["frames"], bins=HIST_BINS, overflow_bin=True,
        p_single_median=h["p_single_median"], n_eff_median=h["n_eff_median"],
        p_single_min=h["p_single_min"], n_eff_min=h["n_eff_min"],
        max_abs_bin_z=float(np.max(np.abs(h["z_per_bin"]))), **common))
    return checks


def _evans(name: str, members: int, ref: dict) -> dict:
    """The paper's rule on the same case: its departure from the reference (no check)."""
    try:
        sim = _simulate(CASES[name], members, "evans")
    except RuntimeError as exc:  # dt collapse
        return {"failure": str(exc)}
    cmp = _compare(sim, ref, sim["time"] >= TAU1)
    return {"info": sim["info"], **cmp}


def _variants(name: str, members: int, ref: dict) -> dict:
    """The hard rule's other schemes and a 4x larger dt against the reference (data only)."""
    out = {}
    for label, (scheme, dt) in VARIANTS.items():
        sim = _simulate(CASES[name], members, "hard", scheme, dt)
        cmp = _compare(sim, ref, sim["time"] >= TAU1)
        out[label] = {"scheme": scheme, "dt": dt, "info": sim["info"],
                      **{k: cmp[k] for k in QUANTITIES},
                      "min_gap_hist_p": cmp["min_gap_hist"]["p"]}
    return out


def restricted_gibbs(name: str, case: dict, members: int, ref_accepted: int, dt: float,
                     t_end: float, prefix: str) -> tuple[list, dict, dict]:
    """One case (``CASES``' keys, optionally ``hydrodynamics``) run with the hard rule's default
    scheme against the exact sampler: the checks ``<prefix>.<name>.<quantity>``, their data
    (the module docstring's quantities and pass rules; frames from ``TAU1`` on) and the
    reference draws (for further comparisons)."""
    ref = _reference(case, ref_accepted, seeds.seed(case["ref_seed"]))
    t0 = time.perf_counter()
    sim = _simulate(case, members, "hard", dt=dt, t_end=t_end)
    use = sim["time"] >= TAU1
    cmp = _compare(sim, ref, use)
    start = _compare(sim, ref, sim["time"] == 0.0)  # the exact start (fiber.initial)
    checks = _case_checks(name, cmp, sim["info"], ref, time.perf_counter() - t0, case, prefix)
    return checks, {
        "sim": sim["info"], "frames_used": int(use.sum()),
        "reference": {k: ref[k] for k in ("tries", "accepted", "acceptance", "wall_s")},
        **cmp, "start": {k: start[k] for k in QUANTITIES}}, ref


def case_sequence(name: str, n_seeds: int | None = None, factors=None) -> dict:
    """The step bias of each scalar quantity of case ``name`` at the quick settings: the case
    at ``DT * factors`` over ``n_seeds`` seeds (default those of
    :mod:`validation.bias_sequence`), the same seeds at every step
    (:func:`validation.bias_sequence.stationary_sequence`: the paired slope, in which the
    seeds' common offset and the reference's own error cancel), relative to the reference's
    mean. The seeds are offsets ``1..n_seeds`` of the case's own, the offsets a calibration
    uses too: a sequence measures the bias, a calibration the spread, on shared streams.
    ``python -m validation.contact_bias`` prints it."""
    from . import bias_sequence as bs

    case, members = CASES[name], MEMBERS[True]
    ref = _reference(case, REF_ACCEPTED[True], seeds.seed(case["ref_seed"]))
    r = _series(ref["ree2"], ref["min_gap"])
    ref_mean = {k: float(r[k].mean()) for k in QUANTITIES}

    def run(h):
        sim = _simulate(case, members, "hard", dt=h)
        use = sim["time"] >= TAU1
        v = _series(sim["ree2"][:, use], sim["min_gap"][:, use])
        return {k: (v[k], ref_mean[k]) for k in QUANTITIES}

    return {"case": name, "reference": ref_mean,
            **bs.stationary_sequence(run, DT, n_seeds or bs.SEEDS, factors or bs.DT_FACTORS)}


def run_equilibrium(quick: bool) -> tuple[list, dict]:
    """Checks ``contact.equilibrium.<case>.<quantity>`` and their data (see the module
    docstring): hard contact against the exact reference; the paper's rule in ``data``."""
    members = MEMBERS[bool(quick)]
    checks, data = [], {"tau1": TAU1, "cases": {}, "evans": {}}
    for name, case in CASES.items():
        c, data["cases"][name], ref = restricted_gibbs(
            name, case, members, REF_ACCEPTED[bool(quick)], DT, T_END, "contact.equilibrium")
        checks += c
        if not quick:  # measurements beside the checks (data only): the full report's
            data["evans"][name] = _evans(name, members, ref)
            data["cases"][name]["variants"] = _variants(name, members, ref)
    data["table"] = [{"case": n, "quantity": k, "sim": r[k]["sim"], "ref": r[k]["ref"],
                      "stderr": r[k]["stderr"], "z": r[k]["z"]}
                     for n, r in data["cases"].items() for k in QUANTITIES]
    return checks, data


__all__ = ["case_obstacles", "restricted_gibbs", "run_equilibrium"]
