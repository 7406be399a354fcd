"""JSON output: numpy values made plain, non-finite numbers as null (JSON has no NaN)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def jsonable(value):
    """Numpy scalars and arrays to Python; non-finite floats to None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def dumps(value: Any) -> str:
    """``value`` as indented JSON text (:func:`jsonable` first)."""
    return json.dumps(jsonable(value), indent=2, allow_nan=False)
