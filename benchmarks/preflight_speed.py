"""Wall time of the pre-flight trajectory check, and what each sample costs.

Usage::

    python benchmarks/preflight_speed.py [--repeats 5] [--rig RIG] [TRAJECTORY ...]

For each trajectory (default: the shipped pitch_sine and six_dof_sine) it
prints the median wall time over ``--repeats`` calls of
``wdpr_hil.design.preflight.check_trajectory`` (after one warm-up call that loads
the numba cache and scipy), the number of samples, and the verdict.  Then,
on the samples of the first trajectory, the median cost per sample of

* the max-margin LP solved in blocks (the check's way; ``LP_BLOCK_SAMPLES``)
  and one LP per sample (``block_samples=1``, on a subset), and the block
  time for a few other block sizes;
* the wire geometry and Jacobians (``sample_kinematics``), the controller's
  tension distribution, and the segment distances (28 wire-wire pairs and
  8 x k wire-capsule pairs).

Timings on a shared 2-core machine are noisy; compare figures from one run.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wdpr_hil.defaults import DEFAULT_GAINS, DEFAULT_RIG, resolve_input  # noqa: E402
from wdpr_hil.config.gains import load_gains  # noqa: E402
from wdpr_hil.design.preflight import check_trajectory, sample_times, wire_segments  # noqa: E402
from wdpr_hil.design.preflight import body_capsules_W  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402
from wdpr_hil.design.segment_distance import segment_distance  # noqa: E402
from wdpr_hil.config.desired_motion import load_desired_motion  # noqa: E402
from wdpr_hil.design.wrench_feasibility import (LP_BLOCK_SAMPLES, controller_tensions,  # noqa: E402
                                         max_margin_tensions, required_wrench,
                                         sample_kinematics)

TRAJECTORIES = ["pitch_sine", "six_dof_sine"]  # bundled names
SINGLE_LP_SAMPLES = 100


def median_s(f, repeats):
    """Median wall time of f() over ``repeats`` calls, s (after one warm-up call)."""
    f()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def per_sample_costs(rig, trajectory, tension_reference, repeats):
    """Lines of the median cost per sample (microseconds) of the parts of the check."""
    times = sample_times(trajectory.duration_s, rig.preflight.sample_period_s)
    X, Xd, Xdd = trajectory.sample(times)
    kin = sample_kinematics(rig, X, Xd)
    w, _ = required_wrench(rig, X, Xd, Xdd, rig.aero_wrench_W)
    T_min, T_max = rig.tension_min_N, rig.tension_max_N
    n = times.size
    few = slice(0, SINGLE_LP_SAMPLES)
    start, end = wire_segments(rig, X, kin)
    i, j = np.triu_indices(start.shape[1], 1)
    c0, c1, _ = body_capsules_W(rig, X, kin)
    costs = {
        f"LP in blocks of {LP_BLOCK_SAMPLES}":
            median_s(lambda: max_margin_tensions(kin.J, w, T_min, T_max), repeats) / n,
        "LP one per sample": median_s(lambda: max_margin_tensions(
            kin.J[few], w[few], T_min, T_max, block_samples=1), repeats) / SINGLE_LP_SAMPLES,
        "wire geometry and Jacobians": median_s(lambda: sample_kinematics(rig, X, Xd),
                                                repeats) / n,
        "controller tension distribution": median_s(lambda: controller_tensions(
            kin.J, w, tension_reference, T_min, T_max), repeats) / n,
        f"wire-wire distances ({i.size} pairs)": median_s(lambda: segment_distance(
            start[:, i], end[:, i], start[:, j], end[:, j]), repeats) / n,
        f"wire-body distances ({start.shape[1]} x {c0.shape[1]} pairs)": median_s(
            lambda: segment_distance(start[:, :, None], end[:, :, None], c0[:, None],
                                     c1[:, None]), repeats) / n,
    }
    lines = [f"per sample ({n} samples of {trajectory.name}), median of {repeats}:"]
    lines += [f"  {name:45s} {1e6 * cost:9.1f} us" for name, cost in costs.items()]
    lines.append("  LP block size scan (whole trajectory):")
    for block in (25, 100, 250, 500, n):
        t = median_s(lambda: max_margin_tensions(kin.J, w, T_min, T_max, block_samples=block),
                     repeats)
        lines.append(f"    blocks of {block:5d}: {1e3 * t:7.1f} ms")
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trajectories", nargs="*", default=TRAJECTORIES)
    parser.add_argument("--rig", default=DEFAULT_RIG)
    parser.add_argument("--gains", default=DEFAULT_GAINS)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    rig = load_rig(resolve_input("rig", args.rig))
    tension_reference = load_gains(resolve_input("gains", args.gains)).tension_reference_N
    trajectories = [load_desired_motion(resolve_input("trajectory", p), rig)
                    for p in args.trajectories]
    for trajectory in trajectories:
        result = check_trajectory(rig, trajectory, tension_reference)
        t = median_s(lambda: check_trajectory(rig, trajectory, tension_reference), args.repeats)
        print(f"check_trajectory {trajectory.name}: {1e3 * t:.0f} ms for "
              f"{result.inputs['samples']} samples ({1e6 * t / result.inputs['samples']:.0f} us "
              f"per sample), {'PASS' if result.passed else 'FAIL ' + ', '.join(result.failed)}")
    for line in per_sample_costs(rig, trajectories[0], tension_reference, args.repeats):
        print(line)


if __name__ == "__main__":
    main()
