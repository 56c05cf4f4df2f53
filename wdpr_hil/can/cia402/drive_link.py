"""The harness's end of a CiA 402 bus: eight drives in cyclic synchronous torque mode.

:class:`CanopenDriveLink` has the method shape of :class:`wdpr_hil.can.host_link.HostLink`
(``connect``, ``enable``, ``step``, ``disable``, ``offline``, ``start_clock``, ``stats``,
``last_feedback``) so that it can stand behind the same
:class:`drake_systems.can_bridge.CanBridge` ports: torques (8,) N m in, encoder counts
(8,) and speeds (8,) rad/s out, every drive disabled whenever it stops.

It holds one python-can bus per channel of the bus file and one ``canopen.Network`` on
each, and uses the library where it is fit and its own code where it is not
(docs/hil.md, "CiA 402 profile"):

- configuration, with canopen (SDO client, ``PdoMap``) in NMT Pre-operational: the
  producer heartbeat 0x1017, RPDO1 = controlword + target torque and TPDO1 = position +
  velocity actual, both synchronous (transmission type 1), read back; 0x1006 cycle
  period, 0x60C2 interpolation period, 0x6072 max torque; 0x6076 rated torque and
  0x608F encoder resolution checked against the rig file; 0x6060 = 10 and 0x6061 read
  back (the library's ``op_mode`` only logs a warning when a drive refuses); the
  drives' consumer heartbeat 0x1016 on the host's heartbeat (canopen's periodic task);
- NMT start, then the power state machine to Operation enabled by SDO, with a
  timeout, before the loop (canopen's ``BaseNode402`` polls for tenths of a second);
- each period, on every channel, the RPDOs then the SYNC, and the TPDOs that answer it
  read back (lock-step: waited for; paced: what came within a quarter period), packed
  and unpacked with ``struct`` from the mapping read back (:mod:`pdo_layout`), on the
  buses directly: canopen's notifier threads are stopped for the loop and every other
  frame (heartbeats, EMCY) is handed to the library's ``Network.notify``;
- the heartbeat consumer's timeout, checked here (the library only records
  heartbeats), a node that leaves NMT Operational, and any EMCY: each disables every
  drive and raises :class:`wdpr_hil.errors.RigLinkError` naming the node.

Why the RPDOs go before the SYNC: the RPDOs are synchronous (CiA 301), so a drive
actuates what it received at the next SYNC.  Sent before the period's SYNC, the torque
of period k acts from that SYNC on and the TPDO that answers it reports its effect, the
timing of the IMAC profile; sent after it (``rpdos_before_sync=False``), the torque
waits one period more.
"""

import contextlib
import dataclasses
import time

import can
import canopen
import numpy as np

from wdpr_hil.can.cia402 import objects as od
from wdpr_hil.can.cia402 import power_state as ps
from wdpr_hil.can.cia402.pdo_layout import PdoLayout
from wdpr_hil.can.cia402.scaling import Cia402Scaling, interpolation_period
from wdpr_hil.can.host_link import LOCKSTEP, MODES, PACED, PACED_FEEDBACK_WAIT, LinkStatistics
from wdpr_hil.can.protocol import (DRIVE_ENABLED, NUM_AXES, FaultReason, RigFeedback,
                                   RigState)
from wdpr_hil.errors import RigLinkError

PowerState = ps.PowerState

# The consumers' heartbeat timeout (both ends), heartbeat periods: CiA 301 wants the
# consumer time above the producer time; three periods ride out one lost heartbeat and
# a late one (the IMAC profile's rig allows three heartbeat periods too).  In lock-step
# it is at least ``lockstep_command_timeout_s``, as there: a wall-clock watchdog only
# catches a peer that is gone, not a slow one.
HEARTBEAT_TIMEOUT_PERIODS = 3
# How often canopen's notifier threads look whether they should stop, s.
NOTIFIER_CYCLE_S = 0.01
# Wall time the harness waits for the drives to answer on the bus when it disables, s.
DISABLE_WAIT_S = 0.05

_ENABLE = ps.CONTROLWORD[ps.Command.ENABLE_OPERATION]
_DISABLE = ps.CONTROLWORD[ps.Command.DISABLE_VOLTAGE]
_SYNC = can.Message(arbitration_id=od.SYNC_COB_ID, is_extended_id=False, data=b"")


