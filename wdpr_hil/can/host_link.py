"""The harness's end of the CAN link to the motion controller.

:class:`HostLink` owns a python-can bus and the IMAC protocol.  Once per
control period it sends the torque command (alive counter, checksum) and
collects the rig's feedback: in lock-step it waits for the feedback of that
very command, paced it takes the newest feedback that arrived.  It counts
what it sees in :class:`LinkStatistics` (frames sent and received, lost,
late, bad checksums, jitter, deadline misses), keeps the host heartbeat
going, and shuts the drives off (DISABLE commands) whenever it stops.

:class:`FaultPlan` injects faults on the host side, for tests and for
rehearsing a rig session: frames dropped at random each way, corrupted
checksums, commands stopped, an unknown frame, a frame of the wrong length,
an emergency stop, each at a run time.
"""

import contextlib
import dataclasses
import time

import can
import numpy as np

from wdpr_hil.can.duration_histogram import DurationHistogram
from wdpr_hil.can.protocol import (NUM_AXES, Control, CounterMonitor, EmergencyStop,
                                   FaultReason, FeedbackAssembler, FrameError,
                                   Heartbeat, ImacProtocol, RigFeedback, RigState,
                                   TorqueCommand)
from wdpr_hil.errors import RigLinkError

# Paced mode: the longest the host waits for the period's feedback, fraction of a period.
PACED_FEEDBACK_WAIT = 0.25

# Longest the host spends discarding a backlog of frames before enabling the drives, s.
BACKLOG_DRAIN_LIMIT_S = 2.0

# Layout of the link-status vector the CAN bridge outputs each period (and the log's
# /bus/link_status): freshness, counters and error counts of both ends, timing in s,
# the forward-kinematics residual in m.
LINK_STATUS_FIELDS = [
    "fresh", "feedback_counter", "rig_state", "rig_fault", "rig_fault_axis",
    "rig_commands_lost", "rig_checksum_errors", "rig_counter_errors", "rig_bad_frames",
    "host_feedback_lost", "host_feedback_late", "host_bad_checksum", "host_bad_frames",
    "period_wall_s", "round_trip_s", "pose_residual_m", "fk_iterations"]

LOCKSTEP = "lockstep"
PACED = "paced"
MODES = (LOCKSTEP, PACED)


@dataclasses.dataclass
class FaultPlan:
    """Faults injected on the host side of the link (all off by default).

    Times are run times in s.  ``drop_fraction`` drops that fraction of the
    frames sent and of the frames received, at random with ``seed``.
    """

    drop_fraction: float = 0.0
    corrupt_checksum_from_s: float | None = None
    stop_commands_at_s: float | None = None
    unknown_frame_at_s: float | None = None
    wrong_length_at_s: float | None = None
    emergency_stop_at_s: float | None = None
    encoder_slip_at_s: float | None = None
    encoder_slip_counts: int = 424972  # drive 1 jumps by this much (20 mm of wire here)
    seed: int = 0

    @classmethod
    def parse(cls, specs, seed=0):
        """Build a plan from ``KIND[@TIME]`` strings (the CLI's ``--inject-fault``).

        KIND is one of drop=FRACTION, corrupt-checksum@T, stop-commands@T,
        unknown-frame@T, wrong-length@T, emergency-stop@T, encoder-slip@T (drive 1's
        position in the feedback jumps by ``encoder_slip_counts`` from T on).
        """
        plan = cls(seed=seed)
        names = {"corrupt-checksum": "corrupt_checksum_from_s",
                 "stop-commands": "stop_commands_at_s",
                 "unknown-frame": "unknown_frame_at_s",
                 "wrong-length": "wrong_length_at_s",
                 "emergency-stop": "emergency_stop_at_s",
                 "encoder-slip": "encoder_slip_at_s"}
        for spec in specs or ():
            if spec.startswith("drop="):
                plan.drop_fraction = float(spec.split("=", 1)[1])
                if not 0.0 <= plan.drop_fraction < 1.0:
                    raise ValueError(f"--inject-fault {spec}: fraction must be in [0, 1)")
                continue
            kind, _, at = spec.partition("@")
            if kind not in names or not at:
                raise ValueError(f"--inject-fault {spec!r}: expected drop=F or one of "
                                 f"{', '.join(k + '@T' for k in names)}")
            setattr(plan, names[kind], float(at))
        return plan

    def describe(self):
        """Short text of the active faults ("none" when the plan is empty)."""
        parts = [f"{f.name}={getattr(self, f.name)}" for f in dataclasses.fields(self)
                 if f.name not in ("seed", "drop_fraction", "encoder_slip_counts")
                 and getattr(self, f.name) is not None]
        if self.drop_fraction > 0.0:
            parts.insert(0, f"drop_fraction={self.drop_fraction} (seed {self.seed})")
        return ", ".join(parts) if parts else "none"


