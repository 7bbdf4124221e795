"""Speed of the filament integrator: microseconds per filament-step in simple shear.

For N in {16, 32, 64}, ensembles of 1, 64, 1024 filaments, 1 and 2 numba threads, Brownian
(``l_p/L = 20``) and deterministic, ``mu_bar = 1e3``, ``dt = 1e-5``: the median over
``--repeat`` timings and the spread (min-max), compile time excluded (a warm-up call first).
The NumPy reference implementation (dense algebra) is timed in the same run on one filament
and the ratio reference/kernel (1 thread, ensemble 1) reported. Then the member-batched
kernels (:mod:`fiber.batched`) against the member-by-member ones at ``N = 32`` on one thread,
timed alternately in the same run and checked bit for bit (:func:`time_batched`): the free
Brownian step, the lattice flow with the Euler and Heun terms, and the hard-contact loop at the
paper's point (full mode). Writes ``OUT/result.json``.
Usage: ``python benchmarks/filament_speed.py --out DIR [--quick]``.
"""
from __future__ import annotations

import functools
import time
from pathlib import Path

import numba
import numpy as np

from fiber.geometry import bent_state
from fiber.integrate import Stepper
from fiber.reference import advance_reference
from fiber.scene import Filament
from flow.field import Shear
from validation.benchmarks import parse_args, write_result
from validation.registry import Figure

MU_BAR, DT = 1e3, 1e-5


def _stepper(nodes: int, brownian: bool) -> Stepper:
    fil = Filament(nodes=nodes, lp_over_L=20.0 if brownian else float("inf"))
    return Stepper(fil, DT, Shear(1.0), MU_BAR, seed=1)


def _states(nodes: int, members: int) -> np.ndarray:
    return np.repeat(bent_state(nodes, 1.0, 0.3, 1, 0.01)[None], members, axis=0)


def time_kernel(nodes: int, members: int, threads: int, brownian: bool, repeat: int,
                work: float) -> dict:
    numba.set_num_threads(threads)
    st = _stepper(nodes, brownian)
    q = _states(nodes, members)
    ids = np.arange(members)
    st.advance(q, ids, 0, 2)  # compile / warm
    n_steps = max(5, int(work / (members * nodes)))
    us = []
    for r in range(repeat):
        t0 = time.perf_counter()
        st.advance(q, ids, (r + 1) * n_steps, n_steps)
        us.append((time.perf_counter() - t0) / (n_steps * members) * 1e6)
    return {"nodes": nodes, "members": members, "threads": threads,
            "noise": "brownian" if brownian else "deterministic",
            "us_per_filament_step": float(np.median(us)), "us_min": min(us), "us_max": max(us),
            "steps": n_steps, "repeat": repeat}


def time_reference(nodes: int, brownian: bool, steps: int) -> float:
    st = _stepper(nodes, brownian)
    q = _states(nodes, 1)
    status = np.empty(1, dtype=np.int64)
    advance_reference(q.copy(), np.arange(1), st.seed, 0, 1, st.par, st.flags, st.fkind, st.data,
                      status)  # warm (jitted flow and RNG helpers compile on first call)
    t0 = time.perf_counter()
    advance_reference(q, np.arange(1), st.seed, 0, steps, st.par, st.flags, st.fkind, st.data,
                      status)
    return (time.perf_counter() - t0) / steps * 1e6


def _lattice_flow(term: str):
    """``(par, flags, fkind, data)`` of the paper's point in the lattice flow (its contact
    left out), with the flow term ``term``."""
    from fiber.run import scene_from_dict, stepper_for
    from transport.studies.lattice import scene_tables

    st = stepper_for(scene_from_dict(scene_tables(True, flow_term=term)))
    return st.par, st.flags, st.fkind, st.data


def _alternate(fns: dict, repeat: int) -> dict[str, list[float]]:
    """Wall seconds of each callable, run alternately ``repeat`` times."""
    t = {k: [] for k in fns}
    for _ in range(repeat):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            t[k].append(time.perf_counter() - t0)
    return t


