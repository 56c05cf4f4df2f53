"""``wdpr-hil emulate-rig``: an IMAC-style motion controller, its drives and the mechanism.

The emulator is the rig as the harness sees it over CAN.  It runs the Drake
drives and cable plant of the simulation core (``add_drives_and_plant``),
applies the torques it receives, publishes the encoder positions and
velocities, applied torques and drive status every period, and keeps its own
safety: it turns torque off (drives disabled, brakes on: the mechanism is
held where it is) when

- no valid command arrives within the bus file's command watchdog (paced: wall time)
  (lock-step: within ``can.lockstep_command_timeout_s`` of wall time, since
  the mechanism waits for the commands there),
- ``can.max_consecutive_frame_errors`` checksum, counter or length errors
  come in a row,
- an emergency-stop frame arrives,
- the host heartbeat stops,
- a drive exceeds its speed limit,

and says why in its status frames (state FAULT, fault reason, axis, error
counters), on stderr and in its MCAP log.  A fault latches until a
FAULT_RESET command.

Modes: ``paced`` advances one period per period of wall time with the latest
command; ``lockstep`` advances one period per command (for deterministic
tests; a counter gap of n + 1 advances n + 1 periods, the lost ones with the
torque held).
"""

import contextlib
import dataclasses
import os
import signal
import sys
import time

import can
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_systems.simulation_diagram import add_drives_and_plant, home_tensions
from wdpr_hil.can.protocol import (DRIVE_ENABLED, DRIVE_FAULT, DRIVE_SPEED_LIMIT,
                                   DRIVE_TORQUE_LIMIT, NUM_AXES, CommandAssembler,
                                   Control, CounterMonitor, EmergencyStop, FaultReason,
                                   FrameError, Heartbeat, ImacProtocol, RigFeedback,
                                   RigState, TorqueCommand, heartbeat_identity)
from wdpr_hil.runs.hil import freeze_heap
from wdpr_hil.can.host_link import LOCKSTEP, MODES, PACED, open_bus
from wdpr_hil.can.remote_server import remote_server
from wdpr_hil.log.channels import AERO_DESCRIPTION, AERO_FIELDS, AERO_TOPIC
from wdpr_hil.log.process_log import ProcessRunLog

COUNTER_LIMIT = 0xFFFF  # the protocol's error counters saturate at 16 bits


