"""The ``buckling`` validation end to end (quick mode): every check passes, every figure is written."""
import pytest


@pytest.mark.slow
def test_buckling_validation_quick(tmp_path):
    from validation.registry import run_validation, validations

    out = run_validation("buckling", quick=True)
    names = {c.name for c in out.checks}
    for required in ("buckling.extension.linear.mode1.c_inf", "buckling.extension.linear.mode2.c_inf",
                     "buckling.extension.linear.mode3.c_inf",
                     "buckling.extension.linear.mode1.c_default",
                     "buckling.shear.linear.mode1.c_inf", "buckling.shear.linear.mode1.c_default",
                     "buckling.extension.simulation.mode1.c_default"):
        assert required in names
    assert all(c.passed for c in out.checks), [c.name for c in out.checks if not c.passed]
    assert all("c" in c.params for c in out.checks)
    figures = validations()["buckling"].plot(out, tmp_path)
    assert len(figures) == 7 and all(f.path.stat().st_size > 1000 for f in figures)
