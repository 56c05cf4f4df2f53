"""Run the closed-loop simulation with progress, divergence stop and no lost data."""

import dataclasses
import gc
import math
import sys
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_systems.simulation_diagram import build_simulation_diagram
from wdpr_hil.errors import RunStopped


@dataclasses.dataclass
class RunResult:
    """What a run produced, whatever way it ended.

    ``signals`` maps a signal group name (see ``build_simulation_diagram``) to
    an (n, k) array sampled at ``times`` (s), one row per control period.
    """

    times: np.ndarray
    signals: dict
    simulated_s: float
    wall_time_s: float
    diverged: bool
    stop_reason: str          # "completed", "diverged: ...", "error: ..."


def _progress_line(t, duration, wall, stream):
    rtf = t / wall if wall > 0 else float("nan")
    end = "" if getattr(stream, "isatty", lambda: False)() else "\n"
    start = "\r" if not end else ""
    return f"{start}  simulated {t:6.2f} / {duration:.2f} s   realtime factor {rtf:5.1f}{end}"


def divergence_reason(pose, desired_pose, acceptance):
    """Why the run must stop (str), or None while the errors are bounded."""
    if not np.all(np.isfinite(pose)):
        return "non-finite pose"
    e = pose - desired_pose
    if np.max(np.abs(e[:3])) > acceptance.divergence_position_error_m:
        return (f"position error {np.max(np.abs(e[:3])):.3g} m > "
                f"{acceptance.divergence_position_error_m} m")
    if np.max(np.abs(e[3:])) > acceptance.divergence_attitude_error_rad:
        return (f"attitude error {np.degrees(np.max(np.abs(e[3:]))):.3g} deg > "
                f"{np.degrees(acceptance.divergence_attitude_error_rad):.3g} deg")
    return None


