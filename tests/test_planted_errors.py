"""Planted errors: each wrong code fails at least one named quick-mode check.

A statistical check that a correct code passes is only half of it: the check must also fail
for a code that is wrong by an amount that matters. Each test runs the quick validation's own
case twice, as it is and with one error planted by monkeypatching the code under test:

- the flow table scaled by 1.03 (tracers' mean velocity, along the flow);
- the stepper's pillar 2 % smaller in diameter than the true one (the tracers reflect off the
  smaller one and draw their start in its fluid, the flow table stays the true pillar's: the
  mean velocity falls with the porosity, ``U = Pe / eps``);
- the noise amplitude 2 % off (tracers without flow: the kernel's step, and only there, 1.02^2
  times the scene's, which at ``Pe = 0`` is exactly the noise variance 4 % high);
- the Ito drift dropped (the filament's plain dynamic step without ``kT div P^-1``).

The unplanted run must pass the same checks, so a failure is the planted error's.
"""
from __future__ import annotations

import dataclasses
import functools

import pytest

import fiber.tracer as ft
from flow.obstacle_kernels import SHAPE_CIRCLE
from validation import equilibrium as ev
from validation import transport as tv


def _failed(checks) -> set[str]:
    return {c.name for c in checks if not c.passed}


def _dir(tmp_path, name):
    (tmp_path / name).mkdir()
    return tmp_path / name


def _scaled_table(monkeypatch, factor: float) -> None:
    real = ft.lattice_field

    def scaled(scene):
        f = real(scene)
        table = dataclasses.replace(f.table, cart=factor * f.table.cart,
                                    band=factor * f.table.band)
        return type(f)(table, f.theta, f.interpolation)

    monkeypatch.setattr(ft, "lattice_field", scaled)


def _smaller_pillar(monkeypatch, factor: float) -> None:
    real = ft.TracerWalls.__init__

    def smaller(self, scene):
        real(self, scene)
        kind, params, periods, reach = self.kernel_args
        assert kind == SHAPE_CIRCLE
        self.kernel_args = (kind, factor * params, periods, reach)

    monkeypatch.setattr(ft.TracerWalls, "__init__", smaller)


def _noise_off(monkeypatch, factor: float) -> None:
    real = ft.TracerStepper.__init__

    def louder(self, scene):
        real(self, scene)
        assert self.par[1] == 0.0  # no flow: the kernel's dt only scales the noise
        self.par = self.par.copy()
        self.par[0] *= factor**2

    monkeypatch.setattr(ft.TracerStepper, "__init__", louder)


VELOCITY = "transport.velocity.pe10.theta0.along"


@pytest.mark.parametrize("plant", [functools.partial(_scaled_table, factor=1.03),
                                   functools.partial(_smaller_pillar, factor=0.98)],
                         ids=["table_x1.03", "pillar_0.98"])
def test_a_planted_flow_error_fails_the_velocity_check(plant, monkeypatch, tmp_path):
    checks, _ = tv.velocity_checks(True, _dir(tmp_path, "true"), cases=[(10.0, 0.0)])
    assert VELOCITY not in _failed(checks)
    plant(monkeypatch)
    checks, _ = tv.velocity_checks(True, _dir(tmp_path, "planted"), cases=[(10.0, 0.0)])
    assert VELOCITY in _failed(checks)


def test_noise_two_percent_off_fails_the_diffusion_check(monkeypatch, tmp_path):
    name = "transport.diffusion.c0.6"
    checks, _ = tv.diffusion_checks(True, _dir(tmp_path, "true"), areas=(0.6,))
    assert name not in _failed(checks)
    _noise_off(monkeypatch, 1.02)
    checks, _ = tv.diffusion_checks(True, _dir(tmp_path, "planted"), areas=(0.6,))
    assert name in _failed(checks)


def test_dropping_the_ito_drift_fails_the_equilibrium_check(monkeypatch):
    checks = ev.case_checks(1.0, 8.2103, True, {})
    zs = {c.name for c in checks if c.name.endswith(".z")}
    assert zs and not (_failed(checks) & zs)
    monkeypatch.setattr(ev, "Stepper", functools.partial(ev.Stepper, ito_drift=False))
    checks = ev.case_checks(1.0, 8.2103, True, {})
    assert _failed(checks) & zs
