"""``wdpr-hil emulate-rig`` on a CiA 402 bus: eight emulated CANopen drives on the one
emulated mechanism.

The drives are :class:`wdpr_hil.can.cia402.emulated_drives.EmulatedDrives` (one
``canopen.LocalNode`` per drive, on the channel the bus file gives it); the mechanism is
the IMAC emulator's :class:`wdpr_hil.runs.rig_emulator.RigMechanism` (the Drake
``MotorDrives`` + ``CablePlant`` of the simulation core, the rig file's aerodynamic
load).  Lock-step: the mechanism advances one period when every channel has had its
SYNC; paced: one period per period of wall time.  The emulator's MCAP log has the IMAC
emulator's groups (true pose, tensions, torques, encoder counts, timing, ``/rig/status``
with the same first column) plus ``/rig/drive_state``, every drive's power state, one
row a period.

Faults of the drives themselves can be injected (:class:`DriveFaults`, ``emulate-rig
--inject-fault``): a drive in Fault from power-up, and an over-speed of one drive at a
run time; what the harness injects is :class:`wdpr_hil.can.cia402.drive_link.DriveLinkFaults`.
"""

import dataclasses
import signal
import sys
import time

from drake_systems.simulation_diagram import home_tensions
from wdpr_hil.can.cia402 import power_state as ps
from wdpr_hil.can.cia402.buses import open_buses
from wdpr_hil.can.cia402.emulated_drives import EmulatedDrives
from wdpr_hil.can.host_link import LOCKSTEP, MODES
from wdpr_hil.can.protocol import NUM_AXES, RigState
from wdpr_hil.log.process_log import ProcessRunLog
from wdpr_hil.runs.hil import freeze_heap
from wdpr_hil.runs.rig_emulator import LOG_GROUPS, RigMechanism, request_realtime_priority

PowerState = ps.PowerState

# Wall time without any frame from the host after which a session that started is over
# (``--once``), s: the host has closed its link (its heartbeat stopped) and no drive is
# in Operation enabled any more.  As the IMAC emulator's "the host is gone" after a fault.
SESSION_END_SILENCE_S = 1.0
# How often the main thread looks whether to stop, s (the drives run on their threads).
WATCH_INTERVAL_S = 0.05
# EMCY code of the drive fault injected at power-up: CiA 301 class 0x5000, device hardware.
EMCY_DEVICE_HARDWARE = 0x5000

# The /rig/status of a CiA 402 bus: the IMAC emulator's first column (so that the
# harness's first ENABLED period can be found the same way), then what CiA 402 says.
CIA402_STATUS_GROUP = (
    "/rig/status", ["state", "error_code", "fault_axis", "drives_enabled", "period_index"],
    "state 0 DISABLED 1 ENABLED (every drive in Operation enabled) 2 FAULT (a drive in "
    "Fault or Fault reaction active); error_code the first faulted drive's 0x603F, "
    "fault_axis its drive number (0: none); drives_enabled in Operation enabled")
DRIVE_STATE_GROUP = (
    "/rig/drive_state", [f"motor{i + 1}_state" for i in range(NUM_AXES)],
    "CiA 402 power state of each drive: " + ", ".join(f"{s.value} {s.name}"
                                                       for s in PowerState))


@dataclasses.dataclass
class DriveFaults:
    """Faults of the emulated drives themselves (off: None).

    ``fault_at_power_up_node``: that node is in Fault from power-up (EMCY 0x5000): it
    refuses enable operation until a fault reset.  ``over_speed_node`` at run time
    ``over_speed_at_s`` (the harness's run time, counted in SYNCs: see
    :meth:`Cia402RigEmulator.run_period`): that drive's over-speed threshold drops to
    0 rad/s at the SYNC of the run period that starts there, so the speed at that
    period's end trips it (Fault, EMCY 0x8400), as a real over-speed would.
    """

    fault_at_power_up_node: int | None = None
    over_speed_node: int | None = None
    over_speed_at_s: float | None = None

    @classmethod
    def parse(cls, specs, bus):
        """From ``KIND`` strings (``emulate-rig --inject-fault``): ``drive-fault=NODE``,
        ``over-speed=NODE@T``; NODE a node id of ``bus``."""
        faults = cls()
        nodes = {bus.node_id(i) for i in range(NUM_AXES)}
        for spec in specs or ():
            kind, _, rest = spec.partition("=")
            node_text, _, at = rest.partition("@")
            try:
                node = int(node_text)
            except ValueError:
                node = None
            if node not in nodes or kind not in ("drive-fault", "over-speed") \
                    or (kind == "over-speed") != bool(at):
                raise ValueError(
                    f"--inject-fault {spec!r}: expected drive-fault=NODE or "
                    f"over-speed=NODE@T, NODE one of the bus's node ids "
                    f"{sorted(nodes)}")
            if kind == "drive-fault":
                faults.fault_at_power_up_node = node
            else:
                faults.over_speed_node, faults.over_speed_at_s = node, float(at)
        return faults

    def describe(self):
        parts = [f"{f.name}={getattr(self, f.name)}" for f in dataclasses.fields(self)
                 if getattr(self, f.name) is not None]
        return ", ".join(parts) if parts else "none"


