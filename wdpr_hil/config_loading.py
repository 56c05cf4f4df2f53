"""Load YAML files into dataclasses with Drake's ``yaml_load_typed``.

Drake's loader rejects unknown and missing fields but its messages do not say
which file or which nested section is wrong.  :func:`load_typed` first walks
the raw YAML against the dataclass schema so that every error names the file
and the dotted field path (``drives.rotor_inertia_kg_m2``), then lets Drake do
the typed load.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed


class ConfigError(ValueError):
    """A configuration file is malformed; the message names file and field."""

    def __init__(self, path, field, problem):
        self.path = str(path)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.path}: field '{field}': {problem}")


def _check_keys(path, raw, schema, prefix):
    if not isinstance(raw, dict):
        raise ConfigError(path, prefix or "<top>", f"expected a mapping, got {type(raw).__name__}")
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    for key in raw:
        if key not in names:
            raise ConfigError(path, prefix + str(key), "unknown field (not in the schema)")
    for name in names:
        if name not in raw:
            raise ConfigError(path, prefix + name, "missing")
        sub = hints[name]
        if dataclasses.is_dataclass(sub):
            _check_keys(path, raw[name], sub, prefix + name + ".")


def load_typed(path, schema):
    """Load ``path`` into an instance of the dataclass ``schema``.

    Raises
    ------
    ConfigError
        On a missing or unknown field, or a value of the wrong type; the
        message names the file and the dotted field path.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(path, "<file>", "no such file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError(path, "<file>", f"not valid YAML: {err}") from None
    _check_keys(path, raw, schema, "")
    try:
        return yaml_load_typed(schema=schema, filename=str(path),
                               allow_schema_with_no_yaml=False)
    except (RuntimeError, TypeError, ValueError, AssertionError) as err:
        raise ConfigError(path, "<value>", f"wrong type: {err}") from None


def require_shape(path, field, value, shape):
    """Return ``value`` as a float array of ``shape`` or raise ConfigError."""
    import numpy as np
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, field, f"expected numbers of shape {shape}") from None
    if arr.shape != tuple(shape):
        raise ConfigError(path, field, f"expected shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(path, field, "contains NaN or infinity")
    return arr


def require_positive(path, field, value, allow_zero=False):
    """Return ``value`` as float if finite and > 0 (or >= 0), else raise."""
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(path, field, "is NaN or infinite")
    if v < 0 or (v == 0 and not allow_zero):
        raise ConfigError(path, field, f"must be {'>= 0' if allow_zero else '> 0'}, got {v}")
    return v
