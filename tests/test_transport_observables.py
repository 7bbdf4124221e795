"""Transport observables (:mod:`transport.observables`) on processes with known answers, and
``postarray transport``."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from transport.observables import (
    Track,
    cell_index,
    d_max,
    fit_dispersion,
    fold,
    load_track,
    mean_velocity,
    summarize,
)

D_TRUE = np.array([[2.0, 0.6], [0.6, 0.5]])
U_TRUE = np.array([3.0, -1.0])


def _brownian(seed, members=200, frames=2001, dt=0.01, tau_c=0.0, amp=0.0):
    """Drifting Brownian motion with diffusion tensor D_TRUE, plus (``amp > 0``) a bounded
    Ornstein-Uhlenbeck part of relaxation time ``tau_c``: MSD = 2 D t + 2 amp^2 (1 - e^-t/tau)."""
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(2 * D_TRUE * dt)
    steps = rng.standard_normal((members, frames - 1, 2)) @ L.T + U_TRUE * dt
    x = np.concatenate([np.zeros((members, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    if amp > 0:
        a = math.exp(-dt / tau_c)
        y = np.empty((members, frames, 2))
        y[:, 0] = amp * rng.standard_normal((members, 2))
        noise = amp * math.sqrt(1 - a * a) * rng.standard_normal((members, frames, 2))
        for k in range(1, frames):
            y[:, k] = a * y[:, k - 1] + noise[:, k]
        x = x + y
    return Track(np.arange(frames) * dt, x, np.arange(members), "s", "m")


def test_drifting_anisotropic_brownian_motion_is_recovered_within_its_errors():
    track = _brownian(1)
    U, se = mean_velocity(track)
    assert np.all(np.abs(U - U_TRUE) < 3.5 * se)
    for est in ("time-averaged", "ensemble"):
        fit = fit_dispersion(track, est)
        assert np.all(np.abs(fit.D - D_TRUE) < 3.5 * fit.stderr), (est, fit.D, fit.stderr)
        dm, phi = d_max(D_TRUE)
        assert abs(fit.d_max - dm) < 3.5 * fit.d_max_stderr
        assert abs(fit.direction - phi) < 0.1


def test_bootstrap_errors_are_calibrated():
    """Over independent ensembles the spread of D_xx matches the bootstrap standard error."""
    fits = [fit_dispersion(_brownian(100 + s, members=100, frames=801)) for s in range(16)]
    values = np.array([f.D[0, 0] for f in fits])
    errs = np.array([f.stderr[0, 0] for f in fits])
    ratio = values.std(ddof=1) / errs.mean()
    assert 0.6 < ratio < 1.5, ratio  # 16 samples: the ratio's own spread is about 0.18


def test_automatic_window_starts_after_the_transient():
    tau_c = 0.5
    track = _brownian(7, members=200, frames=16001, dt=0.01, tau_c=tau_c, amp=1.0)
    fit = fit_dispersion(track)
    assert fit.linear
    assert fit.window[0] >= 2 * tau_c  # the bounded part still bends the MSD before that
    assert np.all(np.abs(fit.D - D_TRUE) < 3.5 * fit.stderr)
    # a window forced onto the transient is flagged non-linear
    early = fit_dispersion(track, window=(0.01, 0.4))
    assert not early.linear
    late = fit_dispersion(track, min_start=3.0)
    assert late.window[0] >= 3.0 and np.all(np.abs(late.D - D_TRUE) < 3.5 * late.stderr)
    with pytest.raises(ValueError, match="min_start"):
        fit_dispersion(track, min_start=1e3)


def test_a_shorter_last_frame_is_dropped_by_both_estimators():
    track = _brownian(3, members=50, frames=401)
    t = track.time.copy()
    t[-1] = t[-2] + 0.4 * (t[1] - t[0])  # t_end not a multiple of the save interval
    cut = Track(t, track.com, track.members)
    for est in ("time-averaged", "ensemble"):
        a, b = fit_dispersion(cut, est), fit_dispersion(
            Track(track.time[:-1], track.com[:, :-1], track.members), est)
        np.testing.assert_array_equal(a.D, b.D)
    t[5] += 1e-3
    with pytest.raises(ValueError, match="evenly spaced"):
        fit_dispersion(Track(t, track.com, track.members))


def test_d_max_direction_convention():
    assert d_max(np.diag([1.0, 3.0])) == pytest.approx((3.0, math.pi / 2))
    val, phi = d_max(np.array([[2.0, -1.0], [-1.0, 2.0]]))
    assert val == pytest.approx(3.0) and phi == pytest.approx(-math.pi / 4)


def test_cells_and_folding():
    p = np.array([[0.59, -0.61], [1.8, 2.41], [-0.6, 0.0]])
    np.testing.assert_array_equal(cell_index(p, 1.2), [[0, -1], [2, 2], [0, 0]])
    f = fold(p, 1.2)
    assert np.all((f >= -0.6) & (f < 0.6))
    np.testing.assert_allclose(f + 1.2 * cell_index(p, 1.2), p, atol=1e-12)


@pytest.fixture(scope="module")
def tracer_runs(tmp_path_factory):
    from fiber.output import run_to_file
    from fiber.run import scene_from_dict

    tmp = tmp_path_factory.mktemp("runs")
    scene = scene_from_dict({"tracer": {"peclet": 5.0},
                             "flow": {"kind": "lattice", "spacing": 1.2, "theta": 0.3},
                             "integrator": {"dt": 1e-3, "t_end": 20.0, "save_every": 10,
                                            "seed": 4}, "ensemble": {"size": 24}})
    whole = run_to_file(scene, tmp / "whole.nc")
    chunks = [run_to_file(scene, tmp / f"c{k}.nc", members=np.arange(8 * k, 8 * k + 8))
              for k in (2, 0, 1)]
    return tmp, whole, chunks


def test_chunks_load_as_the_whole_ensemble(tracer_runs):
    _, whole, chunks = tracer_runs
    a, b = load_track(whole), load_track(chunks)
    np.testing.assert_array_equal(a.com, b.com)
    np.testing.assert_array_equal(b.members, np.arange(24))
    assert a.spacing == 1.2 and a.time_unit == "a^2/D0"
    with pytest.raises(ValueError, match="more than one"):
        load_track([chunks[0], chunks[0]])


def test_cli_writes_the_issue_schema_and_a_figure(tracer_runs, tmp_path):
    from validation.cli import main

    _, whole, _ = tracer_runs
    out = tmp_path / "t.json"
    assert main(["transport", str(whole), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    for key in ("members", "time_unit", "length_unit", "mean_velocity", "mean_velocity_stderr",
                "dispersion", "dispersion_stderr", "d_max", "d_max_stderr", "d_max_direction",
                "fit_window"):
        assert key in d, key
    assert d["members"] == 24 and len(d["mean_velocity"]) == 2
    assert np.array(d["dispersion"]).shape == (2, 2) and len(d["fit_window"]) == 2
    assert -math.pi / 2 < d["d_max_direction"] <= math.pi / 2
    assert (tmp_path / "t.png").stat().st_size > 5000
    from flow.version import code_version

    assert d == summarize(whole) | {"figure": str(tmp_path / "t.png"),
                                    "code_version": code_version()}


def test_a_closed_pipe_ends_without_a_traceback(tracer_runs):
    """``postarray transport RUN | head``: the reader leaves before the output is written."""
    _, whole, _ = tracer_runs
    proc = subprocess.Popen([sys.executable, "-m", "validation.cli", "transport", str(whole)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # long before the child has imported anything and printed
    _, err = proc.communicate(timeout=300)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode == 141
