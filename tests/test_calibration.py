"""Calibration of the statistical checks over 20 independent seed offsets (slow: it reruns
every statistical validation 20 times in quick mode; ``postarray calibrate`` is the command).

A correct code fails none of them at any offset, and the pooled z (measured bias removed)
is consistent with N(0, 1) (:mod:`validation.calibration`). A fast test checks the
machinery on one cheap validation: offsets give independent streams, offset 0 is today's.
"""
from __future__ import annotations

import numpy as np
import pytest

from validation import seeds
from validation.calibration import calibrate, passed
from validation.error_model import is_statistical

#: The validations holding statistical checks (the gate's family).
STATISTICAL = ("equilibrium", "transport", "contact", "lattices", "nonlocal")


def test_seed_offsets_are_independent_and_offset_zero_is_the_base():
    assert seeds.seed(2026) == 2026
    with seeds.seed_offset(1):
        a = [seeds.seed(b) for b in (2026, 2027)]
    with seeds.seed_offset(2):
        b = [seeds.seed(b) for b in (2026, 2027)]
    assert len(set(a + b + [2026, 2027])) == 6 and all(0 <= s < 2**62 for s in a + b)
    assert seeds.seed(2026) == 2026  # the offset is reset on exit
    with pytest.raises(ValueError, match="--seed-offset"):
        seeds.check_offset(-1)


def test_a_validation_at_another_offset_draws_other_numbers():
    from validation import equilibrium as ev

    base = ev.case_checks(20.0, 4.0, True, {})
    with seeds.seed_offset(3):
        other = ev.case_checks(20.0, 4.0, True, {})
    stat = [(a, b) for a, b in zip(base, other, strict=True) if is_statistical(a.to_json())]
    assert stat and all(a.name == b.name and a.value != b.value for a, b in stat)


@pytest.mark.slow
def test_no_false_failure_in_twenty_offsets_and_z_is_standard_normal():
    table = calibrate(STATISTICAL, 20)
    bad = {r["name"]: r["failures"] for r in table["checks"] if r["failures"]}
    assert not bad, bad
    assert passed(table), table["ks"]
    spreads = np.array([r["z_spread"] for r in table["checks"]])
    assert np.all(spreads < 2.0), spreads


def test_the_calibration_table_counts_failures_and_tests_the_pooled_z(monkeypatch, tmp_path):
    """On a fake validation whose one statistical check draws z ~ N(0, 1) per offset (and, at
    offset 7, a planted failure), the table counts that failure and the KS test sees a normal
    sample; a shifted z (a bias the check ignores) fails the KS test."""
    from validation import calibration
    from validation.error_model import stat_compare
    from validation.registry import Outcome

    def fake(shift):
        def run(name, quick, seed_offset=0):
            z = np.random.default_rng(seed_offset).standard_normal(8) + shift
            checks = [stat_compare(f"fake.c{i}", "x", float(v), 0.0, "exact", 1.0, 0.0)
                      for i, v in enumerate(z)]
            if seed_offset == 7 and shift == 0:
                checks[0] = stat_compare("fake.c0", "x", 99.0, 0.0, "exact", 1.0, 0.0)
            return Outcome(checks, {}, 0.1)
        return run

    monkeypatch.setattr(calibration, "run_validation", fake(0.0))
    table = calibration.calibrate(["fake"], 20)
    assert table["false_failures"] == 1 and table["checks"][0]["failures"] == [7]
    assert not calibration.passed(table)
    monkeypatch.setattr(calibration, "run_validation", fake(1.0))
    shifted = calibration.calibrate(["fake"], 20)
    assert shifted["false_failures"] == 0 and shifted["ks"]["p"] < 1e-6
    assert abs(np.mean([r["z_mean"] for r in shifted["checks"]]) - 1.0) < 0.2
    assert calibration.plot(shifted, tmp_path / "c.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, named", [
    (["validate", "relaxation", "--quick", "--seed-offset", "-3"], "--seed-offset"),
    (["calibrate", "relaxation", "--offsets", "1"], "--offsets"),
    (["calibrate", "no-such-validation"], "no-such-validation")])
def test_bad_calibration_arguments_are_refused_by_name(argv, named, capsys):
    from validation.cli import main

    assert main(argv) == 2
    assert named in capsys.readouterr().err
