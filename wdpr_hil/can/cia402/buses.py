"""The python-can buses of a CiA 402 bus file: one classic-CAN bus per channel."""

import can

from wdpr_hil.errors import RigLinkError


def open_buses(interface, channels):
    """One python-can bus per channel of a CiA 402 bus, in its order.

    Classic CAN (CANopen has no CAN FD), not handing back its own frames (both ends of
    the link open theirs so).

    Parameters
    ----------
    interface : str
        python-can interface (``socketcan``, ``virtual``, ...).
    channels : sequence of str
        The python-can channel of each bus channel (``vcan0``, ``vcan1``, ...).

    Returns
    -------
    list of can.BusABC

    Raises
    ------
    RigLinkError
        Naming the channel that cannot be opened (those opened before are closed).
    """
    buses = []
    for channel in channels:
        try:
            buses.append(can.Bus(interface=interface, channel=channel, fd=False,
                                 receive_own_messages=False))
        except (OSError, can.CanError) as err:
            for bus in buses:
                bus.shutdown()
            raise RigLinkError(f"cannot open the CAN bus {interface}:{channel} ({err})") from err
    return buses
