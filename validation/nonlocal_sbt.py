"""Validation ``nonlocal``: the non-local slender-body operator (physics.md section 7).

References: on a straight filament ``L[P_n] = -2 H_n P_n`` (Götz 2000; Tornberg & Shelley
2004; physics.md section 7), the free beam's ``beta_n``, and slender-body theory's rod
mobilities. What is checked (:mod:`fiber.nonlocal_sbt` for the discretisations):

- **Spectral collocation** of ``L``: ``L P_n`` against ``-2 H_n P_n`` for ``n <= 8`` at 24
  nodes (to 1e-6; it is exact for polynomials below the node count), and spectral convergence
  on ``g = sum rho^n P_n`` (``rho = 1/2``, reference the series): the error's decay factor per
  node (fitted with its algebraic prefactor) against ``rho``.
- **Spectral relaxation solver** (Legendre tau): without the non-local term the rates are the
  free beam's ``(1 + 2/c) beta_n^4`` (to 1e-6), and with it they are converged in the degree
  (48 against 32, to 1e-8).
- **The chain's Galerkin operator**, straight: its eigenvalues against the consistent mass to
  ``-2 H_n`` and their observed order in ``N`` (4 up to a logarithm: hat functions and an
  operator of order 0, its symbol growing as ``2 ln n``).
- **Rod mobilities** of the chain against slender-body theory: translation along and across
  (the non-local term does not change them: ``L[1] = 0``) and rotation about the centre
  (``1 / (12 ell)`` in the scene's units: the normal eigenvalue of ``P_1``,
  ``1 + 2/c - 2/c = 1``).
- **Bending relaxation** of the chain (linearised about straight: the rates of ``R^-1 A`` with
  ``R = J^T M^-1 J``, the step's own matrices) against the spectral solve, modes 1-3, and the
  observed order in ``N`` (2, the local model's).
- **Positive definite mobility** (fluctuation-dissipation needs its square root): the chain's
  least eigenvalue on straight chains up to 65 nodes, on equilibrium shapes at
  ``l_p/L = 20`` and 5 (``N = 32``, ``c = 8.2103``; 20 each quick, 200 full), and on hairpins
  whose arms cross (the flow folds filaments so; there the unregularised operator is not
  positive, a check that must come out negative).
- **The regularisation** (Tornberg & Shelley's: ``|R|`` and ``|s - s'|`` in the denominators
  replaced by ``sqrt(. + delta^2)``, ``delta = ell exp(-c/2)``,
  :func:`fiber.nonlocal_sbt.regularisation`; the simulation's operator): its collocation
  against adaptive quadrature of the definition, its tau solve converged in the degree; the
  chain's relaxation rates and the integrated step are checked against this regularised
  spectral solve. Its effect on modes 1-3 is reported (``data``).

- **The integrated step** (:mod:`fiber.nonlocal_step`, no noise): the mode-1 decay rate
  against the spectral solve and against the chain's linearised rate (mode 2 is reported: the
  run starts from the beam's mode 2, which holds some of the faster non-local mode 4).
- **Equilibrium** with the non-local step (noise with the mobility's Cholesky factor, the Ito
  drift by forward differences, the default): the mode variances ``a_1^2 .. a_4^2`` and ``<R^2>`` within 3
  standard errors of the discrete chain's exact Gibbs values at 8 nodes (the measure does not
  depend on the mobility); in full mode the same run without the drift, which must fail, and
  with the random-finite-difference drift, whose bias is reported (``data``).
- **Equilibrium among pillars** (full mode; the hard contact with the dense non-local step,
  :func:`fiber.contact.hard.hard_step_nonlocal`, its ``hold`` scheme, no flow): ``R^2``, the
  smallest gap's probabilities, mean and histogram against the exact sampler of the restricted
  Gibbs measure (:mod:`validation.contact_equilibrium`'s short case at 8 nodes and its pass
  rules).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from numpy.polynomial import legendre as leg

from fiber import nonlocal_sbt as nl

from . import seeds
from .check import compare
from .error_model import Z, stat_compare
from .plotting import pyplot, save_figure
from .registry import Figure, Outcome, register

C = 8.2103
SRC_LEG = "physics.md s.7: L[P_n] = -2 H_n P_n (Goetz 2000; Tornberg & Shelley 2004)"
SRC_BEAM = "references.md s.4: free beam (1 + 2/c) beta_n^4"
SRC_SBT = "slender-body theory, physics.md s.2 and s.7 (straight rod)"
#: The spectral rate: measured 0.5027 with an algebraic power -1.50 (8..28 nodes).
#: The collocation's eigenvalues and the free beam's rates hold to round-off (the unit tests
#: assert 1e-12 and 1e-9): tolerances a hundred times those, not 1e-6.
EIGEN_TOL, SERIES_RHO, RATE_TOL = 1e-10, 0.5, 0.01
#: The series at 24 nodes is a truncation error, not round-off: measured 3.46e-9.
SERIES_TOL = 1e-8
BEAM_TOL, DEGREE_TOL = 1e-7, 1e-8
ORDER_TOL = 0.3
#: Chain rates against the spectral solve at 65 nodes (measured: 0.12 %, 0.20 %, 0.25 %; at 33:
#: 0.48 %, 0.81 %, 1.0 %), and rod mobilities at 33 nodes (rotation measured 0.15 %; the
#: translations are exact, the non-local part of the chain annihilating constants).
CHAIN_RATE_TOL, ROD_TOL = 5e-3, 3e-3
#: The translations hold by construction (a regression check, not a validation): round-off.
ROD_EXACT_TOL = 1e-10
#: The chain operator's eigenvalues: P1 Galerkin for an operator of order 0 (its symbol grows
#: as 2 ln n): h^4 up to a logarithm (measured 3.63 over 9..33 nodes, 3.7 to 65).
RITZ_ORDER, RITZ_ORDER_TOL = 4.0, 0.5
BETA = (4.730040745, 7.853204624, 10.99560784)
#: The integrated relaxation: nodes, against the spectral rates (the linearised chain is
#: 0.5 % off at 33 nodes) and against the linearised chain (the step's time error).
DYN_NODES, DYN_TOL, STEP_TOL = 32, 1e-2, 1e-3
#: Equilibrium with the non-local step (its default drift, forward differences, O(N^4)): a
#: flexible filament (where the drift matters most: without it ``<a_1^2>`` is 3.6 times too
#: large at 16 nodes), 8 nodes, ``dt``, the run (members, t_end) quick and full, the seed.
#: Quick resolves a bias of about 6 % in ``a_1^2`` (ESS about 4e3), full about 2 % (ESS 5e4);
#: measured at full settings with another seed and central differences: ``|z| <= 1.25``.
EQ_NODES, EQ_LP, EQ_DT, EQ_SEED = 8, 1.0, 1e-4, 2026
#: The regularised collocation against adaptive quadrature (measured 3.6e-15 on a degree-5
#: polynomial); the hairpins' tilts (their arms cross: least eigenvalue without the
#: regularisation -6.6 .. -1.7, with it 7.6 .. 9.4).
REG_COLLOCATION_TOL = 1e-12
FOLD_TILTS = (0.25, 0.3, 0.35, 0.4)
EQ_RUN = {True: (48, 0.2), False: (256, 0.4)}
#: Relative bound on each ``nonlocal.equilibrium.*.z`` check's step bias at ``EQ_DT``:
#: ``|k dt| + 2 se(k) dt`` from ``python -m validation.nonlocal_bias`` (the quick ensemble at
#: ``dt, 2 dt, 4 dt, 8 dt`` over 8 seeds, paired slopes; measured 2026-12-25, 6.5 min on one
#: core). No slope is resolved (all ``|k| < 2 se(k)``), so the estimate is 0; the per-seed z
#: spread at ``dt`` was 1.10-1.16 (``a3^2``: 1.59), each +- 0.27.
EQ_BIAS = {"a1^2": 3.85e-3, "a2^2": 1.90e-3, "a3^2": 1.23e-3, "a4^2": 1.88e-3, "R^2": 3.5e-4}
EQ_BIAS_SOURCE = ("step bias of the non-local step, bounded by a sequence at dt, 2 dt, 4 dt and "
                  "8 dt over 8 seeds (validation.nonlocal_bias; none resolved)")
#: Equilibrium among pillars (the hard contact's dense step, ``hold`` scheme, no flow; full mode
#: only: in quick mode it cost 59 s of the report's 10 minutes, 45 s of them compiling the dense
#: contact loop, which the tests compile and check against the NumPy reference): the
#: short case of :mod:`validation.contact_equilibrium` at 8 nodes, its largest ``dt``, run
#: length, members and reference draws. Measured at 32 members: all five checks pass (histogram
#: p = 0.41). Measured without the Ito drift the run does not finish
#: (a member's step collapses below 1e-14 tau at 32 members); the local step on the same case
#: gives ``|z| <= 1.4`` at 64 members.
PILLAR_CASE = {"L_over_a": 0.7, "lp_over_L": 1.0, "nodes": 8, "seed": 43, "ref_seed": 4343,
               "hydrodynamics": "nonlocal"}
PILLAR_DT, PILLAR_T_END = 1e-5, 0.02
PILLAR_RUN = (128, 200_000)


def _hairpin(tilt: float, n: int = 32) -> np.ndarray:
    """Nodes of a chain (``L = 1``) turned by pi over 4 segments mid-way, its return arm
    tilted by ``tilt`` so that it crosses the first arm."""
    from fiber.geometry import positions

    th = np.zeros(n - 1)
    k0 = (n - 1) // 2 - 2
    th[k0:k0 + 4] = np.linspace(0.0, np.pi, 6)[1:-1]
    th[k0 + 4:] = np.pi + tilt
    return positions(np.r_[0.0, 0.0, th], 1.0 / (n - 1))


def _straight(n: int, ell: float = 1.0) -> np.ndarray:
    return np.stack([np.linspace(0.0, ell, n), np.zeros(n)], axis=1)


def _series_reference(s: np.ndarray, rho: float, top: int = 400):
    """``g`` and ``L g`` for ``g = sum rho^n P_n`` (the series to ``top``: ``rho^top`` below
    1e-100)."""
    coef = rho ** np.arange(top)
    Lcoef = np.array([-2.0 * nl.harmonic(n) for n in range(top)]) * coef
    return leg.legval(s, coef), leg.legval(s, Lcoef)


def _spectral_checks(quick: bool, data: dict) -> list:
    checks = []
    t0 = time.perf_counter()
    nodes, L = nl.finite_part_collocation(24)
    worst = 0.0
    for n in range(1, 9):
        P = leg.legval(nodes, [0] * n + [1])
        worst = max(worst, float(np.max(np.abs(L @ P + 2 * nl.harmonic(n) * P))
                                 / (2 * nl.harmonic(n) * np.max(np.abs(P)))))
    checks.append(compare("nonlocal.legendre.eigen", "max relative residual of L P_n = -2 H_n "
                          "P_n, n = 1..8, 24 Gauss nodes", worst, EIGEN_TOL, SRC_LEG, 0.0,
                          time.perf_counter() - t0, mode="upper"))
    t0 = time.perf_counter()
    ms = np.arange(8, 29, 4)
    errs = []
    for m in ms:
        x, Lm = nl.finite_part_collocation(int(m))
        g, Lg = _series_reference(x, SERIES_RHO)
        errs.append(float(np.max(np.abs(Lm @ g - Lg))))
    errs = np.array(errs)
    # log e = a + m log(factor) + beta log m: geometric with an algebraic prefactor (g has a
    # square-root singularity at s = (1 + rho^2) / (2 rho), on the Bernstein ellipse 1/rho)
    fit = np.linalg.lstsq(np.stack([np.ones(len(ms)), ms, np.log(ms)], axis=1), np.log(errs),
                          rcond=None)[0]
    factor = float(np.exp(fit[1]))
    data["spectral"] = {"m": ms.tolist(), "error": errs.tolist(), "factor": factor,
                        "power": float(fit[2])}
    checks.append(compare("nonlocal.legendre.spectral_rate", "geometric error decay factor per "
                          "node of L on sum rho^n P_n (spectral)", factor, SERIES_RHO,
                          f"interpolation on Gauss nodes of a function analytic in the "
                          f"Bernstein ellipse 1/rho, rho = {SERIES_RHO}", RATE_TOL,
                          time.perf_counter() - t0, m=ms.tolist()))
    checks.append(compare("nonlocal.legendre.series_24", "max error of L on sum rho^n P_n at 24 "
                          "nodes", errs[list(ms).index(24)], SERIES_TOL, SRC_LEG, 0.0,
                          time.perf_counter() - t0, mode="upper"))
    t0 = time.perf_counter()
    loc = nl.spectral_relaxation_rates(C, 3, 32, nonlocal_=False)
    for k, (r, b) in enumerate(zip(loc, BETA), 1):
        checks.append(compare(f"nonlocal.spectral_beam.mode{k}", f"local decay rate of mode {k} "
                              "by the spectral solver (1/tau)", r, (1 + 2 / C) * b ** 4, SRC_BEAM,
                              BEAM_TOL, time.perf_counter() - t0, c=C))
    coarse = nl.spectral_relaxation_rates(C, 3, 32)
    fine = nl.spectral_relaxation_rates(C, 3, 48)
    checks.append(compare("nonlocal.spectral_rates.degree", "max relative change of the "
                          "non-local rates, modes 1-3, degree 32 -> 48",
                          float(np.max(np.abs(coarse / fine - 1))), DEGREE_TOL,
                          "self-convergence of the spectral solve", 0.0,
                          time.perf_counter() - t0, mode="upper"))
    # the regularised operator (the simulation's): its collocation against adaptive
    # quadrature of the definition, and its tau solve's convergence in the degree
    t0 = time.perf_counter()
    from scipy.integrate import quad

    dxi = 2.0 * nl.regularisation(1.0, C)
    nodes, Lm = nl.finite_part_collocation(24, dxi)
    g = leg.Legendre(0.5 ** np.arange(12))             # degree 11, below the node count
    ref = np.array([quad(lambda u, s=s: (g(u) - g(s)) / np.hypot(u - s, dxi), -1, 1,
                         points=[s], epsabs=1e-14, epsrel=1e-12, limit=400)[0] for s in nodes])
    checks.append(compare("nonlocal.regularised.collocation", "max error of the regularised "
                          "L_delta on a degree-11 series at 24 nodes (graded panels)",
                          float(np.abs(Lm @ g(nodes) - ref).max()), REG_COLLOCATION_TOL,
                          "adaptive quadrature of the definition (scipy quad)", 0.0,
                          time.perf_counter() - t0, mode="upper", delta_xi=dxi))
    reg = nl.spectral_relaxation_rates(C, 3, 48, delta_over_ell=nl.regularisation(1.0, C))
    reg32 = nl.spectral_relaxation_rates(C, 3, 32, delta_over_ell=nl.regularisation(1.0, C))
    checks.append(compare("nonlocal.regularised.degree", "max relative change of the "
                          "regularised rates, modes 1-3, degree 32 -> 48",
                          float(np.max(np.abs(reg32 / reg - 1))), DEGREE_TOL,
                          "self-convergence of the spectral solve", 0.0,
                          time.perf_counter() - t0, mode="upper"))
    data["spectral_rates"] = {"local": loc.tolist(), "nonlocal": fine.tolist(),
                              "regularised": reg.tolist(), "c": C,
                              "delta_over_ell": nl.regularisation(1.0, C),
                              "regularisation_effect": (reg / fine - 1).tolist()}
    return checks


def _chain_checks(quick: bool, data: dict) -> list:
    from scipy.linalg import eigh

    checks = []
    t0 = time.perf_counter()
    ns = np.array([9, 17, 33] if quick else [9, 17, 33, 65])
    err2, ritz33 = [], None
    for n in ns:
        G = nl.chain_operator(_straight(int(n)))
        ev = eigh(G[1::2, 1::2], nl.consistent_mass(int(n), 1.0), eigvals_only=True)[::-1]
        ref = np.array([-2 * nl.harmonic(k) for k in range(6)])
        err2.append(abs(ev[2] - ref[2]) / abs(ref[2]))
        if n == 33:
            ritz33 = (ev[:6] - ref) / np.where(ref == 0, 1.0, np.abs(ref))
    p = -float(np.polyfit(np.log(ns - 1.0), np.log(err2), 1)[0])
    data["ritz"] = {"nodes": ns.tolist(), "error_mode2": [float(e) for e in err2], "order": p,
                    "error_33": ritz33.tolist()}
    wall = time.perf_counter() - t0
    checks.append(compare("nonlocal.chain.ritz_order", "observed order in N of the chain "
                          "operator's eigenvalue -2 H_2 (consistent mass)", p, RITZ_ORDER,
                          "Galerkin with hat functions for an operator of order 0 (symbol "
                          "2 ln n): h^4 up to a logarithm", RITZ_ORDER_TOL, wall, mode="abs",
                          nodes=ns.tolist()))
    for k in (1, 2, 3, 4):
        checks.append(compare(f"nonlocal.chain.eigen{k}", f"chain eigenvalue {k} at 33 nodes "
                              "(relative error)", abs(ritz33[k]), 1e-3, SRC_LEG, 0.0, wall,
                              mode="upper"))
    # rod mobilities (33 nodes, ell = 1): rigid motions through the nodal resistance
    t0 = time.perf_counter()
    n, ell = 33, 1.0
    x = _straight(n, ell)
    K = np.linalg.inv(nl.chain_mobility(x, ell, C))
    along = np.tile([1.0, 0.0], n)
    across = np.tile([0.0, 1.0], n)
    arm = x[:, 0] - ell / 2
    spin = np.stack([np.zeros(n), arm], axis=1).ravel()
    rod = {"along": (along @ K @ along, ell / (2 * ell ** 4)),
           "across": (across @ K @ across, ell / ((1 + 2 / C) * ell ** 4)),
           "rotation": (spin @ K @ spin, ell ** 3 / 12 / ell ** 4)}
    data["rod"] = {k: list(v) for k, v in rod.items()}
    for k, (v, r) in rod.items():
        exact = k != "rotation"
        src = (SRC_SBT + ("; holds by construction (the non-local part annihilates "
                          "constants): a regression check at round-off" if exact else ""))
        checks.append(compare(f"nonlocal.rod.{k}", f"straight rod drag, {k} (scene units)", v, r,
                              src, ROD_EXACT_TOL if exact else ROD_TOL,
                              time.perf_counter() - t0, nodes=n, c=C))
    return checks


def chain_rates(n: int, c: float = C, nonlocal_: bool = True, modes: int = 3) -> np.ndarray:
    """Bending relaxation rates of the straight chain, linearised: the smallest positive
    eigenvalues of ``R^-1 A`` (generalised coordinates, the step's matrices)."""
    from fiber.reference import _matrices

    ell = 1.0
    J, _, _, _, A = _matrices(np.zeros(n - 1), ell, ell / (n - 1), c)
    At = np.zeros((n + 1, n + 1))
    At[2:, 2:] = A
    from fiber.nonlocal_step import mobility

    M = (mobility(_straight(n, ell), ell, c) if nonlocal_
         else nl.chain_mobility(_straight(n, ell), ell, c, False))
    R = J.T @ np.linalg.inv(M) @ J
    r = np.sort(np.linalg.eigvals(np.linalg.solve(R, At)).real)
    return r[r > 1e-6][:modes]


def _rate_checks(quick: bool, data: dict) -> list:
    checks = []
    t0 = time.perf_counter()
    ref = nl.spectral_relaxation_rates(C, 3, 48, delta_over_ell=nl.regularisation(1.0, C))
    ns = np.array([17, 33, 65] if quick else [17, 33, 65, 97])
    rates = np.array([chain_rates(int(n)) for n in ns])
    local = np.array([chain_rates(int(n), nonlocal_=False) for n in ns])
    errs = np.abs(rates / ref - 1)
    p = -float(np.polyfit(np.log(ns - 1.0), np.log(errs[:, 0]), 1)[0])
    data["rates"] = {"nodes": ns.tolist(), "chain": rates.tolist(), "local": local.tolist(),
                     "reference": ref.tolist(), "order": p}
    wall = time.perf_counter() - t0
    k65 = list(ns).index(65)
    for k in range(3):
        checks.append(compare(f"nonlocal.relaxation.mode{k + 1}", f"chain decay rate of mode "
                              f"{k + 1} with the non-local term, 65 nodes (1/tau)",
                              rates[k65, k], ref[k], "spectral solve of the linearised "
                              "regularised non-local problem (validated above)",
                              CHAIN_RATE_TOL, wall, nodes=65, c=C))
    checks.append(compare("nonlocal.relaxation.order", "observed order in N of the chain's "
                          "mode-1 rate error", p, 2.0, "the local model's order (lumped "
                          "mobility, centred bending)", ORDER_TOL, wall, mode="abs",
                          nodes=ns.tolist()))
    return checks


def _positivity_checks(quick: bool, data: dict) -> list:
    """The mobility's least eigenvalue (assembled by the step's kernels, the same matrix as
    :func:`fiber.nonlocal_sbt.chain_mobility`: tests/test_nonlocal_step.py)."""
    from fiber.geometry import positions
    from fiber.initial import free_chain
    from fiber.nonlocal_step import mobility

    checks = []
    t0 = time.perf_counter()
    ns = [9, 17, 33, 65]
    least = [float(np.linalg.eigvalsh(mobility(_straight(n), 1.0, C)).min()) for n in ns]
    data["positivity_straight"] = {"nodes": ns, "least": least}
    checks.append(compare("nonlocal.positive.straight", "least eigenvalue of the chain "
                          "mobility, straight, 9..65 nodes", min(least), 0.0,
                          "fluctuation-dissipation: the noise needs M^(1/2)", 0.0,
                          time.perf_counter() - t0, mode="lower", nodes=ns))
    # a hairpin whose return arm crosses the first (the local model has no self-contact; the
    # Fig 11 flow makes such folds): without the regularisation the mobility is not positive
    t0 = time.perf_counter()
    folds = [_hairpin(tilt) for tilt in FOLD_TILTS]
    reg = min(float(np.linalg.eigvalsh(mobility(x, 1.0, C)).min()) for x in folds)
    bare = min(float(np.linalg.eigvalsh(mobility(x, 1.0, C, 0.0)).min()) for x in folds)
    data["positivity_folded"] = {"tilts": list(FOLD_TILTS), "regularised": reg,
                                 "unregularised": bare}
    checks.append(compare("nonlocal.positive.folded", "least eigenvalue of the chain mobility "
                          "on hairpins whose arms cross, regularised", reg, 0.0,
                          "fluctuation-dissipation", 0.0, time.perf_counter() - t0,
                          mode="lower", nodes=32, c=C, tilts=list(FOLD_TILTS)))
    checks.append(compare("nonlocal.positive.folded_unregularised", "least eigenvalue on the "
                          "same hairpins without the regularisation (must be negative: why it "
                          "is there)", bare, 0.0, "Keller-Rubinow's 1/|R| where the arms "
                          "cross", 0.0, time.perf_counter() - t0, mode="upper", nodes=32))
    count = 20 if quick else 200
    for lp in (20.0, 5.0):
        t0 = time.perf_counter()
        rng = np.random.default_rng(20261220)
        q = free_chain(rng, count, 32, 1.0, lp, None, (0.0, 0.0))
        x = positions(q, 1.0 / 31)
        vals = [float(np.linalg.eigvalsh(mobility(xi, 1.0, C)).min()) for xi in x]
        checks.append(compare(f"nonlocal.positive.lp{lp:g}", f"least eigenvalue of the chain "
                              f"mobility over {count} equilibrium shapes, l_p/L = {lp:g}",
                              min(vals), 0.0, "fluctuation-dissipation", 0.0,
                              time.perf_counter() - t0, mode="lower", nodes=32, c=C,
                              shapes=count))
    return checks


def _dynamics_checks(quick: bool, data: dict) -> list:
    """The integrated filament (the non-local step, no noise, Crank-Nicolson): its mode decay
    rates against the spectral solve and against the chain's linearised rates."""
    from fiber.relaxation import measured_rate

    checks = []
    ref = nl.spectral_relaxation_rates(C, 2, 48, delta_over_ell=nl.regularisation(1.0, C))
    lin = chain_rates(DYN_NODES, modes=2)
    rows = []
    for k in (1, 2):
        t0 = time.perf_counter()
        r = measured_rate(k, DYN_NODES, 0.01, C, hydrodynamics="nonlocal", lam=ref[k - 1])
        wall = time.perf_counter() - t0
        rows.append(r)
        if k == 2:
            # reported, not checked: the beam's mode 2, from which the run starts, is not the
            # non-local mode 2, and the faster mode 4 it holds is still in the fit window
            # (measured: 0.13 % from the linearised rate, the chain itself 0.86 % from the
            # spectral one at 32 nodes)
            continue
        checks.append(compare(f"nonlocal.dynamics.mode{k}", f"decay rate of mode {k}, the "
                              f"non-local step integrated, {DYN_NODES} nodes, dt lambda = 0.01 "
                              "(1/tau)", r, ref[k - 1], "spectral solve of the linearised "
                              "regularised non-local problem", DYN_TOL, wall, nodes=DYN_NODES,
                              c=C))
        checks.append(compare(f"nonlocal.dynamics.mode{k}.linearised", f"decay rate of mode "
                              f"{k}, integrated against the chain's linearised rate", r,
                              lin[k - 1], "the step's own matrices, linearised about straight "
                              "(an eigenvalue problem)", STEP_TOL, wall, nodes=DYN_NODES))
    data["dynamics"] = {"nodes": DYN_NODES, "integrated": rows, "linearised": lin.tolist(),
                        "reference": ref.tolist()}
    return checks


def equilibrium_sample(members: int, t_end: float, dt: float = EQ_DT, drift: bool = True,
                       how: str = "forward") -> tuple[dict, float]:
    """Free non-local filaments from exact Gibbs samples (seeds through
    :func:`validation.seeds.seed`): ``{name: (per-frame values (M, T), exact discrete value)}``
    of the mode variances and ``<R^2>``, and the wall time."""
    from fiber import statistics as st
    from fiber.integrate import run_states
    from fiber.nonlocal_step import NonlocalStepper
    from fiber.scene import Filament

    t0 = time.perf_counter()
    fil = Filament(nodes=EQ_NODES, lp_over_L=EQ_LP, c=C, hydrodynamics="nonlocal")
    q0 = st.equilibrium_states(members, EQ_NODES, 1.0, EQ_LP,
                               np.random.default_rng(seeds.seed(EQ_SEED)))
    stepper = NonlocalStepper(fil, dt, seed=seeds.seed(EQ_SEED + 1), ito_drift=drift, drift=how)
    q = run_states(stepper, q0, np.arange(members), round(t_end / dt),
                   max(1, round(2e-4 / dt))).q[:, 1:]
    wall = time.perf_counter() - t0
    a2 = st.mode_amplitudes(q, 1.0) ** 2
    out = {f"a{n + 1}^2": (a2[..., n], st.modes_discrete(1.0, EQ_LP, EQ_NODES)[n])
           for n in range(4)}
    out["R^2"] = (st.end_to_end_sq(q, 1.0), st.r2_discrete(1.0, EQ_LP, EQ_NODES))
    return out, wall


def _equilibrium_checks(quick: bool, data: dict) -> list:
    """Free filaments with the non-local step from exact Gibbs samples: the mode variances and
    ``<R^2>`` against the discrete chain's exact Gibbs values (the measure does not depend on
    the mobility). Full mode also runs without the Ito drift, which must fail."""
    members, t_end = EQ_RUN[quick]
    checks, rows = [], {}
    # the default drift; full mode adds the run without a drift (must fail) and the random
    # finite difference (its bias, as data: fiber.nonlocal_step)
    for drift, how in ((True, "forward"),) if quick else ((True, "forward"), (False, "forward"),
                                                        (True, "rfd")):
        quantities, wall = equilibrium_sample(members, t_end, EQ_DT, drift, how)
        label = "" if (drift and how == "forward") else (" (no drift)" if not drift
                                                         else " (rfd drift)")
        tag = "nonlocal.equilibrium" + ("" if drift else ".no_drift")
        worst = 0.0
        for name, (vals, exact) in quantities.items():
            per = vals.mean(axis=1)
            mean, se = float(per.mean()), float(per.std(ddof=1) / np.sqrt(members))
            z = (mean - exact) / se
            worst = max(worst, abs(z))
            rows[f"{name}{label}"] = {
                "value": mean, "exact": exact, "stderr": se, "z": z,
                "ess": float(vals.var() / se ** 2)}
            if drift and how == "forward":
                checks.append(stat_compare(
                    f"{tag}.{name}.z", f"<{name}> against the exact discrete Gibbs value, "
                    "non-local step", mean, exact, "discrete Gibbs value (fiber.statistics; "
                    "independent of the mobility)", se, wall, relative=True,
                    bias_bound=EQ_BIAS[name] * abs(exact), bias_source=EQ_BIAS_SOURCE,
                    nodes=EQ_NODES, lp_over_L=EQ_LP, c=C, members=members, t_end=t_end,
                    dt=EQ_DT))
        if not drift:  # the drift is needed: without it the statistics fail by far
            checks.append(compare(f"{tag}.worst_z", "largest |z| without the Ito drift (must "
                                  "exceed the pass band)", worst, Z, "the drift keeps "
                                  "Gibbs exact; without it the check must be able to fail",
                                  0.0, wall, mode="lower"))
    data["equilibrium"] = rows
    return checks


def _pillar_checks(data: dict) -> list:
    """Equilibrium among pillars with the non-local step (full mode): the restricted Gibbs
    measure of :mod:`validation.contact_equilibrium` (its exact rejection sampler and pass
    rules: ``R^2``, the smallest gap's probabilities, mean and histogram), for the dense hard
    contact."""
    from .contact_equilibrium import restricted_gibbs

    members, draws = PILLAR_RUN
    checks, data["pillars"], _ = restricted_gibbs("pillars", PILLAR_CASE, members, draws,
                                                  PILLAR_DT, PILLAR_T_END, "nonlocal.equilibrium")
    return checks


def plot(outcome: Outcome, outdir: Path) -> list[Figure]:
    plt = pyplot()
    d = outcome.data
    fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
    s = d["spectral"]
    ax[0].semilogy(s["m"], s["error"], "o-", label=f"collocation: factor {s['factor']:.2f} "
                   "per node")
    ax[0].semilogy(s["m"], [SERIES_RHO ** m for m in s["m"]], "k:", label="ρ^m")
    ax[0].set_xlabel("Gauss nodes m")
    ax[0].set_ylabel("max error of L g")
    ax[0].set_title("spectral collocation on g = Σ ρ^n P_n", fontsize=9)
    ax[0].legend(fontsize=8)
    r = d["ritz"]
    ax[1].loglog(np.array(r["nodes"]) - 1, r["error_mode2"], "o-",
                 label=f"chain operator, eigenvalue -2H₂: order {r['order']:.2f}")
    rt = d["rates"]
    err = np.abs(np.array(rt["chain"]) / np.array(rt["reference"]) - 1)
    for k in range(3):
        ax[1].loglog(np.array(rt["nodes"]) - 1, err[:, k], "s--",
                     label=f"relaxation rate, mode {k + 1}")
    ax[1].set_xlabel("N - 1")
    ax[1].set_ylabel("relative error")
    ax[1].set_title("the chain against the references", fontsize=9)
    ax[1].legend(fontsize=7)
    ref = np.array(rt["reference"])
    loc = np.array(d["spectral_rates"]["local"])
    ax[2].bar(np.arange(3) - 0.2, loc, 0.4, label="local (1 + 2/c) β⁴")
    ax[2].bar(np.arange(3) + 0.2, ref, 0.4, label="with the non-local term")
    ax[2].set_yscale("log")
    ax[2].set_xticks(range(3), ["mode 1", "mode 2", "mode 3"])
    ax[2].set_ylabel("decay rate [1/τ]")
    ax[2].set_title(f"relaxation rates, c = {C:g}\nnon-local / local: "
                    + ", ".join(f"{v:.3f}" for v in ref / loc), fontsize=9)
    ax[2].legend(fontsize=8)
    path = outdir / "nonlocal_convergence.png"
    return [save_figure(fig, path, "Left: the spectral collocation of the finite-part operator "
                        "converges geometrically (at the rate of the function's Legendre "
                        "coefficients). Middle: the chain's Galerkin operator (fourth order up to a "
                        "logarithm) and "
                        "its relaxation rates (second order, the local model's) against the "
                        "spectral references. Right: the non-local term slows bending "
                        f"relaxation by {100 * (1 - (ref / loc).max()):.0f}-"
                        f"{100 * (1 - (ref / loc).min()):.0f} % (modes 1-3, this run); look "
                        "for it in the dynamics.")]


#: Named cases (``postarray validate nonlocal --case pillars``).
CASES = ("free", "pillars")


@register("nonlocal", "Non-local slender-body operator: spectral reference, chain, positivity",
          "The Keller-Rubinow operator of physics.md section 7: Legendre eigenvalues by a "
          "spectral collocation, the chain's Galerkin operator and its convergence, rod "
          "mobilities, bending relaxation against a spectral solve, a positive definite "
          "mobility, and equilibrium free and (full mode) among pillars.", plot=plot,
          cases=CASES, quick_s=80)
def run(quick: bool, cases: list[str] | None = None) -> Outcome:
    """Case ``free``: the operator and the free filament (quick and full); ``pillars``: the
    equilibrium among pillars, in full mode or when asked for (the gate asks, as
    ``nonlocal[pillars]``, for a non-local scene among pillars, fig11's)."""
    data: dict = {}
    chosen = cases or (["free"] if quick else list(CASES))
    checks = []
    if "free" in chosen:
        checks += (_spectral_checks(quick, data) + _chain_checks(quick, data)
                   + _rate_checks(quick, data) + _positivity_checks(quick, data)
                   + _dynamics_checks(quick, data) + _equilibrium_checks(quick, data))
    if "pillars" in chosen:
        checks += _pillar_checks(data)
    return Outcome(checks, data)

