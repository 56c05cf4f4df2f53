"""What a built system may take from its Context, and what it may not: the structure of a
rig (geometry, transmission, period, ...) is fixed when the system is built; its
parameters (a campaign's draws) are the Context's."""

import dataclasses

import numpy as np


def _equal(a, b):
    """Whether two configuration values are equal: arrays element by element, dataclasses
    field by field (the same object is equal at once)."""
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    if dataclasses.is_dataclass(a) and type(a) is type(b):
        return all(_equal(getattr(a, f.name), getattr(b, f.name))
                   for f in dataclasses.fields(a))
    try:
        return bool(a == b)
    except (TypeError, ValueError):   # containers of arrays
        return False


def _structure_differs(built, other, ignore):
    """Name of the first field of the rigs (or sensor sections) ``built`` and ``other``
    that differs and is not in ``ignore``, or None."""
    for field in dataclasses.fields(built):
        if field.name not in ignore and not _equal(getattr(built, field.name),
                                                   getattr(other, field.name)):
            return field.name
    return None


def require_same_structure(built, other, parameters, what, unused=()):
    """Refuse ``other`` where it differs from ``built`` in a field that is neither one of
    ``parameters`` (what the system takes from its Context) nor ``unused`` (what the
    system does not read): a built system cannot become another machine through its
    Context.

    Raises
    ------
    ValueError
        Naming the field and the system (``what``).
    """
    field = _structure_differs(built, other, tuple(parameters) + tuple(unused))
    if field is not None:
        raise ValueError(f"{what}: {field} differs from the rig the system was built for "
                         "and is no parameter of its Context: build another system")