def advance_with_checks(simulator, duration_s, check, check_every_s=0.05,
                        progress=sys.stderr, progress_every_s=1.0, initialize=False,
                        drain=None, drain_every_s=0.1):
    """Advance ``simulator`` to ``duration_s`` with one ``AdvanceTo``, checking from a
    Drake monitor (``Simulator.set_monitor``).

    The monitor runs after every simulator step.  It calls ``check(t)`` at the first
    step that ends at or after each multiple of `check_every_s` past the start time
    (every step if `check_every_s` <= 0) and at `duration_s`; a reason (str) returned
    by ``check`` ends the run there (``EventStatus.ReachedTermination``).  It also
    writes the progress line to `progress`, at most once per `progress_every_s` of
    wall time, and once more at the end.

    The monitor only reads the context, so the simulator takes exactly the steps of a
    plain ``AdvanceTo(duration_s)``: results are bit-identical to those of the former
    loop of 50-ms ``AdvanceTo`` chunks (the diagrams are discrete-time, so a step ends
    at each event time whatever the ``AdvanceTo`` boundaries).  A check no longer falls
    on a chunk boundary but on the step ending there or just after, so where the
    control period does not divide `check_every_s` a divergence is reported at that
    step's time (up to one period later, same state); with a smaller `check_every_s`
    (0: every step) a divergence is detected earlier, by up to `check_every_s`.  The
    run ends at `duration_s` itself: the former chunks summed 0.05 s steps and could
    stop a few 1e-15 s short (2.9999999999999973 for 3 s), without the last sample.

    Parameters
    ----------
    simulator : pydrake.systems.analysis.Simulator
        Its monitor is replaced for the call and cleared afterwards.
    duration_s : float
        End time, s of simulated (run) time.
    check : callable
        ``check(t)`` with ``t`` in s; returns None, or the reason (str) the run diverged.
    check_every_s : float, optional
        Simulated time between checks, s (default 0.05).
    progress : text stream or None, optional
        Where the progress line goes (None: silent).
    progress_every_s : float, optional
        Least wall time between two progress lines, s (default 1.0).
    initialize : bool, optional
        Call ``simulator.Initialize()`` first, inside the same protection.
    drain : callable, optional
        ``drain(t)``, called from the monitor at the first step that ends at or after
        each multiple of `drain_every_s` (s of run time) past the start, and once more
        when the run ends, however it ends (exceptions included): where a run hands
        what its logger holds to its log.  An exception it raises ends the run as an
        error (or propagates, from the last call).
    drain_every_s : float, optional
        Run time between two drains, s (default 0.1).

    Returns
    -------
    diverged : bool
        True if a check found a reason or an exception ended the run.
    stop_reason : str
        ``"completed"``, ``"diverged: <why> at t = <t> s"``, ``"stopped: <message>"``
        (a :class:`RunStopped` raised inside; a system of the diagram that ends the
        simulation itself gives ``"stopped: <its message> at t = <t> s"``),
        ``"stopped: interrupted (Ctrl-C) at t = <t> s"`` or ``"error: <type>:
        <message>"`` (any other exception: reported, never re-raised, so the caller
        keeps what was logged).
    wall_time_s : float
        Wall time of the call, s.
    """
    context = simulator.get_context()
    system = simulator.get_system()
    diverged, reason = False, "completed"
    wall_start = time.perf_counter()
    start_t = context.get_time()
    checks_done = 0          # checks are due at start_t + k * check_every_s, k = 1, 2, ...
    drains_done = 0          # drains are due at start_t + k * drain_every_s
    found = None             # (reason, t) of the check that ended the run
    last_line = wall_start

    def write_progress(t):
        progress.write(_progress_line(t, duration_s, time.perf_counter() - wall_start,
                                      progress))
        progress.flush()

    def monitor(root_context):
        nonlocal checks_done, drains_done, found, last_line
        t = root_context.get_time()
        if t <= start_t:
            return EventStatus.Succeeded()   # Initialize(): no check at the start
        if drain is not None and t >= start_t + (drains_done + 1) * drain_every_s - 1e-12:
            drains_done = max(drains_done + 1,
                              math.floor((t - start_t) / drain_every_s + 1e-9))
            drain(t)
        due = (check_every_s <= 0 or t >= duration_s - 1e-12
               or t >= start_t + (checks_done + 1) * check_every_s - 1e-12)
        if due:
            if check_every_s > 0:
                checks_done = max(checks_done + 1,
                                  math.floor((t - start_t) / check_every_s + 1e-9))
            why = check(t)
            if why is not None:
                found = (why, t)
                return EventStatus.ReachedTermination(system, why)
        if progress is not None and time.perf_counter() - last_line >= progress_every_s:
            last_line = time.perf_counter()
            write_progress(t)
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    try:
        if initialize:
            simulator.Initialize()
        status = None
        if context.get_time() < duration_s - 1e-12:
            status = simulator.AdvanceTo(duration_s)
        if found is not None:
            diverged, reason = True, f"diverged: {found[0]} at t = {found[1]:.3f} s"
        elif status is not None and (status.reason()
                                     == status.ReturnReason.kReachedTerminationCondition):
            reason = f"stopped: {status.message()} at t = {context.get_time():.3f} s"
    except RunStopped as err:
        reason = f"stopped: {err}"
    except KeyboardInterrupt:
        reason = f"stopped: interrupted (Ctrl-C) at t = {context.get_time():.3f} s"
    except Exception as err:  # keep what was logged; report instead of crashing
        diverged, reason = True, f"error: {type(err).__name__}: {err}"
    finally:
        simulator.clear_monitor()
        wall = time.perf_counter() - wall_start
        if drain is not None:
            drain(context.get_time())
        if progress is not None:
            write_progress(context.get_time())
            if getattr(progress, "isatty", lambda: False)():
                progress.write("\n")
    return diverged, reason, wall


def freeze_heap():
    """Collect, then move every object alive now out of the garbage collector's reach
    (``gc.freeze``): later collections no longer walk the large Drake / numba heap, so
    they stop costing milliseconds in the middle of a run (a HIL run's control period;
    a simulation's realtime factor: 10-20 % with the command line's imports)."""
    gc.collect()
    gc.freeze()


# Periods a Diagram runs on a scratch context before a run (see warm_up_diagram).
WARM_UP_PERIODS = 5


def warm_up_diagram(diagram, period_s, periods=WARM_UP_PERIODS):
    """Run ``diagram`` for ``periods`` periods of ``period_s`` s on a scratch context.

    Every first call of a run (numba kernels loaded from their cache, or compiled, for
    exactly the run's argument types; Drake's and Python's first-time paths) happens
    here rather than in the run's first periods: some 60 ms with a warm cache, a minute
    with an empty one.  The run's own Context is untouched (all state of the systems
    lives in Contexts; the pose sensor's noise memo is a cache of a pure function).
    """
    scratch = Simulator(diagram)
    scratch.Initialize()
    scratch.AdvanceTo(periods * period_s)


