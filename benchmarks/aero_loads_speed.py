"""Cost of the aerodynamic load: the numba kernel per call and the Drake system per period.

Usage::

    python benchmarks/aero_loads_speed.py [--calls 200000] [--seconds 10] [--repeat 3]

Prints, as medians over ``--repeat`` rounds, on the shipped rig and its bundled aero model
(a pitched, yawed, moving pose at 150 Pa, turbulence on):

* the kernel's own compute per call (``aero_period_into`` called in a numba loop: no
  Python dispatch), and per call from Python (what the system's update pays: numba's
  dispatch of its 9 arguments included);
* the AeroLoads system per control period: a Diagram of a C++ constant input and a
  ``VectorLogSink`` on the system's output, advanced ``--seconds`` simulated seconds,
  minus the same Diagram with the sink on the constant source instead (so the cost of
  pydrake's Python callback, its one ``Eval``, the state read and write are in it); and
  the same for a system with the same ports, state and accessor calls but no kernel.

The figures depend on the machine's load (every pydrake accessor in a Python callback
costs microseconds, more on a loaded host): run it on an otherwise idle machine.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder, LeafSystem  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput  # noqa: E402

from drake_systems.aero_loads import AeroLoads, aero_parameters  # noqa: E402
from wdpr_hil import defaults  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402
from wdpr_hil.model.aero_loads import (INPUT_SIZE, SYSTEM_STATE_SIZE,  # noqa: E402
                                       aero_period_into)

DYNAMIC_PRESSURE_PA = 150.0   # the bundled programs' q
POSE_OFFSET = np.array([0.01, -0.005, 0.0, 0.02, 0.12, -0.04])   # m, rad: off home
TWIST = np.array([0.01, 0.0, -0.02, 0.0, 0.3, 0.0])              # m/s, rad/s


@njit
def _kernel_loop(calls, u, state, params, alpha, beta, tables, out):
    for i in range(calls):
        u[5] = 0.12 + 1e-8 * i          # another pitch each call (no constant folding)
        aero_period_into(u, 1e-3 * i, state, params, alpha, beta, tables, False, out)
        state[-1] = out[-1]
    return out[0]


def _inputs(rig):
    pose = rig.home_pose + POSE_OFFSET
    return np.concatenate([[DYNAMIC_PRESSURE_PA], pose, TWIST])


def kernel_costs(rig, calls):
    """(compute, from Python) us per call of aero_period_into."""
    model, tunnel = rig.tunnel.aero_model, rig.tunnel
    u = _inputs(rig)
    params = aero_parameters(model, tunnel, rig.period_s, tunnel.turbulence_seed)
    tables = (model.alpha_rad, model.beta_rad, model.coefficients)
    state, out = np.zeros(SYSTEM_STATE_SIZE), np.zeros(SYSTEM_STATE_SIZE)
    _kernel_loop(10, u.copy(), state, params, *tables, out)
    start = time.perf_counter()
    _kernel_loop(calls, u.copy(), state, params, *tables, out)
    compute = (time.perf_counter() - start) / calls * 1e6
    start = time.perf_counter()
    for i in range(calls):
        aero_period_into(u, 1e-3 * i, state, params, *tables, False, out)
    return compute, (time.perf_counter() - start) / calls * 1e6


class _SameCallbacks(LeafSystem):
    """AeroLoads' ports, state and update without the kernel: what pydrake's Python
    update costs by itself (the state written in place, one Eval, the time)."""

    def __init__(self, period_s):
        super().__init__()
        self.q_pose_twist_input = self.DeclareVectorInputPort("q_pose_twist", INPUT_SIZE)
        self._index = self.DeclareDiscreteState(SYSTEM_STATE_SIZE)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.aero_state_output = self.DeclareStateOutputPort("aero_state", self._index)

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_value(self._index)
        self.q_pose_twist_input.Eval(context)
        context.get_time()


def _simulator(rig, system):
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(_inputs(rig)))
    if system is not None:
        aero = builder.AddSystem(system)
        builder.Connect(source.get_output_port(), aero.q_pose_twist_input)
        LogVectorOutput(aero.aero_state_output, builder, rig.period_s)
    else:
        LogVectorOutput(source.get_output_port(), builder, rig.period_s)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.1)   # first-time costs
    return simulator


def system_costs(rig, seconds):
    """us per control period of the AeroLoads system and of the same callbacks without
    the kernel (each: the Diagram's cost with it minus without it)."""
    costs = []
    for system in (None, AeroLoads(rig.tunnel.aero_model, rig.tunnel, rig.period_s,
                                   rig.tunnel.turbulence_seed), _SameCallbacks(rig.period_s)):
        simulator = _simulator(rig, system)
        start_t = simulator.get_context().get_time()
        start = time.perf_counter()
        simulator.AdvanceTo(start_t + seconds)
        costs.append((time.perf_counter() - start) / (seconds / rig.period_s) * 1e6)
    return costs[1] - costs[0], costs[2] - costs[0]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=200_000)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    rig = load_rig(defaults.bundled_dir() / f"{defaults.DEFAULT_RIG}.yaml")
    kernels = [kernel_costs(rig, args.calls) for _ in range(args.repeat)]
    systems = [system_costs(rig, args.seconds) for _ in range(args.repeat)]
    print(f"aero kernel aero_period_into: "
          f"{statistics.median(k[0] for k in kernels):.2f} us/call compute, "
          f"{statistics.median(k[1] for k in kernels):.2f} us/call from Python")
    print(f"AeroLoads system: {statistics.median(s[0] for s in systems):.1f} us/period "
          f"(rounds: {', '.join(f'{s[0]:.1f}' for s in systems)}); the same Python "
          f"callbacks without the kernel: {statistics.median(s[1] for s in systems):.1f} "
          f"us/period")
    return 0


if __name__ == "__main__":
    sys.exit(main())
