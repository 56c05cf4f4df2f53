"""Emulated CiA 402 drives: one ``canopen.LocalNode`` per drive around one mechanism.

The library gives each drive its SDO server (the object dictionary of the EDS), its
NMT slave with the heartbeat producer (0x1017) and EMCY sending.  This module writes
the rest, what a CiA 402 drive in cyclic synchronous torque mode does:

- the power state machine (:mod:`power_state`): a controlword, written by SDO or
  received in the RPDO, drives the statusword 0x6041; 0x6060 is taken when the mode is
  supported, and 0x6061 shows the mode in force;
- PDOs only in NMT Operational; the PDO layouts are read from the drive's own object
  dictionary (what the host configured by SDO) when it enters Operational;
- synchronous RPDOs: the received data is copied into the object dictionary at once
  and actuated at the next SYNC (CiA 301, transmission type 0-240);
- on each SYNC the drive latches its targets and sends its TPDO with the mechanism's
  state (position actual 0x6064 in counts, velocity actual 0x606C in counts/s);
- torque only in Operation enabled, saturated at 0x6072; a quick stop or a fault
  reaction turns it off;
- watchdogs in Operation enabled: SYNC lost (fault, EMCY 0x8700), the host's heartbeat
  lost (0x1016, the abort-connection reaction 0x6007, EMCY 0x8130), over-speed (fault,
  EMCY 0x8400); NMT leaving Operational also triggers the abort-connection reaction.

The mechanism is any object with ``step(torques_N_m) -> (counts, speeds)``, one control
period per call (torques (8,) N m; counts (8,) int, speeds (8,) rad/s).  It is stepped
only while at least one drive applies torque; a drive that applies none contributes
zero torque, and with every drive off the mechanism is held (brakes on), as the IMAC
emulator holds it.  Modes:

``lockstep``
    the mechanism advances one period when every channel has had its SYNC: the TPDOs
    answering those SYNCs carry the state at the end of that period.  SYNC lost means
    none for ``bus.lockstep_command_timeout_s`` of wall time.
``paced``
    the drives' cycle is synchronised to the SYNC, as a CST drive's is (0x1006,
    0x60C2), and the mechanism runs on wall time: when every channel has had the
    SYNC of a round, the mechanism advances the periods of wall time since the last
    round (one when the host keeps time; none when it is early), the missed ones with
    the targets held, the last with the targets just latched, and the TPDOs carry the
    state at that period's end (the IMAC emulator's paced convention: the state at a
    period's end is published as the period starts).  SYNC lost means none for the bus
    file's command watchdog (wall time).

Every channel's frames are read by python-can's ``Notifier`` into canopen's listeners.
Where the buses have file descriptors (SocketCAN) all channels are read by one thread,
an asyncio event loop watching every bus (``Notifier(..., loop=...)``): a thread per
channel hands the GIL back and forth for every frame, some 20 a period, which on a
one-CPU guest costs more than the frames themselves.  Buses without one (python-can's
``virtual``) get a reader thread each, as canopen's own ``Network.connect`` gives them.
One lock guards the drives and the mechanism.
"""

import asyncio
import functools
import sys
import threading
import time

import can
import canopen
import numpy as np

from wdpr_hil.can.cia402 import objects as od
from wdpr_hil.can.cia402 import power_state as ps
from wdpr_hil.can.cia402.pdo_layout import PdoLayout
from wdpr_hil.can.cia402.scaling import Cia402Scaling
from wdpr_hil.can.host_link import LOCKSTEP, MODES, PACED

PowerState = ps.PowerState

# Wall time between two watchdog looks in lock-step, s (paced: every period).
LOCKSTEP_WATCH_INTERVAL_S = 0.01
# How often canopen's notifier threads look whether they should stop, s.
NOTIFIER_CYCLE_S = 0.01