def _row(case: str, t: dict, per: float, members: int, same: bool) -> dict:
    m = [x / per * 1e6 for x in t["member"]]
    b = [x / per * 1e6 for x in t["batched"]]
    ratio = [x / y for x, y in zip(m, b)]
    row = {"case": case, "nodes": 32, "members": members, "threads": 1,
           "us_member": float(np.median(m)), "us_batched": float(np.median(b)),
           "us_batched_min": min(b), "us_batched_max": max(b), "speedup": float(np.median(ratio)),
           "speedup_min": min(ratio), "speedup_max": max(ratio), "bit_for_bit": same}
    print(f"{case:<34} member {row['us_member']:6.2f} us  batched {row['us_batched']:6.2f} us "
          f"[{row['us_batched_min']:.2f}, {row['us_batched_max']:.2f}]  x{row['speedup']:.2f} "
          f"[{row['speedup_min']:.2f}, {row['speedup_max']:.2f}]  same: {same}")
    return row


def _advance_into(out: dict, kind: str, q0, ids, n_steps: int, scene_args) -> None:
    """``out[kind]``: ``q0`` advanced ``n_steps`` by the member kernel (``"member"``) or the
    batched one (``"batched"``)."""
    from fiber import batched, kernels

    par, flags, fkind, data = scene_args
    out[kind] = q = q0.copy()
    status = np.empty(len(q), np.int64)
    if kind == "member":
        kernels.advance(q, ids, 1, 0, n_steps, par, flags, fkind, data, status)
    else:
        batched.advance_b(q, ids, 1, 0, n_steps, par, flags, fkind, data, status,
                          batched.LANES)


def time_batched(repeat: int, members: int = 64, n_steps: int = 20,
                 contact_steps: int = 400, contact: bool = True) -> list[dict]:
    """Microseconds per member-step, one thread, ``N = 32``, the member-by-member kernels
    against the batched ones (:mod:`fiber.batched`, :data:`~fiber.batched.LANES` members per
    batch), timed alternately in this run, each checked to give the same numbers bit for bit:

    - the unconstrained step (:func:`fiber.kernels.advance` against
      :func:`fiber.batched.advance_b`), ``members`` Gibbs states of the paper's point in the
      fluid, ``n_steps`` steps from them: the free Brownian filament, and the lattice flow with
      the Euler and the Heun flow term (the pillars left out: a short run stays in the fluid);
    - with ``contact`` (full mode: its compile would cost the quick report a minute), the
      hard-contact loop at the paper's point (Heun, the studies' scene), 32 members after
      ``12 contact_steps`` steps into the flow, ``contact_steps`` nominal steps
      (:func:`fiber.contact.loop.advance_contact` against
      :func:`~fiber.contact.loop.advance_contact_b`)."""
    import copy

    from fiber.initial import initial_states
    from fiber.run import scene_from_dict, stepper_for
    from transport.studies.lattice import scene_tables

    numba.set_num_threads(1)
    scene = scene_from_dict(scene_tables(True))
    gibbs = initial_states(scene)
    q0 = np.resize(gibbs, (members, gibbs.shape[1]))  # the Gibbs states, repeated
    ids = np.arange(members)
    rows = []
    for case, term in {"free Brownian (l_p/L = 20)": None, "lattice flow, Euler": "euler",
                       "lattice flow, Heun": "heun"}.items():
        par, flags, fkind, data = _lattice_flow(term or "euler")
        if term is None:
            flags = flags.copy()
            flags[0] = 0
        out = {}
        member = functools.partial(_advance_into, out, "member", q0, ids, n_steps,
                                   (par, flags, fkind, data))
        batch = functools.partial(_advance_into, out, "batched", q0, ids, n_steps,
                                  (par, flags, fkind, data))
        member()
        batch()  # compile / warm
        same = bool(np.array_equal(out["member"], out["batched"]))
        rows.append(_row(case, _alternate({"member": member, "batched": batch}, repeat),
                         n_steps * members, members, same))
    if not contact:
        return rows
    # the contact loop, from a flowing state
    m = 32
    contact_scene = scene_from_dict(scene_tables(True, members=m))
    st = stepper_for(contact_scene)
    qf = np.resize(gibbs, (m, gibbs.shape[1]))
    st.advance(qf, np.arange(m), 0, 12 * contact_steps)
    state, step = copy.deepcopy(st._state), st._next_step
    steppers = {mode: stepper_for(contact_scene) for mode in ("never", "always")}
    out = {}

    def loop(mode):  # from the same state each time (the steppers built outside the timing)
        s = steppers[mode]
        s._state, s._next_step, s.batched = copy.deepcopy(state), step, mode
        out[mode] = q = qf.copy()
        s.advance(q, np.arange(m), step, contact_steps)

    loop("always")  # compile / warm
    t = _alternate({"member": lambda: loop("never"), "batched": lambda: loop("always")}, repeat)
    rows.append(_row("paper's point, hard contact (loop)", t, contact_steps * m, m,
                     bool(np.array_equal(out["never"], out["always"]))))
    return rows


