"""Run the controller Diagram against the rig over CAN (HIL).

The same controller subsystem as in simulation (``build_controller_subsystem``)
is wired to a :class:`drake_systems.can_bridge.CanBridge` instead of the
drives and the plant.  The bridge talks to the link of the bus file's profile
(:mod:`wdpr_hil.runs.hil_link`: the IMAC-style controller's DBC, or CiA 402
drives over CANopen), the same ports either way.  The run refuses to start when
a channel of the bus would be overloaded, builds and warms up its Diagram before it
opens the bus (a minute on a fresh machine, while the numba kernels compile: nothing on
the bus may wait for that), enables the drives through the link, runs paced to the wall
clock (``paced``) or as fast as the rig answers (``lockstep``), and always ends with the
drives disabled, whatever stopped it.
"""

import contextlib
import dataclasses
import gc
import os
import sys
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_systems.can_bridge import CanBridge
from wdpr_hil.can.host_link import LINK_STATUS_FIELDS, LOCKSTEP, LinkStatistics, RigLinkError
from wdpr_hil.can.protocol import NUM_AXES, FaultReason, RigFeedback, RigState
from drake_systems.signal_logger import add_signal_logger
from drake_systems.simulation_diagram import (add_trajectory_and_controller,
                                              controller_log_ports, home_tensions)
from wdpr_hil.can.bus_load import bus_load_for_bus, require_channels_capacity
from wdpr_hil.runs import hil_link
from wdpr_hil.model.pose_estimation import EncoderPoseEstimator
from wdpr_hil.log.block_layout import BlockLayout
from wdpr_hil.runs.simulation import (BlockCollector, RunResult, advance_with_checks,
                                      WARM_UP_PERIODS, divergence_reason, freeze_heap,
                                      warm_up_diagram)
from wdpr_hil.runs.cyclictest import fifo_permission_hint, fifo_refusal
from wdpr_hil.runs.host_probe import MODES as PROBE_MODES, OFF, AROUND_ONLY, HostProbe, loop_cpu
from wdpr_hil.runs.loop_timing import harness_figures, harness_share_us, not_measured
from wdpr_hil.runs.rt_hygiene import (AllocatedBlocks, heap_frozen, locked_memory, pinned_to,
                                      scheduling_step)


@dataclasses.dataclass
class HilSettings:
    """How to reach the rig and how to run against it."""

    interface: str                # python-can interface, e.g. "socketcan", "virtual"
    channel: str                  # e.g. "vcan0"; one per channel of the bus file: "vcan0,vcan1,..."
    mode: str = LOCKSTEP          # "lockstep" or "paced"
    connect_timeout_s: float = 10.0
    compensate_stretch: bool = True  # wire stretch from the commanded tensions (else home's)
    realtime_priority: int = 0    # SCHED_FIFO priority of the loop while the drives are on (0: none)
    # paced: cyclictest beside the loop (or before and after it) and before it for the
    # pre-flight (wdpr_hil.runs.host_probe): "auto", "around" (before and after only) or "off"
    host_probe: str = "off"
    host_probe_cpu: int | None = None       # the CPU it measures on beside the loop (None: its rule)
    host_probe_before_s: float | None = None  # s before the loop (None: the rules file's)
    # CiA 402: a drive in Fault gets a fault reset before the enable (False: refused)
    reset_faults: bool = True

    @property
    def all_channels(self):
        """The python-can channel of each bus channel, in the bus file's order."""
        return tuple(c.strip() for c in self.channel.split(","))


def build_hil_diagram(rig, gains, trajectory, link, first_feedback, jacobian_table=None,
                      compensate_stretch=True):
    """Trajectory -> controller -> CanBridge -> controller, with a signal logger.

    Returns (diagram, bridge, logger), logger a
    :class:`drake_systems.signal_logger.SignalLogger`; the logged groups are those of the
    simulation that the harness can know on a rig (the pose is the encoder
    estimate) plus ``link_status``.
    """
    T0 = home_tensions(rig, gains)
    builder = DiagramBuilder()
    desired_state, controller = add_trajectory_and_controller(builder, rig, gains, trajectory, T0,
                                                       jacobian_table)
    estimator = EncoderPoseEstimator.for_rig(rig, T0)
    bridge = builder.AddNamedSystem("can_bridge", CanBridge(
        rig, link, estimator, first_feedback, rig.home_pose, compensate_stretch))
    builder.Connect(controller.GetOutputPort("motor_torque_command"),
                    bridge.motor_torque_command_input)
    builder.Connect(controller.GetOutputPort("commanded_tension"),
                    bridge.commanded_tension_input)
    builder.Connect(bridge.measured_state_output, controller.GetInputPort("measured_state"))
    builder.Connect(bridge.motor_velocity_output, controller.GetInputPort("motor_velocity"))
    ports = {
        "desired_state": desired_state,
        "measured_state": bridge.measured_state_output,
        "motor_angle": bridge.motor_angle_output,
        "motor_velocity": bridge.motor_velocity_output,
        "applied_torque": bridge.applied_torque_output,
        **controller_log_ports(controller),
        "link_status": bridge.link_status_output,
    }
    logger = add_signal_logger(builder, ports, rig.period_s)
    diagram = builder.Build()
    diagram.set_name("wdpr_hil")
    return diagram, bridge, logger