class RigMechanism:
    """The drives and the cable plant in a Drake Simulator, one period per call.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    initial_tensions : (8,) N, the wire tensions at home (the homing preload).
    wire_model : "elastic" or "bilateral_rigid"
    aero : wdpr_hil.config.aero.AeroLoading, optional
        The aerodynamic load the emulated rig carries (the harness is not told it); its
        q schedule's time 0 is the mechanism's first period.  None: the rig file's
        constant ``preflight.aero_wrench_W``, as a simulation.
    """

    def __init__(self, rig, initial_tensions, wire_model="elastic", aero=None):
        builder = DiagramBuilder()
        self.drives, self.plant, self.aero = add_drives_and_plant(
            builder, rig, initial_tensions, wire_model,
            rig.aero_wrench_W if aero is None else None, aero=aero)
        builder.ExportInput(self.drives.torque_command_input, "torque_command")
        self.diagram = builder.Build()
        self.diagram.set_name("rig_mechanism")
        self._period = rig.period_s
        self._rad_per_count = 2.0 * np.pi / rig.encoder_counts_per_rev
        self.simulator = Simulator(self.diagram)
        self._context = self.simulator.get_mutable_context()
        self._drives_context = self.drives.GetMyContextFromRoot(self._context)
        self._plant_context = self.plant.GetMyContextFromRoot(self._context)
        self._aero_context = (None if self.aero is None
                              else self.aero.GetMyContextFromRoot(self._context))
        self._torque = self.diagram.GetInputPort("torque_command").FixValue(
            self._context, rig.mu * np.asarray(initial_tensions, float))
        self.simulator.Initialize()
        self._warm_up(rig.mu * np.asarray(initial_tensions, float))
        self.applied_torque = np.zeros(NUM_AXES)
        self._periods_done = 0  # integer, so the period boundaries never drift

    def _warm_up(self, torque, periods=2):
        """Advance a scratch copy a few periods (first-time costs now, not when the host
        waits for the first feedback)."""
        scratch = Simulator(self.diagram)
        context = scratch.get_mutable_context()
        self.diagram.GetInputPort("torque_command").FixValue(context, torque)
        scratch.Initialize()
        scratch.AdvanceTo(periods * self._period)
        self.drives.applied_torque_output.Eval(self.drives.GetMyContextFromRoot(context))
        self.drives.motor_angle_output.Eval(self.drives.GetMyContextFromRoot(context))
        self.drives.motor_velocity_output.Eval(self.drives.GetMyContextFromRoot(context))

    def advance(self, torque):
        """Apply ``torque`` (8,) N m for one period; the drives saturate it."""
        self._torque.GetMutableData().get_mutable_value().SetFromVector(torque)
        self.applied_torque = self.drives.applied_torque_output.Eval(self._drives_context)
        self._periods_done += 1
        self.simulator.AdvanceTo(self._periods_done * self._period)

    def step(self, torques_N_m):
        """One period with ``torques_N_m`` (8,) N m, then what the drives' encoders give:
        (counts (8,) int64, speeds (8,) rad/s, the count difference over the period).

        The mechanism interface of the emulated CiA 402 drives
        (:class:`wdpr_hil.can.cia402.emulated_drives.EmulatedDrives`).
        """
        self.advance(np.asarray(torques_N_m, float))
        return self.encoder_counts(), self.encoder_velocity()

    def encoder_counts(self):
        """(8,) int64 encoder counts (zero at home, positive reels in)."""
        angle = self.drives.motor_angle_output.Eval(self._drives_context)
        return np.round(angle / self._rad_per_count).astype(np.int64)

    def encoder_velocity(self):
        """(8,) rad/s, count difference over the last period."""
        return self.drives.motor_velocity_output.Eval(self._drives_context).copy()

    def state(self):
        """Dict of the plant's true signals: pose, pose_rate, tensions, wire_lengths,
        motor_velocity (rad/s)."""
        p, c = self.plant, self._plant_context
        return {"pose": p.pose_output.Eval(c), "pose_rate": p.pose_rate_output.Eval(c),
                "tensions": p.tensions_output.Eval(c),
                "wire_lengths": p.wire_lengths_output.Eval(c),
                "motor_velocity": p.motor_velocity_output.Eval(c)}

    @property
    def log_groups(self):
        """The groups of the emulator's log that only this mechanism has, as
        (topic, fields, description): the applied aerodynamic load when it carries one
        (the emulators declare these after :data:`LOG_GROUPS`)."""
        return [] if self.aero is None else [(AERO_TOPIC, AERO_FIELDS, AERO_DESCRIPTION)]

    def aero_state(self):
        """(16,) the aero state (wrench, alpha, beta, q, coefficients, turbulence) the plant applies in
        the mechanism's next period (None without aerodynamic load)."""
        if self.aero is None:
            return None
        return self.aero.aero_state_output.Eval(self._aero_context)

    def write_log(self, log, t, commanded_torque_N_m, torque_on):
        """The mechanism's groups of the emulator's log at run time ``t`` (s): the true
        pose, its rate, tensions, wire lengths, the torques commanded (8,) N m and
        applied (zero while ``torque_on`` is False: drives off, brakes on), encoders, and
        with an aerodynamic load the one applied from ``t`` on (``/aero/applied``; the
        mechanism's time stands still while torque is off, and so does its load)."""
        st = self.state()
        log.write("/rig/pose", t, st["pose"])
        log.write("/rig/pose_rate", t, st["pose_rate"])
        log.write("/rig/wire_tension", t, st["tensions"])
        log.write("/rig/wire_length", t, st["wire_lengths"])
        log.write("/rig/torque_command", t, commanded_torque_N_m)
        log.write("/rig/torque_applied", t,
                  self.applied_torque if torque_on else np.zeros(NUM_AXES))
        log.write("/rig/encoder", t, self.encoder_counts())
        if self.aero is not None:
            log.write(AERO_TOPIC, t, self.aero_state())


