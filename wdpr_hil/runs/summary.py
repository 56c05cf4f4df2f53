"""Figures of merit of a run and its pass/fail criteria (``summary.json``)."""

import dataclasses

import numpy as np

from wdpr_hil.model.kinematics import pose_rate_matrix, wire_jacobian_kernel
from wdpr_hil.model.nominal_model import model_matrices

AXES = ("x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg")


def theoretical_motor_velocity(rig, desired_state):
    """Motor speeds (n, 8) rad/s of the desired motion on rigid wires:
    theta_dot_d = -(1/mu) J(X_d) G(X_d) X_d_dot."""
    out = np.empty((len(desired_state), 8))
    for k, d in enumerate(desired_state):
        X = np.ascontiguousarray(d[:6])
        out[k] = -(wire_jacobian_kernel(rig.p_PA, rig.p_WB, X) @ pose_rate_matrix(X)
                   @ d[6:12]) / rig.mu
    return out


def lumped_disturbance(rig, times, pose, pose_rate, torque):
    """The total disturbance of eq. (17) as the plant realised it (n, 6), N m for the
    position rows and N m^2 for the angle rows (the equation is scaled by mu):
    D = A X_ddot + B X_dot + c_g + J^T tau, X_ddot by central differences."""
    n = len(times)
    D = np.full((n, 6), np.nan)
    if n < 3:
        return D
    Xdd = np.gradient(pose_rate, times, axis=0)
    cg = -rig.mu * rig.weight_wrench
    for k in range(n):
        X, Xd = np.ascontiguousarray(pose[k]), np.ascontiguousarray(pose_rate[k])
        if not all(np.all(np.isfinite(a)) for a in (X, Xd, Xdd[k], torque[k])):
            continue
        A, B, J, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                    rig.M0, rig.C0, rig.mu, X, Xd)
        D[k] = A @ Xdd[k] + B @ Xd + cg + J.T @ torque[k]
    return D


def pose_error_in_report_units(pose, desired_pose):
    """Pose error (n, 6) in m and deg, columns named by :data:`AXES`."""
    e = pose - desired_pose
    e[:, 3:] = np.degrees(e[:, 3:])
    return e


def _criterion(ident, name, limit, value, passed, paper_limit=None):
    """One criterion: a stable ``id``, its ``name``, the ``limit`` used, the measured
    ``value``, the verdict ``pass`` and, for the bounds the paper's Section 6 states,
    the paper's own bound ``paper_limit`` (else None)."""
    return {"id": ident, "name": name, "limit": limit, "value": value, "pass": bool(passed),
            "paper_limit": paper_limit}


def _stated(bound):
    """A paper bound of the acceptance file, or None where the file states none (NaN)."""
    return bound if bound == bound else None


def _finite_stat(fn, arr):
    """``fn`` of the finite values of ``arr`` (NaN when there are none)."""
    finite = arr[np.isfinite(arr)] if arr.size else arr
    return float(fn(finite)) if finite.size else float("nan")


def _strict_stat(fn, arr, worst):
    """``fn`` of ``arr``, but ``worst`` (+-inf) when any value is not finite: a run
    whose judged signals blew up must not pass on its finite samples.  NaN when
    ``arr`` is empty (nothing judged)."""
    if arr.size == 0:
        return float("nan")
    if not np.all(np.isfinite(arr)):
        return worst
    return float(fn(arr))


@dataclasses.dataclass
class JudgedSignals:
    """The signals a run is judged on, as a simulation gives them or as its log holds them.

    Attributes
    ----------
    times_s : numpy.ndarray
        (n,) sample times, s.
    pose_error : numpy.ndarray
        (n, 6) X - X_d in m and deg, columns :data:`AXES`.
    motor1_velocity_error : numpy.ndarray
        (n,) motor #1 encoder speed minus its theoretical speed, rad/s.
    applied_torque : numpy.ndarray
        (n, 8) torques the drives apply, N m.
    tensions : numpy.ndarray
        (n, 8) wire tensions, N: measured (plant) or, on the rig, commanded.
    tensions_measured : bool
        Whether `tensions` are the plant's (True) or the commanded ones.
    """

    times_s: np.ndarray
    pose_error: np.ndarray
    motor1_velocity_error: np.ndarray
    applied_torque: np.ndarray
    tensions: np.ndarray
    tensions_measured: bool


