"""Helpers shared by command modules."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from validation.check import _jsonable


def write_json(obj: dict[str, Any], path: str | None) -> str:
    """Serialise ``obj`` (numpy-safe), write it to ``path`` if given, return the text."""
    text = json.dumps(_jsonable(obj), indent=2)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    return text
