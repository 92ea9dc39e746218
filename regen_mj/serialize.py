"""Plain JSON types from the nested dicts, lists, numpy arrays and floats the library reports."""

from __future__ import annotations

import math
from typing import Any


def jsonable(value: Any, *, nan_to_none: bool = False) -> Any:
    """``value`` with arrays as lists, keys as strings and infinities (an open circuit's load) as
    the strings "inf" / "-inf"; with ``nan_to_none``, NaN (e.g. a one-sample standard error)
    becomes None. The result goes through ``json.dumps(..., allow_nan=False)``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v, nan_to_none=nan_to_none) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, nan_to_none=nan_to_none) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist(), nan_to_none=nan_to_none)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if nan_to_none and math.isnan(value):
            return None
    return value
