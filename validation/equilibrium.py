"""Validation ``equilibrium``: thermal shape statistics of free filaments without flow.

References (``references.md`` section 3, 2D, free ends): ``<a_n^2> = L^2/(l_p n^2 pi^2)``
(``n = 1..4``), ``<R^2> = 4 l_p L - 8 l_p^2 (1 - exp(-L/(2 l_p)))``, tangent correlation
``<t(s).t(s + L/2)> = exp(-L/(4 l_p))``; independent of ``c``. For each of ``l_p/L in {20, 1}``
and ``c in {4, 8.2103}`` (``N = 32``) an ensemble starts from exact samples of the discrete Gibbs
measure and is advanced for many mode-1 relaxation times. Error bars: the members are independent,
so the standard error is the spread of the per-member time averages over ``sqrt(M)``; the
effective sample size is ``Var(single frame) / stderr^2``, with a floor per case
(:data:`ESS_MIN`, ``.ess_min``) so the z checks keep their resolution. Two checks per quantity:
the statistical one, ``|value - exact discrete value| <= 3 stderr`` (the discrete chain's Gibbs
values, :mod:`fiber.statistics`, differ from the continuum by ``O(ds^2)``: 1.4 % for ``a_4`` at
``N = 32``), and ``|value / continuum - 1| <= 3 %`` (for ``<R^2>/L^2`` and the tangent
correlation, both at most 1, on their thermal parts ``1 - value``: at ``l_p/L = 20`` a rigid
rod is within 1.2 % of the values themselves).

Sampler: the plain dynamic step of :mod:`fiber.kernels`, the one every flow uses (Brownian
default: backward-Euler bending with the compensating bending noise, exact Ito drift
``kT div P^{-1}``), ``dt = 1e-4``. The Metropolis-adjusted step of :mod:`fiber.metropolis`
(exact Gibbs sampling at any ``dt``, no flow) is a cross-check outside this validation.
Measured when this was written (full run, 512 members over ``0.5 tau``, 153 s on 2 cores): all
48 checks pass, largest ``|z|`` 1.81 (``<a_2^2>``, ``l_p/L = 1``, ``c = 8.2103``), effective
sample sizes 1.3e5-1.3e6. The earlier schemes at the same settings: Crank-Nicolson with an RFD
drift ``<a_1^2>`` +5.4 % (z = 14); Crank-Nicolson with the exact drift ``<a_3^2>`` +0.69 %
(z = 5.3) (the kernel docstring says why).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from fiber import statistics as st
from fiber.integrate import Stepper, run_states
from fiber.scene import Filament

from . import seeds
from .check import compare
from .error_model import Z, stat_compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register

NODES = 32
DT = 1e-4
REL_TOL = 0.03
#: Floor on the effective sample size of every quantity (quick, full). A mode variance is a
#: chi-square variable (variance 2 mean^2), so ESS >= 1e4 puts its standard error at <= 1.4 %
#: and a bias above about 4 % fails the z check (full: 5e4, 0.63 %, about 2 %). Measured: quick
#: (128 members, 0.2 tau) smallest ESS 1.48e4 (<a_1^2>, l_p/L = 1, c = 8.2103), full
#: 1.3e5-1.3e6. A sampler that decorrelates slowly (a stuck or over-damped step) fails it.
ESS_MIN = {True: 1e4, False: 5e4}
SRC_ESS = "statistical resolution: stderr of a chi-square variable <= sqrt(2 / ESS)"
CASES = [(20.0, 4.0), (20.0, 8.2103), (1.0, 4.0), (1.0, 8.2103)]
SRC = "references.md s.3 (Gittes et al. 1993; 2D worm-like chain)"


def quantities(q: np.ndarray, L: float, lp: float) -> dict[str, tuple[np.ndarray, float, float]]:
    """name -> (per-sample values (M, T), discrete exact, continuum)."""
    a2 = st.mode_amplitudes(q, L) ** 2
    lag = (NODES - 1) // 2
    sep = lag * L / (NODES - 1)
    out = {f"a{n + 1}^2": (a2[..., n], st.modes_discrete(L, lp, NODES)[n],
                           st.modes_continuum(L, lp)[n]) for n in range(4)}
    out["R^2"] = (st.end_to_end_sq(q, L), st.r2_discrete(L, lp, NODES), st.r2_continuum(L, lp))
    tc = st.tangent_continuum(sep, lp)
    out[f"t.t(lag {sep / L:.3f} L)"] = (st.tangent_correlation(q, lag), tc, tc)
    return out


def sample(lp_over_L: float, c: float, members: int, t_end: float, dt: float = DT,
           seed: int = 0, metropolis: bool = False,
           nodes: int = NODES) -> tuple[np.ndarray, float]:
    """Saved states ``(members, frames, N + 1)`` of an equilibrium run (frame 0 dropped) and the
    Metropolis acceptance rate (nan without ``metropolis``)."""
    fil = Filament(nodes=nodes, lp_over_L=lp_over_L, c=c)
    L = fil.L_over_a
    q0 = st.equilibrium_states(members, nodes, L, lp_over_L * L, np.random.default_rng(seed))
    n_steps = round(t_end / dt)
    save = max(1, round(2e-4 / dt))
    stepper = Stepper(fil, dt, seed=seed + 1, metropolis=metropolis)
    traj = run_states(stepper, q0, np.arange(members), n_steps, save)
    rate = stepper.accepted / stepper.proposed if metropolis else float("nan")
    return traj.q[:, 1:], rate


#: Relative bound on each ``.z`` check's step bias at :data:`DT`, per ``(l_p/L, c, quantity)``:
#: ``|k dt| + 2 se(k) dt`` from ``python -m validation.equilibrium_bias`` (the quick case at
#: ``dt, 2 dt, 4 dt, 8 dt`` over 8 seeds; measured 2026-12-25, 3 min on one core). No slope is
#: resolved (all ``|k| < 2 se(k)``), so the bias estimate is 0; the per-seed ``z`` spread at
#: ``dt`` was 0.39-1.16 (each +- 0.27). Largest bound 0.23 % (``a4^2``, ``l_p/L = 1``), against
#: the checks' standard errors of 0.3-1.1 %.
BIAS = {
    (20, 4, 'a1^2'): 1.43e-03,
    (20, 4, 'a2^2'): 1.42e-03,
    (20, 4, 'a3^2'): 7.77e-04,
    (20, 4, 'a4^2'): 1.46e-03,
    (20, 4, 'R^2'): 9.00e-06,
    (20, 4, 't.t(lag 0.484 L)'): 1.40e-05,
    (20, 8.2103, 'a1^2'): 1.50e-03,
    (20, 8.2103, 'a2^2'): 1.55e-03,
    (20, 8.2103, 'a3^2'): 7.51e-04,
    (20, 8.2103, 'a4^2'): 1.43e-03,
    (20, 8.2103, 'R^2'): 9.00e-06,
    (20, 8.2103, 't.t(lag 0.484 L)'): 1.50e-05,
    (1, 4, 'a1^2'): 2.05e-03,
    (1, 4, 'a2^2'): 1.72e-03,
    (1, 4, 'a3^2'): 1.21e-03,
    (1, 4, 'a4^2'): 2.26e-03,
    (1, 4, 'R^2'): 1.89e-04,
    (1, 4, 't.t(lag 0.484 L)'): 3.36e-04,
    (1, 8.2103, 'a1^2'): 2.31e-03,
    (1, 8.2103, 'a2^2'): 1.79e-03,
    (1, 8.2103, 'a3^2'): 1.16e-03,
    (1, 8.2103, 'a4^2'): 2.27e-03,
    (1, 8.2103, 'R^2'): 2.21e-04,
    (1, 8.2103, 't.t(lag 0.484 L)'): 3.79e-04,
}
BIAS_SOURCE = ("step bias of the plain dynamic step, bounded by a sequence at dt, 2 dt, 4 dt and "
               "8 dt over 8 seeds (validation.equilibrium_bias; none resolved)")
#: (members, t_end) of a case, quick and full.
QUICK_RUN, FULL_RUN = (128, 0.2), (512, 0.5)


def case_checks(lp_over_L: float, c: float, quick: bool, data: dict) -> list:
    members, t_end = QUICK_RUN if quick else FULL_RUN
    t0 = time.perf_counter()
    q, _ = sample(lp_over_L, c, members, t_end, seed=seeds.seed(0))
    wall = time.perf_counter() - t0
    L = 1.0
    checks, rows = [], []
    for name, (vals, exact, cont) in quantities(q, L, lp_over_L * L).items():
        per_member = vals.mean(axis=1)
        mean = float(per_member.mean())
        se = float(per_member.std(ddof=1) / np.sqrt(members))
        ess = float(vals.var() / se**2)
        tag = f"equilibrium.lp{lp_over_L:g}.c{c:g}.{name}"
        common = {"lp_over_L": lp_over_L, "c": c, "nodes": NODES, "dt": DT, "members": members,
                  "t_end": t_end, "stderr": se, "ess": ess, "exact_discrete": exact,
                  "continuum": cont, "sampler": "plain dynamic step (exact Ito drift)"}
        checks.append(stat_compare(
            tag + ".z", f"<{name}> against the exact discrete Gibbs value", mean, exact,
            SRC + "; discrete Gibbs value", se, wall, relative=True,
            bias_bound=BIAS[(lp_over_L, c, name)] * abs(exact), bias_source=BIAS_SOURCE,
            **{k: v for k, v in common.items() if k != "stderr"}))
        if name.startswith("a"):
            checks.append(compare(tag + ".rel", f"<{name}> vs continuum", mean, cont, SRC,
                                  REL_TOL, wall, **common))
        else:  # bounded by 1 (L = 1): compare the thermal part, or a rigid rod would pass
            checks.append(compare(tag + ".rel", f"1 - <{name}> vs continuum (thermal part)",
                                  1.0 - mean, 1.0 - cont, SRC, REL_TOL, wall, **common))
        rows.append({"quantity": name, "mean": mean, "stderr": se, "ess": ess,
                     "exact_discrete": exact, "continuum": cont})
    worst = min(rows, key=lambda r: r["ess"])
    checks.append(compare(f"equilibrium.lp{lp_over_L:g}.c{c:g}.ess_min",
                          "smallest effective sample size over the quantities", worst["ess"],
                          ESS_MIN[quick], SRC_ESS, 0.0, wall, mode="lower",
                          worst_quantity=worst["quantity"], members=members, t_end=t_end,
                          frames=int(q.shape[1])))
    data[(lp_over_L, c)] = rows
    return checks


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    """What the checks test, on linear axes: the z of every quantity against the exact
    discrete Gibbs value (band: the tolerance), and the relative deviations from it with
    their 95 % CIs beside the continuum value's known O(ds^2) offset."""
    plt = pyplot()

    fig, (az, ar) = plt.subplots(1, 2, figsize=(10, 3.8))
    cases = list(outcome.data.items())
    names = [r["quantity"] for r in cases[0][1]] if cases else []
    x = np.arange(len(names))
    width = 0.8 / max(len(cases), 1)
    for k, ((lp, c), rows) in enumerate(cases):
        xs = x - 0.4 + width * (k + 0.5)
        z = [(r["mean"] - r["exact_discrete"]) / r["stderr"] for r in rows]
        az.plot(xs, z, "o", ms=5, label=f"l_p/L={lp:g}, c={c:g}")
        rel, ci, cont = [], [], []
        for r in rows:  # bounded quantities (R^2, t.t at most 1): their thermal parts, as checked
            thermal = not r["quantity"].startswith("a")
            m, e, cn = ((1 - r["mean"], 1 - r["exact_discrete"], 1 - r["continuum"]) if thermal
                        else (r["mean"], r["exact_discrete"], r["continuum"]))
            rel.append(100 * (m / e - 1))
            ci.append(100 * 1.96 * r["stderr"] / abs(e))
            cont.append(100 * (cn / e - 1))
        color = az.lines[-1].get_color()
        ar.errorbar(xs, rel, yerr=ci, fmt="o", ms=4, color=color, capsize=2)
        ar.plot(xs, cont, "_", ms=10, mew=2, color=color, alpha=0.6)
    az.axhspan(-Z, Z, color="0.9", zorder=0, label=f"|z| <= {Z:.2f} (family-wise; passes)")
    az.axhline(0, color="k", lw=0.8)
    az.set_ylabel("(mean - exact discrete) / stderr")
    az.set_ylim(-1.5 * Z, 1.5 * Z)
    ar.axhline(0, color="k", lw=0.8, label="exact discrete Gibbs value")
    ar.plot([], [], "_", ms=10, mew=2, color="0.4", label="continuum value (its O(ds²) offset)")
    ar.set_ylabel("deviation from exact discrete [%]")
    labels = [n.replace("^2", "²").replace("t.t(lag ", "t·t(") for n in names]
    for a in (az, ar):
        a.set_xticks(x, labels, fontsize=8)
    az.legend(fontsize=7, loc="upper right", ncol=2)
    ar.legend(fontsize=7, loc="upper left")
    path = outdir / "equilibrium_modes.png"
    return [save_figure(fig, path, (
        f"What the checks test (N = {NODES}, dt = {DT:g} tau, the plain dynamic step). Left: "
        "z of each mean against the exact discrete Gibbs value; inside the grey band the "
        "check passes. Right: the same deviations in percent with 95 % CIs (R² and t.t on "
        "their thermal parts 1 - value, as checked); dashes mark the continuum value, below "
        "the discrete one by the discretisation offset (1.4 % for mode 4 at N = 32) that the "
        "continuum check allows (3 %). Look for points inside the band and CIs that cover 0."))]


