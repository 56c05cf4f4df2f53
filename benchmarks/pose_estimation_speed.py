"""Time per call of the encoder pose estimator (wdpr_hil.model.pose_estimation).

Usage::

    python benchmarks/pose_estimation_speed.py [--calls 200] [--batches 100]

Cases (median over ``--batches`` batches of ``--calls`` calls from Python,
microseconds per call, dispatcher and wrapper costs included, i.e. what a
Drake callback pays):

* ``estimate warm (1 kHz)``: ``EncoderPoseEstimator.estimate`` at ``--calls``
  instants spread over one period of the paper's pitch sine (pi/6 sin t, up
  to 30 deg and 0.52 rad/s), quantised encoder counts, each call warm-started
  from the estimate one control period earlier (the typical HIL use);
* ``estimate cold (home)``: the same instants, each started from the home pose;
* ``forward_kinematics warm`` / ``cold``: the compiled solver alone;
* ``pose_rate_from_wire_rates``: the least-squares rate alone.

The mean iteration count of each case is printed with it.  Timings on a
shared machine are noisy; compare figures from the same run.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wdpr_hil.model import kinematics as K  # noqa: E402
from wdpr_hil.model import pose_estimation as PE  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402

PRETENSION_N = 10.0  # uniform home tension of the benchmark (the figures hardly depend on it)


def pitch_sine_sample(rig, est, t):
    """Pose of the pitch sine at time t (s), its quantised encoder counts and
    motor velocities (rad/s)."""
    X = rig.home_pose.copy()
    X[4] = np.pi / 6 * np.sin(t)
    X_dot = np.zeros(6)
    X_dot[4] = np.pi / 6 * np.cos(t)
    T = est.reference_tensions
    L = K.cable_lengths(rig, X)
    L_rest = L - T * (L + rig.wire_extra_length_m) / (rig.wire_EA_N + T)
    theta = (est.L_rest0 - L_rest) / rig.mu
    counts = np.round(theta * rig.encoder_counts_per_rev / (2 * np.pi))
    velocity = -(PE.length_jacobian(X, rig.p_PA, rig.p_WB) @ X_dot) / rig.mu
    return X, counts, velocity


def pitch_sine_inputs(rig, est, n):
    """n samples spread over one period of the pitch sine (pitch up to 30 deg):
    poses, counts, velocities, and the warm starts (the estimate one control
    period earlier)."""
    poses, counts, velocities, warm = [], [], [], []
    for t in np.linspace(0.0, 2 * np.pi, n, endpoint=False):
        X, c, v = pitch_sine_sample(rig, est, t)
        _, c_prev, v_prev = pitch_sine_sample(rig, est, t - rig.period_s)
        warm.append(est.estimate(c_prev, v_prev, rig.home_pose)[0])
        poses.append(X)
        counts.append(c)
        velocities.append(v)
    return poses, counts, velocities, warm


def time_batches(run, calls, batches):
    """Median over batches of the time per call of run(k), k = 0..calls-1, in us,
    and the mean of the iteration counts it returns."""
    run_all = lambda: [run(k) for k in range(calls)]  # noqa: E731
    run_all()  # compile / load from cache
    times, iters = np.empty(batches), []
    for b in range(batches):
        t0 = time.perf_counter()
        its = run_all()
        times[b] = (time.perf_counter() - t0) / calls
        iters.extend(its)
    return 1e6 * float(np.median(times)), float(np.mean(iters))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=200, help="calls per batch")
    parser.add_argument("--batches", type=int, default=100, help="timed batches")
    opts = parser.parse_args()
    rig = load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml")
    est = PE.EncoderPoseEstimator.for_rig(rig, np.full(8, PRETENSION_N))
    poses, counts, velocities, last = pitch_sine_inputs(rig, est, opts.calls)
    home = rig.home_pose.copy()
    L_meas = [est.wire_lengths(c) for c in counts]
    L_dot = [-rig.mu * v for v in velocities]
    p_PA, p_WB, max_it, tol = rig.p_PA, rig.p_WB, est.max_iterations, est.tolerance

    cases = [
        ("estimate warm (1 kHz)",
         lambda k: est.estimate(counts[k], velocities[k], last[k])[3]),
        ("estimate cold (home)",
         lambda k: est.estimate(counts[k], velocities[k], home)[3]),
        ("forward_kinematics warm",
         lambda k: PE.forward_kinematics(L_meas[k], last[k], p_PA, p_WB, max_it, tol)[2]),
        ("forward_kinematics cold",
         lambda k: PE.forward_kinematics(L_meas[k], home, p_PA, p_WB, max_it, tol)[2]),
        ("pose_rate_from_wire_rates",
         lambda k: PE.pose_rate_from_wire_rates(poses[k], L_dot[k], p_PA, p_WB) is None),
    ]
    print(f"median time per call, us ({opts.batches} batches of {opts.calls} calls; "
          f"tolerance {tol:g}, max_iterations {max_it})")
    print(f"{'case':28s} {'us/call':>9s} {'iterations':>11s}")
    for label, run in cases:
        us, it = time_batches(run, opts.calls, opts.batches)
        it_text = "-" if label.startswith("pose_rate") else f"{it:.2f}"
        print(f"{label:28s} {us:9.2f} {it_text:>11s}")


if __name__ == "__main__":
    main()