def summary_state(states):
    """The /rig/status state of the 8 power states: FAULT if a drive is in Fault (or
    its reaction), ENABLED if every drive is in Operation enabled, else DISABLED."""
    if any(s in (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE) for s in states):
        return RigState.FAULT
    if all(s == PowerState.OPERATION_ENABLED for s in states):
        return RigState.ENABLED
    return RigState.DISABLED


class Cia402RigEmulator:
    """The emulated drives and mechanism on one python-can bus per channel, and the log.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
        Its ``bus`` is a CiA 402 bus (channels, node ids, timeouts, EDS).
    initial_tensions : (8,) N, the wire tensions at home (the homing preload).
    buses : sequence of can.BusABC, one per channel of ``rig.bus`` (not closed here)
    mode : "lockstep" or "paced"
    log : ProcessRunLog, IncrementalRunLog or None
    wire_model : plant wire model
    faults : DriveFaults, optional
    stream : text stream for event lines (None: silent)
    aero : wdpr_hil.config.aero.AeroLoading, optional
        The aerodynamic load of the emulated rig
        (:class:`wdpr_hil.runs.rig_emulator.RigMechanism`).
    """

    def __init__(self, rig, initial_tensions, buses, mode=LOCKSTEP, log=None,
                 wire_model="elastic", faults=None, stream=sys.stderr, aero=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.rig = rig
        self.mode = mode
        self.faults = faults or DriveFaults()
        self.mechanism = RigMechanism(rig, initial_tensions, wire_model, aero)
        self._log = log
        self._stream = stream
        self._stop = False
        self._enable_period = None   # the period of the enable's SYNC (run_period)
        self._over_speed_done = False
        self._last_period_wall = time.perf_counter()
        self.drives = EmulatedDrives(buses, rig.bus, rig, self.mechanism, mode,
                                     stream=stream, on_period=self._on_period)
        if log is not None:
            for topic, fields, description in LOG_GROUPS:
                if topic != "/rig/status":
                    log.add_group(topic, fields, description)
            for topic, fields, description in (CIA402_STATUS_GROUP, DRIVE_STATE_GROUP,
                                               *self.mechanism.log_groups):
                log.add_group(topic, fields, description)

    def _event(self, text):
        if self._stream is not None:
            print(f"emulate-rig: {text}", file=self._stream, flush=True)

    # ---- one period (EmulatedDrives calls it with its lock held) ---------------------
    def _on_period(self, drives, applied_torque_N_m, stepped):
        started = time.perf_counter()
        states = [d.state for d in drives.drives]
        state = summary_state(states)
        if state == RigState.ENABLED and self._enable_period is None:
            self._enable_period = drives.period_index
        self._inject_over_speed(drives)
        if self._log is None:
            return
        t = drives.period_index * self.rig.period_s
        log = self._log
        self.mechanism.write_log(log, t, applied_torque_N_m, stepped)
        faulted = [d for d in drives.drives if d.state in (PowerState.FAULT,
                                                           PowerState.FAULT_REACTION_ACTIVE)]
        log.write("/rig/status", t, [
            int(state), faulted[0].error_code if faulted else 0,
            faulted[0].index + 1 if faulted else 0,
            sum(s == PowerState.OPERATION_ENABLED for s in states), drives.period_index])
        log.write("/rig/drive_state", t, [int(s) for s in states])
        now = time.perf_counter()
        log.write("/rig/timing", t, [now - self._last_period_wall, now - started,
                                     drives.overruns])
        self._last_period_wall = now

    def run_period(self, period_index):
        """The harness's run period (0, 1, ...) that the emulator's period
        ``period_index`` is; None before the enable's period.

        The harness enables the drives by SDO and reads every statusword back before
        it sends any SYNC; then one period with the holding torque (the enable's
        period: the first that finds every drive in Operation enabled, whatever the
        speed of either end), then its run periods.  So run period k, whose torques the
        harness computed at run time k h and which spans run time [k h, (k + 1) h], is
        the k-th period after the enable's; the TPDOs answering its SYNC carry the state
        at (k + 1) h.  Lock-step: one period a SYNC round, so this count is exact;
        paced: the periods of wall time since the enable, which the harness's run time
        also follows.  (-1: the enable's own period.)

        Counting run time from the enable's period itself (as this emulator once did)
        puts a fault one period early: in run period k - 1, which the harness may then
        read, by the order of the EMCY and the TPDOs on the bus (which CiA 402 leaves
        open), before run time k h.
        """
        if self._enable_period is None:
            return None
        return period_index - self._enable_period - 1

    def _inject_over_speed(self, drives):
        """At the SYNC of the run period that starts at ``over_speed_at_s``: the drive's
        threshold drops to 0 before the speed at that period's end is judged (in the
        same period: EmulatedDrives watches right after this call)."""
        f = self.faults
        k = self.run_period(drives.period_index)
        if f.over_speed_node is None or self._over_speed_done or k is None or k < 0:
            return
        h = self.rig.period_s
        if k * h + 1e-9 >= f.over_speed_at_s:
            self._over_speed_done = True
            i = next(d.index for d in drives.drives if d.node_id == f.over_speed_node)
            drives.max_speed_rad_s[i] = 0.0
            drives.event(drives.drives[i], f"injected at run period {k} (t = {k * h:.3f} s): "
                                           "over-speed threshold now 0 rad/s")

    # ---- life ---------------------------------------------------------------------------
    def stop(self, *_):
        """Ask the loop to end (signal-handler safe)."""
        self._stop = True

    def _session_over(self, started):
        """A host configured the drives (its heartbeat was heard), then went silent with
        no drive in Operation enabled any more."""
        d = self.drives
        return (started and time.perf_counter() - d.last_frame_wall > SESSION_END_SILENCE_S
                and PowerState.OPERATION_ENABLED not in d.states())

    def run(self, once=False, idle_exit_s=None):
        """Serve until stopped (``once``: until the host's session ends)."""
        bus = self.rig.bus
        self._event(
            f"{self.mode}, CiA 402 bus {bus.name} ({bus.variant}), "
            + ", ".join(f"{c.name}: nodes {', '.join(map(str, c.node_ids))}"
                        for c in bus.channels)
            + f", period {self.rig.period_s * 1e3:g} ms, faults: {self.faults.describe()}; "
            "waiting for the host")
        self.drives.start()
        try:
            if self.faults.fault_at_power_up_node is not None:
                node = self.faults.fault_at_power_up_node
                i = next(d.index for d in self.drives.drives if d.node_id == node)
                self.drives.trip(i, EMCY_DEVICE_HARDWARE, "injected: in Fault from power-up")
            while not self._stop:
                time.sleep(WATCH_INTERVAL_S)
                started = any(d.last_host_heartbeat is not None for d in self.drives.drives)
                if once and self._session_over(started):
                    break
                silent = time.perf_counter() - self.drives.last_frame_wall
                if idle_exit_s is not None and silent > idle_exit_s:
                    break
        finally:
            self.drives.close()
        states = self.drives.states()
        self._event(f"stopped after {self.drives.period_index} periods: "
                    + ", ".join(f"node {d.node_id} {s.name}"
                                for d, s in zip(self.drives.drives, states)))


def run_cia402_emulator(rig, gains, interface, channels, mode, log_path,
                        wire_model="elastic", once=False, idle_exit_s=None,
                        realtime_priority=0, faults=None, aero=None):
    """Run the emulated CiA 402 drives and mechanism until stopped (SIGTERM, SIGINT, or
    ``once``); the arguments as :func:`wdpr_hil.runs.rig_emulator.run_emulator`'s, with
    ``channels`` one python-can channel per channel of ``rig.bus``, ``faults`` a
    :class:`DriveFaults` and ``aero`` the emulated rig's aerodynamic load."""
    T0 = home_tensions(rig, gains)
    metadata = {"role": "rig emulator", "rig": rig.path, "rig_sha256": rig.sha256,
                "mode": mode, "interface": interface, "channel": ",".join(channels),
                "bus_file": rig.bus.path, "bus_file_sha256": rig.bus.sha256,
                "profile": rig.bus.profile, "variant": rig.bus.variant,
                "period_s": repr(rig.period_s), "wire_model": wire_model,
                "faults": (faults or DriveFaults()).describe()}
    buses = open_buses(interface, channels)
    sys.setswitchinterval(min(sys.getswitchinterval(), 5e-4))
    log = ProcessRunLog(log_path, metadata)
    try:
        emulator = Cia402RigEmulator(rig, T0, buses, mode, log, wire_model, faults,
                                     aero=aero)
        signal.signal(signal.SIGTERM, emulator.stop)
        signal.signal(signal.SIGINT, emulator.stop)
        # (before the drives' threads start: they inherit the policy)
        request_realtime_priority(realtime_priority)
        freeze_heap()
        emulator.run(once=once, idle_exit_s=idle_exit_s)
    finally:
        log.close()
        for bus in buses:
            bus.shutdown()