@dataclasses.dataclass
class SafetyState:
    """The emulator's safety bookkeeping (counters as the status frames carry them)."""

    state: RigState = RigState.DISABLED
    fault: FaultReason = FaultReason.NONE
    fault_axis: int = 0
    commands_lost: int = 0
    checksum_errors: int = 0
    counter_errors: int = 0
    bad_frames: int = 0
    error_streak: int = 0
    was_enabled: bool = False


def _count(value):
    return min(COUNTER_LIMIT, value + 1)


LOG_GROUPS = [
    ("/rig/pose", ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"],
     "true pose of the emulated platform, W frame (z down), ZYX angles"),
    ("/rig/pose_rate", ["x_dot_m_s", "y_dot_m_s", "z_dot_m_s", "roll_dot_rad_s",
                        "pitch_dot_rad_s", "yaw_dot_rad_s"], "true pose rate"),
    ("/rig/wire_tension", [f"wire{i + 1}_N" for i in range(NUM_AXES)], "true wire tensions"),
    ("/rig/wire_length", [f"wire{i + 1}_m" for i in range(NUM_AXES)],
     "true geometric wire lengths"),
    ("/rig/torque_command", [f"motor{i + 1}_N_m" for i in range(NUM_AXES)],
     "torque command received and applied this period (0 when torque is off)"),
    ("/rig/torque_applied", [f"motor{i + 1}_N_m" for i in range(NUM_AXES)],
     "mean torque the drives applied over the period"),
    ("/rig/encoder", [f"motor{i + 1}_counts" for i in range(NUM_AXES)],
     "encoder counts published"),
    ("/rig/timing", ["period_wall_s", "work_s", "overruns"],
     "wall time since the previous period and spent on this one (mechanism, frames, log), s; "
     "periods that started more than one period late (paced)"),
    ("/rig/status", ["state", "fault", "fault_axis", "commands_lost", "checksum_errors",
                     "counter_errors", "bad_frames", "period_index"],
     "state 0 DISABLED 1 ENABLED 2 FAULT; fault 0 NONE 1 COMMAND_TIMEOUT 2 FRAME_ERRORS "
     "3 EMERGENCY_STOP 4 DRIVE_SPEED_LIMIT 5 DRIVE_TORQUE_LIMIT 6 HOST_HEARTBEAT_LOST"),
]


