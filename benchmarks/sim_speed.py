"""What one control period of the closed-loop simulation costs, system by system.

Run: ``taskset -c 0 python3 benchmarks/sim_speed.py`` (one core, as the issue measures);
``--sections`` picks some of the figures (a quick look: ``--sections sources aero
controller``).  Prints

1. ``loop``: the per-period cost of the whole loop (Simulator + every system + the signal
   logger), median and minimum of repeated 0.1-s stretches after a warm-up;
2. ``systems``: the exclusive cost of each Python system's callbacks per period (its calc
   and update methods, timed in place in the running Diagram, minus what the callbacks it
   triggers upstream cost, minus the timer's own overhead), and what is left for Drake's
   framework, the C++ systems and the logger;
3. ``sources``: the desired-state source per period, Drake's C++ ``TrajectorySource`` of a
   compiled test program's PiecewisePolynomial against the Python source of the sine
   files (``DesiredTrajectorySource``), each alone before a C++ ``ZeroOrderHold`` that
   reads it once a period, and their ratio;
4. ``aero``: what the aerodynamic load (``drake_systems.aero_loads``) adds to a period of
   the closed loop: the same wind-on program flown with and without it, in alternating
   stretches, beside the goal of issue 20, and the exclusive cost of its callback;
5. ``realtime``: the realtime factor of 10-s runs of the bundled trajectories;
6. ``controller``: one control-law evaluation (numba) on its own, called with the
   arguments the controller system builds (``BacksteppingSmcController.law_arguments``).

The figures move with the machine's load (up to 2x): each is a median of several
repetitions, and the pairs that are compared run interleaved and are timed in CPU time
of this thread (``time.thread_time``: the wall time of a stretch on a shared machine
holds whatever the scheduler gave other processes meanwhile; the loop's own figure is
wall time, as its realtime factor is).  A benchmark prints figures and ratios; it fails
on no timing.

The script measures the checkout it is in (before site-packages, so before an editable
install of another checkout); the same script runs against an older checkout to give the
"before" figures: ``PYTHONPATH=/path/to/old/checkout python3 benchmarks/sim_speed.py
--sections loop systems aero realtime`` (those use only ``build_simulation_diagram``,
the Drake Simulator and the systems' callbacks; ``sources`` and ``controller`` call
functions an older checkout may not have).
"""

import argparse
import functools
import gc
import inspect
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

