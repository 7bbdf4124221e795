import matplotlib

matplotlib.use("Agg")


import pytest


@pytest.fixture(autouse=True)
def _validation_records(tmp_path_factory, monkeypatch):
    """Validation records (validation.gate) go to this session's temp dir, not the user cache:
    tests build reports and gate runs with fake validations."""
    from validation import gate

    path = tmp_path_factory.getbasetemp() / "validation-records"
    monkeypatch.setattr(gate, "record_dir", lambda: path)
