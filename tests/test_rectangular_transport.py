"""Transport in a rectangular lattice against answers that do not come from trajectories:
Brownian tracers among reflecting pillars in a 1.2 x 2.0 cell disperse anisotropically, as
Brenner's cell problem on the rectangular mesh says (``Pe = 0``: no flow involved), and with the
tabulated flow their mean velocity is the exact ``Pe e_Theta / eps`` of the uniform stationary
density (the table's superficial velocity over the whole ``S_x S_y`` cell)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fiber.output import run_to_file
from fiber.run import scene_from_dict
from flow import Lattice
from flow.shapes import Circle
from transport import cell_problem as cp
from transport.observables import fit_dispersion, load_track, mean_velocity

SX, SY = 1.2, 2.0
LATTICE = Lattice(SX, Circle(), SY)


def _run(tmp_path, peclet, dt, members, t_end, **flow):
    scene = scene_from_dict({
        "tracer": {"peclet": peclet},
        "flow": flow or {"kind": "none"},
        "obstacles": {"shape": "circle", "spacing": SX, "spacing_y": SY},
        "integrator": {"dt": dt, "t_end": t_end, "save_every": 200, "seed": 7},
        "ensemble": {"size": members}})
    return load_track(run_to_file(scene, tmp_path / "run.nc"))


def test_pure_diffusion_is_anisotropic_as_the_cell_problem_says(tmp_path):
    """``D_xx`` (along the open channels between rows) and ``D_yy`` (through the 0.2 gaps)
    within 3 standard errors of the cell problem, which is converged in ``h`` far below that;
    the two differ by many standard errors, so a cell treated as square (one period) fails."""
    ref = cp.solve_cell_problem(LATTICE, 0.0, h=0.05).dispersion
    finer = cp.solve_cell_problem(LATTICE, 0.0, h=0.025).dispersion
    assert np.abs(ref - finer).max() < 1e-5
    track = _run(tmp_path, 0.0, 5e-4, 512, 100.0)
    fit = fit_dispersion(track, min_start=5 * SY**2 / (4 * math.pi**2))  # 5 relaxation times
    D, se = fit.D, fit.stderr
    for i, j in ((0, 0), (1, 1), (0, 1)):
        assert abs(D[i, j] - ref[i, j]) <= 3 * se[i, j], (i, j, D[i, j], ref[i, j], se[i, j])
    assert ref[0, 0] - ref[1, 1] > 0.25 and (D[0, 0] - D[1, 1]) > 10 * max(se[0, 0], se[1, 1])


def test_mean_velocity_is_exact_with_the_rectangular_flow_table(tmp_path):
    """``U = Pe e_Theta / eps`` exactly (a uniform start is stationary), along and across the
    flow within 3 standard errors, the standard error under 1.5 % of ``|U|``."""
    pe, theta = 10.0, math.pi / 6
    track = _run(tmp_path, pe, 2.5e-4, 512, 16.0, kind="lattice", spacing=SX, spacing_y=SY,
                 theta=theta, table_grid=64)
    U, se = mean_velocity(track)
    exact = pe / LATTICE.porosity * np.array([math.cos(theta), math.sin(theta)])
    assert np.all(se < 0.015 * np.hypot(*exact)), se
    np.testing.assert_array_less(np.abs(U - exact), 3 * se)
    assert U == pytest.approx(exact, rel=0.05)