def judge(signals, acceptance, rated_torque_N_m, complete):
    """Figures of merit and the pass/fail criteria of a run.

    Parameters
    ----------
    signals : JudgedSignals
        What the run measured.
    acceptance : wdpr_hil.config.acceptance.AcceptanceConfig
        Limits; errors are judged from ``acceptance.settle_s`` on.
    rated_torque_N_m : float
        The drives' rated torque, N m (the paper's bound on the torque).
    complete : bool
        Whether the run ran its whole duration without diverging.

    Returns
    -------
    figures : dict
        ``pose_error_max``, ``pose_error_rms`` (per axis, m / deg),
        ``motor1_velocity_error_max_rad_s``, ``torque_abs_max_Nm``,
        ``tension_min_N``, ``tension_max_N``.
    criteria : list of dict
        ``id``, ``name``, ``limit``, ``value``, ``pass`` and ``paper_limit`` of each
        criterion (see :func:`_criterion`).  Any non-finite judged sample makes
        the value +-inf, so the criterion fails.
    """
    judged = signals.times_s >= acceptance.settle_s - 1e-9
    e_j = signals.pose_error[judged]
    inf = float("inf")
    err_max = {a: _strict_stat(lambda x: np.max(np.abs(x)), e_j[:, i], inf)
               for i, a in enumerate(AXES)}
    err_rms = {a: _strict_stat(lambda x: np.sqrt(np.mean(x**2)), e_j[:, i], inf)
               for i, a in enumerate(AXES)}
    vel_err_max = _strict_stat(lambda x: np.max(np.abs(x)),
                               signals.motor1_velocity_error[judged], inf)
    torque_max = _strict_stat(np.max, np.abs(signals.applied_torque), inf)
    tension_min = _strict_stat(np.min, signals.tensions, -inf)
    tension_max = _strict_stat(np.max, signals.tensions, inf)
    pos_max = max(err_max["x_m"], err_max["y_m"], err_max["z_m"])
    other_att = max(err_max["roll_deg"], err_max["yaw_deg"])
    criteria = [
        _criterion("completed", "run completed without divergence", True, complete, complete),
        _criterion("pitch_error", "pitch error max (deg)", acceptance.pitch_error_max_deg,
                   err_max["pitch_deg"], err_max["pitch_deg"] <= acceptance.pitch_error_max_deg,
                   _stated(acceptance.paper_pitch_error_max_deg)),
        _criterion("attitude_error", "roll and yaw error max (deg)",
                   acceptance.attitude_error_max_deg, other_att,
                   other_att <= acceptance.attitude_error_max_deg),
        _criterion("position_error", "position error max (m)", acceptance.position_error_max_m,
                   pos_max, pos_max <= acceptance.position_error_max_m),
        _criterion("motor1_velocity_error", "motor #1 velocity error max (rad/s)",
                   acceptance.motor1_velocity_error_max_rad_s, vel_err_max,
                   vel_err_max <= acceptance.motor1_velocity_error_max_rad_s,
                   _stated(acceptance.paper_motor1_velocity_error_max_rad_s)),
        _criterion("torque", "|torque| max (N m), rated", rated_torque_N_m, torque_max,
                   torque_max <= rated_torque_N_m, rated_torque_N_m),
        _criterion("tension_min",
                   "tension min (N) above floor (no slack wire)" if signals.tensions_measured
                   else "commanded tension min (N) above floor (rig: no tension sensors)",
                   acceptance.tension_floor_N, tension_min,
                   tension_min > acceptance.tension_floor_N),
    ]
    figures = {"pose_error_max": err_max, "pose_error_rms": err_rms,
               "motor1_velocity_error_max_rad_s": vel_err_max,
               "torque_abs_max_Nm": torque_max,
               "tension_min_N": tension_min, "tension_max_N": tension_max}
    return figures, criteria


def run_completed(diverged, simulated_s, duration_s):
    """Whether a run ran its whole ``duration_s`` (s) without diverging."""
    return not diverged and simulated_s >= duration_s - 1e-9


def summarize(result, rig, gains, trajectory, acceptance, duration_s, wire_model,
              target="sim"):
    """The summary dict of a run (see the README for its keys)."""
    s = result.signals
    t = result.times
    theta_d_theory = theoretical_motor_velocity(rig, s["desired_state"])
    # On the rig nothing measures the tensions: judge the commanded ones there.
    measured_tensions = "tensions" in s
    tensions = s["tensions"] if measured_tensions else s["commanded_tension"]
    signals = JudgedSignals(
        times_s=t, pose_error=pose_error_in_report_units(s["pose"], s["desired_state"][:, :6]),
        motor1_velocity_error=s["motor_velocity"][:, 0] - theta_d_theory[:, 0],
        applied_torque=s["applied_torque"], tensions=tensions,
        tensions_measured=measured_tensions)
    complete = run_completed(result.diverged, result.simulated_s, duration_s)
    figures, criteria = judge(signals, acceptance, rig.rated_torque_N_m, complete)
    wall = result.wall_time_s
    feasible = s["tension_feasible"][:, 0]
    return {
        "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
        "trajectory": trajectory.path, "target": target, "wire_model": wire_model,
        "torque_map": gains.torque_map, "duration_s": float(duration_s),
        "simulated_s": result.simulated_s, "control_period_s": rig.period_s,
        "settle_s": acceptance.settle_s,
        **figures,
        "torque_command_abs_max_Nm": _finite_stat(np.max, np.abs(s["torque_command"])),
        "tension_min_limit_N": rig.tension_min_N, "tension_max_limit_N": rig.tension_max_N,
        "rated_torque_N_m": rig.rated_torque_N_m,
        "tensions_measured": measured_tensions,
        "slack_wire_fraction": _finite_stat(np.mean, (tensions <= 0.0).any(axis=1)),
        "tension_distribution_infeasible_fraction": _finite_stat(np.mean, feasible < 0.5),
        "diverged": bool(result.diverged), "stop_reason": result.stop_reason,
        "wall_time_s": wall,
        "realtime_factor": result.simulated_s / wall if wall > 0 else float("nan"),
        "acceptance": dataclasses.asdict(acceptance),
        "criteria": criteria,
        "pass": all(c["pass"] for c in criteria),
    }