def plot_batched(rows: list[dict], out: Path) -> Figure:
    """Bars of the member and batched costs per case, the speed-up above each pair."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 3.6))
    x = np.arange(len(rows))
    for k, (key, label) in enumerate((("us_member", "member by member (fiber.kernels)"),
                                      ("us_batched", "batched (fiber.batched)"))):
        ax.bar(x + (k - 0.5) * 0.38, [r[key] for r in rows], 0.38, label=label)
    for i, r in enumerate(rows):
        ax.annotate(f"x{r['speedup']:.2f} [{r['speedup_min']:.2f}-{r['speedup_max']:.2f}]",
                    (i, r["us_member"]), textcoords="offset points", xytext=(0, 4),
                    ha="center", fontsize=8)
    ax.set_xticks(x, [r["case"] for r in rows], fontsize=8)
    ax.set_ylabel("us per member-step (N = 32, 1 thread)")
    ax.set_ylim(0, 1.18 * max(r["us_member"] for r in rows))
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    path = Path(out) / "filament_speed_batched.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Figure(path, "The member-batched step against the member-by-member kernel, timed "
                        "alternately in this run (median of the repeats; the speed-up's range "
                        "over the repeats above each pair). Both give the same numbers bit for "
                        "bit.")


def main(argv: list[str] | None = None) -> None:
    args = parse_args(__doc__, "filament_speed", argv)
    nodes = [16, 32] if args.quick else [16, 32, 64]
    ensembles = [1, 64] if args.quick else [1, 64, 1024]
    repeat = args.repeat or (3 if args.quick else 5)
    work = 2e5 if args.quick else 1e6
    threads_max = numba.config.NUMBA_NUM_THREADS
    rows = []
    for brownian in (True, False):
        for n in nodes:
            ref_us = time_reference(n, brownian, 5 if args.quick else 20)
            for m in ensembles:
                for th in sorted({1, min(2, threads_max)}):
                    row = time_kernel(n, m, th, brownian, repeat, work)
                    row["numpy_reference_us"] = ref_us
                    row["reference_over_kernel"] = ref_us / row["us_per_filament_step"]
                    rows.append(row)
                    print(f"{row['noise']:<13} N={n:<3} M={m:<5} threads={th} "
                          f"{row['us_per_filament_step']:8.2f} us [{row['us_min']:.2f}, "
                          f"{row['us_max']:.2f}]  numpy ref {ref_us:9.1f} us "
                          f"(x{row['reference_over_kernel']:.0f})")
    brows = time_batched(repeat, contact=not args.quick)
    rows += brows
    numba.set_num_threads(threads_max)
    write_result(args.out, "Benchmark: filament integrator speed",
                           "Microseconds per filament-step in shear (mu_bar = 1e3, dt = 1e-5)"
                           f", median of {repeat} (min-max in us_min/us_max), compile time "
                           "excluded; numpy_reference_us is the dense NumPy reference step on "
                           "one filament in the same run. Target: <= 10 us at N = 32, one "
                           "thread, Brownian. Rows with a case: the member-by-member kernel against the "
                           "member-batched one (fiber.batched) at N = 32, one thread, timed "
                           "alternately in this run (speedup = member / batched per repeat), "
                           "and whether they agree bit for bit. Shared 2-core machine: other "
                           "load possible.", rows, [plot_batched(brows, args.out)])


if __name__ == "__main__":
    main()
