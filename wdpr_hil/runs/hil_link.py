"""The harness's end of the bus for each profile of the bus file, behind one interface.

``imac``: :class:`wdpr_hil.can.host_link.HostLink` on one bus with the DBC's protocol;
``cia402``: :class:`wdpr_hil.can.cia402.drive_link.CanopenDriveLink` on one classic-CAN
bus per channel.  Both have the methods :func:`wdpr_hil.runs.hil.run_hil` and
:class:`drake_systems.can_bridge.CanBridge` call (``connect``, ``enable``, ``step``,
``disable``, ``offline``, ``start_clock``, ``stats``, ``fault_plan``): torques (8,) N m in,
a :class:`wdpr_hil.can.protocol.RigFeedback` out.  What differs is here: the fault plan's
kinds, how the link is opened and closed, the enable's options and what the summary
reports of the drives' side.
"""

import contextlib
import sys

import can

from wdpr_hil.can.cia402.buses import open_buses
from wdpr_hil.can.cia402.drive_link import CanopenDriveLink, DriveLinkFaults
from wdpr_hil.can.host_link import FaultPlan, HostLink, fault_name, open_bus
from wdpr_hil.can.protocol import NUM_AXES, ImacProtocol, heartbeat_identity

IMAC, CIA402 = "imac", "cia402"


def parse_fault_plan(bus, specs, seed=0):
    """The host-side fault plan of ``--inject-fault`` for ``bus``'s profile.

    imac: :meth:`FaultPlan.parse` (drop=F, corrupt-checksum@T, ...); cia402:
    :meth:`DriveLinkFaults.parse` (stop-heartbeat@T, stop-sync@T, nmt-stop=NODE@T).
    ValueError naming the option for a kind the profile does not have.
    """
    if bus.profile == CIA402:
        if seed:
            raise ValueError("--fault-seed: the CiA 402 faults are not random")
        return DriveLinkFaults.parse(specs, [bus.node_id(i) for i in range(NUM_AXES)])
    return FaultPlan.parse(specs, seed=seed)


@contextlib.contextmanager
def open_link(rig, settings, fault_plan=None, bus=None):
    """The link of ``rig.bus``'s profile on ``settings``' interface and channels.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    settings : wdpr_hil.runs.hil.HilSettings
    fault_plan : FaultPlan (imac) or DriveLinkFaults (cia402), optional
    bus : can.BusABC, optional
        imac only: an already open bus (not closed here).

    Yields
    ------
    HostLink or CanopenDriveLink
        Not connected; on leaving, a CiA 402 link's heartbeat and readers are stopped
        and the buses this opened are closed.
    """
    if rig.bus.profile == IMAC:
        protocol = ImacProtocol(rig.dbc_path, rig.can.variant)
        own_bus = bus is None
        if own_bus:
            bus = open_bus(settings.interface, settings.channel, protocol)
        try:
            yield HostLink(bus, protocol, rig.can, rig.period_s, settings.mode, fault_plan,
                           identity=heartbeat_identity(rig))
        finally:
            if own_bus:
                shut_down(bus)
        return
    if bus is not None:
        raise ValueError("an open bus is for the imac profile (one channel) only")
    buses = open_buses(settings.interface, settings.all_channels)
    try:
        link = CanopenDriveLink(buses, rig.bus, rig, settings.mode, fault_plan)
        try:
            yield link
        finally:
            link.close()
    finally:
        for b in buses:
            shut_down(b)


def shut_down(bus, stream=None):
    """``bus.shutdown()``, a failure of which is reported on ``stream`` (default: stderr)
    and not raised.

    Closing a bus whose peer has gone can fail (python-can-remote: ``OSError: Transport
    endpoint is not connected`` once the emulator closed its server after a fault).  Raised
    from the ``finally`` of :func:`open_link`, that error replaced the one that ended the run
    and stopped the caller from writing the run's outputs; the bus is closed as far as it
    can be either way.
    """
    try:
        bus.shutdown()
    except (OSError, can.CanError) as err:
        print(f"wdpr-hil: closing the CAN bus {getattr(bus, 'channel_info', '')} failed "
              f"({type(err).__name__}: {err}); the peer had gone",
              file=sys.stderr if stream is None else stream)


def enable(link, holding_torque, settings):
    """Enable the drives with ``holding_torque`` (8,) N m; a CiA 402 drive in Fault gets a
    fault reset unless ``settings.reset_faults`` is False (then the run is refused,
    naming it).  Returns the first feedback with the drives enabled."""
    if isinstance(link, CanopenDriveLink):
        return link.enable(holding_torque, timeout_s=settings.connect_timeout_s,
                           reset_faults=settings.reset_faults)
    return link.enable(holding_torque, timeout_s=settings.connect_timeout_s)


def drives_side_statistics(link):
    """What the summary's ``bus`` section says of the rig's side of the link.

    imac: the rig's last status frame (state, fault, its error counters); cia402: what
    the link found when it disabled the drives (each node's power state by SDO) and
    the EMCYs it received.
    """
    if isinstance(link, CanopenDriveLink):
        return {"drive_states": {str(d.node_id): getattr(link.final_states.get(d.index), "name",
                                                         None)
                                 for d in link.drives},
                "drives_disabled": link.disabled_text(),
                "emcy": [{"node": d.node_id, "code": f"0x{e.code:04X}"}
                         for d, e in link.emcys_received]}
    fb = link.last_rig_status
    return {} if fb is None else {
        "rig_state": int(fb.state), "rig_fault": fault_name(fb.fault),
        "rig_fault_axis": fb.fault_axis, "rig_commands_lost": fb.commands_lost,
        "rig_checksum_errors": fb.checksum_errors, "rig_counter_errors": fb.counter_errors,
        "rig_bad_frames": fb.bad_frames}