@dataclasses.dataclass
class LinkStatistics:
    """What the host saw on the bus.  Times in s."""

    frames_sent: int = 0
    frames_received: int = 0
    feedback_received: int = 0
    feedback_lost: int = 0         # periods whose feedback never came (counter gaps, timeouts)
    feedback_late: int = 0         # feedback that came after its period (stale or repeated)
    bad_checksum: int = 0
    bad_frames: int = 0            # unknown id, wrong length, incomplete multi-frame
    frames_dropped_injected: int = 0
    commands_dropped_injected: int = 0
    deadline_misses: int = 0       # periods that started more than one period late
    periods_without_feedback: int = 0  # periods that ran on the previous feedback
    periods: int = 0
    enable_to_first_period_s: float = float("nan")  # wall time from enabled to the first command
    loop_cpu_s: float = float("nan")  # CPU time of the harness's process while the loop ran
    gc_collections: int = 0           # garbage-collector passes while the loop ran
    gc_pause_max_s: float = float("nan")  # the longest of them
    # wall time between period starts: the last one, s, and |that - period| counted
    last_period_wall_s: float = float("nan")
    period_jitter: DurationHistogram = dataclasses.field(default_factory=DurationHistogram)
    # command-to-feedback time (lock-step), counted
    round_trip: DurationHistogram = dataclasses.field(default_factory=DurationHistogram)
    # paced: how late each period started against the wall clock's schedule (the time of
    # its event since start_clock), counted: the harness's wake-up latency, as cyclictest
    # measures the host's (timing.harness of summary.json)
    wake_up_latency: DurationHistogram = dataclasses.field(default_factory=DurationHistogram)
    longest_period_wall_s: float = float("nan")   # the longest wall time between two periods

    def add_period_wall(self, wall_s, period_s):
        """Count one period's wall time ``wall_s`` (s) against the period ``period_s``."""
        self.last_period_wall_s = wall_s
        self.period_jitter.add(abs(wall_s - period_s))

    def start_period(self, now, last_period_wall, wall_start, t, period_s, paced):
        """Count a period that starts at wall time ``now`` (perf_counter, s) for run time
        ``t`` (s): its wall time since the last one's start ``last_period_wall`` (None:
        the first, timed from the enable at ``wall_start``), and, paced, a missed
        deadline when it starts more than 1.5 periods after ``t`` (the bridge's event
        runs half a period after the sample t: late by more than a period after that)."""
        if last_period_wall is not None:
            self.add_period_wall(now - last_period_wall, period_s)
            if not self.longest_period_wall_s >= now - last_period_wall:
                self.longest_period_wall_s = now - last_period_wall
        else:
            self.enable_to_first_period_s = now - wall_start
        self.periods += 1
        if paced:
            # due at t + half a period (the bridge's event); a few us early at most, from
            # the Simulator's own real-time origin set just before start_clock: 0 then
            late = now - wall_start - (t + 0.5 * period_s)
            self.wake_up_latency.add(max(0.0, late))
            if late > period_s:
                self.deadline_misses += 1

    def as_dict(self, period_s):
        """Counts plus median / p99 / max of the period jitter and round trip (s; to
        the histograms' 1 us bins)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if not isinstance(getattr(self, f.name), DurationHistogram)}
        out.pop("last_period_wall_s")
        out.pop("longest_period_wall_s")   # in summary.json's timing.harness
        out.update(self.period_jitter.figures("period_jitter"))
        out.update(self.round_trip.figures("round_trip"))
        return out


class _FaultyBus:
    """The bus as the faults of a :class:`FaultPlan` leave it (host side).

    Random drops hit the per-period frames (commands out, feedback in), not
    the heartbeats, so a lock-step run with a seed is reproducible.
    """

    def __init__(self, bus, plan, stats, period_ids):
        self._bus = bus
        self._plan = plan
        self._stats = stats
        self._period_ids = period_ids
        self._rng = np.random.default_rng(plan.seed)

    def _drop(self, msg):
        if (self._plan.drop_fraction > 0.0 and msg.arbitration_id in self._period_ids
                and self._rng.random() < self._plan.drop_fraction):
            self._stats.frames_dropped_injected += 1
            return True
        return False

    def send(self, msg):
        if self._drop(msg):
            self._stats.commands_dropped_injected += 1
            return
        self._bus.send(msg)
        self._stats.frames_sent += 1

    def recv(self, timeout):
        deadline = time.perf_counter() + timeout
        while True:
            msg = self._bus.recv(max(0.0, deadline - time.perf_counter()))
            if msg is None:
                return None
            if msg.is_error_frame:
                continue
            self._stats.frames_received += 1
            if not self._drop(msg):
                return msg


def _corrupted(msg):
    """A copy of ``msg`` with its last payload byte flipped (checksum no longer matches)."""
    data = bytearray(msg.data)
    data[-1] ^= 0xFF
    return can.Message(arbitration_id=msg.arbitration_id, data=bytes(data),
                       is_extended_id=msg.is_extended_id, is_fd=msg.is_fd,
                       bitrate_switch=msg.bitrate_switch)


class HostLink:
    """Send torque commands and collect feedback, once per control period.

    Parameters
    ----------
    bus : can.BusABC
        An open python-can bus (socketcan, virtual, ...); not closed here.
    protocol : ImacProtocol
    can_config : wdpr_hil.config.rig.CanConfig
        Timeouts and error limits (the rig file's ``can`` section).
    period_s : float
        Control period, s.
    mode : "lockstep" or "paced"
    fault_plan : FaultPlan, optional
    identity : (int, int), optional
        (control period in us, 24-bit rig file hash) of the harness
        (``heartbeat_identity(rig)``): sent in its heartbeats, and a rig whose
        heartbeat says otherwise is refused by :meth:`connect`.
    """

    def __init__(self, bus, protocol: ImacProtocol, can_config, period_s, mode,
                 fault_plan=None, identity=(0, 0)):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.protocol = protocol
        self.identity = identity
        self.mode = mode
        self.period_s = period_s
        self.stats = LinkStatistics()
        self.fault_plan = fault_plan or FaultPlan()
        self._cfg = can_config
        period_ids = {i for i, kind in protocol.frame_kinds().items()
                      if kind in ("command", "feedback")}
        self._bus = _FaultyBus(bus, self.fault_plan, self.stats, period_ids)
        self._rig_left_enabled = None
        self._offline = False
        self._lockstep_offset = None  # rig period counter - command counter (lock-step)
        self._assembler = FeedbackAssembler(protocol)
        self._feedback_counter = CounterMonitor()
        self._counter = 0
        self._heartbeat_counter = 0
        self._last_heartbeat_wall = -np.inf
        self._last_period_wall = None
        self._wall_start = None
        self._events_done = set()
        self._missing_streak = 0
        self._last_fresh_wall = time.perf_counter()
        self.last_feedback = None   # the latest fresh feedback
        self.last_rig_status = None  # the latest feedback of any kind (counters, state)
        self.last_torque = np.zeros(NUM_AXES)
        self.enabled = False

    # ---- frames -------------------------------------------------------------------
    def _send_all(self, frames, corrupt=False):
        for msg in frames:
            self._bus.send(_corrupted(msg) if corrupt else msg)

    def _send_heartbeat_if_due(self, state):
        now = time.perf_counter()
        if now - self._last_heartbeat_wall >= self._cfg.heartbeat_period_s:
            self._last_heartbeat_wall = now
            hb = Heartbeat(sender="host", counter=self._heartbeat_counter, state=state,
                           fault=FaultReason.NONE, period_us=self.identity[0],
                           rig_hash=self.identity[1])
            self._heartbeat_counter = (self._heartbeat_counter + 1) % 256
            self._send_all([self.protocol.heartbeat_frame(hb)])

    def _receive(self, timeout_s):
        """Next complete record or None after ``timeout_s``; bad frames counted."""
        deadline = time.perf_counter() + timeout_s
        while True:
            remaining = max(0.0, deadline - time.perf_counter())
            msg = self._bus.recv(remaining)
            if msg is None:
                return None
            try:
                record = self._assembler.feed(msg)
            except FrameError as err:
                if err.kind == "checksum":
                    self.stats.bad_checksum += 1
                else:
                    self.stats.bad_frames += 1
                continue
            if record is not None:
                self._watch(record)
                return record

    def _discard_pending_frames(self):
        """Drop the frames queued while the harness was busy (building, compiling), and
        forget the feedback counter: decoding a backlog would starve the rig of commands.

        A kernel socket drops what overflows its queue, but a python-can-remote server
        queues every frame and delivers the backlog at its own pace: so frames are read
        until one that was sent after this call (their timestamps are wall-clock time,
        ``time.time()``, on socketcan, virtual and remote), none comes within a period,
        or ``BACKLOG_DRAIN_LIMIT_S`` has passed (an interface without timestamps).
        """
        started = time.time()
        deadline = time.perf_counter() + BACKLOG_DRAIN_LIMIT_S
        while time.perf_counter() < deadline:
            msg = self._bus.recv(self.period_s)
            if msg is None or (msg.timestamp and msg.timestamp >= started):
                break
        self._assembler = FeedbackAssembler(self.protocol)
        self._feedback_counter.reset()

    def _watch(self, record):
        """Keep the rig's latest status; remember a rig that reports it is no longer
        enabled (in a status frame or a heartbeat)."""
        if isinstance(record, RigFeedback):
            self.last_rig_status = record
        if (self.enabled and isinstance(record, (RigFeedback, Heartbeat))
                and getattr(record, "sender", "rig") == "rig"
                and record.state != RigState.ENABLED and self._rig_left_enabled is None):
            self._rig_left_enabled = record

    def _accept_feedback(self, fb):
        """Classify a feedback frame by its counter; True if it is fresh."""
        verdict, lost = self._feedback_counter.check(fb.counter)
        if verdict in ("repeated", "stale"):
            self.stats.feedback_late += 1
            return False
        self.stats.feedback_lost += lost
        self.stats.feedback_received += 1
        self.last_feedback = fb
        return True

    # ---- session ------------------------------------------------------------------
    def _command(self, torque, control):
        cmd = TorqueCommand(counter=self._counter, torque_N_m=np.asarray(torque, float),
                            control=control)
        self._counter = (self._counter + 1) % 256
        return self.protocol.command_frames(cmd)

    def connect(self, timeout_s=5.0):
        """Wait for the rig's heartbeat, check that it runs this harness's control period
        and rig file, and clear a latched fault; return its feedback, drives disabled.

        Raises RigLinkError when no rig answers within ``timeout_s`` or the rig's
        heartbeat names another period or rig file (a rig that leaves them 0 is
        not checked).
        """
        deadline = time.perf_counter() + timeout_s
        heard = None
        while heard is None and time.perf_counter() < deadline:
            self._send_heartbeat_if_due(RigState.DISABLED)
            record = self._receive(min(0.05, self._cfg.heartbeat_period_s))
            if isinstance(record, Heartbeat):
                heard = record
        if heard is None:
            raise RigLinkError(f"no rig answered within {timeout_s:g} s (no heartbeat): "
                               "is `wdpr-hil emulate-rig` (or the rig) running on this "
                               "interface and channel?")
        self._check_identity(heard)
        zero = np.zeros(NUM_AXES)
        control = Control.FAULT_RESET if heard.state == RigState.FAULT else Control.DISABLE
        fb = None
        while time.perf_counter() < deadline:
            fb = self._exchange(zero, control) or fb
            if fb is not None and fb.state != RigState.FAULT:
                return fb
            control = Control.FAULT_RESET
            if self.mode == PACED:
                time.sleep(self.period_s)
        raise RigLinkError("the rig did not clear its fault ("
                           + ("no feedback" if fb is None else
                              f"fault {fault_name(fb.fault)}") + ")")

    def _check_identity(self, heartbeat):
        """RigLinkError if the rig's heartbeat says another period or rig file."""
        period_us, rig_hash = self.identity
        if heartbeat.period_us and period_us and heartbeat.period_us != period_us:
            raise RigLinkError(
                f"the rig runs a control period of {heartbeat.period_us / 1e3:g} ms, the "
                f"harness {period_us / 1e3:g} ms: start both with the same rig file and "
                "--period")
        if heartbeat.rig_hash and rig_hash and heartbeat.rig_hash != rig_hash:
            raise RigLinkError(
                f"the rig was started from another rig file (hash {heartbeat.rig_hash:06x}, "
                f"the harness's {rig_hash:06x}): start both with the same rig file")

    def enable(self, holding_torque, timeout_s=1.0):
        """Enable the drives with ``holding_torque`` (8,) N m, the torques that hold the
        platform at home; return the first feedback with the drives enabled."""
        deadline = time.perf_counter() + timeout_s
        fb = None
        self._discard_pending_frames()
        self._last_heartbeat_wall = -np.inf
        while time.perf_counter() < deadline:
            self._send_heartbeat_if_due(RigState.ENABLED)
            fb = self._exchange(holding_torque, Control.ENABLE)
            if fb is not None and fb.state == RigState.ENABLED:
                if self.mode == LOCKSTEP:
                    self._lockstep_offset = (fb.counter - (self._counter - 1)) % 256
                self.enabled = True
                self._missing_streak = 0
                self._last_fresh_wall = time.perf_counter()
                self._wall_start = time.perf_counter()
                self._last_period_wall = None
                return fb
            if self.mode == PACED:
                time.sleep(0.5 * self.period_s)
        self.disable()
        state = "no feedback" if fb is None else \
            f"state {RigState(fb.state).name}, fault {fault_name(fb.fault)}"
        raise RigLinkError(f"the rig did not enable its drives ({state})")

    def _exchange(self, torque, control, corrupt=False, send=True):
        """Send one command; return the fresh feedback of this period or None."""
        sent_at = time.perf_counter()
        if send:
            self._send_all(self._command(torque, control), corrupt=corrupt)
        if self.mode == LOCKSTEP:
            # The rig advances one period per accepted command (n + 1 on a counter gap of
            # n + 1), so its period counter keeps a fixed offset to the command counter:
            # only the feedback of the command just sent is this period's; an older one
            # (the answer to a command whose reply timed out) is late.
            expected = None
            if self._lockstep_offset is not None:
                expected = (self._counter - 1 + self._lockstep_offset) % 256
            deadline = sent_at + self._cfg.lockstep_timeout_s
            while True:
                record = self._receive(max(0.0, deadline - time.perf_counter()))
                if record is None:
                    return None
                if not isinstance(record, RigFeedback):
                    continue
                if expected is not None and record.counter != expected:
                    self.stats.feedback_late += 1
                    continue
                if self._accept_feedback(record):
                    self.stats.round_trip.add(time.perf_counter() - sent_at)
                    return record
        # paced: take the newest feedback that came; if none yet, wait a little for it
        # (up to PACED_FEEDBACK_WAIT of a period), so the host stays in step with the rig
        fresh = None
        wait_until = sent_at + PACED_FEEDBACK_WAIT * self.period_s
        while True:
            timeout = 0.0 if fresh is not None else max(0.0, wait_until - time.perf_counter())
            record = self._receive(timeout)
            if record is None:
                return fresh
            if isinstance(record, RigFeedback) and self._accept_feedback(record):
                fresh = record

    def _due(self, name, at_s, t):
        if at_s is None or t < at_s or name in self._events_done:
            return False
        self._events_done.add(name)
        return True

    def _inject_events(self, t):
        plan = self.fault_plan
        if self._due("unknown", plan.unknown_frame_at_s, t):
            unused = max(self.protocol.frame_kinds()) + 1
            self._bus.send(can.Message(arbitration_id=unused, data=bytes(8),
                                       is_extended_id=False))
        if self._due("length", plan.wrong_length_at_s, t):
            # the frame the next command would be, cut short (its counter is not used up)
            frame = self.protocol.command_frames(TorqueCommand(
                counter=self._counter, torque_N_m=self.last_torque, control=Control.ENABLE))[0]
            short = frame.data[:-1] if len(frame.data) <= 8 else frame.data[:8]
            self._bus.send(can.Message(arbitration_id=frame.arbitration_id, data=short,
                                       is_extended_id=False, is_fd=frame.is_fd,
                                       bitrate_switch=frame.bitrate_switch))
        if self._due("estop", plan.emergency_stop_at_s, t):
            self.emergency_stop()

    def start_clock(self):
        """Run time 0 is now (call when the Simulator starts pacing to real time)."""
        self._wall_start = time.perf_counter()
        self._last_period_wall = None

    @contextlib.contextmanager
    def offline(self):
        """Within this block :meth:`step` sends nothing, counts nothing and returns the
        last feedback again (the harness runs its Diagram on a scratch context to warm
        up every code path but the bus)."""
        self._offline = True
        try:
            yield self
        finally:
            self._offline = False

    def step(self, t, torque):
        """One control period at run time ``t`` (s): send ``torque`` (8,) N m, get feedback.

        Returns the fresh RigFeedback, or None when this period's feedback is
        missing (the caller predicts it from the last one).  Raises RigLinkError, after
        disabling the drives, when feedback is missing for
        the bus file's feedback watchdog (lock-step: that many periods in a row,
        rounded up; paced: that long in wall time) or the rig reports any state but
        ENABLED.
        """
        if self._offline:
            return self.last_feedback
        now = time.perf_counter()
        self.stats.start_period(now, self._last_period_wall, self._wall_start, t,
                                self.period_s, self.mode == PACED)
        self._last_period_wall = now
        self.last_torque = np.asarray(torque, float)
        self._send_heartbeat_if_due(RigState.ENABLED)
        self._inject_events(t)
        plan = self.fault_plan
        send = plan.stop_commands_at_s is None or t < plan.stop_commands_at_s
        corrupt = plan.corrupt_checksum_from_s is not None and t >= plan.corrupt_checksum_from_s
        fb = self._exchange(torque, Control.ENABLE, corrupt=corrupt, send=send)
        gone = self._rig_left_enabled
        if gone is not None:
            self.disable()
            raise RigLinkError(
                f"rig left ENABLED at t = {t:.3f} s: state {RigState(gone.state).name}, fault "
                f"{fault_name(gone.fault)}" + (f" on axis {gone.fault_axis}"
                                               if getattr(gone, "fault_axis", 0) else "")
                + "; drives disabled")
        watchdog = self._cfg.feedback_timeout
        slip_at = plan.encoder_slip_at_s
        if fb is not None and slip_at is not None and t >= slip_at:
            counts = fb.position_counts.copy()
            counts[0] += plan.encoder_slip_counts
            fb = dataclasses.replace(fb, position_counts=counts)
        if fb is None:
            self._missing_streak += 1
            self.stats.periods_without_feedback += 1
            # lock-step: periods without feedback; paced: wall time without feedback (a
            # host that catches up after a stall runs periods faster than the rig answers)
            silent_s = time.perf_counter() - self._last_fresh_wall
            if (self._missing_streak >= watchdog.periods_at(self.period_s)
                    if self.mode == LOCKSTEP else silent_s > watchdog.seconds_at(self.period_s)):
                self.disable()
                raise RigLinkError(
                    f"no fresh feedback for {self._missing_streak} control periods "
                    f"({silent_s * 1e3:.1f} ms) at t = {t:.3f} s (limit "
                    f"{watchdog.describe(self.period_s, self.mode == LOCKSTEP)}): link or rig lost; drives disabled")
            return None
        self._missing_streak = 0
        self._last_fresh_wall = time.perf_counter()
        return fb

    def emergency_stop(self):
        """Send the emergency-stop frame (highest priority)."""
        self._bus.send(self.protocol.emergency_stop_frame(EmergencyStop(counter=self._counter)))

    def disable(self, repeats=3):
        """Command DISABLE with zero torque a few times (best effort, never raises)."""
        zero = np.zeros(NUM_AXES)
        for _ in range(repeats):
            try:
                self._send_all(self._command(zero, Control.DISABLE))
            except can.CanError:
                pass
            if self.mode == LOCKSTEP:
                try:
                    self._receive(min(0.01, self._cfg.lockstep_timeout_s))
                except can.CanError:
                    pass
        self.enabled = False


def open_bus(interface, channel, protocol):
    """A python-can Bus on ``interface``/``channel``, CAN FD when the protocol is, that
    does not hand back its own frames (both ends of the link open theirs so).

    Raises RigLinkError when the bus cannot be reached (e.g. no python-can-remote
    server listening at a ``remote`` channel's address).
    """
    try:
        return can.Bus(interface=interface, channel=channel, fd=protocol.is_fd,
                       receive_own_messages=False)
    except OSError as err:
        raise RigLinkError(f"cannot open the CAN bus {interface}:{channel} ({err})") from err


def fault_name(code):
    """Name of a FaultReason code (or "code N" for one the protocol does not know)."""
    try:
        return FaultReason(code).name
    except ValueError:
        return f"code {code}"
