"""What one control period of the closed-loop simulation costs, system by system.

Run: ``taskset -c 0 python3 benchmarks/sim_speed.py`` (one core, as the issue measures).
Prints

1. the per-period cost of the whole loop (Simulator + every system + the signal
   logger), median and minimum of repeated 0.5-s stretches after a warm-up;
2. the exclusive cost of each Python system's callbacks per period (its calc and update
   methods, timed in place in the running Diagram, minus what the callbacks it
   triggers upstream cost, minus the timer's own overhead), and what is left for
   Drake's framework, the C++ systems and the logger;
3. the realtime factor of 10-s runs of the bundled trajectories, and one control-law
   evaluation (numba) on its own.

The same script runs against an older checkout to give the "before" figures:
``PYTHONPATH=/path/to/old/checkout python3 benchmarks/sim_speed.py`` (it uses only
``build_simulation_diagram`` and the Drake Simulator).
"""

import argparse
import functools
import inspect
import statistics
import time
from collections import defaultdict

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus, LeafSystem

import drake_systems
from drake_systems import simulation_diagram
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.defaults import (DEFAULT_ACCEPTANCE, DEFAULT_GAINS, DEFAULT_RIG,
                               PITCH_TRAJECTORY, resolve_input)
from wdpr_hil.model import control_law as law
from wdpr_hil.runs.simulation import run_simulation

# Name prefixes of the LeafSystem methods Drake calls back each period.
CALLBACK_PREFIXES = ("_calc", "_advance", "_compute", "_estimate", "_shift", "_exchange")


def per_period_cost(sd, period_s, stretch_s=0.1, stretches=50, warm_up_s=0.2):
    """(median, min) wall time of one simulated period, s, over ``stretches`` stretches
    of ``stretch_s`` simulated s each, after ``warm_up_s`` s; with a monitor like the
    runs' (one Python call a step).  Where the Diagram has one signal logger (this
    version), it is emptied after each stretch, as runs do (a sink that keeps a whole
    run grows by copying); an older version's sinks keep everything, as its runs did."""
    diagram = sd.diagram
    logger = getattr(sd, "logger", None)
    simulator = Simulator(diagram)
    simulator.set_monitor(lambda context: EventStatus.Succeeded())
    simulator.Initialize()
    simulator.AdvanceTo(warm_up_s)
    costs = []
    for _ in range(stretches):
        t = simulator.get_context().get_time()
        start = time.perf_counter()
        simulator.AdvanceTo(t + stretch_s)
        costs.append((time.perf_counter() - start) * period_s / stretch_s)
        if logger is not None:
            logger.take_raw(simulator.get_context())
    return statistics.median(costs), min(costs)