def warm_up(diagram, link, period_s, periods=WARM_UP_PERIODS):
    """Run the Diagram for a few periods on a scratch context, the link offline.

    Every first call of the run (numba kernels loaded or compiled for exactly
    the run's argument types, Drake's and Python's first-time paths) happens
    here, before the drives are enabled, where otherwise the first control periods
    would miss the rig's watchdog: up to a second in a slow guest such as
    user-mode-linux.  The compiling itself (a minute with an empty numba cache) is
    done before the bus is opened, by :func:`warm_up_before_the_bus`.
    """
    with link.offline():
        warm_up_diagram(diagram, period_s, periods)


class RestingLink:
    """A stand-in for the link while the harness warms up before it opens the bus: the
    rig at rest at home (encoder counts zero, the holding torques applied), nothing sent.

    It has what :class:`drake_systems.can_bridge.CanBridge` calls (``step``, ``stats``,
    ``disable``) and ``offline`` for :func:`warm_up`.
    """

    def __init__(self, holding_torque):
        self.stats = LinkStatistics()
        zeros = np.zeros(NUM_AXES, dtype=np.int64)
        self.feedback = RigFeedback(
            counter=0, position_counts=zeros.copy(), velocity_rad_s=np.zeros(NUM_AXES),
            applied_torque_N_m=np.asarray(holding_torque, float), drive_status=zeros.copy(),
            state=RigState.DISABLED, fault=FaultReason.NONE, fault_axis=0, commands_lost=0,
            checksum_errors=0, counter_errors=0, bad_frames=0)

    def step(self, _t, _torque):
        return self.feedback

    def disable(self):
        pass

    @contextlib.contextmanager
    def offline(self):
        yield self


def warm_up_before_the_bus(rig, gains, trajectory, jacobian_table=None,
                           compensate_stretch=True):
    """Build the run's Diagram on a :class:`RestingLink` and warm it up, before the bus
    is opened.

    The first calls of a run (numba kernels compiled for the run's argument types: a
    minute on a fresh machine; Drake's first-time paths) happen here, where nothing
    waits: once the harness has connected, the rig watches it (an emulator that idles
    out, a python-can-remote server that queues every frame the harness does not read,
    a command watchdog as soon as the drives are enabled).  What follows the connect
    then costs well under a second natively (measured: the run's own Diagram 7 ms, its
    warm-up 7 ms, freezing the heap 0.2-0.5 s).  Measured with an empty numba cache
    here: this warm-up 35 s.
    """
    link = RestingLink(rig.mu * home_tensions(rig, gains))
    diagram, _, _ = build_hil_diagram(rig, gains, trajectory, link, link.feedback,
                                      jacobian_table, compensate_stretch)
    warm_up(diagram, link, rig.period_s)


class GcPauses:
    """The garbage collector's passes while the block runs: how many, and the longest
    and total pause (``gc.callbacks``).

    Attributes
    ----------
    collections : int
    max_s, total_s : float
        Longest and summed pause, s.
    """

    def __init__(self):
        self.collections = 0
        self.max_s = 0.0
        self.total_s = 0.0
        self._started = None

    def _callback(self, phase, _info):
        if phase == "start":
            self._started = time.perf_counter()
        elif self._started is not None:
            pause = time.perf_counter() - self._started
            self._started = None
            self.collections += 1
            self.total_s += pause
            self.max_s = max(self.max_s, pause)

    def __enter__(self):
        gc.callbacks.append(self._callback)
        return self

    def __exit__(self, *_):
        gc.callbacks.remove(self._callback)


