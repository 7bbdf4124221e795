"""One validation check: a measured value against an independent reference.

The JSON schema of a check is fixed (read by tools outside this repo)::

    {"name", "quantity", "value", "reference", "reference_source",
     "rel_error", "tolerance", "passed", "wall_s", "params"}
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

#: Keys of a check's JSON record, in order.
CHECK_KEYS = (
    "name", "quantity", "value", "reference", "reference_source",
    "rel_error", "tolerance", "passed", "wall_s", "params",
)


@dataclass(frozen=True)
class Check:
    """A value compared with a reference.

    ``rel_error`` is ``|value - reference| / |reference|``; where the reference is zero (a count
    that must vanish) or the comparison is a bound, it is the absolute error or the amount by
    which the bound is exceeded (``mode`` in ``params`` says which).
    """

    #: Dotted name, unique in a validation module (``flow_drag.c0.2``).
    name: str
    #: What is measured, in words with units.
    quantity: str
    value: float
    reference: float
    #: Where the reference comes from (paper, table, closed form).
    reference_source: str
    rel_error: float
    tolerance: float
    passed: bool
    wall_s: float
    params: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: _jsonable(d[k]) for k in CHECK_KEYS}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if getattr(v, "ndim", 0) > 0 and hasattr(v, "tolist"):  # numpy array
        return _jsonable(v.tolist())
    if hasattr(v, "item") and callable(v.item):  # numpy scalar
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else (1e308 if v > 0 else -1e308)
    return v


def compare(name: str, quantity: str, value: float, reference: float, source: str,
            tolerance: float, wall_s: float, mode: str = "rel", **params: Any) -> Check:
    """Build a :class:`Check`.

    ``mode``: ``"rel"`` relative error ``|v - r|/|r|``; ``"abs"`` absolute error ``|v - r|``;
    ``"upper"`` passes when ``value <= reference`` (error = excess over the bound, relative to
    the bound when it is non-zero); ``"lower"`` passes when ``value >= reference``.
    """
    value, reference = float(value), float(reference)
    if mode == "rel":
        err = abs(value - reference) / abs(reference) if reference != 0 else abs(value)
    elif mode == "abs":
        err = abs(value - reference)
    elif mode in ("upper", "lower"):
        excess = value - reference if mode == "upper" else reference - value
        scale = abs(reference) if reference != 0 else 1.0
        err = max(excess, 0.0) / scale
    else:
        raise ValueError(f"mode must be one of 'rel', 'abs', 'upper', 'lower', got {mode!r}")
    passed = bool(math.isfinite(value) and err <= tolerance)
    params = {"mode": mode, **params}
    return Check(name, quantity, value, reference, source, float(err), float(tolerance),
                 passed, float(wall_s), params)
