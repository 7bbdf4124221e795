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


#: Markers of the longest tests (minutes each: a quick validation, the wheel's fresh env).
LONG = ("wheel", "validation")


def pytest_collection_modifyitems(session, config, items):
    """The longest tests first: with several workers (``python3 tasks.py test`` runs one per
    core, pytest-xdist) they then start at once instead of one of them ending the run alone.
    A stable sort: the order within each group is the collection order."""
    items.sort(key=lambda item: not any(item.get_closest_marker(m) for m in LONG))
