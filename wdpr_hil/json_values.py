"""Values made fit for strict JSON (``json.dumps(..., allow_nan=False)``)."""

import math

import numpy as np


def json_safe(value):
    """``value`` (dicts, lists, tuples, numpy arrays and scalars, numbers, text) as plain
    Python values, with every non-finite float as None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