class CallbackTimer:
    """Exclusive wall time of the callbacks of every Python LeafSystem class of
    ``drake_systems``, per class: wrap the methods before a Diagram is built (Drake
    binds them at declaration), run, read :attr:`seconds` and :attr:`calls`."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)
        self._stack = []
        self._originals = []

    def install(self):
        for module in _system_modules():
            for _, cls in inspect.getmembers(module, inspect.isclass):
                if issubclass(cls, LeafSystem) and cls.__module__ == module.__name__:
                    for name in list(vars(cls)):
                        if name.startswith(CALLBACK_PREFIXES):
                            self._wrap(cls, name)
        return self

    def uninstall(self):
        for cls, name, original in self._originals:
            setattr(cls, name, original)
        self._originals.clear()

    def reset(self):
        self.seconds.clear()
        self.calls.clear()

    def _wrap(self, cls, name):
        original = getattr(cls, name)
        stack, seconds, calls, key = self._stack, self.seconds, self.calls, cls.__name__

        @functools.wraps(original)
        def timed(system, *args):
            stack.append(0.0)
            start = time.perf_counter()
            try:
                return original(system, *args)
            finally:
                elapsed = time.perf_counter() - start
                nested = stack.pop()
                seconds[key] += elapsed - nested
                calls[key] += 1
                if stack:
                    stack[-1] += elapsed

        self._originals.append((cls, name, original))
        setattr(cls, name, timed)


def _system_modules():
    import importlib
    import pkgutil
    return [importlib.import_module(f"drake_systems.{m.name}")
            for m in pkgutil.iter_modules(drake_systems.__path__)]


def timer_overhead(repeats=20000):
    """Wall time (s) the timer adds to one call: a wrapped no-op minus a plain one."""
    class Probe:
        def _calc_nothing(self):
            return None
    probe = Probe()
    plain = _loop_time(probe._calc_nothing, repeats)
    timer = CallbackTimer()
    timer._wrap(Probe, "_calc_nothing")
    wrapped = _loop_time(probe._calc_nothing, repeats)
    timer.uninstall()
    return max(0.0, wrapped - plain)


def _loop_time(fn, repeats):
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best


def system_costs(rig, gains, trajectory, periods=3000):
    """{system class: (calls per period, exclusive s per period)} in a running loop."""
    timer = CallbackTimer().install()
    try:
        sd = simulation_diagram.build_simulation_diagram(rig, gains, trajectory)
        simulator = Simulator(sd.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(0.2)
        timer.reset()
        simulator.AdvanceTo(0.2 + periods * rig.period_s)
    finally:
        timer.uninstall()
    overhead = timer_overhead()
    return {name: (timer.calls[name] / periods,
                   max(0.0, timer.seconds[name] - overhead * timer.calls[name]) / periods)
            for name in timer.seconds}


def controller_step_time(rig, gains, trajectory, repeats=2000):
    """Median wall time (s) of one control-law evaluation at points of the trajectory.

    The kernel and its arguments are the controller system's own
    (``BacksteppingSmcController.law_kernel`` and ``law_arguments``, what its update
    calls), at the measured state = the desired one, the drives at rest, and the
    observer's outputs at the start of a run (its default Context).
    """
    from drake_systems.controller import BacksteppingSmcController, NonlinearDisturbanceObserver
    ctrl = BacksteppingSmcController(rig, gains, simulation_diagram.home_tensions(rig, gains))
    observer = NonlinearDisturbanceObserver(rig, gains)
    observer_context = observer.CreateDefaultContext()
    D_hat = observer.disturbance_estimate_output.Eval(observer_context)
    friction = observer.friction_parameters_output.Eval(observer_context)
    theta_dot = np.zeros(law.NUM_DRIVES)
    kernel = ctrl.law_kernel
    times = []
    for k in range(repeats):
        X, Xd, Xdd = trajectory.evaluate(k * rig.period_s)
        args = ctrl.law_arguments(np.concatenate([X, Xd, Xdd]), np.concatenate([X, Xd]),
                                  D_hat, theta_dot, friction)
        start = time.perf_counter()
        kernel(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default=DEFAULT_RIG, help="bundled name or path")
    parser.add_argument("--gains", default=DEFAULT_GAINS, help="bundled name or path")
    parser.add_argument("--duration", type=float, default=10.0,
                        help="simulated s of each realtime-factor run")
    parser.add_argument("--trajectories", nargs="+", default=["pitch_sine", "six_dof_sine"],
                        help="desired motions of the realtime-factor runs: bundled names or "
                             "paths of sine trajectories or test programs (a program's "
                             "desired state comes from Drake's C++ TrajectorySource)")
    args = parser.parse_args()
    rig = load_rig(resolve_input("rig", args.rig))
    gains = load_gains(resolve_input("gains", args.gains))
    acceptance = load_acceptance(resolve_input("acceptance", DEFAULT_ACCEPTANCE))
    pitch = load_desired_motion(resolve_input("trajectory", PITCH_TRAJECTORY), rig)
    print(f"control period {rig.period_s * 1e6:.0f} us; code: {drake_systems.__file__}")

    sd = simulation_diagram.build_simulation_diagram(rig, gains, pitch)
    median, best = per_period_cost(sd, rig.period_s)
    print(f"closed loop, pitch_sine: {median * 1e6:.1f} us a period (median; min "
          f"{best * 1e6:.1f}), {rig.period_s / median:.1f} x real time")

    costs = system_costs(rig, gains, pitch)
    python_total = sum(cost for _, cost in costs.values())
    print("exclusive cost of each Python system's callbacks, per period:")
    for name, (calls, cost) in sorted(costs.items(), key=lambda kv: -kv[1][1]):
        print(f"  {name:32s} {cost * 1e6:6.1f} us  ({calls:.0f} callbacks)")
    print(f"  {'all Python systems':32s} {python_total * 1e6:6.1f} us")
    print(f"  {'Drake, C++ systems, logger':32s} {(median - python_total) * 1e6:6.1f} us "
          "(loop median minus the above)")

    for name in args.trajectories:
        trajectory = load_desired_motion(resolve_input("trajectory", name), rig)
        run_simulation(rig, gains, trajectory, 0.05, acceptance, progress=None)  # warm-up
        for model in ("elastic", "bilateral_rigid"):
            r = run_simulation(rig, gains, trajectory, args.duration, acceptance, model,
                               progress=None)
            print(f"{name:13s} {model:16s} simulated {r.simulated_s:5.2f} s in "
                  f"{r.wall_time_s:6.2f} s wall: realtime factor "
                  f"{r.simulated_s / r.wall_time_s:6.2f}  ({r.stop_reason})")
    controller_step_time(rig, gains, pitch, repeats=50)
    print(f"controller step (control law, numba): median "
          f"{controller_step_time(rig, gains, pitch) * 1e6:.1f} us")


if __name__ == "__main__":
    main()