@contextlib.contextmanager
def realtime_scheduling(priority, who="wdpr-hil", stream=sys.stderr):
    """Run the block with the calling thread under SCHED_FIFO at ``priority``, then give
    it back its former policy.

    Only the control loop wants it: building and warming up the Diagram under SCHED_FIFO
    starves every normal thread on a one-CPU host for as long, among them an emulator's
    log thread, which may hold the emulator's interpreter lock (seen in
    user-mode-linux: the emulator's loop stopped for 445 ms while the harness warmed up).

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority, 1-99; 0 leaves the scheduling alone.
    who : str
        Name in the line written to ``stream`` when the system refuses (no root, no
        CAP_SYS_NICE); the block then runs with normal scheduling.
    stream : text stream

    Yields
    ------
    bool
        True when the block runs under SCHED_FIFO.
    """
    if priority <= 0:
        yield False
        return
    try:
        former = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as err:
        print(f"{who}: {fifo_permission_hint(priority, err)}; the loop runs under normal "
              "scheduling", file=stream)
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, *former)


def _paced_timing(probe, stats, period_s, hygiene):
    """summary.json's ``timing`` of a paced run (:mod:`wdpr_hil.runs.loop_timing`)."""
    timing = {"period_s": period_s,
              "host": (probe.finish() if probe is not None
                       else not_measured("host probe off (--host-probe off)")),
              "harness": harness_figures(stats, period_s)}
    timing["harness_minus_host_us"] = harness_share_us(timing)
    timing["preflight"] = (probe.preflight if probe is not None
                           else {"measured": False, "reason": "host probe off"})
    timing["hygiene"] = [step.as_dict() for step in hygiene]
    return timing


def bus_statistics(link, settings, rig, load_reports):
    """The bus figures of a run for ``summary.json`` (``bus_load``: the most loaded
    channel's; ``bus_load_per_channel`` with more than one)."""
    stats = link.stats.as_dict(rig.period_s)
    loads = {"bus_load": max(r.load for r in load_reports)}
    if len(load_reports) > 1:
        loads["bus_load_per_channel"] = [r.load for r in load_reports]
    return {"interface": settings.interface, "channel": settings.channel,
            "mode": settings.mode, "bus_name": rig.bus.name, "bus_file": rig.bus.path,
            "profile": rig.bus.profile, "variant": rig.bus.variant,
            "bitrate": rig.bus.bitrate, "data_bitrate": rig.bus.data_bitrate,
            **loads, "period_s": rig.period_s,
            "fault_plan": link.fault_plan.describe(), **stats,
            **hil_link.drives_side_statistics(link)}


def run_hil(rig, gains, trajectory, duration_s, acceptance, settings, fault_plan=None,
            jacobian_table=None, progress=sys.stderr, bus=None, on_check=None,
            on_block=None, block_s=0.1, progress_every_s=1.0):
    """Run the loop against the rig for ``duration_s`` s.

    Returns (RunResult, bus statistics dict).  Raises
    :class:`wdpr_hil.can.bus_load.BusOverloadError` before anything is sent when
    the configuration would overload the bus, ConfigError before the link opens when a
    paced run's watchdog of the bus file is not longer than the control period, and
    RigLinkError when the rig cannot be enabled.  After the drives were enabled, every
    way the run can end (completed, diverged, link lost, rig fault, an error) returns normally
    with the reason in ``stop_reason`` and the drives disabled.
    ``bus`` (optional) is an already open bus (it is not closed here).
    ``on_check(t)`` (optional) is called every check interval with the run time.
    ``on_block(times, data, layout)`` (optional) receives the logged samples every
    ``block_s`` s of run time, raw, which the logger then forgets (a live log; the
    result's ``times`` and ``signals`` are None), as in
    :func:`wdpr_hil.runs.simulation.run_simulation`.
    """
    load_reports = bus_load_for_bus(rig.bus, rig.period_s)
    require_channels_capacity(load_reports)
    paced = settings.mode != LOCKSTEP
    if paced:  # a lock-step link counts periods, not wall time
        rig.bus.check_watchdogs(rig.period_s)
    if settings.host_probe not in PROBE_MODES:
        raise ValueError(f"host_probe must be one of {PROBE_MODES}, got {settings.host_probe!r}")
    probe = None
    if paced and settings.host_probe != OFF:   # a bad --host-probe-cpu refused here
        from wdpr_hil import defaults
        from wdpr_hil.config.host_check import load_host_check
        rules = load_host_check(defaults.resolve_input("host_check",
                                                       defaults.DEFAULT_HOST_CHECK))
        probe = HostProbe(rig, rules, settings.realtime_priority,
                          settings.host_probe_before_s, settings.host_probe_cpu,
                          stream=progress if progress is not None else sys.stderr,
                          around=settings.host_probe == AROUND_ONLY)
    warm_up_before_the_bus(rig, gains, trajectory, jacobian_table, settings.compensate_stretch)
    if not paced:
        with hil_link.open_link(rig, settings, fault_plan, bus) as link:
            result, stats = _run_on_link(link, rig, gains, trajectory, duration_s, acceptance,
                                         settings, jacobian_table, progress, on_check,
                                         on_block, block_s, progress_every_s, load_reports)
        stats["timing"] = {"period_s": rig.period_s, "mode": LOCKSTEP,
                           "host": not_measured("lock-step: the loop waits for the rig, "
                                                "not the wall clock")}
        return result, stats
    if probe is not None:   # before the bus: nothing waits for it
        probe.run_before()
    try:
        # the whole process's memory locked before the bus is opened (it costs 0.15 s)
        with locked_memory() as memory_step:
            hygiene = [memory_step]
            with hil_link.open_link(rig, settings, fault_plan, bus) as link:
                result, stats = _run_on_link(link, rig, gains, trajectory, duration_s,
                                             acceptance, settings, jacobian_table, progress,
                                             on_check, on_block, block_s, progress_every_s,
                                             load_reports, probe, hygiene)
    finally:   # a rig that did not enable, an error: no cyclictest left running
        if probe is not None:
            probe.stop_beside()
    stats["timing"] = _paced_timing(probe, link.stats, rig.period_s, hygiene)
    return result, stats


