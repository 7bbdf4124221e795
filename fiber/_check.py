"""The one rule for bad input in scene sections: a ``ValueError`` naming the key, the allowed
range and the value given."""
from __future__ import annotations

from typing import Any


def check(ok: bool, key: str, rule: str, value: Any) -> None:
    """Raise ``ValueError("KEY must be RULE, got VALUE")`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{key} must be {rule}, got {value!r}")
