"""Slow accuracy runs (excluded by default; the report runs the full validations)."""
import pytest

from validation import equilibrium


@pytest.mark.slow
def test_stiff_equilibrium_passes_every_check():
    data: dict = {}
    checks = equilibrium._case(20.0, 8.2103, True, data)
    assert checks and all(c.passed for c in checks), [c.name for c in checks if not c.passed]
