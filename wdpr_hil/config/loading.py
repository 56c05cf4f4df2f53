"""Load YAML files into dataclasses with Drake's ``yaml_load_typed``.

Drake's loader rejects unknown and missing fields but its messages do not say
which file or which nested section is wrong.  :func:`load_typed` first walks
the raw YAML against the dataclass schema so that every error names the file
and the dotted field path (``drives.rotor_inertia_kg_m2``), then lets Drake do
the typed load.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed
from wdpr_hil.errors import ConfigError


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


class TaggedMapping(dict):
    """A YAML mapping written with a type tag (``!Gaussian {mean: 1, stddev: 0.1}``),
    as Drake's loader reads the alternatives of a variant (``typing.Union``) field."""

    def __init__(self, tag, mapping):
        super().__init__(mapping)
        self.tag = tag


class _TagTolerantLoader(yaml.SafeLoader):
    """A safe loader that keeps ``!Tag`` mappings as :class:`TaggedMapping`."""


def _construct_tagged(loader, suffix, node):
    """A ``!suffix`` mapping as a :class:`TaggedMapping` (other tagged nodes are refused)."""
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(
            None, None, f"the tag !{suffix} must mark a mapping", node.start_mark)
    return TaggedMapping(suffix, loader.construct_mapping(node, deep=True))


_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


def _schema_fields(cls):
    """{name: type} of the fields of a dataclass, or of a Drake schema class
    (``__fields__``)."""
    if dataclasses.is_dataclass(cls):
        hints = typing.get_type_hints(cls)
        return {f.name: hints[f.name] for f in dataclasses.fields(cls)}
    return {f.name: f.type for f in getattr(cls, "__fields__", ())}


def _check_variant(path, field, value, options):
    """Raise ConfigError unless ``value`` is one of the ``typing.Union`` ``options``:
    a plain scalar for a scalar option, or a mapping tagged with an option's class name
    holding exactly that class's fields."""
    if isinstance(value, TaggedMapping):
        by_name = {o.__name__: o for o in options if isinstance(o, type)}
        if value.tag not in by_name:
            raise ConfigError(path, field, f"unknown type tag !{value.tag}; expected one of "
                              + ", ".join(f"!{n}" for n in by_name if n not in ("float", "int",
                                                                               "str", "bool")))
        fields = _schema_fields(by_name[value.tag])
        optional = getattr(by_name[value.tag], "OPTIONAL_FIELDS", ())
        for key in value:
            if key not in fields:
                raise ConfigError(path, f"{field}.{key}",
                                  f"unknown field of !{value.tag} (fields: {', '.join(fields)})")
        for name, hint in fields.items():
            if name not in value:
                if name in optional:
                    continue
                raise ConfigError(path, f"{field}.{name}", f"missing in !{value.tag}")
            _check_value_type(path, f"{field}.{name}", value[name], hint)
        return
    for option in options:
        if option is type(None):   # typing.Optional: null
            if value is None:
                return
        elif option in (float, int, str, bool) or typing.get_origin(option) is list:
            try:
                _check_value_type(path, field, value, option)
            except ConfigError:
                continue
            return
    tags = [f"!{o.__name__}" for o in options if isinstance(o, type)
            and o not in (float, int, str, bool, type(None))]
    if tags and float in options:
        raise ConfigError(path, field, f"expected a number or a tagged distribution, got {value!r}")
    expected = (f"a mapping tagged with one of {', '.join(tags)}" if tags else
                " or ".join("null" if o is type(None) else getattr(o, "__name__", str(o))
                            for o in options))
    raise ConfigError(path, field, f"expected {expected}, got {value!r}")


def _check_value_type(path, field, value, hint):
    """Raise ConfigError unless ``value`` fits the scalar, list or variant type ``hint``."""
    origin = typing.get_origin(hint)
    if origin is typing.Union:
        _check_variant(path, field, value, typing.get_args(hint))
    elif origin is list:
        if not isinstance(value, list):
            raise ConfigError(path, field, f"expected a list, got {type(value).__name__}")
        (item,) = typing.get_args(hint)
        for k, v in enumerate(value):
            _check_value_type(path, f"{field}[{k}]", v, item)
    elif isinstance(value, TaggedMapping):
        raise ConfigError(path, field, f"the type tag !{value.tag} has no meaning here: "
                                       f"expected {getattr(hint, '__name__', hint)}")
    elif hint is float and not _is_number(value):
        raise ConfigError(path, field, f"expected a number, got {value!r}")
    elif hint is int and not (isinstance(value, int) and not isinstance(value, bool)):
        raise ConfigError(path, field, f"expected an integer, got {value!r}")
    elif hint is bool and not isinstance(value, bool):
        raise ConfigError(path, field, f"expected true or false, got {value!r}")
    elif hint is str and not isinstance(value, str):
        raise ConfigError(path, field, f"expected a string, got {value!r}")


def _check_keys(path, raw, schema, prefix):
    """Raise ConfigError unless ``raw`` has exactly the fields of dataclass ``schema``,
    each of its type (recursively)."""
    if not isinstance(raw, dict):
        raise ConfigError(path, prefix.rstrip(".") or "<top>",
                          f"expected a mapping, got {type(raw).__name__}")
    if isinstance(raw, TaggedMapping):
        raise ConfigError(path, prefix.rstrip(".") or "<top>",
                          f"the type tag !{raw.tag} has no meaning here (tags select a "
                          "distribution of a variant field)")
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    # fields added after files of the schema were in use: a file written before them
    # loads with their defaults (each schema says why its default is the old behaviour)
    optional = getattr(schema, "OPTIONAL_FIELDS", ())
    for key in raw:
        if key not in names:
            raise ConfigError(path, prefix + str(key), "unknown field (not in the schema)")
    for name in names:
        if name not in raw:
            if name in optional:
                continue
            raise ConfigError(path, prefix + name, "missing")
        sub = hints[name]
        if dataclasses.is_dataclass(sub):
            _check_keys(path, raw[name], sub, prefix + name + ".")
        else:
            _check_value_type(path, prefix + name, raw[name], sub)


def load_raw(path):
    """The YAML of ``path`` as PyYAML reads it, type tags kept (:class:`TaggedMapping`);
    to tell kinds of file apart by their keys before a typed load.

    Raises
    ------
    ConfigError
        No such file, or not valid YAML; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(path, "<file>", "no such file")
    try:
        return yaml.load(path.read_text(), Loader=_TagTolerantLoader)
    except yaml.YAMLError as err:
        raise ConfigError(path, "<file>", f"not valid YAML: {err}") from None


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
    raw = load_raw(path)
    _check_keys(path, raw, schema, "")
    try:
        # every field that is not optional was checked to be present above
        return yaml_load_typed(schema=schema, filename=str(path),
                               allow_schema_with_no_yaml=True)
    except (RuntimeError, TypeError, ValueError, AssertionError) as err:
        raise ConfigError(path, "<value>", f"wrong type: {err}") from None


def file_sha256(path):
    """Hex SHA-256 of a file's bytes (identifies a rig, an aero model, ... in tables and
    logs)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