class RigEmulator:
    """The emulated rig on a CAN bus.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    initial_tensions : (8,) N, preload of the wires at home.
    bus : can.BusABC (not closed here)
    mode : "lockstep" or "paced"
    log : IncrementalRunLog, ProcessRunLog or None
    wire_model : plant wire model
    stream : text stream for event lines (None: silent)
    aero : wdpr_hil.config.aero.AeroLoading, optional
        The aerodynamic load of the emulated rig (:class:`RigMechanism`).
    """

    def __init__(self, rig, initial_tensions, bus, mode=LOCKSTEP, log=None,
                 wire_model="elastic", stream=sys.stderr, aero=None):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.rig = rig
        self.mode = mode
        self.bus = bus
        self.protocol = ImacProtocol(rig.dbc_path, rig.can.variant)
        self._identity = heartbeat_identity(rig)
        self.mechanism = RigMechanism(rig, initial_tensions, wire_model, aero)
        self.safety = SafetyState()
        self.period_index = 0
        self._assembler = CommandAssembler(self.protocol)
        self._commands = CounterMonitor()
        self._torque = rig.mu * np.asarray(initial_tensions, float)
        self._pending_torque = self._torque
        self._log = log
        self._stream = stream
        self._heartbeat_counter = 0
        now = time.perf_counter()
        self._last_command_wall = now
        self._last_host_heartbeat_wall = now
        self._last_frame_wall = now
        self._last_rig_heartbeat_wall = -np.inf
        self._stop = False
        self.session_over = False
        self.overruns = 0
        self._unknown_ids = set()
        self._last_period_wall = self._period_start_wall = now
        if log is not None:
            for topic, fields, description in LOG_GROUPS + self.mechanism.log_groups:
                log.add_group(topic, fields, description)

    # ---- safety -------------------------------------------------------------------
    def _event(self, text):
        if self._stream is not None:
            t = self.period_index * self.rig.period_s
            print(f"emulate-rig: period {self.period_index} (t = {t:.3f} s): {text}",
                  file=self._stream, flush=True)

    def trip(self, reason, why, axis=0):
        """Turn torque off and latch a fault."""
        s = self.safety
        if s.state == RigState.FAULT:
            return
        s.state, s.fault, s.fault_axis = RigState.FAULT, reason, axis
        self._log_status()
        self._event(f"FAULT {reason.name}" + (f" on axis {axis}" if axis else "")
                    + f": {why}; torque off, brakes on")

    def _frame_error(self, kind):
        s = self.safety
        if kind == "checksum":
            s.checksum_errors = _count(s.checksum_errors)
        elif kind == "counter":
            s.counter_errors = _count(s.counter_errors)
        else:
            s.bad_frames = _count(s.bad_frames)
        if kind in ("checksum", "counter", "length"):
            s.error_streak += 1
            if s.error_streak >= self.rig.can.max_consecutive_frame_errors:
                self.trip(FaultReason.FRAME_ERRORS,
                          f"{s.error_streak} consecutive frame errors (last: {kind})")

    def _timeouts(self, now):
        s = self.safety
        cfg = self.rig.can
        if self.mode == PACED:
            limit = cfg.command_timeout.seconds_at(self.rig.period_s)
            why = f"no valid command for {cfg.command_timeout.describe(self.rig.period_s)}"
        else:
            limit = cfg.lockstep_command_timeout_s
            why = f"no valid command for {limit:g} s (lock-step)"
        if s.state == RigState.ENABLED:
            if now - self._last_command_wall > limit:
                self.trip(FaultReason.COMMAND_TIMEOUT, why)
            hb_limit = max(3 * cfg.heartbeat_period_s, limit)
            if now - self._last_host_heartbeat_wall > hb_limit:
                self.trip(FaultReason.HOST_HEARTBEAT_LOST,
                          f"no host heartbeat for {hb_limit:.3g} s")

    def _apply_control(self, control):
        s = self.safety
        if control == Control.FAULT_RESET and s.state == RigState.FAULT:
            self._event(f"fault {s.fault.name} reset")
            s.state, s.fault, s.fault_axis, s.error_streak = (RigState.DISABLED,
                                                              FaultReason.NONE, 0, 0)
        elif control == Control.ENABLE and s.state == RigState.DISABLED:
            s.state, s.was_enabled = RigState.ENABLED, True
            # the watchdogs watch an enabled rig: they start now
            self._last_host_heartbeat_wall = self._last_command_wall
            self._event("drives enabled")
        elif control == Control.DISABLE and s.state == RigState.ENABLED:
            s.state = RigState.DISABLED
            self._event("drives disabled by the host")
            self.session_over = True

    # ---- frames -------------------------------------------------------------------
    def _handle(self, record, now):
        """Act on one decoded record; return the number of periods to advance."""
        s = self.safety
        if isinstance(record, Heartbeat):
            self._last_host_heartbeat_wall = now
            return 0
        if isinstance(record, EmergencyStop):
            self.trip(FaultReason.EMERGENCY_STOP, "emergency stop from the host")
            return 0
        if not isinstance(record, TorqueCommand):
            return 0
        if s.state != RigState.ENABLED:
            self._commands.reset()  # a (new) host session may start from any counter
        verdict, lost = self._commands.check(record.counter)
        if verdict in ("repeated", "stale"):
            self._frame_error("counter")
            return 0
        s.error_streak = 0
        s.commands_lost = min(COUNTER_LIMIT, s.commands_lost + lost)
        self._last_command_wall = now
        if self.mode == LOCKSTEP:  # in lock-step a valid command is a sign of life too
            self._last_host_heartbeat_wall = now
        self._apply_control(record.control)
        self._pending_torque = np.asarray(record.torque_N_m, float)
        return 1 + lost

    def _receive(self, timeout_s):
        """(frame seen, decoded record or None) of the next frame within ``timeout_s``;
        bad frames are counted."""
        msg = self.bus.recv(timeout_s)
        if msg is None:
            return False, None
        if msg.is_error_frame:
            return True, None
        self._last_frame_wall = time.perf_counter()
        try:
            return True, self._assembler.feed(msg)
        except FrameError as err:
            self._frame_error(err.kind)
            if err.kind == "unknown_id" and err.arbitration_id not in self._unknown_ids:
                self._unknown_ids.add(err.arbitration_id)  # said once per id, counted always
                self._event(f"ignored a frame with unknown id 0x{err.arbitration_id:X}")
            elif err.kind == "length":
                self._event(f"rejected a frame of wrong length on id 0x{err.arbitration_id:X}")
            return True, None

    # ---- periods ------------------------------------------------------------------
    def _advance_period(self, torque, publish=False):
        """Advance the mechanism one period with ``torque`` (8,) N m (torque off unless
        ENABLED) and log it; with ``publish``, send that period's feedback first.

        The feedback leaves before the period's log rows are buffered, so that a
        python-can-remote server's sending thread in this process gets the interpreter
        as soon as possible (the rows are only copied into the log's buffers here; a
        writer process encodes them).
        """
        self._period_start_wall = time.perf_counter()
        s = self.safety
        on = s.state == RigState.ENABLED
        applied_cmd = torque if on else np.zeros(NUM_AXES)
        if on:
            self.mechanism.advance(torque)
            speed = np.abs(self.mechanism.state()["motor_velocity"])
            over = np.flatnonzero(speed > self.rig.max_speed_rad_s)
            if over.size:
                self.trip(FaultReason.DRIVE_SPEED_LIMIT,
                          f"motor speed {speed[over[0]]:.1f} rad/s > "
                          f"{self.rig.max_speed_rad_s} rad/s", axis=int(over[0]) + 1)
        self.period_index += 1
        if publish:
            self._publish_feedback()
        self._log_period(applied_cmd, on)

    def _drive_status(self, torque):
        s = self.safety
        status = np.zeros(NUM_AXES, dtype=np.int64)
        if s.state == RigState.ENABLED:
            status |= DRIVE_ENABLED
            status[np.abs(torque) > self.rig.peak_torque_N_m] |= DRIVE_TORQUE_LIMIT
        if s.state == RigState.FAULT:
            if s.fault_axis:
                status[s.fault_axis - 1] |= DRIVE_FAULT
            else:
                status |= DRIVE_FAULT
        speed = np.abs(self.mechanism.encoder_velocity())
        status[speed > self.rig.max_speed_rad_s] |= DRIVE_SPEED_LIMIT
        return status

    def feedback(self):
        """The RigFeedback of the current period."""
        s = self.safety
        on = s.state == RigState.ENABLED
        m = self.mechanism
        return RigFeedback(
            counter=self.period_index % 256, position_counts=m.encoder_counts(),
            velocity_rad_s=m.encoder_velocity() if on else np.zeros(NUM_AXES),
            applied_torque_N_m=m.applied_torque if on else np.zeros(NUM_AXES),
            drive_status=self._drive_status(self._torque), state=s.state, fault=s.fault,
            fault_axis=s.fault_axis, commands_lost=s.commands_lost,
            checksum_errors=s.checksum_errors, counter_errors=s.counter_errors,
            bad_frames=s.bad_frames)

    def _publish_feedback(self):
        for msg in self.protocol.feedback_frames(self.feedback()):
            self._send(msg)

    def _send(self, msg):
        try:
            self.bus.send(msg)
        except can.CanError as err:  # a full queue must not kill the rig's safety loop
            self._event(f"send failed: {err}")

    def _heartbeat_if_due(self, now):
        if now - self._last_rig_heartbeat_wall >= self.rig.can.heartbeat_period_s:
            self._last_rig_heartbeat_wall = now
            s = self.safety
            period_us, rig_hash = self._identity
            self._send(self.protocol.heartbeat_frame(Heartbeat(
                sender="rig", counter=self._heartbeat_counter, state=s.state, fault=s.fault,
                period_us=period_us, rig_hash=rig_hash)))
            self._heartbeat_counter = (self._heartbeat_counter + 1) % 256

    def _log_period(self, command, on):
        if self._log is None:
            return
        t = self.period_index * self.rig.period_s
        log = self._log
        self.mechanism.write_log(log, t, command, on)
        now = time.perf_counter()
        log.write("/rig/timing", t, [now - self._last_period_wall, now - self._period_start_wall,
                                     self.overruns])
        self._last_period_wall = now
        self._log_status()

    def _log_status(self):
        """One /rig/status row now (every period, and at once on a state change)."""
        if self._log is None:
            return
        s = self.safety
        self._log.write("/rig/status", self.period_index * self.rig.period_s,
                        [int(s.state), int(s.fault), s.fault_axis, s.commands_lost,
                         s.checksum_errors, s.counter_errors, s.bad_frames, self.period_index])

    # ---- loops --------------------------------------------------------------------
    def stop(self, *_):
        """Ask the loop to end after the current period (signal-handler safe)."""
        self._stop = True

    def _done(self, now, once, idle_exit_s):
        if self._stop:
            return True
        if once and self.session_over:
            return True
        if once and self.safety.was_enabled and self.safety.state == RigState.FAULT \
                and now - self._last_frame_wall > 1.0:
            return True  # the host is gone after a fault
        return idle_exit_s is not None and now - self._last_frame_wall > idle_exit_s

    def run(self, once=False, idle_exit_s=None):
        """Serve until stopped (``once``: until the host's session ends)."""
        self._event(f"{self.mode} on {self.bus.channel_info}, variant {self.protocol.variant}, "
                    f"period {self.rig.period_s * 1e3:g} ms; waiting for the host")
        if self.mode == LOCKSTEP:
            self._run_lockstep(once, idle_exit_s)
        else:
            self._run_paced(once, idle_exit_s)
        self._event(f"stopped: state {self.safety.state.name}, fault {self.safety.fault.name}, "
                    f"{self.safety.commands_lost} commands lost, "
                    f"{self.safety.checksum_errors} checksum errors, "
                    f"{self.safety.counter_errors} counter errors, "
                    f"{self.safety.bad_frames} bad frames")

    def _run_lockstep(self, once, idle_exit_s):
        slice_s = min(0.01, self.rig.can.lockstep_timeout_s)
        while True:
            now = time.perf_counter()
            self._heartbeat_if_due(now)
            state = self.safety.state
            self._timeouts(now)
            if self._done(now, once, idle_exit_s):
                return
            _, record = self._receive(slice_s)
            periods = 0 if record is None else self._handle(record, time.perf_counter())
            if periods == 0:
                if self.safety.state == RigState.FAULT and state != RigState.FAULT:
                    self._publish_feedback()  # tell the host at once why torque went off
                continue
            for k in range(periods):
                if k == periods - 1:
                    self._torque = self._pending_torque
                self._advance_period(self._torque)
            self._publish_feedback()

    def _run_paced(self, once, idle_exit_s):
        h = self.rig.period_s
        next_tick = time.perf_counter() + h
        while True:
            # serve frames until the tick, and always drain what is queued (after an
            # overrun the commands waiting there must count before the watchdog looks)
            while True:
                seen, record = self._receive(max(0.0, next_tick - time.perf_counter()))
                if record is not None and self._handle(record, time.perf_counter()) > 0:
                    self._torque = self._pending_torque
                now = time.perf_counter()
                if (not seen and now >= next_tick) or now >= next_tick + h:
                    break  # (a bus that never falls silent must not starve the tick)
            now = time.perf_counter()
            self._heartbeat_if_due(now)
            self._timeouts(now)
            if self._done(now, once, idle_exit_s):
                return
            self._advance_period(self._torque, publish=True)
            next_tick += h
            if time.perf_counter() > next_tick + h:  # overran: resynchronise
                self.overruns += 1
                next_tick = time.perf_counter() + h


