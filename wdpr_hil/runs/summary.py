"""Figures of merit of a run and its pass/fail criteria (``summary.json``)."""

import dataclasses
import warnings

import numpy as np

from wdpr_hil.model.kinematics import pose_rate_matrix, wire_jacobian_kernel
from wdpr_hil.model.nominal_model import model_matrices
from wdpr_hil.log.channels import AERO_FIELDS
from wdpr_hil.runs.balance_reading import ESTIMATED_AERO_FIELDS, with_balance_reading
from wdpr_hil.runs.hold_points import HoldPointAccumulator, hold_criteria, loads_from_columns
from wdpr_hil.runs.pose_error import AXES, pose_error_in_report_units



def theoretical_motor_velocity(rig, desired_state):
    """Motor speeds (n, 8) rad/s of the desired motion on rigid wires:
    theta_dot_d = -(1/mu) J(X_d) G(X_d) X_d_dot."""
    out = np.empty((len(desired_state), rig.p_PA.shape[0]))
    for k, d in enumerate(desired_state):
        X = np.ascontiguousarray(d[:6])
        out[k] = -(wire_jacobian_kernel(rig.p_PA, rig.p_WB, X) @ pose_rate_matrix(X)
                   @ d[6:12]) / rig.mu
    return out


class MotorSpeedMemo:
    """:func:`theoretical_motor_velocity` of the desired states of many runs, computed once.

    Every run of a campaign logs the same desired states (the same program at the same
    sample times; a run that stopped early, the first of them): a campaign's worker keeps
    the speeds of the longest run judged and hands out their first rows where the desired
    states are equal to those it computed them of (compared element by element, so the
    result is exactly :func:`theoretical_motor_velocity`'s).  It holds nothing of a run
    but the program's desired states.
    """

    def __init__(self):
        self._rig = self._desired = self._speeds = None

    def __call__(self, rig, desired_state):
        """The (n, 8) theoretical motor speeds, rad/s, of ``desired_state`` (n, 18) on
        ``rig`` (the controller's)."""
        n = len(desired_state)
        known = self._desired
        if (rig is self._rig and known is not None and n <= len(known)
                and np.array_equal(known[:n], desired_state)):
            return self._speeds[:n].copy()
        speeds = theoretical_motor_velocity(rig, desired_state)
        if rig is not self._rig or known is None or n > len(known):
            self._rig, self._desired, self._speeds = rig, np.array(desired_state), speeds.copy()
        return speeds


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


def _criterion(ident, name, limit, value, passed, paper_limit=None):
    """One criterion: a stable ``id``, its ``name``, the ``limit`` used, the measured
    ``value``, the verdict ``pass`` and, for the bounds the paper's Section 6 states,
    the paper's own bound ``paper_limit`` (else None)."""
    return {"id": ident, "name": name, "limit": limit, "value": value, "pass": bool(passed),
            "paper_limit": paper_limit}


def _stated(bound):
    """A paper bound of the acceptance file, or None where the file states none (NaN)."""
    return bound if bound == bound else None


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


