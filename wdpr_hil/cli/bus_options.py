"""``--bus`` and ``--can-channel``: the bus file of a command and the real channels it
maps onto (``pitch-test --target hil`` and ``emulate-rig`` then speak the bus file's
profile: :mod:`wdpr_hil.runs.hil_link`, :mod:`wdpr_hil.cli.emulate_rig`).

``--bus B`` takes a bundled bus name (``rigs/can/B.yaml``) or a path; without it the
rig file's bus is used.  ``--can-channel`` takes one python-can channel per channel of
the bus file, comma-separated, in the bus file's order (``vcan0,vcan1,vcan2,vcan3``).
"""

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import input_file


def add_bus_argument(parser, what="the CAN bus"):
    """Add ``--bus`` (a bundled name or a path; default None: the rig file's bus)."""
    parser.add_argument("--bus", type=input_file("bus"), default=None,
                        help=f"bus file of {what} (a bundled name: "
                             f"{', '.join(defaults.bundled_names('bus'))}; or a path; "
                             "default: the rig file's bus)")


def rig_with_bus_option(rig, args):
    """``rig`` with the bus of ``--bus`` when given (the rig file's otherwise)."""
    from wdpr_hil.config.rig import with_bus
    return with_bus(rig, getattr(args, "bus", None))


def can_channels(bus, text):
    """The channels of ``--can-channel`` mapped onto the bus file's channels in order.

    Parameters
    ----------
    bus : wdpr_hil.config.bus.Bus
    text : str
        Comma-separated python-can channels, one per channel of ``bus``.

    Returns
    -------
    tuple of str
        Channel k of ``bus`` is reached on the k-th name.

    Raises
    ------
    ValueError
        An empty name, or not one name per channel of the bus (the message names
        ``--can-channel``, the bus file and its channels); the command exits 2.
    """
    names = tuple(name.strip() for name in text.split(","))
    labels = ", ".join(c.name for c in bus.channels)
    if any(not name for name in names):
        raise ValueError(f"argument --can-channel: an empty channel name in {text!r}")
    if len(names) != len(bus.channels):
        raise ValueError(
            f"argument --can-channel: {len(names)} channel(s) given ({text}) but the bus "
            f"{bus.name!r} ({bus.path}) has {len(bus.channels)} ({labels}): give one "
            "python-can channel per bus channel, comma-separated, in that order")
    return names