class EmulatedDrive:
    """One CiA 402 drive: a LocalNode, its power state and its latched targets.

    Methods that change state are called with the owner's lock held.
    """

    def __init__(self, owner, index, node_id, channel, eds_path, supported_modes):
        self.owner = owner
        self.index = index            # drive 0..7
        self.node_id = node_id
        self.channel = channel        # channel index
        self.node = canopen.LocalNode(node_id, eds_path)
        self.supported_modes = tuple(supported_modes)
        self.state = PowerState.SWITCH_ON_DISABLED  # after transitions 0 and 1 at power-up
        self.controlword = 0
        self.mode = 0
        self.operational = False
        self.pending_controlword = None  # from the RPDO, actuated at the next SYNC
        self.pending_torque_pm = 0
        self.target_torque_pm = 0        # in force since the last SYNC
        self.counts = 0
        self.velocity = 0                # counts/s
        self.torque_actual_pm = 0
        self.error_register = 0
        self.error_code = 0
        self.host_heartbeat_limit_s = None  # from 0x1016
        self.last_host_heartbeat = None
        self.enabled_at = None           # wall time of entering Operation enabled
        self.rpdo = None                 # (cob_id, offsets, layout) in Operational
        self.tpdo = None                 # (cob_id, getters, layout)
        self._watched_producer = None
        scaling = owner.scaling
        self.node.data_store[od.MOTOR_RATED_TORQUE] = {0: _u32(scaling.rated_torque_mN_m)}
        self.node.data_store[od.ENCODER_RESOLUTION] = {1: _u32(scaling.counts_per_rev),
                                                       2: _u32(1)}
        self.node.add_read_callback(self._read)
        self.node.add_write_callback(self._write)
        # parameters the cyclic path reads, kept here as they are written (the EDS's
        # defaults first)
        self.max_torque_pm = self.value(_MAX_TORQUE)
        self.quick_stop_option = self.value(_QUICK_STOP_OPTION)
        self.abort_option = self.value(_ABORT_OPTION)

    # ---- object dictionary --------------------------------------------------------
    def _live_values(self):
        return {od.STATUSWORD: ps.statusword(self.state),
                od.MODES_OF_OPERATION_DISPLAY: self.mode,
                od.POSITION_ACTUAL: self.counts, od.VELOCITY_ACTUAL: self.velocity,
                od.TORQUE_ACTUAL: self.torque_actual_pm,
                od.ERROR_REGISTER: self.error_register, od.ERROR_CODE: self.error_code}

    # (canopen calls these with keywords: ``od`` is the ODVariable there, not the module)
    def _read(self, index, subindex, od):
        if index in _LIVE:
            with self.owner.lock:
                return self._live_values()[index]
        return None

    def _write(self, index, subindex, od, data):
        value = od.decode_raw(data)
        with self.owner.lock:
            if index == _CONTROLWORD:
                self.apply_controlword(value)
            elif index == _TARGET_TORQUE:
                self.pending_torque_pm = self.target_torque_pm = value
            elif index == _MODES:
                if value in self.supported_modes:
                    self.mode = value
                else:
                    self.owner.event(self, f"mode {value} not supported; "
                                           f"mode display stays {self.mode}")
            elif index == _CONSUMER_HEARTBEAT and subindex == 1:
                self._watch_host_heartbeat(value)
            elif index == _CYCLE_PERIOD and value != self.owner.period_us:
                # the mechanism runs at one period: a host at another is refused
                self.owner.event(self, f"0x1006 cycle period {value} us refused: the drives "
                                       f"run at {self.owner.period_us} us")
                raise canopen.SdoAbortedError(_ABORT_VALUE_RANGE)
            elif index == _MAX_TORQUE:
                self.max_torque_pm = value
            elif index == _QUICK_STOP_OPTION:
                self.quick_stop_option = value
            elif index == _ABORT_OPTION:
                self.abort_option = value
        self.owner.flush_emcy()

    def value(self, index, subindex=0):
        """An object's value as the SDO server would answer (callbacks, store, EDS)."""
        return self.node.sdo[index].raw if subindex == 0 and isinstance(
            self.node.object_dictionary[index], canopen.objectdictionary.ODVariable) \
            else self.node.sdo[index][subindex].raw

    # ---- power state machine ------------------------------------------------------
    def apply_controlword(self, word):
        """Obey one controlword (a CiA 402 command; fault reset on bit 7's rising edge)."""
        command = ps.command_of(word, self.controlword)
        self.controlword = word
        before = self.state
        self.state = ps.next_state(self.state, command, self.quick_stop_option)
        if self.state != before:
            if self.state == PowerState.OPERATION_ENABLED:
                self.enabled_at = time.perf_counter()
            if before == PowerState.FAULT:
                self.error_register, self.error_code = 0, 0
                self.owner.queue_emcy(self, 0, 0)  # error reset
            self.owner.event(self, f"{before.name} -> {self.state.name} ({command.value})")

    def trip(self, code, register_bits, why):
        """A fault: Fault reaction active (torque off), EMCY ``code``."""
        if self.state in (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE):
            return
        self.state = ps.fault(self.state)
        self.error_register |= od.ERROR_GENERIC | register_bits
        self.error_code = code
        self.owner.queue_emcy(self, code, self.error_register)
        self.owner.event(self, f"FAULT 0x{code:04X}: {why}; torque off")

    def abort_connection(self, why, code=None, register_bits=0):
        """The reaction of 0x6007 to a lost connection, in Operation enabled only."""
        if self.state != PowerState.OPERATION_ENABLED:
            return
        option = self.abort_option
        if option == od.ABORT_FAULT:
            self.trip(code or od.EMCY_HEARTBEAT, register_bits or od.ERROR_COMMUNICATION, why)
            return
        if option in (od.ABORT_DISABLE_VOLTAGE, od.ABORT_QUICK_STOP):
            self.state = (PowerState.SWITCH_ON_DISABLED if option == od.ABORT_DISABLE_VOLTAGE
                          else PowerState.QUICK_STOP_ACTIVE)
            if code is not None:
                self.error_register |= register_bits
                self.error_code = code
                self.owner.queue_emcy(self, code, self.error_register)
            self.owner.event(self, f"{why}: {self.state.name}, torque off")

    def finish_reactions(self):
        """What ends by itself within a period: the fault reaction and the quick stop
        (torque mode: the torque is off at once)."""
        if self.state == PowerState.FAULT_REACTION_ACTIVE:
            self.state = ps.fault_reaction_done(self.state)
        elif self.state == PowerState.QUICK_STOP_ACTIVE:
            self.state = ps.quick_stop_done(self.state, self.quick_stop_option)

    def applied_torque_pm(self):
        """Torque in force, per mille: the latched target saturated at 0x6072 in
        Operation enabled, else 0."""
        if not ps.applies_torque(self.state):
            return 0
        limit = self.max_torque_pm
        return max(-limit, min(limit, self.target_torque_pm))

    # ---- PDOs -----------------------------------------------------------------------
    def _pdo_layout(self, communication, mapping):
        cob_id = self.value(communication, 1)
        if cob_id & (1 << 31):
            return None
        count = self.value(mapping, 0)
        entries = []
        for sub in range(1, count + 1):
            raw = self.value(mapping, sub)
            entries.append((raw >> 16, (raw >> 8) & 0xFF, raw & 0xFF))
        return PdoLayout.from_mapping(cob_id & 0x7FF, self.value(communication, 2),
                                      entries, self.node.object_dictionary)

    def enter_operational(self):
        """Read the PDO layouts from the object dictionary (what the host configured)."""
        self.operational = True
        self.rpdo = self.tpdo = None
        try:
            rpdo = self._pdo_layout(od.RPDO1_COMMUNICATION, od.RPDO1_MAPPING)
            tpdo = self._pdo_layout(od.TPDO1_COMMUNICATION, od.TPDO1_MAPPING)
        except ValueError as err:
            self.owner.event(self, f"PDO mapping refused: {err}")
            return
        if rpdo is not None:
            offsets, at = [], 0
            for (index, sub, bits) in rpdo.entries:
                offsets.append((index, sub, at, at + bits // 8))
                at += bits // 8
            self.rpdo = (rpdo.cob_id, offsets, rpdo)
        if tpdo is not None:
            getters = [_TPDO_GETTERS.get(index) for index, _, _ in tpdo.entries]
            if None in getters:
                self.owner.event(self, f"TPDO maps {tpdo.entries}: only "
                                       f"{sorted(hex(i) for i in _TPDO_GETTERS)} can be sent")
            else:
                self.tpdo = (tpdo.cob_id, getters, tpdo)

    def on_rpdo(self, data):
        """Copy the RPDO's objects into the object dictionary; the controlword and the
        target torque wait for the next SYNC."""
        if not self.operational or self.rpdo is None:
            return
        _, offsets, layout = self.rpdo
        if len(data) != layout.codec.size:
            return
        store = self.node.data_store
        for index, sub, start, end in offsets:
            chunk = bytes(data[start:end])
            store.setdefault(index, {})[sub] = chunk
            if index == _CONTROLWORD:
                self.pending_controlword = int.from_bytes(chunk, "little")
            elif index == _TARGET_TORQUE:
                self.pending_torque_pm = int.from_bytes(chunk, "little", signed=True)

    def latch(self):
        """At SYNC: end the last period's reactions, then actuate the RPDO data received
        since the last SYNC."""
        self.finish_reactions()
        if self.pending_controlword is not None:
            word, self.pending_controlword = self.pending_controlword, None
            self.apply_controlword(word)
        self.target_torque_pm = self.pending_torque_pm

    def tpdo_frame(self):
        """The TPDO with the values of now, or None (not Operational, not configured)."""
        if not self.operational or self.tpdo is None:
            return None
        cob_id, getters, layout = self.tpdo
        return can.Message(arbitration_id=cob_id, is_extended_id=False,
                           data=layout.codec.pack(*[g(self) for g in getters]))

    # ---- watchdogs ------------------------------------------------------------------
    def _watch_host_heartbeat(self, value):
        producer, time_ms = (value >> 16) & 0x7F, value & 0xFFFF
        self.host_heartbeat_limit_s = time_ms / 1000.0 if producer and time_ms else None
        self.last_host_heartbeat = None  # monitoring starts at the first heartbeat
        if self.host_heartbeat_limit_s is not None and producer != self._watched_producer:
            self._watched_producer = producer
            self.owner.watch_heartbeat(self, producer)

    def on_host_heartbeat(self):
        self.last_host_heartbeat = time.perf_counter()

    def watch(self, now, last_sync, sync_limit_s, max_speed_rad_s, speed_rad_s):
        """The watchdogs of Operation enabled at wall time ``now``.

        The SYNC watchdog allows ``sync_limit_s`` between two SYNCs; before the first
        SYNC since Operation enabled it allows the host's heartbeat consumer time too
        (the host enables the drives by SDO and reads their statuswords back before its
        first cyclic period, which a few SDO round trips can make longer than a few
        periods; a host that is gone meanwhile is the heartbeat consumer's).
        """
        if self.state != PowerState.OPERATION_ENABLED:
            return
        since = max(last_sync or -np.inf, self.enabled_at or -np.inf)
        limit = sync_limit_s
        if last_sync is None or (self.enabled_at is not None and last_sync < self.enabled_at):
            limit = max(limit, self.host_heartbeat_limit_s or 0.0)
        if now - since > limit:
            self.trip(od.EMCY_SYNC, od.ERROR_COMMUNICATION,
                      f"no SYNC for {now - since:.3f} s (limit {limit:g} s)")
        elif (self.host_heartbeat_limit_s is not None and self.last_host_heartbeat is not None
              and now - self.last_host_heartbeat > self.host_heartbeat_limit_s):
            self.abort_connection(
                f"no host heartbeat for {now - self.last_host_heartbeat:.3f} s (limit "
                f"{self.host_heartbeat_limit_s:g} s)", od.EMCY_HEARTBEAT, od.ERROR_COMMUNICATION)
        elif abs(speed_rad_s) > max_speed_rad_s:
            self.trip(od.EMCY_VELOCITY, od.ERROR_PROFILE,
                      f"speed {abs(speed_rad_s):.1f} rad/s > {max_speed_rad_s:g} rad/s")


_CONTROLWORD = od.CONTROLWORD
_TARGET_TORQUE = od.TARGET_TORQUE
_MODES = od.MODES_OF_OPERATION
_CONSUMER_HEARTBEAT = od.CONSUMER_HEARTBEAT
_MAX_TORQUE = od.MAX_TORQUE
_CYCLE_PERIOD = od.CYCLE_PERIOD
_ABORT_VALUE_RANGE = 0x06090030  # SDO abort: value range of parameter exceeded (CiA 301)
_SDO_TX_BASE = 0x580             # COB-ID base of a node's SDO responses (CiA 301)
_QUICK_STOP_OPTION = od.QUICK_STOP_OPTION
_ABORT_OPTION = od.ABORT_CONNECTION_OPTION
_LIVE = (od.STATUSWORD, od.MODES_OF_OPERATION_DISPLAY, od.POSITION_ACTUAL, od.VELOCITY_ACTUAL,
         od.TORQUE_ACTUAL, od.ERROR_REGISTER, od.ERROR_CODE)
# what a TPDO may carry: index -> value of the drive now
_TPDO_GETTERS = {
    od.POSITION_ACTUAL: lambda d: _wrap_i32(d.counts),
    od.VELOCITY_ACTUAL: lambda d: d.velocity,
    od.STATUSWORD: lambda d: ps.statusword(d.state),
    od.TORQUE_ACTUAL: lambda d: d.torque_actual_pm,
    od.MODES_OF_OPERATION_DISPLAY: lambda d: d.mode,
    od.ERROR_REGISTER: lambda d: d.error_register,
}


class _FrameClock(can.Listener):
    """Notes the wall time of every frame a channel receives from another node than the
    drives (the emulator's idle exit and end of session).

    The drives' own frames may come back: on SocketCAN the heartbeats leave through the
    kernel's broadcast manager (python-can's cyclic sending), a socket of its own whose
    frames the bus's socket receives like any other node's.
    """

    def __init__(self, drives, node_ids):
        self._drives = drives
        self._own = {base + n for n in node_ids
                     for base in (od.HEARTBEAT_BASE, od.TPDO1_BASE, od.EMCY_BASE, _SDO_TX_BASE)}

    def on_message_received(self, msg):
        if msg.arbitration_id not in self._own:
            self._drives.last_frame_wall = time.perf_counter()


def _u32(value):
    return int(value).to_bytes(4, "little")


def _wrap_i32(value):
    """INT32 two's-complement wrap of an encoder count (a multi-turn counter rolls over)."""
    return (int(value) + 2 ** 31) % 2 ** 32 - 2 ** 31


class EmulatedDrives:
    """The 8 drives of a CiA 402 bus, on one python-can bus per channel.

    Parameters
    ----------
    buses : sequence of can.BusABC
        One open bus per channel of ``bus_config`` (not closed here).
    bus_config : Bus
        The bus file (channels with their node ids, ``node_id(i)``,
        ``drive_channel(i)``, timeouts, ``eds_path``).
    rig : Rig
        Encoder counts, rated torque, period, top speed.
    mechanism : object with ``step(torques_N_m) -> (counts, speeds)``
    mode : "lockstep" or "paced"
    stream : text stream for event lines (None: silent); every event is also kept in
        :attr:`events`.
    supported_modes : modes of operation the drives accept (0x6060); default CST only.
    on_period : callable, optional
        ``on_period(drives, applied_torque_N_m, stepped)`` after each period of the
        mechanism, with the lock held (the emulator's log): the torques (8,) N m in force
        over it, and whether the mechanism moved (False: every drive off, brakes on).
    """

    def __init__(self, buses, bus_config, rig, mechanism, mode=LOCKSTEP, stream=sys.stderr,
                 supported_modes=(od.MODE_CST,), on_period=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if len(buses) != len(bus_config.channels):
            raise ValueError(f"{len(buses)} buses for {len(bus_config.channels)} channels")
        self.mode = mode
        self.bus_config = bus_config
        self.rig = rig
        self.mechanism = mechanism
        self.scaling = Cia402Scaling.for_rig(rig)
        self.period_us = int(round(rig.period_s * 1e6))  # the only 0x1006 accepted
        # each drive's over-speed limit, rad/s (the rig file's; a fault injection may
        # lower one)
        self.max_speed_rad_s = np.full(8, float(rig.max_speed_rad_s))
        self.lock = threading.RLock()
        self.events = []
        self._on_period = on_period
        # wall time (perf_counter) of the last frame received on any channel
        self.last_frame_wall = time.perf_counter()
        self._stream = stream
        self._emcy_queue = []
        self.networks = []
        self.drives = []
        for c, bus in enumerate(buses):
            network = canopen.Network(bus)
            network.NOTIFIER_CYCLE = NOTIFIER_CYCLE_S
            network.listeners.append(_FrameClock(self, bus_config.channels[c].node_ids))
            self.networks.append(network)
            network.subscribe(od.SYNC_COB_ID, functools.partial(self._on_sync, c))
        for i in range(8):
            c = bus_config.drive_channel(i)
            drive = EmulatedDrive(self, i, bus_config.node_id(i), c, bus_config.eds_path,
                                  supported_modes)
            network = self.networks[c]
            network.add_node(drive.node)
            network.subscribe(od.NMT_COB_ID, functools.partial(self._on_nmt, drive))
            network.subscribe(od.RPDO1_BASE + drive.node_id,
                              functools.partial(self._on_rpdo, drive))
            self.drives.append(drive)
        self._channel_drives = [[d for d in self.drives if d.channel == c]
                                for c in range(len(buses))]
        self.period_index = 0
        self._syncs = [0] * len(buses)
        self._answered = set()  # paced: the channels whose SYNC of this round came
        self._paced_origin = None  # paced: wall time of period 0 of the mechanism
        self._last_sync = [None] * len(buses)
        self.speeds = np.zeros(8)
        self.overruns = 0
        self._stop = threading.Event()
        self._clock = None
        self._loop = None    # the event loop reading every channel (SocketCAN), or None
        self._reader = None  # its thread
        if mode == PACED:
            self.sync_limit_s = bus_config.command_timeout.seconds_at(rig.period_s)
        else:
            self.sync_limit_s = bus_config.lockstep_command_timeout_s

    # ---- life -----------------------------------------------------------------------
    def start(self):
        """Start reading the buses, boot every drive (boot-up message, Pre-operational)
        and start the clock thread.  What the buses queued before (a host polling while
        the emulator started) is dropped, as a drive not yet powered never sees it."""
        for bus in (network.bus for network in self.networks):
            while bus.recv(0.0) is not None:
                pass
        self._start_readers()
        for drive in self.drives:
            drive.node.nmt.send_command(0x81)  # reset: the boot-up message
            drive.node.nmt.send_command(0x80)  # to Pre-operational (heartbeat from 0x1017)
        self._clock = threading.Thread(target=self._run_clock, name="cia402-drives-clock",
                                       daemon=True)
        self._clock.start()
        return self

    def close(self):
        """Stop the clock, the heartbeats and the bus readers (the buses stay open)."""
        self._stop.set()
        if self._clock is not None:
            self._clock.join(timeout=2.0)
        for drive in self.drives:
            drive.node.nmt.stop_heartbeat()
        self._stop_readers()

    def _start_readers(self):
        """One python-can Notifier per channel into that network's listeners (canopen's
        dispatch and the frame clock), all on one event loop thread where every bus has
        a file descriptor."""
        try:
            for network in self.networks:
                network.bus.fileno()
            self._loop = asyncio.new_event_loop()
        except NotImplementedError:
            self._loop = None
        for network in self.networks:
            network.notifier = can.Notifier(network.bus, network.listeners,
                                            NOTIFIER_CYCLE_S, loop=self._loop)
        if self._loop is not None:
            self._reader = threading.Thread(target=self._loop.run_forever,
                                            name="cia402-drives-reader", daemon=True)
            self._reader.start()

    def _stop_readers(self):
        """Stop the Notifiers, then the loop: in the loop's thread (asyncio's readers
        are not thread safe) while it runs."""
        def stop_all():
            for network in self.networks:
                if network.notifier is not None:
                    network.notifier.stop(timeout=2.0)
                    network.notifier = None
        loop, reader = self._loop, self._reader
        self._loop = self._reader = None
        if loop is None or not reader.is_alive():
            stop_all()
        else:
            def stop_in_loop():
                stop_all()
                loop.stop()
            loop.call_soon_threadsafe(stop_in_loop)
            reader.join(timeout=2.0)
        if loop is not None and not loop.is_running():
            loop.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # ---- events -----------------------------------------------------------------------
    def event(self, drive, text):
        """Keep (and print) one event line of ``drive``."""
        line = (f"node {drive.node_id} (drive {drive.index + 1}, channel "
                f"{self.bus_config.channels[drive.channel].name}), period "
                f"{self.period_index}: {text}")
        self.events.append(line)
        if self._stream is not None:
            print(f"emulated drives: {line}", file=self._stream, flush=True)

    def queue_emcy(self, drive, code, register):
        """Send an EMCY once the lock is released (never from a stopped node)."""
        self._emcy_queue.append((drive, code, register))

    def flush_emcy(self):
        while self._emcy_queue:
            drive, code, register = self._emcy_queue.pop(0)
            if drive.node.nmt.state == "STOPPED":
                continue
            try:
                drive.node.emcy.send(code, register)
            except can.CanError as err:
                self.event(drive, f"EMCY 0x{code:04X} not sent: {err}")

    def watch_heartbeat(self, drive, producer):
        """Subscribe ``drive`` to the heartbeat of node ``producer`` (its 0x1016)."""
        self.networks[drive.channel].subscribe(
            od.HEARTBEAT_BASE + producer, lambda *_: drive.on_host_heartbeat())

    def trip(self, drive_index, code, why):
        """Fault drive ``drive_index`` (0..7) now, as a failure would (tests, demos)."""
        with self.lock:
            self.drives[drive_index].trip(code, od.ERROR_PROFILE, why)
        self.flush_emcy()

    def states(self):
        """(8,) PowerState of the drives, drive order."""
        with self.lock:
            return [d.state for d in self.drives]

    # ---- frames (notifier threads) ----------------------------------------------------
    def _on_nmt(self, drive, can_id, data, timestamp):
        now_operational = drive.node.nmt.state == "OPERATIONAL"
        with self.lock:
            if now_operational and not drive.operational:
                drive.enter_operational()
            elif drive.operational and not now_operational:
                drive.operational = False
                drive.abort_connection(f"NMT {drive.node.nmt.state}")
        self.flush_emcy()

    def _on_rpdo(self, drive, can_id, data, timestamp):
        with self.lock:
            drive.on_rpdo(data)

    def _on_sync(self, channel, can_id, data, timestamp):
        frames = []
        with self.lock:
            self._last_sync[channel] = time.perf_counter()
            if self.mode == PACED and not self._answered:
                self._catch_up(self._last_sync[channel])  # (before this round's latches)
            for drive in self._channel_drives[channel]:
                if drive.operational:
                    drive.latch()
            if self.mode == LOCKSTEP:
                self._syncs[channel] += 1
                if min(self._syncs) > self.period_index:
                    self._advance()
                    drives = self.drives
                else:
                    drives = ()
            else:
                drives = self._paced_sync(channel)
            for drive in drives:
                msg = drive.tpdo_frame()
                if msg is not None:
                    frames.append((drive.channel, msg))
        for c, msg in frames:
            self._send(c, msg)
        self.flush_emcy()

    def _periods_due(self, now):
        """Paced: periods of the mechanism that wall time ``now`` has reached (the first
        round: 1)."""
        h = self.rig.period_s
        if self._paced_origin is None:
            self._paced_origin = now - h
        return int(np.floor((now - self._paced_origin) / h + 0.5))

    def _catch_up(self, now):
        """Paced, at a round's first SYNC: the periods missed since the last round, with
        the targets held (lock held).  After a gap longer than the SYNC watchdog's (no
        drive can have applied torque through it: a new session, or drives that timed
        out) the mechanism's clock restarts at this round instead."""
        missed = self._periods_due(now) - 1 - self.period_index
        if missed > self.bus_config.command_timeout.periods_at(self.rig.period_s):
            self._paced_origin = now - (self.period_index + 1) * self.rig.period_s
            return
        for _ in range(missed):
            self._advance()

    def _paced_sync(self, channel):
        """Paced: the drives whose TPDOs this channel's SYNC completes (all, when every
        channel has had its SYNC of the round; the mechanism advanced first if wall time
        has reached the next period), else none."""
        self._answered.add(channel)
        if len(self._answered) < len(self.networks):
            return ()
        self._answered.clear()
        if self._periods_due(time.perf_counter()) > self.period_index:
            self._advance()
        return self.drives

    def _send(self, channel, msg):
        network = self.networks[channel]
        try:
            with network.send_lock:
                network.bus.send(msg)
        except can.CanError as err:  # a full queue must not stop the drives' safety
            self.event(self._channel_drives[channel][0], f"send failed: {err}")

    # ---- the mechanism ------------------------------------------------------------------
    def _advance(self):
        """One period of the mechanism with the torques in force (lock held)."""
        torque_pm = np.array([d.applied_torque_pm() for d in self.drives])
        if np.any(torque_pm != 0) or any(ps.applies_torque(d.state) for d in self.drives):
            counts, speeds = self.mechanism.step(self.scaling.per_mille_to_torque(torque_pm))
            self.speeds = np.asarray(speeds, float)
            velocity = self.scaling.rad_s_to_velocity(self.speeds)
            for d, n, v, t in zip(self.drives, counts, velocity, torque_pm):
                d.counts, d.velocity, d.torque_actual_pm = int(n), int(v), int(t)
            stepped = True
        else:  # every drive off: brakes hold the mechanism where it is
            self.speeds = np.zeros(8)
            for d in self.drives:
                d.velocity, d.torque_actual_pm = 0, 0
            stepped = False
        self.period_index += 1
        if self._on_period is not None:
            self._on_period(self, self.scaling.per_mille_to_torque(torque_pm), stepped)
        self._watch(time.perf_counter())

    def _watch(self, now):
        for d in self.drives:
            d.watch(now, self._last_sync[d.channel], self.sync_limit_s,
                    self.max_speed_rad_s[d.index], self.speeds[d.index])

    def _run_clock(self):
        """The watchdogs and the reactions that end by themselves (paced: every period;
        lock-step: every LOCKSTEP_WATCH_INTERVAL_S)."""
        h = self.rig.period_s if self.mode == PACED else LOCKSTEP_WATCH_INTERVAL_S
        next_tick = time.perf_counter() + h
        while not self._stop.wait(max(0.0, next_tick - time.perf_counter())):
            next_tick += h
            now = time.perf_counter()
            if now > next_tick:  # overran a whole period: resynchronise
                self.overruns += 1
                next_tick = now + h
            with self.lock:
                self._watch(now)
                for d in self.drives:
                    if d.state in (PowerState.FAULT_REACTION_ACTIVE,
                                   PowerState.QUICK_STOP_ACTIVE):
                        d.finish_reactions()
            self.flush_emcy()