class JudgeAccumulator:
    """The figures of merit of a run, gathered block by block.

    A run that writes its log as it goes never holds all its signals: it adds each
    block of samples (:meth:`add`) and judges at the end (:meth:`judge`).  Maxima,
    minima and counts are exact whatever the blocks; the RMS is the root of a sum of
    per-block sums of squares, equal to the whole-run ``np.mean`` to rounding (1e-15
    relative), and it is no criterion.
    """

    def __init__(self, settle_s):
        self._settle_s = settle_s
        inf = float("inf")
        self._err_max = np.zeros(len(AXES))          # max |e| after settle, per axis
        self._err_sq = np.zeros(len(AXES))           # sum of e^2 after settle
        self._judged = 0                             # samples after settle
        self._vel_err_max = 0.0
        self._torque_max = 0.0
        self._tension_min, self._tension_max = inf, -inf
        self._nonfinite = {"pose": np.zeros(len(AXES), bool), "velocity": False,
                           "torque": False, "tension": False}
        self._samples = 0
        self.tensions_measured = True

    def add(self, signals):
        """Take one block of :class:`JudgedSignals` (any length, in time order)."""
        with warnings.catch_warnings():
            self._add(signals)

    def _add(self, signals):
        n = len(signals.times_s)
        if n == 0:
            return
        self._samples += n
        self.tensions_measured = signals.tensions_measured
        judged = signals.times_s >= self._settle_s - 1e-9
        e_j = signals.pose_error[judged]
        warnings.simplefilter("ignore", RuntimeWarning)   # all-NaN columns: flagged below
        if len(e_j):
            self._judged += len(e_j)
            finite = np.isfinite(e_j).all(axis=0)
            self._nonfinite["pose"] |= ~finite
            with np.errstate(invalid="ignore"):
                self._err_max = np.fmax(self._err_max, np.nanmax(np.abs(e_j), axis=0))
                # per column, as np.mean of the whole column sums (pairwise)
                self._err_sq += [np.nansum(e_j[:, i]**2) for i in range(len(AXES))]
            v = signals.motor1_velocity_error[judged]
            self._nonfinite["velocity"] |= not np.all(np.isfinite(v))
            self._vel_err_max = max(self._vel_err_max, float(np.nanmax(np.abs(v), initial=0.0)))
        torque, tensions = signals.applied_torque, signals.tensions
        self._nonfinite["torque"] |= not np.all(np.isfinite(torque))
        self._nonfinite["tension"] |= not np.all(np.isfinite(tensions))
        self._torque_max = max(self._torque_max, float(np.nanmax(np.abs(torque), initial=0.0)))
        self._tension_min = min(self._tension_min, float(np.nanmin(tensions, initial=np.inf)))
        self._tension_max = max(self._tension_max, float(np.nanmax(tensions, initial=-np.inf)))

    def judge(self, acceptance, rated_torque_N_m, complete):
        """(figures, criteria) as :func:`judge` returns them, of every block added."""
        inf, nan = float("inf"), float("nan")

        def strict(value, nonfinite, worst, empty):
            return nan if empty else (worst if nonfinite else float(value))

        none_judged = self._judged == 0
        err_max = {a: strict(self._err_max[i], self._nonfinite["pose"][i], inf, none_judged)
                   for i, a in enumerate(AXES)}
        err_rms = {a: strict(np.sqrt(self._err_sq[i] / max(self._judged, 1)),
                             self._nonfinite["pose"][i], inf, none_judged)
                   for i, a in enumerate(AXES)}
        vel_err_max = strict(self._vel_err_max, self._nonfinite["velocity"], inf, none_judged)
        no_samples = self._samples == 0
        torque_max = strict(self._torque_max, self._nonfinite["torque"], inf, no_samples)
        tension_min = strict(self._tension_min, self._nonfinite["tension"], -inf, no_samples)
        tension_max = strict(self._tension_max, self._nonfinite["tension"], inf, no_samples)
        return _criteria(err_max, err_rms, vel_err_max, torque_max, tension_min, tension_max,
                         self.tensions_measured, acceptance, rated_torque_N_m, complete)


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
    accumulator = JudgeAccumulator(acceptance.settle_s)
    accumulator.add(signals)
    return accumulator.judge(acceptance, rated_torque_N_m, complete)


def _criteria(err_max, err_rms, vel_err_max, torque_max, tension_min, tension_max,
              tensions_measured, acceptance, rated_torque_N_m, complete):
    """(figures, criteria) of a run from its figures of merit."""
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
                   "tension min (N) above floor (no slack wire)" if tensions_measured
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