def request_realtime_priority(priority, who="emulate-rig"):
    """Put the calling thread under SCHED_FIFO at ``priority`` (0: leave it alone).

    Says so on stderr when the system refuses (no root, no CAP_SYS_NICE) and goes on.
    """
    if priority <= 0:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as err:
        print(f"{who}: real-time priority {priority} refused ({err}); normal scheduling",
              file=sys.stderr)
        return False
    return True


def run_emulator(rig, gains, interface, channel, mode, log_path, wire_model="elastic",
                 once=False, idle_exit_s=None, realtime_priority=0, serve_remote=None,
                 aero=None):
    """Run the emulated rig on a CAN bus until stopped (SIGTERM, SIGINT, or ``once``).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
        The rig the emulator is (geometry, drives, CAN settings, control period).
    gains : wdpr_hil.config.gains.GainSet
        Only its reference tension is used: the homing preload, N.
    interface, channel : str
        python-can interface and channel (``socketcan``, ``vcan0``).
    mode : str
        ``paced`` (wall clock) or ``lockstep`` (one period per command).
    log_path : str or pathlib.Path
        The emulator's MCAP log, written while it runs.
    wire_model : str
        ``elastic`` (unilateral) or ``bilateral_rigid``.
    once : bool
        Exit when the host's session ends (disable, or a fault and silence).
    idle_exit_s : float or None
        Exit after this many s without any frame.
    realtime_priority : int
        SCHED_FIFO priority of the loop's thread (0: normal scheduling).
    serve_remote : (str, int) or None
        (loopback host, TCP port) of a python-can-remote server to host in this process
        on the emulator's own bus (:func:`wdpr_hil.can.remote_server.remote_server`):
        the harness then opens ``--can-interface remote --can-channel ws://HOST:PORT/``.
        None: no server.
    aero : wdpr_hil.config.aero.AeroLoading, optional
        The aerodynamic load the emulated rig carries (:class:`RigMechanism`).
    """
    T0 = home_tensions(rig, gains)
    protocol = ImacProtocol(rig.dbc_path, rig.can.variant)
    metadata = {"role": "rig emulator", "rig": rig.path, "rig_sha256": rig.sha256,
                "mode": mode, "interface": interface, "channel": channel,
                "bus_file": rig.bus.path, "bus_file_sha256": rig.bus.sha256,
                "variant": rig.can.variant, "period_s": repr(rig.period_s),
                "wire_model": wire_model}
    bus = open_bus(interface, channel, protocol)
    # the log is encoded and written by a process of its own (its rows leave in batches
    # every 50 ms), so that this interpreter holds only the loop and the server's threads
    sys.setswitchinterval(min(sys.getswitchinterval(), 5e-4))
    log = ProcessRunLog(log_path, metadata)
    try:
        with contextlib.ExitStack() as stack:
            emulator = RigEmulator(rig, T0, bus, mode, log, wire_model, aero=aero)
            signal.signal(signal.SIGTERM, emulator.stop)
            signal.signal(signal.SIGINT, emulator.stop)
            if serve_remote is not None:
                url = stack.enter_context(remote_server(*serve_remote, interface, channel,
                                                        protocol.is_fd))
                print(f"emulate-rig: python-can-remote server on {url} (bus {interface}:"
                      f"{channel}); harness: --can-interface remote --can-channel {url}",
                      file=sys.stderr, flush=True)
            request_realtime_priority(realtime_priority)  # this thread only, not the log's
            freeze_heap()
            emulator.run(once=once, idle_exit_s=idle_exit_s)
    finally:
        log.close()
        bus.shutdown()