def run_simulation(rig, gains, trajectory, duration_s, acceptance, wire_model="elastic",
                   external_wrench=None, check_every_s=0.05, progress=sys.stderr,
                   progress_every_s=1.0, jacobian_table=None, plant_rig=None,
                   period_jitter=None, on_block=None, block_s=0.1, aero=None):
    """Simulate ``duration_s`` seconds; stop early (cleanly) on divergence.

    ``plant_rig``, ``external_wrench`` (6,) N, N m or ``aero`` (a
    :class:`wdpr_hil.config.aero.AeroLoading`, the aerodynamic load: then the signals
    have ``aero_applied`` too) and ``period_jitter`` make the plant differ from the
    controller's rig (see ``build_simulation_diagram``).

    Any exception inside the simulator is caught and reported in
    ``stop_reason``; the signals logged up to that moment are returned.
    ``progress`` is a text stream for a progress line (None: silent), written at most
    every ``progress_every_s`` s of wall time; the divergence check runs every
    ``check_every_s`` s of simulated time (see :func:`advance_with_checks`).
    ``jacobian_table`` (optional) makes the controller use the offline table.

    ``on_block`` (optional): ``on_block(times, data, layout)`` receives what the logger
    held every ``block_s`` s of run time and at the end, raw (``data`` (n, width), the
    muxed samples; ``layout`` a :class:`wdpr_hil.log.block_layout.BlockLayout`), and
    the logger forgets it, so the run's memory stays flat (a live log,
    :mod:`wdpr_hil.runs.live_log`); the result's ``times`` and ``signals`` are then
    None.  Without it the blocks are kept and the result holds every signal.

    The Diagram is built for this one run (:func:`simulate_on` runs a built one on a
    Context of its own, as a campaign's worker does for each drawn plant).
    """
    sd = build_simulation_diagram(rig, gains, trajectory, wire_model, external_wrench,
                                  jacobian_table=jacobian_table, plant_rig=plant_rig,
                                  period_jitter=period_jitter, aero=aero)
    warm_up_diagram(sd.diagram, rig.period_s)   # the loop's wall time is the loop's
    return simulate_on(sd, sd.diagram.CreateDefaultContext(), trajectory, duration_s,
                       acceptance, check_every_s=check_every_s, progress=progress,
                       progress_every_s=progress_every_s, on_block=on_block,
                       block_s=block_s)


def simulate_on(sd, context, trajectory, duration_s, acceptance, check_every_s=0.05,
                progress=sys.stderr, progress_every_s=1.0, on_block=None, block_s=0.1):
    """Simulate the built Diagram ``sd`` (a
    :class:`drake_systems.simulation_diagram.SimulationDiagram`, warmed up:
    :func:`warm_up_diagram`) from ``context``, a Context of its own that nothing has
    run yet (``sd.diagram.CreateDefaultContext()``: the plant ``sd`` was built with, or
    ``sd.create_context(...)``: another drawn plant), for ``duration_s`` seconds;
    :func:`run_simulation`'s loop, whose other arguments it takes.  ``context`` is
    advanced; the Diagram itself holds nothing of the run.

    Returns
    -------
    RunResult
    """
    freeze_heap()
    simulator = Simulator(sd.diagram, context)
    context = simulator.get_mutable_context()
    plant_context = sd.plant.GetMyContextFromRoot(context)
    blocks = BlockCollector() if on_block is None else None
    deliver = blocks.add if on_block is None else on_block

    def check(t):
        X = sd.plant.pose_output.Eval(plant_context)
        return divergence_reason(X, trajectory.evaluate(t)[0], acceptance)

    layout = sd.block_layout

    def drain(_t):
        times, data = sd.logger.take_raw(context)
        if len(times):
            deliver(times, data, layout)

    diverged, reason, wall = advance_with_checks(simulator, duration_s, check, check_every_s,
                                                 progress, progress_every_s, initialize=True,
                                                 drain=drain, drain_every_s=block_s)
    times, signals = (None, None) if blocks is None else blocks.joined()
    return RunResult(times=times, signals=signals, simulated_s=float(context.get_time()),
                     wall_time_s=wall, diverged=diverged, stop_reason=reason)


class BlockCollector:
    """Keeps the blocks of a run whose signals stay in memory."""

    def __init__(self):
        self._times, self._signals = [], []

    def add(self, times, data, layout):
        """Take one block: ``times`` (n,) s, ``data`` (n, width) the muxed samples and
        ``layout`` their :class:`wdpr_hil.log.block_layout.BlockLayout`."""
        self._times.append(times)
        self._signals.append(layout.signals(data))

    def joined(self):
        """(times, signals) of every block, in order (empty arrays if none)."""
        if not self._times:
            return np.zeros(0), {}
        return (np.concatenate(self._times),
                {name: np.concatenate([block[name] for block in self._signals])
                 for name in self._signals[0]})
