"""Figures of the ``contact`` validation: gap histograms, snapshots, rejection rate vs ``dt``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .contact_cases import COMPARED
from .plotting import save_figure
from .registry import Figure, Outcome


def _gap_histograms(cases: dict, path: Path) -> Figure:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in cases.values():
        edges, h = np.asarray(r["gap_edges"]), np.asarray(r["gap_hist"], dtype=float)
        ax.stairs(h / max(h.sum(), 1), edges, label=f"{r['name']} (eps_c = {r['eps_c_a']:.4g} a)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("minimum gap of an accepted step, g / a")
    ax.set_ylabel("fraction of accepted steps")
    ax.legend(fontsize=7)
    return save_figure(fig, path, "Per-step minimum node gap over all accepted steps of each case "
                        "(log bins; the lowest bin also holds gaps below 1e-8 a). No mass at or "
                        "below 0: no accepted step ends inside a pillar.")


def _ree(x: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x[..., -1, :] - x[..., 0, :], axis=-1)


def _pillars(ax, r: dict, x: np.ndarray) -> None:
    import matplotlib.patches as mp

    lo, hi = x.reshape(-1, 2).min(0) - 0.8, x.reshape(-1, 2).max(0) + 0.8
    lam = r.get("spacing", 1.2)
    for i in np.arange(np.floor(lo[0] / lam), np.ceil(hi[0] / lam) + 1):
        for j in np.arange(np.floor(lo[1] / lam), np.ceil(hi[1] / lam) + 1):
            ax.add_patch(mp.Circle((i * lam, j * lam), 0.5, color="0.8"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def _snapshots(cases: dict, path: Path) -> Figure:
    import matplotlib.pyplot as plt

    if "wrapping" not in cases or "vaulting" not in cases:
        fig, ax = plt.subplots(figsize=(5, 2))
        ax.text(0.5, 0.5, "wrapping or vaulting case did not complete (see checks)",
                ha="center", va="center")
        ax.set_axis_off()
        return save_figure(fig, path, "Snapshots unavailable: a case did not complete.")
    wrap = cases["wrapping"]
    xw = np.asarray(wrap["snap_x"])
    ree_w = _ree(xw) / wrap["L_over_a"]
    mw, kw = np.unravel_index(np.argmin(ree_w), ree_w.shape)
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
    ax = axes[0]
    seg = xw[mw, max(kw - 3, 0):kw + 4]
    _pillars(ax, {"spacing": 1.2}, seg)
    for k, xs in enumerate(seg):
        ax.plot(xs[:, 0], xs[:, 1], "-", color=plt.cm.viridis(k / max(len(seg) - 1, 1)), lw=1.5)
    ax.set_title(f"wrapping: member {mw}, R_ee/L = {ree_w[mw, kw]:.2f} at t = "
                 f"{wrap['snap_t'][kw]:.2e}", fontsize=8)
    ax.set_aspect("equal")
    vault, r = cases["vaulting"]["turning_vault"], cases["vaulting"]
    ax = axes[1]
    if vault is None:
        ax.set_title("vaulting case: no vaulting interaction", fontsize=8)
    else:
        m, k0, k1 = vault["member"], vault["start"], vault["stop"]
        x = np.asarray(r["snap_x"])[m, k0:k1]
        _pillars(ax, {"spacing": 1.2}, x)
        for k, xs in enumerate(x):
            ax.plot(xs[:, 0], xs[:, 1], "-", color=plt.cm.viridis(k / max(len(x) - 1, 1)),
                    lw=1.2)
        t = r["snap_t"]
        ax.set_title(f"vaulting: member {m}, t = {t[k0]:.3g} to {t[k1 - 1]:.3g}, "
                     f"min R_ee/L = {vault['min_ree']:.2f}, turns {vault['turn']:.2f} rad"
                     f"\n({r['vaulting_interactions']} of "
                     f"{r['interactions']} interactions vault)", fontsize=8)
    ax.set_aspect("equal")
    return save_figure(fig, path, "Left: the most wrapped saved frame of the wrapping case (smallest "
                        "end-to-end distance) with its neighbouring frames. Right: the vaulting "
                        "interaction of the vaulting case that turns the filament most (R_ee "
                        "within 12 % of L on every frame of a contact episode and the frames on "
                        "either side, physics.md s.5), every saved frame; colour = time.")


def _rejection_vs_dt(cases: dict, path: Path) -> Figure:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in cases.values():
        att, rej = np.asarray(r["att_hist"]), np.asarray(r["rej_hist"])
        edges = np.asarray(r["dt_edges"])
        mid = np.sqrt(edges[:-1] * edges[1:])
        ok = att >= 20
        ax.plot(mid[ok], rej[ok] / att[ok], "o-", ms=3, label=r["name"])
    ax.set_xscale("log")
    ax.set_xlabel("attempted dt (tau), bins of a factor 2 below dt_max")
    ax.set_ylabel("rejected fraction of attempts")
    ax.legend(fontsize=7)
    return save_figure(fig, path, "Rejection rate versus attempted step size (bins with >= 20 attempts); "
                        "the controller halves dt after a rejection and grows it by 1.25 after "
                        "an accepted step, up to dt_max. Look for low rates everywhere: the step shrinks "
                        "rarely, never collapses (checked: min dt >= dt_max / 100).")


def _rule_comparison(data: dict, path: Path) -> Figure:
    import matplotlib.pyplot as plt

    comp = {k: v for k, v in data.get("rule_comparison", {}).items() if "failure" not in v}
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    labels = {"member_time_in_contact": "fraction of time in contact",
              "member_episode_mean": "mean contact episode (tau)",
              "member_com_speed": "COM speed along x (a / tau)"}
    for ax, key in zip(axes, COMPARED):
        for k, (name, c) in enumerate(comp.items()):
            scale = c[key]["hard"][0]  # each case relative to its hard-contact mean
            for j, rule in enumerate(("hard", "evans")):
                m, e = c[key][rule]
                ax.errorbar(k + 0.15 * (2 * j - 1), m / scale, yerr=1.96 * e / scale, fmt="os"[j],
                            color=f"C{j}", label=rule if k == 0 else None)
            ax.annotate(f"z = {c[key]['z']:.1f}", (k, 1.0), xycoords=("data", "axes fraction"),
                        fontsize=7, ha="center", va="bottom")
        ax.set_xticks(range(len(comp)), list(comp), fontsize=7, rotation=20)
        ax.set_ylabel(labels[key] + " / hard-contact mean", fontsize=8)
        ax.legend(fontsize=7)
    notes = "; ".join(f"{n}: p = {c['episode_p']:.2g}, mean dt x"
                      f"{c['mean_dt']['evans'] / c['mean_dt']['hard']:.2f}"
                      for n, c in comp.items())
    return save_figure(fig, path, "The paper's rule (evans, eps_c = 0.005 L) against the hard contact on "
                        "the cases where both complete: ensemble means with 95 % intervals, "
                        "z = difference in combined standard errors (|z| > 2: the statistics "
                        "differ; the paper's layer repels within eps_c). Chi-square homogeneity "
                        "p-value of the contact-episode duration histograms and the paper's "
                        "rule's mean accepted dt relative to the hard contact's: " + notes
                        + ".")


def _equilibrium(eq: dict, path: Path) -> Figure:
    """Simulated against exact restricted-Gibbs statistics, per case: scalars as ratios to the
    reference with 95 % intervals; the minimum-gap histogram with its reference."""
    import matplotlib.pyplot as plt

    from .contact_equilibrium import QUANTITIES

    cases = eq["cases"]
    fig, axes = plt.subplots(1, 1 + len(cases), figsize=(4.2 * (1 + len(cases)), 3.8))
    ax = axes[0]
    for j, (name, c) in enumerate(cases.items()):
        for k, q in enumerate(QUANTITIES):
            v = c[q]
            ax.errorbar(k + 0.15 * (2 * j - 1), v["sim"] / v["ref"],
                        yerr=1.96 * v["stderr"] / v["ref"], fmt="os"[j], color=f"C{j}",
                        label=name if k == 0 else None)
            for label, var in c.get("variants", {}).items():
                if label == "projection":
                    ax.plot(k + 0.15 * (2 * j - 1), var[q]["sim"] / var[q]["ref"], "x",
                            color=f"C{j}", label=f"{name}, projection" if k == 0 else None)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(range(len(QUANTITIES)), list(QUANTITIES), fontsize=7, rotation=15)
    ax.set_ylabel("hard contact / exact sampler")
    ax.legend(fontsize=7)
    for ax, (name, c) in zip(axes[1:], cases.items()):
        h = c["min_gap_hist"]
        e = np.asarray(h["edges"])
        mid = 0.5 * (e[1:] + e[:-1])
        ax.stairs(np.asarray(h["ref_fraction"])[:-1], e, color="k", label="exact sampler")
        ax.errorbar(mid, np.asarray(h["sim_fraction"])[:-1],
                    yerr=1.96 * np.asarray(h["sim_stderr"])[:-1], fmt="o", ms=3, color="C0",
                    label=f"hard contact (p = {h['p']:.2g})")
        ax.set_xlabel("smallest node gap / a")
        ax.set_ylabel("fraction of frames")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=7)
    return save_figure(fig, path, "Equilibrium among pillars (no flow, lambda/a = 1.2): the hard "
                        "contact's stationary statistics against the exact rejection sampler "
                        "of the restricted Gibbs measure. Left: ratios with 95 % intervals "
                        "(full report: crosses mark the projection scheme at the same dt, biased toward the "
                        "wall). Right: histogram of the smallest node gap (last bin = overflow "
                        "not drawn), chi-square p-value with the member covariance.")


def _convergence(conv: dict, path: Path) -> Figure:
    """Hard contact against dt and the paper's rule against eps_c, per case and quantity."""
    import matplotlib.pyplot as plt

    from .contact_convergence import QUANTITIES

    cases = conv["cases"]
    fig, axes = plt.subplots(len(cases), len(QUANTITIES), figsize=(13, 3.2 * len(cases)),
                             squeeze=False)
    for row, (name, c) in zip(axes, cases.items()):
        for ax, q in zip(row, QUANTITIES):
            r = np.asarray(conv["refine"], dtype=float)
            m = np.array([h[q][0] for h in c["hard"]])
            e = np.array([h[q][1] for h in c["hard"]])
            ax.errorbar(1.0 / r, m, yerr=1.96 * e, fmt="o-", color="C0", label="hard, dt / r")
            ext = c["order"][q]["extrapolated"]
            if np.isfinite(ext):
                ax.axhline(ext, color="C0", ls="--", lw=0.8,
                           label=f"extrapolated (order {c['order'][q]['order']:.2f})")
            ev = [(x["eps_c"], x[q]) for x in c["evans"] if "failure" not in x]
            if ev:
                x = np.array([v[0] for v in ev]) / conv["evans_eps"][0]
                ax.errorbar(x, [v[1][0] for v in ev], yerr=[1.96 * v[1][1] for v in ev],
                            fmt="s:", color="C1", label="paper's rule, eps_c / 0.005 L")
            ax.set_xscale("log", base=2)
            ax.set_title(f"{name}: {q}", fontsize=8)
            ax.set_xlabel("dt / dt_scene  or  eps_c / (0.005 L)", fontsize=7)
            ax.legend(fontsize=6)
    return save_figure(fig, path, "Convergence: the hard contact at dt, dt/2, dt/4, dt/8 (blue, "
                        "95 % intervals; dashed: Richardson value where the differences are "
                        "resolved) and the paper's rule at eps_c = 0.005, 0.0025, 0.00125 L "
                        "(orange, where it completes), on frame statistics with one contact "
                        "threshold (0.005 L). Head-on is deterministic (one member).")


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    import matplotlib

    matplotlib.use("Agg")
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    cases = outcome.data["cases"]
    figs = [_gap_histograms(cases, outdir / "contact_gap_histograms.png"),
            _snapshots(cases, outdir / "contact_snapshots.png"),
            _rejection_vs_dt(cases, outdir / "contact_rejection_vs_dt.png"),
            _equilibrium(outcome.data["equilibrium"], outdir / "contact_equilibrium.png")]
    if outcome.data.get("rule_comparison"):  # full mode only
        figs.insert(3, _rule_comparison(outcome.data, outdir / "contact_rule_comparison.png"))
    if "convergence" in outcome.data:  # full mode only
        figs.append(_convergence(outcome.data["convergence"],
                                 outdir / "contact_convergence.png"))
    return figs