# The checkout this script is in, after the PYTHONPATH entries (Python puts them at
# sys.path[1:]) and before site-packages, where an editable install may map the packages
# to another checkout.
_PYTHONPATH = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
sys.path.insert(1 + len(_PYTHONPATH), str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource, ZeroOrderHold  # noqa: E402

import drake_systems  # noqa: E402
from drake_systems import simulation_diagram  # noqa: E402
from wdpr_hil.config.acceptance import load_acceptance  # noqa: E402
from wdpr_hil.config.aero import aero_loading_for  # noqa: E402
from wdpr_hil.config.gains import load_gains  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402
from wdpr_hil.config.desired_motion import load_desired_motion  # noqa: E402
from wdpr_hil.defaults import (DEFAULT_ACCEPTANCE, DEFAULT_GAINS, DEFAULT_RIG,  # noqa: E402
                               PITCH_TRAJECTORY, resolve_input)
from wdpr_hil.model import control_law as law  # noqa: E402
from wdpr_hil.runs.simulation import freeze_heap, run_simulation  # noqa: E402

# Name prefixes of the LeafSystem methods Drake calls back each period.
CALLBACK_PREFIXES = ("_calc", "_advance", "_compute", "_estimate", "_shift", "_exchange")
# The bundled wind-on test program the sources and the aero load are measured on.
WIND_PROGRAM = "alpha_sweep_pitch_pause"
# Issue 20's goal for the aerodynamic load's cost in the closed loop, us per period.
AERO_GOAL_US = 15.0
SECTIONS = ("loop", "systems", "sources", "aero", "realtime", "controller")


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


def system_costs(rig, gains, trajectory, periods=3000, aero=None, start_s=0.2):
    """{system class: (calls per period, exclusive s per period)} in a running loop (with
    the aerodynamic load ``aero``, an AeroLoading, if given), over ``periods`` periods from
    ``start_s`` s."""
    timer = CallbackTimer().install()
    try:
        sd = simulation_diagram.build_simulation_diagram(rig, gains, trajectory, aero=aero)
        simulator = Simulator(sd.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(start_s)
        timer.reset()
        simulator.AdvanceTo(start_s + periods * rig.period_s)
    finally:
        timer.uninstall()
    overhead = timer_overhead()
    return {name: (timer.calls[name] / periods,
                   max(0.0, timer.seconds[name] - overhead * timer.calls[name]) / periods)
            for name in timer.seconds}


def _first_move_s(program):
    """Start (s) of the first move of a test program: the wind is on (the bundled programs
    ramp it first) and the pose moves."""
    return next((seg.start_s for seg in program.segments if seg.kind == "move"), 0.0)


def _source_diagram(source, period_s, start_s):
    """A Simulator of ``source`` alone before a C++ ``ZeroOrderHold`` at ``period_s``
    (one periodic update a period that Evals the source, as the controller does), started
    at ``start_s`` s and run one period."""
    builder = DiagramBuilder()
    system = builder.AddSystem(source)
    size = system.get_output_port(0).size()
    hold = builder.AddSystem(ZeroOrderHold(period_s, size))
    builder.Connect(system.get_output_port(0), hold.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.get_mutable_context().SetTime(start_s)
    simulator.Initialize()
    simulator.AdvanceTo(start_s + period_s)
    return simulator


def trajectory_source_costs(rig, sine, program, seconds=1.0, rounds=7):
    """Per-period cost of the desired-state sources, s: (C++, Python) medians.

    C++: Drake's ``TrajectorySource`` of ``program``'s PiecewisePolynomial (value and two
    derivatives); Python: the ``DesiredTrajectorySource`` of the sine trajectory
    ``sine``; each made by :func:`drake_systems.simulation_diagram.desired_state_source`,
    as the loop makes it.  Each is alone in a Diagram with a C++ ``ZeroOrderHold`` that
    reads it once a period, run ``seconds`` simulated s from the program's first move;
    its cost is that Diagram's minus the same one with a C++ ``ConstantVectorSource`` of
    the same size in its place, paired within each of ``rounds`` rounds (the three built,
    then run in turn with the heap frozen as runs freeze it); CPU time of this thread.
    """
    start_s = _first_move_s(program)
    size = simulation_diagram.desired_state_source(sine).get_output_port(0).size()
    sources = {"constant": lambda: ConstantVectorSource(np.zeros(size)),
               "cpp": lambda: simulation_diagram.desired_state_source(program),
               "python": lambda: simulation_diagram.desired_state_source(sine)}
    costs = defaultdict(list)
    for _ in range(rounds):
        simulators = {name: _source_diagram(make(), rig.period_s, start_s)
                      for name, make in sources.items()}
        freeze_heap()   # as runs do: the Python source's garbage is collected cheaply
        per_period = {}
        for name, simulator in simulators.items():
            t = simulator.get_context().get_time()
            start = time.thread_time()
            simulator.AdvanceTo(t + seconds)
            per_period[name] = (time.thread_time() - start) * rig.period_s / seconds
        gc.unfreeze()
        for name in ("cpp", "python"):
            costs[name].append(per_period[name] - per_period["constant"])
    return statistics.median(costs["cpp"]), statistics.median(costs["python"])


def aero_cost(rig, gains, program, stretches=100, stretch_s=0.05):
    """What the aerodynamic load adds to a period of the closed loop, s.

    Simulators of the same wind-on ``program`` with its aerodynamic load
    (:func:`wdpr_hil.config.aero.aero_loading_for`: the AeroLoads system, its q source,
    Multiplexer and Demultiplexer, its logged state) and without it (the plant's wrench a
    constant zero), two of each, built with, without, without, with (the order a Diagram
    is built in moves its cost by a few us: the two pairs cancel that), all warmed up to
    the program's first move (wind on) with the heap frozen as runs freeze it, then
    advanced in ``stretches`` rounds of one stretch of ``stretch_s`` simulated s each (the
    order rotated every round, the loggers emptied as runs empty them), so that all see
    the same load of the machine; CPU time of this thread.  The difference also holds
    what the load's motion changes in the other systems' work (the controller's): not
    measurable on the shipped rig (the same Diagram with the plant's wrench a constant
    zero beside the running load costs as much, within 1.5 us).  Both variants take the
    same steps (2 a period, no continuous state: no integrator stage reads the wrench).

    Returns
    -------
    (difference, quartiles, with, without)
        Median of the paired per-period differences (s), their first and third quartiles
        (s), and the median per-period cost with and without the load (s).
    """
    aero = aero_loading_for(rig, program)
    if aero is None:
        raise SystemExit(f"{program.name} runs no wind on rig {rig.name}: give a wind-on "
                         "test program (--program)")
    start_s = _first_move_s(program)
    built = (aero, None, None, aero)
    pairs = ((0, 1), (3, 2))   # (with, without)
    loops = []
    for loading in built:
        sd = simulation_diagram.build_simulation_diagram(rig, gains, program, aero=loading)
        simulator = Simulator(sd.diagram)
        simulator.set_monitor(lambda context: EventStatus.Succeeded())
        simulator.Initialize()
        simulator.AdvanceTo(start_s)
        sd.logger.take_raw(simulator.get_context())
        loops.append((simulator, sd.logger))
    freeze_heap()
    costs = [[] for _ in loops]
    try:
        for k in range(stretches):
            for j in range(len(loops)):
                i = (j + k) % len(loops)
                simulator, logger = loops[i]
                t = simulator.get_context().get_time()
                start = time.thread_time()
                simulator.AdvanceTo(t + stretch_s)
                costs[i].append((time.thread_time() - start) * rig.period_s / stretch_s)
                logger.take_raw(simulator.get_context())
    finally:
        gc.unfreeze()
    differences = [a - b for w, wo in pairs for a, b in zip(costs[w], costs[wo])]
    quartiles = statistics.quantiles(differences, n=4)
    return (statistics.median(differences), (quartiles[0], quartiles[2]),
            statistics.median(c for w, _ in pairs for c in costs[w]),
            statistics.median(c for _, wo in pairs for c in costs[wo]))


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
    parser.add_argument("--program", default=WIND_PROGRAM,
                        help="the wind-on test program (bundled name or path) of the "
                             "sources' and the aero load's figures")
    parser.add_argument("--rounds", type=int, default=7,
                        help="rounds of the sources' figure (median)")
    parser.add_argument("--aero-stretches", type=int, default=100,
                        help="rounds of 0.05-s stretches of the aero load's figure (two "
                             "pairs a round; median)")
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS),
                        help="the figures to print (default: all, in this order)")
    args = parser.parse_args()
    sections = set(args.sections)
    rig = load_rig(resolve_input("rig", args.rig))
    gains = load_gains(resolve_input("gains", args.gains))
    acceptance = load_acceptance(resolve_input("acceptance", DEFAULT_ACCEPTANCE))
    pitch = load_desired_motion(resolve_input("trajectory", PITCH_TRAJECTORY), rig)
    program = load_desired_motion(resolve_input("trajectory", args.program), rig)
    print(f"control period {rig.period_s * 1e6:.0f} us; code: {drake_systems.__file__}")

    median = None
    if "loop" in sections:
        sd = simulation_diagram.build_simulation_diagram(rig, gains, pitch)
        median, best = per_period_cost(sd, rig.period_s)
        print(f"closed loop, pitch_sine: {median * 1e6:.1f} us a period (median; min "
              f"{best * 1e6:.1f}), {rig.period_s / median:.1f} x real time")

    if "systems" in sections:
        costs = system_costs(rig, gains, pitch)
        python_total = sum(cost for _, cost in costs.values())
        print("exclusive cost of each Python system's callbacks, per period (pitch_sine):")
        for name, (calls, cost) in sorted(costs.items(), key=lambda kv: -kv[1][1]):
            print(f"  {name:32s} {cost * 1e6:6.1f} us  ({calls:.0f} callbacks)")
        print(f"  {'all Python systems':32s} {python_total * 1e6:6.1f} us")
        if median is not None:
            print(f"  {'Drake, C++ systems, logger':32s} "
                  f"{(median - python_total) * 1e6:6.1f} us (loop median minus the above)")

    if "sources" in sections:
        cpp, python = trajectory_source_costs(rig, pitch, program, rounds=args.rounds)
        print(f"desired-state source alone, per period (median of {args.rounds} rounds, "
              "net of a constant source):")
        print(f"  C++ TrajectorySource, {program.name} "
              f"({program.pose.get_number_of_segments()} pieces): {cpp * 1e6:5.2f} us")
        print(f"  Python DesiredTrajectorySource, {pitch.name}: {python * 1e6:5.2f} us")
        print(f"  ratio Python / C++: {python / cpp:.1f}")

    if "aero" in sections:
        difference, (low, high), with_aero, without = aero_cost(
            rig, gains, program, stretches=args.aero_stretches)
        print(f"aerodynamic load in the closed loop, {program.name} from its first move: "
              f"{with_aero * 1e6:.1f} us a period with it, {without * 1e6:.1f} without "
              f"(medians)")
        print(f"  aero cost: {difference * 1e6:.1f} us a period (median of "
              f"{2 * args.aero_stretches} paired stretches, quartiles {low * 1e6:.1f} .. "
              f"{high * 1e6:.1f}); goal <= {AERO_GOAL_US:g} us: "
              f"{difference * 1e6 / AERO_GOAL_US:.2f} x the goal")
        aero_systems = system_costs(rig, gains, program, aero=aero_loading_for(rig, program),
                                    start_s=_first_move_s(program))
        for name, (calls, cost) in aero_systems.items():
            if "Aero" in name:
                print(f"  {name} callback in place: {cost * 1e6:.1f} us exclusive "
                      f"({calls:.0f} callback a period; its output is a state port, "
                      "no Python per evaluation)")

    if "realtime" in sections:
        for name in args.trajectories:
            trajectory = load_desired_motion(resolve_input("trajectory", name), rig)
            run_simulation(rig, gains, trajectory, 0.05, acceptance, progress=None)  # warm-up
            for model in ("elastic", "bilateral_rigid"):
                r = run_simulation(rig, gains, trajectory, args.duration, acceptance, model,
                                   progress=None)
                print(f"{name:13s} {model:16s} simulated {r.simulated_s:5.2f} s in "
                      f"{r.wall_time_s:6.2f} s wall: realtime factor "
                      f"{r.simulated_s / r.wall_time_s:6.2f}  ({r.stop_reason})")

    if "controller" in sections:
        controller_step_time(rig, gains, pitch, repeats=50)
        print(f"controller step (control law, numba): median "
              f"{controller_step_time(rig, gains, pitch) * 1e6:.1f} us")


if __name__ == "__main__":
    main()
