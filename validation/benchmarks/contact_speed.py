"""Cost of contact: hard contact against the paper's rule on the contact validation's cases.

Per case of :mod:`validation.contact_cases` and rule (``hard``, ``evans``), measured in one
run: seconds of wall time per ``tau`` of simulated time per member (median of ``--repeat``
runs, min-max beside it; compile time excluded by a warm-up in
:func:`validation.contact_cases.run_scene`), the mean accepted ``dt`` over the scene's ``dt``,
the retry rate, and whether every member completed; then the ratio paper's rule / hard where
both complete, and the cost of the same scene without contact (the floor). Both rules run the same scene (members, seeds, start). Writes
``OUT/result.json``. Usage: ``python benchmarks/contact_speed.py --out DIR [--quick]``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from validation.benchmarks import parse_args, write_result
from validation.contact_cases import CASES, case_scene, run_scene


def _scene(name: str, rule: str, members: int, fraction: float):
    scene = case_scene(name, True, rule)
    i = scene.integrator
    steps = max(i.save_every, round(i.n_steps * fraction / i.save_every) * i.save_every)
    return dataclasses.replace(scene, ensemble=dataclasses.replace(scene.ensemble,
                                                                   size=members),
                               integrator=dataclasses.replace(i, t_end=steps * i.dt))


def time_case(name: str, rule: str, members: int, fraction: float, repeat: int) -> dict:
    scene = _scene(name, rule, members, fraction)
    costs, r = [], None
    for _ in range(repeat):
        try:
            r = run_scene(name, scene, audit_states=False)
        except RuntimeError as exc:
            return {"case": name, "rule": rule, "completed": False, "failure": str(exc)[:80]}
        costs.append(r["cost_s_per_tau"])
    return {"case": name, "rule": rule, "completed": True, "members": members,
            "t_end": scene.integrator.t_end, "s_per_tau_member": float(np.median(costs)),
            "s_min": min(costs), "s_max": max(costs),
            "mean_dt_over_dt": r["mean_dt"] / scene.integrator.dt,
            "retry_rate": r["rejection_rate"], "repeat": repeat}


def time_floor(name: str, members: int, fraction: float, repeat: int) -> float:
    """Seconds per tau per member of the same scene without contact (``rule = "none"``: the
    plain step, which crosses the pillars) -- the cost no contact treatment can go below."""
    import time

    from fiber.integrate import run_states
    from fiber.run import initial_states, stepper_for

    scene = _scene(name, "none", members, fraction)
    i = scene.integrator
    m = np.arange(members)
    stepper_for(scene).advance(initial_states(scene), m, 0, 1)  # compile
    costs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_states(stepper_for(scene), initial_states(scene), m, i.n_steps, i.save_every)
        costs.append((time.perf_counter() - t0) / (members * i.t_end))
    return float(np.median(costs))


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "contact_speed", argv)
    members, fraction = (4, 0.1) if args.quick else (8, 1.0)
    repeat = args.repeat or (2 if args.quick else 3)
    rows = []
    for name in CASES:
        pair = {rule: time_case(name, rule, members, fraction, repeat)
                for rule in ("hard", "evans")}
        both = pair["hard"]["completed"] and pair["evans"]["completed"]
        ratio = (pair["evans"]["s_per_tau_member"] / pair["hard"]["s_per_tau_member"]
                 if both else float("nan"))
        floor = time_floor(name, members, fraction, repeat)
        for row in pair.values():
            row["evans_over_hard"] = ratio
            row["no_contact_s_per_tau"] = floor
            rows.append(row)
        print(f"{name:<18} hard {pair['hard'].get('s_per_tau_member', float('nan')):9.2f} "
              f"s/tau  evans {pair['evans'].get('s_per_tau_member', float('nan')):9.2f} s/tau"
              f"  ratio {ratio:6.2f}  no contact {floor:9.2f} s/tau", flush=True)
    write_result(
        args.out, "Benchmark: cost of contact, hard against the paper's rule",
        f"Seconds per tau of simulated time per member (median of {repeat}, min-max in "
        f"s_min/s_max), {members} members over {fraction:g} of each case's t_end, mean accepted "
        "dt over the scene's dt and retry rate, measured in one run on this machine (2 cores, "
        "other load possible); evans_over_hard = cost ratio where both complete; "
        "no_contact_s_per_tau = the same scene without contact (the plain step, through the "
        "pillars): the floor of any contact treatment, so evans / no_contact bounds the "
        "attainable ratio. Target of the hard-contact issue: >= 10x cheaper than the paper's "
        "rule.", rows)


if __name__ == "__main__":
    main()