@dataclasses.dataclass
class DriveLinkFaults:
    """Faults injected on the host side of a CiA 402 link (run times in s; off: None)."""

    stop_heartbeat_at_s: float | None = None   # the host's heartbeat stops
    stop_sync_at_s: float | None = None        # no more SYNC (the RPDOs go on)
    nmt_stop_node: int | None = None           # this node is sent NMT stop ...
    nmt_stop_at_s: float | None = None         # ... at this run time

    # --inject-fault KIND -> the field of its time
    KINDS = {"stop-heartbeat": "stop_heartbeat_at_s", "stop-sync": "stop_sync_at_s"}

    @classmethod
    def parse(cls, specs, node_ids=range(1, 128)):
        """A plan from ``KIND@T`` strings (the CLI's ``--inject-fault`` on a CiA 402 bus):
        ``stop-heartbeat@T``, ``stop-sync@T``, ``nmt-stop=NODE@T`` (NODE one of
        ``node_ids``, sent NMT stop from the host's bus, as another NMT master or a
        service tool would)."""
        plan = cls()
        for spec in specs or ():
            kind, _, at = spec.partition("@")
            try:
                time_s = float(at)
            except ValueError:
                time_s = None
            name, _, node = kind.partition("=")
            if name == "nmt-stop" and node.isdigit() and int(node) in node_ids \
                    and time_s is not None:
                plan.nmt_stop_node, plan.nmt_stop_at_s = int(node), time_s
            elif kind in cls.KINDS and time_s is not None:
                setattr(plan, cls.KINDS[kind], time_s)
            else:
                raise ValueError(
                    f"--inject-fault {spec!r} on a CiA 402 bus: expected one of "
                    + ", ".join(k + "@T" for k in cls.KINDS)
                    + f", nmt-stop=NODE@T (NODE one of {sorted(node_ids)})")
        return plan

    def describe(self):
        """Short text of the active faults ("none" when the plan is empty)."""
        parts = [f"{f.name}={getattr(self, f.name)}" for f in dataclasses.fields(self)
                 if getattr(self, f.name) is not None]
        return ", ".join(parts) if parts else "none"


@dataclasses.dataclass
class _Drive:
    """What the link knows of one drive (drive order)."""

    index: int
    node_id: int
    channel: int
    node: canopen.RemoteNode
    pack_rpdo: object = None       # pack(controlword, target torque per mille) -> bytes
    rpdo_cob_id: int = 0
    rpdo_message: can.Message = None  # sent every period with new data
    last_heartbeat: float | None = None  # perf_counter
    nmt_state: int | None = None

    def name(self, channels):
        return (f"node {self.node_id} (drive {self.index + 1}, channel "
                f"{channels[self.channel].name})")


