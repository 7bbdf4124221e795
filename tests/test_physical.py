"""[physical]: laboratory units set the dimensionless groups (physics.md sections 2, 3)."""
import math
import tomllib

import pytest

from fiber.scene import Scene

LAB = {"length_um": 0.7, "diameter_nm": 7.0, "bending_rigidity_pN_um2": 0.07,
       "viscosity_mPa_s": 1.0, "flow_speed_um_s": 20.0, "pillar_diameter_um": 1.0,
       "temperature_K": 300.0}


def _si(lab):
    """The groups from the definitions, in SI units, written out independently."""
    mu, L, u = lab["viscosity_mPa_s"] * 1e-3, lab["length_um"] * 1e-6, lab["flow_speed_um_s"] * 1e-6
    B, a, d = lab["bending_rigidity_pN_um2"] * 1e-24, lab["pillar_diameter_um"] * 1e-6, lab["diameter_nm"] * 1e-9
    c = -math.log((d / L) ** 2 * math.e)
    kT = 1.380649e-23 * lab["temperature_K"]
    return {"L_over_a": L / a, "c": c, "lp_over_L": B / kT / L,
            "mu_bar": 8 * math.pi * mu * L ** 4 * u / (B * a * c)}


def _scene(lab, **tables):
    return Scene.from_dict({"physical": lab, "flow": {"kind": "uniform"}, **tables})


def test_the_groups_follow_their_definitions():
    s, ref = _scene(LAB), _si(LAB)
    got = {"L_over_a": s.filament.L_over_a, "c": s.filament.c,
           "lp_over_L": s.filament.lp_over_L, "mu_bar": s.flow.mu_bar}
    assert got == pytest.approx(ref, rel=1e-12)


def test_a_length_sweep_changes_mu_bar_as_L4_over_c_and_c_through_the_aspect_ratio():
    short, long = _scene(LAB), _scene({**LAB, "length_um": 1.7})
    r = 1.7 / 0.7
    assert long.filament.c - short.filament.c == pytest.approx(2 * math.log(r), rel=1e-12)
    assert long.flow.mu_bar / short.flow.mu_bar == pytest.approx(
        r ** 4 * short.filament.c / long.filament.c, rel=1e-12)
    assert long.filament.lp_over_L / short.filament.lp_over_L == pytest.approx(1 / r)


def test_the_scene_records_both_forms_and_reloads():
    s = _scene(LAB)
    tables = tomllib.loads(s.to_toml())
    assert tables["physical"] == pytest.approx(LAB)
    assert tables["filament"]["L_over_a"] == pytest.approx(0.7)
    assert Scene.from_dict(tables) == s
    assert "physical" not in Scene.from_dict({"filament": {"L_over_a": 0.7}}).to_dict()


def test_a_dimensionless_value_that_disagrees_is_named():
    with pytest.raises(ValueError, match=r"filament.L_over_a = 0.5 disagrees with \[physical\], "
                                         r"which gives 0.7"):
        _scene(LAB, filament={"L_over_a": 0.5})
    assert _scene(LAB, filament={"L_over_a": 0.7, "nodes": 16}).filament.nodes == 16


@pytest.mark.parametrize("change, message", [
    ({"diameter_nm": 600.0}, (r"physical.diameter_nm = 600 with physical.length_um = 0.7 gives "
                              r"alpha = d/L = 0.857.*needs alpha < 0.6065")),
    ({"viscosity_mPa_s": 0.0}, r"physical.viscosity_mPa_s must be > 0 and finite, got 0.0"),
    ({"temperature_K": math.inf}, r"physical.temperature_K must be > 0 and finite"),
    ({"speed": 1.0}, r"unknown key physical.speed"),
])
def test_bad_laboratory_values_are_named(change, message):
    with pytest.raises(ValueError, match=message):
        _scene({**LAB, **change})


def test_a_sweep_over_the_length_sets_every_points_groups():
    from transport.sweep import Sweep

    lengths = (0.7, 1.0, 1.7)
    sweep = Sweep({"physical": LAB, "flow": {"kind": "uniform"}},
                  {"physical.length_um": lengths})
    for L, scene in zip(lengths, sweep.scenes):
        ref = _si({**LAB, "length_um": L})
        assert (scene.filament.L_over_a, scene.flow.mu_bar) == pytest.approx(
            (ref["L_over_a"], ref["mu_bar"]), rel=1e-12)