class SummaryAccumulator:
    """Everything ``summary.json`` says of a run's signals, gathered block by block.

    ``add_block`` takes the signal groups of a stretch of the run (as
    ``SimulationDiagram.signals`` or the HIL logger give them); :meth:`summary` builds
    the summary of every block added.  A whole run added as one block gives exactly
    what the former whole-run code gave.
    """

    def __init__(self, rig, acceptance, holds=(), motor_speeds=None):
        self._rig = rig
        # theoretical_motor_velocity, or a MotorSpeedMemo of it (a campaign's worker)
        self._motor_speeds = theoretical_motor_velocity if motor_speeds is None else motor_speeds
        self._judge = JudgeAccumulator(acceptance.settle_s)
        # a test program's hold points (its ``holds``; none for a sine trajectory)
        self._holds = HoldPointAccumulator(holds, acceptance.hold_attitude_error_max_deg)
        self._command_max = float("nan")
        self._slack, self._infeasible, self._samples = 0, 0, 0
        self.tensions_measured = None

    def add_block(self, times, signals):
        """Take one block: ``times`` (n,) s and ``signals`` {name: (n, k) array}."""
        if len(times) == 0:
            return
        s = signals
        theory = self._motor_speeds(self._rig, s["desired_state"])
        # On the rig nothing measures the tensions: judge the commanded ones there.
        self.tensions_measured = "tensions" in s
        tensions = s["tensions"] if self.tensions_measured else s["commanded_tension"]
        self._judge.add(JudgedSignals(
            times_s=times,
            pose_error=pose_error_in_report_units(s["pose"], s["desired_state"][:, :6]),
            motor1_velocity_error=s["motor_velocity"][:, 0] - theory[:, 0],
            applied_torque=s["applied_torque"], tensions=tensions,
            tensions_measured=self.tensions_measured))
        command = np.abs(s["torque_command"])
        finite = command[np.isfinite(command)]
        if finite.size:
            self._command_max = float(np.fmax(self._command_max, finite.max()))
        self._holds.add(times, s["pose"], s["desired_state"][:, :6],
                        estimated=loads_from_columns(ESTIMATED_AERO_FIELDS,
                                                     s.get("aero_estimated")),
                        applied=loads_from_columns(AERO_FIELDS, s.get("aero_applied")))
        self._slack += int(np.count_nonzero((tensions <= 0.0).any(axis=1)))
        self._infeasible += int(np.count_nonzero(s["tension_feasible"][:, 0] < 0.5))
        self._samples += len(times)

    def summary(self, result, gains, trajectory, acceptance, duration_s, wire_model,
                target="sim"):
        """The summary dict (see the README for its keys) of the blocks added and of
        ``result`` (its stop, its times; its ``signals`` are not read)."""
        rig = self._rig
        complete = run_completed(result.diverged, result.simulated_s, duration_s)
        figures, criteria = self._judge.judge(acceptance, rig.rated_torque_N_m, complete)
        holds = self._holds.rows()
        criteria += hold_criteria(holds, acceptance, duration_s)
        wall = result.wall_time_s
        n = self._samples
        return {
            "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
            "trajectory": trajectory.path, "target": target, "wire_model": wire_model,
            "controller": gains.controller, "torque_map": gains.torque_map,
            "duration_s": float(duration_s),
            "simulated_s": result.simulated_s, "control_period_s": rig.period_s,
            "settle_s": acceptance.settle_s,
            **figures,
            "torque_command_abs_max_Nm": self._command_max,
            "tension_min_limit_N": rig.tension_min_N, "tension_max_limit_N": rig.tension_max_N,
            "rated_torque_N_m": rig.rated_torque_N_m,
            "tensions_measured": bool(self.tensions_measured),
            "slack_wire_fraction": self._slack / n if n else float("nan"),
            "tension_distribution_infeasible_fraction":
                self._infeasible / n if n else float("nan"),
            "diverged": bool(result.diverged), "stop_reason": result.stop_reason,
            "wall_time_s": wall,
            "realtime_factor": result.simulated_s / wall if wall > 0 else float("nan"),
            "acceptance": dataclasses.asdict(acceptance),
            "criteria": criteria,
            "pass": all(c["pass"] for c in criteria),
            "holds": holds,
        }


def summarize(result, rig, gains, trajectory, acceptance, duration_s, wire_model,
              target="sim", motor_speeds=None):
    """The summary dict of a run whose signals ``result`` holds (see the README);
    ``motor_speeds`` (optional) a :class:`MotorSpeedMemo` the runs of a campaign share."""
    accumulator = SummaryAccumulator(rig, acceptance, trajectory.holds, motor_speeds)
    accumulator.add_block(result.times, with_balance_reading(rig, trajectory, result.times,
                                                             result.signals))
    return accumulator.summary(result, gains, trajectory, acceptance, duration_s,
                               wire_model, target)
