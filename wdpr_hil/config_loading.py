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


def _is_number(value):
    """A YAML number; PyYAML leaves forms such as ``4.0e4`` as strings that Drake's
    loader reads as floats, so those count too."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return False
        return True
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_value_type(path, field, value, hint):
    """Raise ConfigError unless ``value`` fits the scalar or list type ``hint``."""
    origin = typing.get_origin(hint)
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(path, field, f"expected a list, got {type(value).__name__}")
        (item,) = typing.get_args(hint)
        for k, v in enumerate(value):
            _check_value_type(path, f"{field}[{k}]", v, item)
    elif hint is float and not _is_number(value):
        raise ConfigError(path, field, f"expected a number, got {value!r}")
    elif hint is int and not (isinstance(value, int) and not isinstance(value, bool)):
        raise ConfigError(path, field, f"expected an integer, got {value!r}")
    elif hint is bool and not isinstance(value, bool):
        raise ConfigError(path, field, f"expected true or false, got {value!r}")
    elif hint is str and not isinstance(value, str):
        raise ConfigError(path, field, f"expected a string, got {value!r}")


def _check_keys(path, raw, schema, prefix):
    if not isinstance(raw, dict):
        raise ConfigError(path, prefix.rstrip(".") or "<top>",
                          f"expected a mapping, got {type(raw).__name__}")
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
        else:
            _check_value_type(path, prefix + name, raw[name], sub)


def load_typed(path, schema):
    """Load ``path`` into an instance of the dataclass ``schema``.

    Every field is checked against its type before Drake's typed load, so a
    wrong type is reported with its dotted field name too.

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
