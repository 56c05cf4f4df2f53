"""Time per call of the online Jacobian computation against the table lookup.

Usage::

    python benchmarks/jacobian_table_speed.py [--calls 50] [--batches 200] [--points N]

Compares, on the pitch test's table (rigs/wind_tunnel_8w.yaml,
rigs/trajectories/pitch_sine.yaml; automatic grid unless ``--points``):

* J + (J^T)^+ online: the numba kernels J(X) and J_dot(X, X_dot)
  (``nominal_model.jacobian_and_rate``) plus ``np.linalg.pinv(J.T)`` from
  Python, against ``jacobian_table_lookup`` (J, J_dot and (J^T)^+);
* ``controller_step`` against ``controller_step_tabulated`` with both torque
  maps (pseudo-inverse: the table replaces pinv; tension distribution: the
  table replaces J, J_dot only);
* ``observer_step`` against ``observer_step_tabulated``;
* and, inside a compiled loop (no dispatcher), the lookup against J + J_dot
  and against J + J_dot + (J^T)^+, which shows what the computation itself
  costs: the dispatcher's unboxing (~0.1 us per argument) is a good part of
  the figures above, and the tabulated kernels take 11 table arrays where
  the online ones take two geometry arrays.

Each function is called once to compile (or load from the numba cache), then
timed in ``--batches`` batches of ``--calls`` back-to-back calls from Python;
the figure is the median over batches of the batch time per call, in
microseconds, including the numba dispatcher's argument unboxing (what a
Drake callback pays too).  Timings on a shared machine are noisy; compare
figures from the same run.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.kernel_speed import median_us  # noqa: E402
from wdpr_hil.model import control_law as law  # noqa: E402
from wdpr_hil.config.gains import load_gains  # noqa: E402
from wdpr_hil.model.jacobian_tables import build_jacobian_table, jacobian_table_lookup  # noqa: E402
from wdpr_hil.model.nominal_model import jacobian_and_rate  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402
from wdpr_hil.config.desired_motion import load_desired_motion  # noqa: E402


def online_jacobians(p_PA, p_WB, X, Xd):
    """J, J_dot (numba) and (J^T)^+ (numpy) at X, X_dot: what the table replaces."""
    J, Jd, _ = jacobian_and_rate(p_PA, p_WB, X, Xd)
    return J, Jd, np.linalg.pinv(J.T)


@njit
def loop_online(n, p_PA, p_WB, X, Xd, with_pinv):
    """n evaluations of J, J_dot (and (J^T)^+) in compiled code."""
    s = 0.0
    for _ in range(n):
        J, Jd, _ = jacobian_and_rate(p_PA, p_WB, X, Xd)
        s += J[0, 0] + Jd[0, 0]
        if with_pinv:
            s += np.linalg.pinv(J.T)[0, 0]
    return s


@njit
def loop_lookup(n, X, Xd, axes, grid_min, grid_step, n_points, interpolation, lower, upper,
                J_tab, dJ_tab, JTpinv_tab, dJTpinv_tab):
    """n table lookups in compiled code."""
    s = 0.0
    for _ in range(n):
        J, Jd, P, _ = jacobian_table_lookup(X, Xd, axes, grid_min, grid_step, n_points,
                                            interpolation, lower, upper, J_tab, dJ_tab,
                                            JTpinv_tab, dJTpinv_tab)
        s += J[0, 0] + Jd[0, 0] + P[0, 0]
    return s


def law_args(rig, gains, torque_map):
    """The gain arguments of controller_step after the model (the controller system's)."""
    from drake_systems.controller import law_gain_arguments
    return law_gain_arguments(rig, gains, torque_map)


def cases(rig, gains, trajectory, table):
    """(label, online function, online args, tabulated function, tabulated args)."""
    Xdes, Xdes_d, Xdes_dd = trajectory.evaluate(0.7)
    X, Xd = Xdes.copy(), Xdes_d.copy()
    pitch = 4
    X[pitch] += 1e-3
    Xd[pitch] += 1e-2
    model = (rig.mass_kg, rig.inertia_P_kg_m2, rig.weight_wrench, rig.M0, rig.C0, rig.mu)
    tab = table.kernel_args()
    state = (X, Xd, Xdes, Xdes_d, Xdes_dd, np.zeros(6), np.zeros(8),
             np.full(8, gains.friction_compensation_N_m), np.zeros(9))
    out = [("J, J_dot, (J^T)^+", online_jacobians, (rig.p_PA, rig.p_WB, X, Xd),
            jacobian_table_lookup, (X, Xd) + tab)]
    for name, torque_map in (("pseudo_inverse", law.MAP_PINV),
                             ("tension_distribution", law.MAP_TENSION)):
        g = law_args(rig, gains, torque_map)
        out.append((f"controller_step ({name})", law.controller_step,
                    state + (rig.p_PA, rig.p_WB) + model + g,
                    law.controller_step_tabulated, state + tab + model + g))
    P = np.asarray(gains.P, dtype=float)
    obs = (np.zeros(6), X, Xd, rig.mu * np.full(8, 10.0))
    out.append(("observer_step", law.observer_step,
                obs + (rig.p_PA, rig.p_WB) + model + (P, rig.period_s, law.OBS_BACKWARD),
                law.observer_step_tabulated,
                obs + tab + model + (P, rig.period_s, law.OBS_BACKWARD)))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=50, help="calls per batch")
    parser.add_argument("--batches", type=int, default=200, help="timed batches")
    parser.add_argument("--points", type=int, default=None,
                        help="table points over pitch (default: automatic)")
    opts = parser.parse_args()
    rig = load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml")
    gains = load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml")
    trajectory = load_desired_motion(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml", rig)
    table = build_jacobian_table(rig, trajectory, points_per_axis=opts.points)
    print(f"table: {table.n_points[0]} points over pitch, spacing {table.grid_step[0]:.4g} rad")
    print(f"median time per call, us ({opts.batches} batches of {opts.calls} calls)")
    print(f"{'call':40s} {'online':>9s} {'table':>9s} {'online/table':>13s}")
    for label, f_online, a_online, f_table, a_table in cases(rig, gains, trajectory, table):
        t_online = median_us(f_online, a_online, opts.calls, opts.batches)
        t_table = median_us(f_table, a_table, opts.calls, opts.batches)
        print(f"{label:40s} {t_online:9.2f} {t_table:9.2f} {t_online / t_table:12.2f}x")
    n = 10 * opts.calls * 20
    X, Xd = cases(rig, gains, trajectory, table)[0][2][2:]
    batches = max(5, opts.batches // 10)
    t_table = median_us(loop_lookup, (n, X, Xd) + table.kernel_args(), 1, batches) / n
    print(f"inside a compiled loop ({n} calls; median of {batches})")
    for label, with_pinv in (("J, J_dot", False), ("J, J_dot, (J^T)^+", True)):
        t_online = median_us(loop_online, (n, rig.p_PA, rig.p_WB, X, Xd, with_pinv), 1,
                             batches) / n
        print(f"{label:40s} {t_online:9.2f} {t_table:9.2f} {t_online / t_table:12.2f}x")


if __name__ == "__main__":
    main()
