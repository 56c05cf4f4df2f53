"""Run the closed-loop simulation with progress, divergence stop and no lost data."""

import dataclasses
import sys
import time

import numpy as np
from pydrake.systems.analysis import Simulator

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
                        progress=sys.stderr, progress_every_s=1.0, initialize=False):
    """Advance ``simulator`` to ``duration_s`` in chunks, calling ``check(t)`` after each.

    ``check`` returns None or the reason (str) the run diverged.  Returns
    (diverged, stop_reason, wall_time_s).  A :class:`RunStopped` raised inside
    gives ``"stopped: <message>"``; any other exception ``"error: ..."``
    (reported, never re-raised, so the caller keeps what was logged); Ctrl-C gives
    ``"stopped: interrupted"``.  ``initialize``: call ``simulator.Initialize()``
    first, inside the same protection.
    """
    context = simulator.get_context()
    diverged, reason = False, "completed"
    wall_start = time.perf_counter()
    try:
        if initialize:
            simulator.Initialize()
        t = context.get_time()
        while t < duration_s - 1e-12:
            t = min(duration_s, t + check_every_s)
            simulator.AdvanceTo(t)
            why = check(context.get_time())
            if why is not None:
                diverged, reason = True, f"diverged: {why} at t = {context.get_time():.3f} s"
                break
            if progress is not None and (t + 1e-9) % progress_every_s < check_every_s:
                progress.write(_progress_line(t, duration_s, time.perf_counter() - wall_start,
                                              progress))
                progress.flush()
    except RunStopped as err:
        reason = f"stopped: {err}"
    except KeyboardInterrupt:
        reason = f"stopped: interrupted (Ctrl-C) at t = {context.get_time():.3f} s"
    except Exception as err:  # keep what was logged; report instead of crashing
        diverged, reason = True, f"error: {type(err).__name__}: {err}"
    finally:
        wall = time.perf_counter() - wall_start
        if progress is not None and getattr(progress, "isatty", lambda: False)():
            progress.write("\n")
    return diverged, reason, wall


def logged_signals(loggers, context):
    """(times (n,), {name: (n, k) array}) of VectorLogSinks, cut to a common length."""
    signals, times = {}, None
    for name, logger in loggers.items():
        log = logger.FindLog(context)
        if times is None:
            times = np.array(log.sample_times())
        signals[name] = np.array(log.data()).T[: len(times)]
    n = min(len(v) for v in signals.values())
    return times[:n], {k: v[:n] for k, v in signals.items()}


def run_simulation(rig, gains, trajectory, duration_s, acceptance, wire_model="elastic",
                   external_wrench=None, check_every_s=0.05, progress=sys.stderr,
                   progress_every_s=1.0, jacobian_table=None, plant_rig=None,
                   period_jitter=None):
    """Simulate ``duration_s`` seconds; stop early (cleanly) on divergence.

    ``plant_rig``, ``external_wrench`` (6,) N, N m and ``period_jitter`` make the
    plant differ from the controller's rig (see ``build_simulation_diagram``).

    Any exception inside the simulator is caught and reported in
    ``stop_reason``; the signals logged up to that moment are returned.
    ``progress`` is a text stream for a progress line (None: silent).
    ``jacobian_table`` (optional) makes the controller use the offline table.
    """
    sd = build_simulation_diagram(rig, gains, trajectory, wire_model, external_wrench,
                                  jacobian_table=jacobian_table, plant_rig=plant_rig,
                                  period_jitter=period_jitter)
    simulator = Simulator(sd.diagram)
    context = simulator.get_mutable_context()
    plant_context = sd.plant.GetMyContextFromRoot(context)

    def check(t):
        X = sd.plant.pose_output.Eval(plant_context)
        return divergence_reason(X, trajectory.evaluate(t)[0], acceptance)

    diverged, reason, wall = advance_with_checks(simulator, duration_s, check, check_every_s,
                                                 progress, progress_every_s, initialize=True)
    times, signals = logged_signals(sd.loggers, context)
    return RunResult(times=times, signals=signals, simulated_s=float(context.get_time()),
                     wall_time_s=wall, diverged=diverged, stop_reason=reason)
