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
  coefficients applied (``/aero/applied``), each with its coefficients, averaged over
  the window, and the coefficients' differences.

Blocks may split a hold anywhere: the accumulator keeps only the samples of the holds
(a few seconds each), never the whole run.
"""

import math

import numpy as np

from wdpr_hil.config.motion_program import HoldPoint
from wdpr_hil.runs.pose_error import AXES, pose_error_in_report_units

# The attitude columns of a pose error in report units (deg).
_ATTITUDE = slice(3, 6)
_POSITION = slice(0, 3)


class HoldPointAccumulator:
    """Per-hold figures of a run, gathered block by block.

    Parameters
    ----------
    holds : sequence of hold points, each with ``index``, ``segment``, ``start_s``,
        ``end_s``, ``window_start_s``, ``window_end_s`` (s of run time), ``pose`` (6,)
        m and rad, ``dynamic_pressure_Pa`` (the tunnel's dynamic pressure there, Pa)
    attitude_tolerance_deg : float, the settling band of the attitude error, deg

    The loads come per sample, as the log holds them: ``{"wrench": (n, 6), "coefficients":
    {name: (n,)}}``, the wrench [f; m about P] in W (N, N m) and the dimensionless
    coefficients; a row's are their means over the window.
    """

    def __init__(self, holds, attitude_tolerance_deg):
        self._holds = list(holds)
        self._tolerance = float(attitude_tolerance_deg)
        self._parts = [[] for _ in self._holds]
        self._t_last = -math.inf     # the latest sample time seen, s
        self._spacing = 0.0          # the samples' spacing, s (the control period)

    def add(self, times, pose, desired_pose, estimated=None, applied=None):
        """Take one block.

        Parameters
        ----------
        times : (n,) s
        pose : (n, 6) achieved pose, m and rad (as judged: the plant's, or on the rig the
            encoder estimate)
        desired_pose : (n, 6) X_d, m and rad
        estimated : dict or None, the balance reading (``/aero/estimated``)
        applied : dict or None, the aerodynamic load the plant got (``/aero/applied``)
        """
        times = np.asarray(times, dtype=float)
        if len(times) == 0:
            return
        self._t_last = max(self._t_last, float(times[-1]))
        if len(times) > 1:
            self._spacing = max(self._spacing, float(np.median(np.diff(times))))
        for k, hold in enumerate(self._holds):
            inside = (times >= hold.start_s - 1e-9) & (times <= hold.end_s + 1e-9)
            if not inside.any():
                continue
            part = {"t": times[inside], "pose": np.asarray(pose)[inside],
                    "error": pose_error_in_report_units(np.asarray(pose)[inside],
                                                        np.asarray(desired_pose)[inside])}
            for kind, loads in (("estimated", estimated), ("applied", applied)):
                if loads is not None:
                    part[f"{kind}_wrench"] = np.asarray(loads["wrench"])[inside]
                    part[f"{kind}_coefficients"] = {
                        name: np.asarray(v)[inside]
                        for name, v in loads["coefficients"].items()}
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
               for key in ("t", "pose", "error", "estimated_wrench", "applied_wrench")
               if key in parts[0]}
        for key in ("estimated_coefficients", "applied_coefficients"):
            if key in parts[0]:
                out[key] = {name: np.concatenate([p[key][name] for p in parts])
                            for name in parts[0][key]}
        return out

    def _row(self, hold, data):
        nan = float("nan")
        row = {"index": int(hold.index), "segment": int(hold.segment),
               "start_s": float(hold.start_s), "end_s": float(hold.end_s),
               "window_s": [float(hold.window_start_s), float(hold.window_end_s)],
               "q_Pa": float(hold.dynamic_pressure_Pa),
               "commanded_pose": _pose_dict(np.asarray(hold.pose, dtype=float)),
               "reached": False, "samples": 0, "mean_pose": None, "pose_std": None,
               "settling_time_s": nan, "attitude_error_max_deg": nan,
               "position_error_max_m": nan}
        if data is None:
            return row
        t = data["t"]
        # the run got through the hold: a sample at or within one sample spacing of its
        # end (the samples need not fall on the hold's end)
        complete = self._t_last + self._spacing >= hold.end_s - 1e-9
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
        for kind in ("estimated", "applied"):
            if f"{kind}_wrench" in data:
                row[f"{kind}_wrench"] = [float(v) for v in
                                         data[f"{kind}_wrench"][window].mean(axis=0)]
                row[f"{kind}_coefficients"] = {
                    name: float(np.mean(v[window]))
                    for name, v in data[f"{kind}_coefficients"].items()}
        if "estimated_coefficients" in row and "applied_coefficients" in row:
            row["coefficient_difference"] = {
                name: row["estimated_coefficients"][name] - value
                for name, value in row["applied_coefficients"].items()
                if name in row["estimated_coefficients"]}
        return row


def loads_from_columns(field_names, values):
    """A load topic's columns (``/aero/applied``, ``/aero/estimated``:
    :data:`wdpr_hil.log.channels.AERO_FIELDS`) as :meth:`HoldPointAccumulator.add` takes
    them: the first six columns are the wrench [f; m about P] in W (N, N m), every other
    column (the coefficients, and the flow angles, rad, and q, Pa, they hold at) by its
    name.  None stays None (a run without loads)."""
    if values is None:
        return None
    values = np.asarray(values, dtype=float)
    return {"wrench": values[:, :6],
            "coefficients": {name: values[:, k] for k, name in enumerate(field_names)
                             if k >= 6}}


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


# A hold point as a run's summary keeps it: the compiled program's own hold points.
HoldDefinition = HoldPoint


def holds_from_rows(rows):
    """The hold definitions of a summary's ``holds`` rows (see :meth:`rows`), so the
    table can be made again from the log alone."""
    out = []
    for r in rows:
        pose = [r["commanded_pose"][a] for a in AXES]
        pose = np.array([v if k < 3 else math.radians(v) for k, v in enumerate(pose)])
        out.append(HoldDefinition(index=int(r["index"]), segment=int(r["segment"]),
                                  start_s=float(r["start_s"]), end_s=float(r["end_s"]),
                                  window_start_s=float(r["window_s"][0]),
                                  window_end_s=float(r["window_s"][1]), pose=pose,
                                  dynamic_pressure_Pa=float(r["q_Pa"])))
    return out


def judged_rows(rows, duration_s):
    """The rows of the holds a run of ``duration_s`` (s) had to reach: those that end
    within it (a run cut short by ``--duration`` is not judged on the holds after it)."""
    return [r for r in rows if r["end_s"] <= duration_s + 1e-9]


def hold_criteria(rows, acceptance, duration_s):
    """The hold criteria of a test program's run (list of dict, as
    :func:`wdpr_hil.runs.summary.judge` gives its criteria; empty when the run had no
    hold to reach): every hold reached, and over the holds the largest attitude and
    position errors in the averaging windows and the longest settling time within the
    acceptance file's ``hold_*`` limits.  A hold not reached, or one that never settles
    (NaN), fails its criterion."""
    judged = judged_rows(rows, duration_s)
    if not judged:
        return []
    inf = float("inf")

    def worst(key):
        values = [r[key] for r in judged]
        return inf if any(not math.isfinite(v) for v in values) else max(values)

    reached = sum(bool(r["reached"]) for r in judged)
    attitude, position = worst("attitude_error_max_deg"), worst("position_error_max_m")
    settling = worst("settling_time_s")
    item = _hold_criterion
    return [
        item("holds_reached", "holds reached (of those within the run)", len(judged),
             reached, reached == len(judged)),
        item("hold_attitude_error", "attitude error max over the holds' windows (deg)",
             acceptance.hold_attitude_error_max_deg, attitude,
             attitude <= acceptance.hold_attitude_error_max_deg),
        item("hold_position_error", "position error max over the holds' windows (m)",
             acceptance.hold_position_error_max_m, position,
             position <= acceptance.hold_position_error_max_m),
        item("hold_settling_time", f"settling time to {acceptance.hold_attitude_error_max_deg:g}"
             " deg, longest hold (s)", acceptance.hold_settling_time_max_s, settling,
             settling <= acceptance.hold_settling_time_max_s),
    ]


def _hold_criterion(ident, name, limit, value, passed):
    """One hold criterion, with the keys of the run's other criteria (no paper bound:
    the paper ran no test program)."""
    return {"id": ident, "name": name, "limit": limit, "value": value, "pass": bool(passed),
            "paper_limit": None}