def _run_on_link(link, rig, gains, trajectory, duration_s, acceptance, settings,
                 jacobian_table, progress, on_check, on_block, block_s, progress_every_s,
                 load_reports, probe=None, hygiene=None):
    """:func:`run_hil` on an open link; a paced run's hygiene steps are appended to
    ``hygiene`` (a list), its probe beside the loop started and stopped."""
    T0 = home_tensions(rig, gains)
    first = link.connect(timeout_s=settings.connect_timeout_s)
    diagram, bridge, logger = build_hil_diagram(rig, gains, trajectory, link, first,
                                                 jacobian_table, settings.compensate_stretch)
    simulator = Simulator(diagram)
    if settings.mode != LOCKSTEP:
        simulator.set_target_realtime_rate(1.0)
    context = simulator.get_mutable_context()
    bridge_context = bridge.GetMyContextFromRoot(context)
    warm_up(diagram, link, rig.period_s)
    freeze_heap()
    simulator.Initialize()
    paced = hygiene is not None
    if paced:
        hygiene.append(heap_frozen())
    if probe is not None:
        probe.start_beside(duration_s)
    cpu = loop_cpu(os.sched_getaffinity(0)) if paced else None
    with (pinned_to(cpu) if paced else contextlib.nullcontext()) as affinity, \
            realtime_scheduling(settings.realtime_priority) as under_fifo:
        if paced:
            hygiene += [affinity, scheduling_step(
                settings.realtime_priority, under_fifo,
                "" if under_fifo or settings.realtime_priority <= 0
                else fifo_refusal(settings.realtime_priority))]
        hil_link.enable(link, rig.mu * T0, settings)
        simulator.ResetStatistics()  # the real-time pacing counts from here
        link.start_clock()
        try:

            def check(t):
                if on_check is not None:
                    on_check(t)
                X = bridge.measured_state_output.Eval(bridge_context)[:6]
                return divergence_reason(X, trajectory.evaluate(t)[0], acceptance)

            layout = BlockLayout(columns=dict(logger.layout),
                                 pose_from_measured_state=True)

            def drain(_t):
                times, data = logger.take_raw(context)
                if len(times):
                    deliver(times, data, layout)

            blocks = BlockCollector() if on_block is None else None
            deliver = blocks.add if on_block is None else on_block
            cpu_start = time.process_time()
            with GcPauses() as pauses, AllocatedBlocks() as blocks_kept:
                diverged, reason, wall = advance_with_checks(
                    simulator, duration_s, check, progress=progress,
                    progress_every_s=progress_every_s, drain=drain, drain_every_s=block_s)
            link.stats.loop_cpu_s = time.process_time() - cpu_start
            link.stats.gc_collections = pauses.collections
            link.stats.gc_pause_max_s = pauses.max_s
            if paced:
                hygiene.append(blocks_kept.step(link.stats.periods))
        finally:
            link.disable()
            if probe is not None:
                probe.stop_beside()
    times, signals = (None, None) if blocks is None else blocks.joined()
    result = RunResult(times=times, signals=signals,
                       simulated_s=float(context.get_time()), wall_time_s=wall,
                       diverged=diverged, stop_reason=reason)
    return result, bus_statistics(link, settings, rig, load_reports)


__all__ = ["HilSettings", "run_hil", "build_hil_diagram", "RigLinkError", "LINK_STATUS_FIELDS"]