class CanopenDriveLink:
    """Configure the drives, enable them, and exchange one period at a time.

    Parameters
    ----------
    buses : sequence of can.BusABC
        One open bus per channel of ``bus_config`` (not closed here).
    bus_config : Bus
        Channels with their node ids, ``node_id(i)``, ``drive_channel(i)``, heartbeat
        period, timeouts, ``eds_path``.
    rig : Rig
        Encoder counts, rated and peak torque, control period.
    mode : "lockstep" or "paced"
    faults : DriveLinkFaults, optional
    rpdos_before_sync : bool
        Send each period's RPDOs before its SYNC (default; see the module's text).
    """

    def __init__(self, buses, bus_config, rig, mode, faults=None, rpdos_before_sync=True):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if len(buses) != len(bus_config.channels):
            raise ValueError(f"{len(buses)} buses for {len(bus_config.channels)} channels")
        self.mode = mode
        self.period_s = rig.period_s
        self.rig = rig
        self.bus_config = bus_config
        self.scaling = Cia402Scaling.for_rig(rig)
        self.fault_plan = faults or DriveLinkFaults()
        self.rpdos_before_sync = rpdos_before_sync
        self.stats = LinkStatistics()
        self._buses = list(buses)
        self._channels = bus_config.channels
        taken = {bus_config.node_id(i) for i in range(NUM_AXES)}
        self.host_node_id = max(set(range(1, 128)) - taken)
        timeout = HEARTBEAT_TIMEOUT_PERIODS * bus_config.heartbeat_period_s
        if mode == LOCKSTEP:
            timeout = max(timeout, bus_config.lockstep_command_timeout_s)
        # the drives' consumer time on the host's heartbeat (0x1016), and the time the
        # link allows between two heartbeats of a drive
        self.host_heartbeat_timeout_s = self.heartbeat_timeout_s = timeout
        self.networks = []
        for bus in self._buses:
            network = canopen.Network(bus)
            network.NOTIFIER_CYCLE = NOTIFIER_CYCLE_S
            self.networks.append(network)
        self.drives = []
        for i in range(NUM_AXES):
            c = bus_config.drive_channel(i)
            node = self.networks[c].add_node(bus_config.node_id(i), bus_config.eds_path)
            drive = _Drive(i, node.id, c, node)
            node.emcy.add_callback(lambda entry, d=drive: self._on_emcy(d, entry))
            node.nmt.add_heartbeat_callback(lambda state, d=drive: self._on_heartbeat(d, state))
            self.drives.append(drive)
        # the cyclic path: TPDO COB-ID -> (drive index, unpack) per channel
        self._tpdo_slots = [dict() for _ in self._buses]
        self._heartbeat_tasks = []
        self._cyclic = False        # notifiers stopped, the link reads the buses
        self._offline = False
        self._alarm = False         # an EMCY or a node out of Operational came
        self._emcys = []             # the EMCYs that stop the run (or the enable)
        self.emcys_received = []     # every EMCY but error resets: (drive, canopen entry)
        self._counts = np.zeros(NUM_AXES, dtype=np.int64)
        self._velocity = np.zeros(NUM_AXES, dtype=np.int64)
        self._fresh = np.zeros(NUM_AXES, dtype=bool)
        self._period = 0
        self._missing_streak = 0
        self._last_period_wall = None
        self._wall_start = None
        self._last_fresh_wall = time.perf_counter()
        self._events_done = set()
        self.last_feedback = None
        self.last_rig_status = None
        self.last_torque = np.zeros(NUM_AXES)
        self.final_states = {}
        self.enabled = False

    def _name(self, drive):
        return drive.name(self._channels)

    # ---- callbacks (notifier threads while configuring, the loop's thread after) -----
    def _on_emcy(self, drive, entry):
        if entry.code & 0xFF00 == 0:
            return  # error reset
        self._emcys.append((drive, entry))
        self.emcys_received.append((drive, entry))
        self._alarm = True

    def _on_heartbeat(self, drive, state):
        drive.last_heartbeat = time.perf_counter()
        drive.nmt_state = state
        if state != od.NMT_OPERATIONAL:
            self._alarm = True

    # ---- configuration --------------------------------------------------------------
    def _sdo(self, drive, what, action):
        """Run one SDO ``action``; RigLinkError naming the drive and ``what`` on failure."""
        try:
            return action()
        except canopen.SdoAbortedError as err:
            raise RigLinkError(f"{self._name(drive)}: SDO {what} refused: {err}") from err
        except canopen.SdoCommunicationError as err:
            raise RigLinkError(f"{self._name(drive)}: no SDO answer to {what} ({err}): is the "
                               "drive powered, on this channel, at this node id and bit "
                               "rate?") from err

    def connect(self, timeout_s=5.0):
        """Put the drives in Pre-operational, configure and check each by SDO, start the
        host's heartbeat; return the drives' feedback at rest (RigFeedback).

        Raises RigLinkError naming the node when a drive does not answer, is no CiA 402
        device, refuses an object, reports another rated torque or encoder resolution
        than the rig file, or does not show mode 10 in 0x6061 after 0x6060 = 10.
        """
        self._go_library()  # (after a run or a failed enable: the library reads again)
        for network in self.networks:
            if network.notifier is None:
                network.connect()  # canopen's notifier thread on the bus given
            network.nmt.send_command(0x80)  # all nodes: enter Pre-operational
        for drive in self.drives:
            for attempt in range(max(1, int(timeout_s / drive.node.sdo.RESPONSE_TIMEOUT))):
                try:
                    asked_at = time.perf_counter()
                    device_type = drive.node.sdo[od.DEVICE_TYPE].raw
                    # a drive that came up while polled may still answer a poll the
                    # library gave up on (an earlier attempt, or the library's own
                    # retry: an answer slower than its timeout): let those arrive
                    # before the next request, which clears the library's queue of
                    # answers, so that none is taken for the answer to another object
                    if attempt or time.perf_counter() - asked_at > \
                            drive.node.sdo.RESPONSE_TIMEOUT:
                        time.sleep(drive.node.sdo.RESPONSE_TIMEOUT)
                    break
                except canopen.SdoCommunicationError:
                    continue
            else:
                raise RigLinkError(f"{self._name(drive)} did not answer an SDO read of 0x1000 "
                                   f"within {timeout_s:g} s: is it powered, on this channel, "
                                   "at this node id and bit rate?")
            if device_type & 0xFFFF != od.DEVICE_PROFILE_402:
                raise RigLinkError(f"{self._name(drive)} is no CiA 402 drive (device type "
                                   f"0x{device_type:08X})")
            self._configure(drive)
        self._start_heartbeat()
        limit_ms = int(round(self.host_heartbeat_timeout_s * 1000))
        for drive in self.drives:
            self._sdo(drive, "0x1016 consumer heartbeat", lambda d=drive: setattr(
                d.node.sdo[od.CONSUMER_HEARTBEAT][1], "raw",
                self.host_node_id << 16 | limit_ms))
        fb = self._feedback_by_sdo()
        self.last_feedback = fb
        return fb

    def _configure(self, drive):
        """The SDO configuration of one drive in Pre-operational."""
        sdo, name = drive.node.sdo, self._name(drive)
        heartbeat_ms = int(round(self.bus_config.heartbeat_period_s * 1000))
        self._sdo(drive, "0x1017 producer heartbeat",
                  lambda: setattr(sdo[od.PRODUCER_HEARTBEAT], "raw", heartbeat_ms))
        rpdo = self._map_pdo(drive, drive.node.rpdo, od.RPDO1_OBJECTS, od.RPDO1_BASE)
        tpdo = self._map_pdo(drive, drive.node.tpdo, od.TPDO1_OBJECTS, od.TPDO1_BASE)
        try:
            drive.pack_rpdo = rpdo.packer((od.CONTROLWORD, od.TARGET_TORQUE))
            unpack = tpdo.unpacker((od.POSITION_ACTUAL, od.VELOCITY_ACTUAL))
        except ValueError as err:
            raise RigLinkError(f"{name}: the PDO mapping read back is not the one written "
                               f"({err})") from err
        drive.rpdo_cob_id = rpdo.cob_id
        drive.rpdo_message = can.Message(arbitration_id=rpdo.cob_id, is_extended_id=False,
                                         data=bytes(rpdo.codec.size))
        self._tpdo_slots[drive.channel][tpdo.cob_id] = (drive.index, unpack,
                                                        tpdo.codec.size)
        period_us = int(round(self.period_s * 1e6))
        value, index = interpolation_period(self.period_s)
        max_pm = int(self.scaling.torque_to_per_mille(self.rig.peak_torque_N_m))
        for what, obj, sub, v in [("0x1006 cycle period", od.CYCLE_PERIOD, None, period_us),
                                  ("0x60C2 interpolation period", od.INTERPOLATION_PERIOD, 1,
                                   value),
                                  ("0x60C2 interpolation index", od.INTERPOLATION_PERIOD, 2,
                                   index),
                                  ("0x6072 max torque", od.MAX_TORQUE, None, max_pm)]:
            var = sdo[obj] if sub is None else sdo[obj][sub]
            self._sdo(drive, what, lambda var=var, v=v: setattr(var, "raw", v))
        rated = self._sdo(drive, "0x6076 rated torque", lambda: sdo[od.MOTOR_RATED_TORQUE].raw)
        if rated != self.scaling.rated_torque_mN_m:
            raise RigLinkError(f"{name}: motor rated torque 0x6076 is {rated} mN m, the rig "
                               f"file's {self.scaling.rated_torque_mN_m} mN m "
                               "(drives.rated_torque_N_m): torques would be scaled wrong")
        if od.ENCODER_RESOLUTION in drive.node.object_dictionary:
            inc = self._sdo(drive, "0x608F encoder resolution",
                            lambda: (sdo[od.ENCODER_RESOLUTION][1].raw,
                                     sdo[od.ENCODER_RESOLUTION][2].raw))
            if inc[1] == 0 or inc[0] != self.scaling.counts_per_rev * inc[1]:
                raise RigLinkError(f"{name}: encoder resolution 0x608F is {inc[0]} counts per "
                                   f"{inc[1]} revolutions, the rig file's "
                                   f"{self.scaling.counts_per_rev} per revolution "
                                   "(drives.encoder_counts_per_rev)")
        self._sdo(drive, "0x6060 = 10",
                  lambda: setattr(sdo[od.MODES_OF_OPERATION], "raw", od.MODE_CST))
        shown = self._sdo(drive, "0x6061 modes of operation display",
                          lambda: sdo[od.MODES_OF_OPERATION_DISPLAY].raw)
        if shown != od.MODE_CST:
            raise RigLinkError(f"{name} refused cyclic synchronous torque: 0x6061 modes of "
                               f"operation display reads {shown} after 0x6060 = "
                               f"{od.MODE_CST}")

    def _map_pdo(self, drive, pdo, entries, cob_base):
        """Map PDO 1 of ``pdo`` (RPDO or TPDO) to ``entries``, synchronous, the others
        off; save it by SDO and read it back; return the layout read back."""
        def write():
            pdo.read()
            for number, pdo_map in pdo.map.items():
                if number != 1:
                    pdo_map.enabled = False
            first = pdo[1]
            first.clear()
            for index, sub, bits in entries:
                first.add_variable(index, sub, bits)
            first.cob_id = cob_base + drive.node_id
            first.trans_type = od.SYNCHRONOUS
            first.enabled = True
            pdo.save()
            pdo.read()
            return PdoLayout.from_pdo_map(pdo[1])
        kind = "RPDO1" if cob_base == od.RPDO1_BASE else "TPDO1"
        layout = self._sdo(drive, f"{kind} mapping", write)
        if layout.transmission_type != od.SYNCHRONOUS or layout.cob_id != cob_base + drive.node_id:
            raise RigLinkError(f"{self._name(drive)}: {kind} reads back COB-ID "
                               f"0x{layout.cob_id:03X}, transmission type "
                               f"{layout.transmission_type} (written: 0x"
                               f"{cob_base + drive.node_id:03X}, {od.SYNCHRONOUS})")
        return layout

    def _start_heartbeat(self):
        """The host's heartbeat on every channel (canopen's periodic task), state
        Operational (the NMT master's)."""
        self._stop_heartbeat()
        for network in self.networks:
            self._heartbeat_tasks.append(network.send_periodic(
                od.HEARTBEAT_BASE + self.host_node_id, [od.NMT_OPERATIONAL],
                self.bus_config.heartbeat_period_s))

    def _stop_heartbeat(self):
        for task in self._heartbeat_tasks:
            task.stop()
        self._heartbeat_tasks = []

    def _feedback_by_sdo(self):
        counts = np.zeros(NUM_AXES, dtype=np.int64)
        velocity = np.zeros(NUM_AXES, dtype=np.int64)
        for d in self.drives:
            counts[d.index] = self._sdo(d, "0x6064 position actual",
                                        lambda d=d: d.node.sdo[od.POSITION_ACTUAL].raw)
            velocity[d.index] = self._sdo(d, "0x606C velocity actual",
                                          lambda d=d: d.node.sdo[od.VELOCITY_ACTUAL].raw)
        return self._feedback(counts, velocity, np.zeros(NUM_AXES, dtype=np.int64),
                              RigState.DISABLED)

    def _feedback(self, counts, velocity, torque_pm, state=RigState.ENABLED):
        on = state == RigState.ENABLED
        return RigFeedback(
            counter=self._period % 256, position_counts=counts.copy(),
            velocity_rad_s=self.scaling.velocity_to_rad_s(velocity),
            # TPDO1 carries no torque actual: the torque commanded, as the drives got it
            applied_torque_N_m=self.scaling.per_mille_to_torque(torque_pm),
            drive_status=np.full(NUM_AXES, DRIVE_ENABLED if on else 0, dtype=np.int64),
            state=state, fault=FaultReason.NONE, fault_axis=0, commands_lost=0,
            checksum_errors=0, counter_errors=0, bad_frames=0)

    # ---- enabling -------------------------------------------------------------------
    def _statusword_states(self):
        return {d.index: ps.state_of_statusword(self._sdo(
            d, "0x6041 statusword", lambda d=d: d.node.sdo[od.STATUSWORD].raw))
            for d in self.drives}

    def enable(self, holding_torque, timeout_s=1.0, reset_faults=True):
        """NMT start, the holding torque (8,) N m as target, every drive to Operation
        enabled (a fault reset first where a drive is in Fault, if ``reset_faults``),
        then the cyclic path; return the first period's feedback.

        Raises RigLinkError (every drive disabled first) naming the drives that do not
        reach NMT Operational or Operation enabled within ``timeout_s``, or are in Fault
        with ``reset_faults`` False.
        """
        try:
            return self._enable(holding_torque, timeout_s, reset_faults)
        except RigLinkError:
            self.disable()
            raise

    def _enable(self, holding_torque, timeout_s, reset_faults):
        deadline = time.perf_counter() + timeout_s
        self._emcys = []
        for d in self.drives:
            d.nmt_state = None
            d.node.nmt.send_command(0x01)  # NMT start
        while any(d.nmt_state != od.NMT_OPERATIONAL for d in self.drives):
            if time.perf_counter() > deadline:
                late = [f"{self._name(d)}: " + ("no heartbeat" if d.nmt_state is None else
                                                 od.nmt_state_name(d.nmt_state))
                        for d in self.drives if d.nmt_state != od.NMT_OPERATIONAL]
                raise RigLinkError("drives not NMT Operational within "
                                   f"{timeout_s:g} s: " + "; ".join(late))
            time.sleep(0.001)
        torque_pm = self.scaling.torque_to_per_mille(holding_torque)
        for d in self.drives:
            self._sdo(d, "0x6071 target torque", lambda d=d: setattr(
                d.node.sdo[od.TARGET_TORQUE], "raw", int(torque_pm[d.index])))
        while True:
            states = self._statusword_states()
            if all(s == PowerState.OPERATION_ENABLED for s in states.values()):
                break
            if time.perf_counter() > deadline:
                raise RigLinkError(
                    f"drives not in Operation enabled within {timeout_s:g} s: " + "; ".join(
                        f"{self._name(self.drives[i])}: {s.name}" for i, s in states.items()
                        if s != PowerState.OPERATION_ENABLED) + self._emcy_text())
            waiting = True
            for i, state in states.items():
                d = self.drives[i]
                if state == PowerState.FAULT and not reset_faults:
                    raise RigLinkError(f"{self._name(d)} is in Fault (error code 0x603F = "
                                       f"0x{d.node.sdo[od.ERROR_CODE].raw:04X}): it refuses "
                                       "enable until a fault reset" + self._emcy_text())
                word = ps.controlword_toward_enabled(state)
                if word is None:
                    continue
                waiting = False
                if word & ps.FAULT_RESET_BIT:  # a rising edge of bit 7
                    self._write_controlword(d, _DISABLE)
                self._write_controlword(d, word)
            if waiting:
                time.sleep(0.001)
        self._emcys = []  # those of the faults just reset
        self._alarm = False
        self._go_cyclic()
        # (paced too: the first answer may take longer than a quarter period)
        fb = self._exchange(torque_pm, _ENABLE, wait_s=max(
            self.bus_config.lockstep_timeout_s, deadline - time.perf_counter()))
        if fb is None:
            raise RigLinkError("no TPDO from " + self._missing_text()
                               + " in the first period after enabling")
        self._check_alarms(0.0)
        self.enabled = True
        self._missing_streak = 0
        self._last_fresh_wall = self._wall_start = time.perf_counter()
        self._last_period_wall = None
        return fb

    def _write_controlword(self, drive, word):
        self._sdo(drive, f"0x6040 controlword 0x{word:04X}", lambda: setattr(
            drive.node.sdo[od.CONTROLWORD], "raw", word))

    def _emcy_text(self):
        if not self._emcys:
            return ""
        return " (EMCY: " + "; ".join(f"{self._name(d)} 0x{e.code:04X}"
                                      for d, e in self._emcys) + ")"

    def _go_cyclic(self):
        """Stop canopen's notifier threads: the loop reads the buses itself."""
        for network in self.networks:
            if network.notifier is not None:
                network.notifier.stop(timeout=1.0)
                network.notifier = None
        self._want = [np.array([i for i, _, _ in slots.values()])
                      for slots in self._tpdo_slots]
        self._cyclic = True

    def _go_library(self):
        """Hand the buses back to canopen's notifier threads (SDO after the loop)."""
        if not self._cyclic:
            return
        self._cyclic = False
        for network in self.networks:
            network.notifier = can.Notifier(network.bus, network.listeners, NOTIFIER_CYCLE_S)

    # ---- the cyclic path ------------------------------------------------------------
    def _send(self, c, msg):
        self._buses[c].send(msg)
        self.stats.frames_sent += 1

    def _send_period(self, torque_pm, controlword, send_sync):
        torque = torque_pm.tolist()
        if not self.rpdos_before_sync and send_sync:
            for c in range(len(self._buses)):
                self._send(c, _SYNC)
        for d in self.drives:  # (python-can's interfaces copy the data as they send)
            msg = d.rpdo_message
            msg.data = bytearray(d.pack_rpdo(controlword, torque[d.index]))
            self._send(d.channel, msg)
        if self.rpdos_before_sync and send_sync:
            for c in range(len(self._buses)):
                self._send(c, _SYNC)

    def _take(self, c, msg, fresh, count=True):
        """One frame read on channel ``c``: a TPDO into the period's arrays (``fresh``:
        this period's, else late), anything else to canopen (heartbeats, EMCY);
        ``count``: in the statistics."""
        self.stats.frames_received += count
        slot = self._tpdo_slots[c].get(msg.arbitration_id)
        if slot is None:
            if not msg.is_error_frame and not msg.is_remote_frame:
                self.networks[c].notify(msg.arbitration_id, msg.data, msg.timestamp)
            return
        i, unpack, size = slot
        if len(msg.data) != size:
            self.stats.bad_frames += count
            return
        if not fresh or self._fresh[i]:
            self.stats.feedback_late += count  # answered an earlier SYNC
            return
        self._counts[i], self._velocity[i] = unpack(msg.data)
        self._fresh[i] = True

    def _drain(self, count=True):
        """Take what is queued (late TPDOs of earlier periods, heartbeats, EMCY)."""
        for c, bus in enumerate(self._buses):
            while (msg := bus.recv(0.0)) is not None:
                self._take(c, msg, fresh=False, count=count)

    def _exchange(self, torque_pm, controlword, send_sync=True, wait_s=None):
        """One period: RPDOs and SYNC on every channel, then the TPDOs that answer it.

        Returns the RigFeedback when every drive's TPDO came (within ``wait_s``; by
        default lock-step: ``lockstep_timeout_s``, paced: a quarter period), else None.
        """
        self._drain()
        self._fresh[:] = False
        sent_at = time.perf_counter()
        self._send_period(torque_pm, controlword, send_sync)
        if send_sync:
            self._period += 1
        if wait_s is None:
            wait_s = (self.bus_config.lockstep_timeout_s if self.mode == LOCKSTEP
                      else PACED_FEEDBACK_WAIT * self.period_s)
        deadline = sent_at + wait_s
        for c, bus in enumerate(self._buses):
            want = self._want[c]
            while not self._fresh[want].all() and not self._alarm:
                msg = bus.recv(max(0.0, deadline - time.perf_counter()))
                if msg is None:
                    break
                self._take(c, msg, fresh=True)
        if not self._fresh.all():
            return None
        self.stats.round_trip.add(time.perf_counter() - sent_at)
        self.stats.feedback_received += 1
        fb = self._feedback(self._counts, self._velocity, torque_pm)
        self.last_feedback = self.last_rig_status = fb
        return fb

    def _missing_text(self):
        return ", ".join(self._name(d) for d in self.drives if not self._fresh[d.index])

    def _check_alarms(self, t):
        """RigLinkError (every drive disabled first) on an EMCY, a node out of NMT
        Operational, or a heartbeat older than the consumer's timeout."""
        why = None
        if self._emcys:
            d, e = self._emcys[0]
            why = (f"EMCY from {self._name(d)}: code 0x{e.code:04X} "
                   f"({od.emcy_description(e.code)}), error register 0x{e.register:02X}")
        else:
            now = time.perf_counter()
            for d in self.drives:
                if d.nmt_state is not None and d.nmt_state != od.NMT_OPERATIONAL:
                    why = (f"{self._name(d)} left NMT Operational (heartbeat: "
                           f"{od.nmt_state_name(d.nmt_state)})")
                    break
                if d.last_heartbeat is None or now - d.last_heartbeat > self.heartbeat_timeout_s:
                    since = "ever" if d.last_heartbeat is None else \
                        f"{now - d.last_heartbeat:.3f} s"
                    why = (f"no heartbeat from {self._name(d)} for {since} (consumer "
                           f"timeout {self.heartbeat_timeout_s:g} s)")
                    break
        if why is None:
            return
        self.disable()
        raise RigLinkError(f"{why} at t = {t:.3f} s; drives disabled ({self.disabled_text()})")

    # ---- the run ----------------------------------------------------------------------
    def start_clock(self):
        """Run time 0 is now (call when the Simulator starts pacing to real time)."""
        self._wall_start = time.perf_counter()
        self._last_period_wall = None

    @contextlib.contextmanager
    def offline(self):
        """Within this block :meth:`step` sends nothing, counts nothing and returns the
        last feedback again (the harness warms its Diagram up on a scratch context)."""
        self._offline = True
        try:
            yield self
        finally:
            self._offline = False

    def _due(self, name, at_s, t):
        if at_s is None or t < at_s or name in self._events_done:
            return False
        self._events_done.add(name)
        return True

    def step(self, t, torque):
        """One control period at run time ``t`` (s): send ``torque`` (8,) N m, get feedback.

        Returns the fresh RigFeedback, or None when a drive's TPDO of this period is
        missing (the caller predicts the period).  Raises RigLinkError, after disabling
        every drive, on an EMCY, a node leaving NMT Operational, a heartbeat timeout, or
        TPDOs missing for the bus file's feedback watchdog (lock-step: that many periods,
        rounded up; paced: that long in wall time).
        """
        if self._offline:
            return self.last_feedback
        now = time.perf_counter()
        self.stats.start_period(now, self._last_period_wall, self._wall_start, t,
                                self.period_s, self.mode == PACED)
        self._last_period_wall = now
        self.last_torque = np.asarray(torque, float)
        plan = self.fault_plan
        if self._due("heartbeat", plan.stop_heartbeat_at_s, t):
            self._stop_heartbeat()
        if self._due("nmt-stop", plan.nmt_stop_at_s, t):
            drive = next(d for d in self.drives if d.node_id == plan.nmt_stop_node)
            drive.node.nmt.send_command(0x02)  # NMT stop remote node
        send_sync = plan.stop_sync_at_s is None or t < plan.stop_sync_at_s
        fb = self._exchange(self.scaling.torque_to_per_mille(torque), _ENABLE, send_sync)
        self._check_alarms(t)
        if fb is not None:
            self._missing_streak = 0
            self._last_fresh_wall = time.perf_counter()
            return fb
        self._missing_streak += 1
        self.stats.periods_without_feedback += 1
        self.stats.feedback_lost += 1
        watchdog = self.bus_config.feedback_timeout
        silent_s = time.perf_counter() - self._last_fresh_wall
        if (self._missing_streak >= watchdog.periods_at(self.period_s)
                if self.mode == LOCKSTEP else silent_s > watchdog.seconds_at(self.period_s)):
            missing = self._missing_text()
            self.disable()
            raise RigLinkError(
                f"no TPDO from {missing} for {self._missing_streak} control periods "
                f"({silent_s * 1e3:.1f} ms) at t = {t:.3f} s (limit "
                f"{watchdog.describe(self.period_s, self.mode == LOCKSTEP)}): link or "
                f"drive lost; drives disabled ({self.disabled_text()})")
        return None

    # ---- stopping ---------------------------------------------------------------------
    def disable(self):
        """Disable every drive, best effort, never raises: controlword 0 (disable
        voltage) with zero torque in the RPDOs and a SYNC that actuates it, NMT
        Pre-operational, then by SDO controlword 0 to every drive (one that missed the
        PDOs too) and its statusword read back into :attr:`final_states` (drive index ->
        PowerState, or None where no answer came)."""
        zero = np.zeros(NUM_AXES, dtype=np.int64)
        if self._cyclic:
            for _ in range(2):  # twice: with SYNC first the second SYNC actuates the first
                try:
                    self._send_period(zero, _DISABLE, True)
                except can.CanError:
                    pass
            end = time.perf_counter() + DISABLE_WAIT_S
            while time.perf_counter() < end:
                try:
                    self._drain(count=False)  # the answers to the disabling periods
                except can.CanError:
                    break
                time.sleep(0.002)
            self._go_library()
        for network in self.networks:
            with contextlib.suppress(can.CanError):
                network.nmt.send_command(0x80)  # all nodes: enter Pre-operational
        self.final_states = {}
        for d in self.drives:
            try:
                d.node.sdo[od.CONTROLWORD].raw = _DISABLE
                self.final_states[d.index] = ps.state_of_statusword(
                    d.node.sdo[od.STATUSWORD].raw)
            except (canopen.SdoAbortedError, canopen.SdoCommunicationError, can.CanError,
                    ValueError):
                self.final_states[d.index] = None
        self.enabled = False
        return self.final_states

    def disabled_text(self):
        """What :meth:`disable` found: "all 8 disabled" or the drives that are not."""
        bad = [f"{self._name(self.drives[i])}: " + ("no answer" if s is None else s.name)
               for i, s in self.final_states.items()
               if s is None or s in (PowerState.OPERATION_ENABLED, PowerState.QUICK_STOP_ACTIVE)]
        if not self.final_states:
            return "not checked"
        return "; ".join(bad) if bad else (
            f"all {len(self.final_states)} disabled: "
            + ", ".join(sorted({s.name for s in self.final_states.values()})))

    def close(self):
        """Stop the host's heartbeat and canopen's notifiers (the buses stay open)."""
        self._stop_heartbeat()
        for network in self.networks:
            if network.notifier is not None:
                network.notifier.stop(timeout=1.0)
                network.notifier = None
        self._cyclic = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
