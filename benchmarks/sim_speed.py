"""Realtime factor of the 10-s pitch_sine and six_dof_sine runs, and the cost of one
controller step.  Run: ``python benchmarks/sim_speed.py`` (single process; numba's
first compile is excluded by a warm-up run)."""

import argparse
import statistics
import time

import numpy as np

from wdpr_hil.model import control_law as law
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.defaults import (DEFAULT_ACCEPTANCE, DEFAULT_GAINS, DEFAULT_RIG,
                               PITCH_TRAJECTORY, resolve_input)
from drake_systems.controller import BacksteppingSmcController, _model_args
from drake_systems.simulation_diagram import home_tensions


def controller_step_time(rig, gains, trajectory, repeats=2000):
    """Median wall time (s) of one control-law evaluation at points of the trajectory."""
    ctrl = BacksteppingSmcController(rig, gains, home_tensions(rig, gains))
    args = ctrl._args
    friction = np.full(8, gains.friction_compensation_N_m)
    times = []
    for k in range(repeats):
        X, Xd, Xdd = trajectory.evaluate(k * rig.period_s)
        t0 = time.perf_counter()
        law.controller_step(X, Xd, X, Xd, Xdd, np.zeros(6), np.zeros(8), friction,
                            np.zeros(9), *_model_args(rig), *args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rig", default=DEFAULT_RIG, help="bundled name or path")
    parser.add_argument("--gains", default=DEFAULT_GAINS, help="bundled name or path")
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    rig = load_rig(resolve_input("rig", args.rig))
    gains = load_gains(resolve_input("gains", args.gains))
    acceptance = load_acceptance(resolve_input("acceptance", DEFAULT_ACCEPTANCE))
    for name in ("pitch_sine", "six_dof_sine"):
        trajectory = load_trajectory(resolve_input("trajectory", name))
        run_simulation(rig, gains, trajectory, 0.05, acceptance, progress=None)  # warm-up
        for model in ("elastic", "bilateral_rigid"):
            r = run_simulation(rig, gains, trajectory, args.duration, acceptance, model,
                               progress=None)
            print(f"{name:13s} {model:16s} simulated {r.simulated_s:5.2f} s in "
                  f"{r.wall_time_s:6.2f} s wall: realtime factor {r.simulated_s / r.wall_time_s:6.2f}"
                  f"  ({r.stop_reason})")
    pitch = load_trajectory(resolve_input("trajectory", PITCH_TRAJECTORY))
    controller_step_time(rig, gains, pitch, repeats=50)
    print(f"controller step (control law, numba): median "
          f"{controller_step_time(rig, gains, pitch) * 1e6:.1f} us")
    print(f"control period: {rig.period_s * 1e6:.0f} us")


if __name__ == "__main__":
    main()
