"""Every registered validation, in quick mode: all checks pass and every figure is written.

This is how CI runs the validations (``python3 tasks.py test``): a regression in any validated
number fails the submission, not only the report. Each validation runs once; its figures go to a
temporary directory. ``-m "not validation"`` leaves them out of a local unit-test run.
"""
from __future__ import annotations

import math

import pytest

from validation.registry import run_validation, validations

#: The params of a statistical check's error model (validation.error_model).
ERROR_MODEL = ("stderr", "bias_bound", "bias_source", "z_family", "z", "min_detectable_error")
#: Checks a validation must report (a validation that silently drops a case fails here).
REQUIRED = {
    "buckling": ("buckling.extension.linear.mode1.c_inf", "buckling.extension.linear.mode2.c_inf",
                 "buckling.extension.linear.mode3.c_inf",
                 "buckling.extension.linear.mode1.c_default",
                 "buckling.shear.linear.mode1.c_inf",
                 "buckling.extension.simulation.mode1.c_default",
                 "buckling.shear.simulation.log_gain.eta2", "buckling.shear.simulation.log_gain.eta5",
                 "buckling.shear.simulation.log_gain.eta10", "buckling.shear.simulation.gain_1e3",
                 "buckling.shear.simulation.below.c_default",
                 "buckling.shear.simulation.cshape.c_default"),
    "contact": tuple(f"contact.{case}.{k}" for case in ("head_on_1e4", "head_on_1e5",
                                                        "wrapping", "squeezing", "floppy_noisy",
                                                        "ellipse_squeezing", "vaulting")
                     for k in ("completed", "penetrations", "min_gap", "min_dt")),
    "equilibrium": tuple(f"equilibrium.lp{lp}.c{c}.ess_min" for lp in ("20", "1")
                         for c in ("4", "8.2103")),
    "flow-drag": ("flow_drag.fem.order_h",),
    "nonlocal": ("nonlocal.legendre.eigen", "nonlocal.legendre.spectral_rate",
                 "nonlocal.chain.ritz_order", "nonlocal.rod.rotation",
                 *(f"nonlocal.relaxation.mode{k}" for k in (1, 2, 3)),
                 "nonlocal.positive.lp20", "nonlocal.positive.lp5", "nonlocal.dynamics.mode1",
                 *(f"nonlocal.equilibrium.{q}.z" for q in ("a1^2", "a2^2", "a3^2", "a4^2",
                                                         "R^2"))),
    "flow-crosscheck": ("flow_crosscheck.bem_spectral_rate",),
    "lattices": ("lattices.flow.turned.drag_y", "lattices.flow.turned.drag_x",
                 "lattices.flow.turned.velocity", "lattices.table.bulk", "lattices.table.added",
                 "lattices.contact.penetrating", "lattices.contact.segment_depth",
                 *(f"lattices.tracer.diffusion.{d}" for d in ("D_xx", "D_yy", "D_xy")),
                 "lattices.tracer.diffusion.window", "lattices.tracer.velocity.along",
                 "lattices.tracer.velocity.across"),
    "relaxation": ("relaxation.order_N", "relaxation.order_dt"),
    "shapes": tuple(f"triangle.{k}" for k in ("table.bulk", "table.wall", "table.corner",
                                               "fem.order", "flux")),
    "transport": ("transport.diffusion.c0.1", "transport.diffusion.c0.6",
                  "transport.diffusion.c0.1.ci", "transport.diffusion.c0.6.ci",
                  "transport.diffusion.c0.1.window", "transport.diffusion.c0.6.window",
                  "transport.diffusion.order.reflection", "transport.cell.order_h",
                  "transport.cell.pe0.c0.6", "transport.filament.short_time_com",
                  *(f"transport.velocity.pe{pe}.theta{th}.{k}" for pe in ("10", "100")
                    for th in ("0", "pi6") for k in ("along", "across", "precision")),
                  *(f"transport.cell.pe{pe}.theta{th}.{k}" for pe in ("1", "10")
                    for th in ("0", "pi6") for k in ("xx", "yy", "xy", "precision",
                                                      "window"))),
}


@pytest.mark.validation
@pytest.mark.parametrize("name", sorted(validations()))
def test_validation_passes_in_quick_mode(name, tmp_path):
    out = run_validation(name, quick=True)
    assert out.checks, f"{name} reported no checks"
    failed = [f"{c.name}: value {c.value:.6g}, reference {c.reference:.6g}, error "
              f"{c.rel_error:.3g} > tolerance {c.tolerance:.3g}"
              for c in out.checks if not c.passed]
    assert not failed, "\n".join(failed)
    names = {c.name for c in out.checks}
    missing = [r for r in REQUIRED.get(name, ()) if r not in names]
    assert not missing, missing
    for c in out.checks:  # every check carries the numbers a reader needs
        assert math.isfinite(c.tolerance) and c.reference_source and c.wall_s >= 0
        if c.params.get("statistical"):  # and a statistical one its error model
            assert all(k in c.params for k in ERROR_MODEL), (c.name, c.params)
            assert c.params["bias_bound"] >= 0 and c.params["bias_source"], c.name
    plot = validations()[name].plot
    if plot is not None:
        figures = plot(out, tmp_path)
        assert figures and all(f.path.stat().st_size > 1000 for f in figures)
