"""The hold points of a test program, judged block by block: what the balance read.

A pitch-pause program holds the model at each angle while the balance averages over a
window at the end of the hold.  For each hold this gathers, from the samples of the run:

- the commanded pose and the mean and standard deviation of the achieved pose over the
  averaging window;
- the settling time: from the start of the hold until the attitude error stays within
  the acceptance file's ``hold_attitude_error_max_deg`` (the paper's 0.05 deg) for the
  rest of the hold (NaN when it never does);
- the largest attitude and position errors inside the window;
- the external wrench the observer read as a balance (``/aero/estimated``) and, where
  the run knows it (a simulation; the emulated rig's own log in HIL), the wrench and the
  coefficients applied (``/aero/applied``), averaged over the window, with the
  coefficients of the mean estimated wrench and their differences.

Blocks may split a hold anywhere: the accumulator keeps only the samples of the holds
(a few seconds each), never the whole run.
"""

import math

import numpy as np

from wdpr_hil.runs.summary import AXES, pose_error_in_report_units

# The attitude columns of a pose error in report units (deg).
_ATTITUDE = slice(3, 6)
_POSITION = slice(0, 3)


class HoldPointAccumulator:
    """Per-hold figures of a run, gathered block by block.

    Parameters
    ----------
    holds : sequence of hold points, each with ``index``, ``segment``, ``start_s``,
        ``end_s``, ``window_start_s``, ``window_end_s`` (s of run time), ``pose`` (6,)
        m and rad, ``q_Pa`` (the tunnel's dynamic pressure there, Pa)
    attitude_tolerance_deg : float, the settling band of the attitude error, deg
    coefficients : callable or None
        ``coefficients(X (6,), wrench_W (6,), q_Pa) -> dict`` of the aerodynamic
        coefficients a wrench [f; m about P] in W (N, N m) gives at pose X: how the
        balance reading turns into coefficients (None: the run has no aero model).
    """

    def __init__(self, holds, attitude_tolerance_deg, coefficients=None):
        self._holds = list(holds)
        self._tolerance = float(attitude_tolerance_deg)
        self._coefficients = coefficients
        self._parts = [[] for _ in self._holds]

    def add(self, times, pose, desired_pose, estimated_wrench=None, applied=None):
        """Take one block.

        Parameters
        ----------
        times : (n,) s
        pose : (n, 6) achieved pose, m and rad (as judged: the plant's, or on the rig the
            encoder estimate)
        desired_pose : (n, 6) X_d, m and rad
        estimated_wrench : (n, 6) or None, the balance reading [f; m about P] in W
        applied : dict or None, {"wrench": (n, 6), "coefficients": {name: (n,)}} of the
            aerodynamic load the plant got
        """
        times = np.asarray(times, dtype=float)
        if len(times) == 0:
            return
        for k, hold in enumerate(self._holds):
            inside = (times >= hold.start_s - 1e-9) & (times <= hold.end_s + 1e-9)
            if not inside.any():
                continue
            part = {"t": times[inside], "pose": np.asarray(pose)[inside],
                    "error": pose_error_in_report_units(np.asarray(pose)[inside],
                                                        np.asarray(desired_pose)[inside])}
            if estimated_wrench is not None:
                part["estimated"] = np.asarray(estimated_wrench)[inside]
            if applied is not None:
                part["applied_wrench"] = np.asarray(applied["wrench"])[inside]
                part["applied_coefficients"] = {
                    name: np.asarray(v)[inside] for name, v in applied["coefficients"].items()}
            self._parts[k].append(part)

    def rows(self):
        """One dict per hold (see the module docstring); a hold the run did not reach
        has ``reached`` False and NaN figures."""
        return [self._row(hold, self._joined(k)) for k, hold in enumerate(self._holds)]

    def _joined(self, k):
        parts = self._parts[k]
        if not parts:
            return None
        out = {key: np.concatenate([p[key] for p in parts])
               for key in ("t", "pose", "error", "estimated", "applied_wrench")
               if key in parts[0]}
        if "applied_coefficients" in parts[0]:
            out["applied_coefficients"] = {
                name: np.concatenate([p["applied_coefficients"][name] for p in parts])
                for name in parts[0]["applied_coefficients"]}
        return out

    def _row(self, hold, data):
        nan = float("nan")
        row = {"index": int(hold.index), "segment": int(hold.segment),
               "start_s": float(hold.start_s), "end_s": float(hold.end_s),
               "window_s": [float(hold.window_start_s), float(hold.window_end_s)],
               "q_Pa": float(hold.q_Pa),
               "commanded_pose": _pose_dict(np.asarray(hold.pose, dtype=float)),
               "reached": False, "samples": 0, "mean_pose": None, "pose_std": None,
               "settling_time_s": nan, "attitude_error_max_deg": nan,
               "position_error_max_m": nan}
        if data is None:
            return row
        t = data["t"]
        complete = t[-1] >= hold.end_s - 1e-9
        window = (t >= hold.window_start_s - 1e-9) & (t <= hold.window_end_s + 1e-9)
        row["reached"] = bool(complete and window.any())
        row["samples"] = int(np.count_nonzero(window))
        if not window.any():
            return row
        pose_w = data["pose"][window]
        row["mean_pose"] = _pose_dict(pose_w.mean(axis=0))
        row["pose_std"] = _pose_dict(pose_w.std(axis=0))
        error = data["error"]
        attitude = np.max(np.abs(error[:, _ATTITUDE]), axis=1)
        row["attitude_error_max_deg"] = float(np.max(attitude[window]))
        row["position_error_max_m"] = float(np.max(np.abs(error[window][:, _POSITION])))
        row["settling_time_s"] = settling_time(t, attitude, self._tolerance, hold.start_s)
        if "estimated" in data:
            estimated = data["estimated"][window].mean(axis=0)
            row["estimated_wrench"] = [float(v) for v in estimated]
            if self._coefficients is not None:
                row["estimated_coefficients"] = {
                    k: float(v) for k, v in self._coefficients(
                        pose_w.mean(axis=0), estimated, hold.q_Pa).items()}
        if "applied_wrench" in data:
            row["applied_wrench"] = [float(v) for v in
                                     data["applied_wrench"][window].mean(axis=0)]
            row["applied_coefficients"] = {
                name: float(np.mean(v[window]))
                for name, v in data["applied_coefficients"].items()}
        if "estimated_coefficients" in row and "applied_coefficients" in row:
            row["coefficient_difference"] = {
                name: row["estimated_coefficients"][name] - value
                for name, value in row["applied_coefficients"].items()
                if name in row["estimated_coefficients"]}
        return row


def settling_time(times, attitude_error_deg, tolerance_deg, start_s):
    """Time from ``start_s`` until ``attitude_error_deg`` stays within ``tolerance_deg``
    to the last sample, s (0 when it never left the band; NaN when the last sample is
    outside it)."""
    outside = np.flatnonzero(~(attitude_error_deg <= tolerance_deg))
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last + 1 >= len(times):
        return float("nan")
    return max(0.0, float(times[last + 1] - start_s))


def _pose_dict(X):
    """A pose (6,) m and rad as the report's units: {x_m, ..., pitch_deg, ...}."""
    values = [float(X[k]) if k < 3 else math.degrees(float(X[k])) for k in range(6)]
    return dict(zip(AXES, values))