#: The bias sequence's own seed base (offsets 1..8 of it; :func:`case_sequence`).
SEQ_BASE_SEED = 7100


def case_sequence(lp_over_L: float, c: float, n_seeds: int | None = None,
                  factors=None) -> dict:
    """The bias sequence of one case at the quick settings (:mod:`validation.equilibrium_bias`,
    the method: :func:`validation.bias_sequence.stationary_sequence`)."""
    from . import bias_sequence as bs

    members, t_end = QUICK_RUN

    def run(h):
        q, _ = sample(lp_over_L, c, members, t_end, dt=h, seed=seeds.seed(SEQ_BASE_SEED))
        return {k: (v, ex) for k, (v, ex, _) in quantities(q, 1.0, lp_over_L).items()}

    return {"lp_over_L": lp_over_L, "c": c, "t_end": t_end,
            **bs.stationary_sequence(run, DT, n_seeds or bs.SEEDS, factors or bs.DT_FACTORS)}


def bias_checks() -> list:
    """Full mode: the bias sequence measured again (:func:`case_sequence`); each
    quantity's step bias at :data:`DT` must lie within the bound its ``.z`` check uses, to
    within the family's z times its own error."""
    out = []
    for lp, c in CASES:
        t0 = time.perf_counter()
        r = case_sequence(lp, c)
        wall = time.perf_counter() - t0
        for name, q in r["quantities"].items():
            bound = BIAS[(lp, c, name)]
            out.append(compare(
                f"equilibrium.lp{lp:g}.c{c:g}.{name}.bias", f"|step bias of <{name}>| at dt, "
                "relative, measured again, within the .z check's bound", abs(q["bias_at_dt"]),
                bound + Z * q["slope_stderr"] * DT, BIAS_SOURCE, 0.0, wall, mode="upper",
                bias_at_dt=q["bias_at_dt"], slope=q["slope"], slope_stderr=q["slope_stderr"],
                order=q["order"], bound=bound, dt=r["dt"], seeds=r["seeds"]))
    return out


@register("equilibrium", "Filament equilibrium statistics (no flow)",
          "Mode variances <a_n^2>, <R^2> and the tangent correlation of Brownian filaments "
          "against the 2D worm-like-chain closed forms, l_p/L in {20, 1}, c in {4, 8.2103}, "
          "sampled by the plain dynamic step that flows use (exact Ito drift).",
          plot=plot, quick_s=14)
def run(quick: bool) -> Outcome:
    data: dict = {}
    checks = []
    for lp, c in CASES:
        checks += case_checks(lp, c, quick, data)
    if not quick:
        checks += bias_checks()
    return Outcome(checks, data)
