"""The hold-point table of a test program (wdpr_hil.runs.hold_points): settling time,
window statistics, the balance's coefficients, and blocks that split a hold anywhere."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.config.acceptance import AcceptanceConfig
from wdpr_hil.config.motion_program import HoldPoint as Hold
from wdpr_hil.runs.hold_points import (HoldPointAccumulator, hold_criteria, holds_from_rows,
                                      loads_from_columns, settling_time)


PERIOD_S = 0.001
HOME = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])


def _hold(index, start, end, window, pitch_deg, q=150.0):
    pose = HOME.copy()
    pose[4] = math.radians(pitch_deg)
    return Hold(index, 2 * index + 1, start, end, end - window, end, pose, q)


def _run(holds, duration_s, rng):
    """A synthetic run: at each hold the pitch settles exponentially (time constant
    0.1 s) onto the commanded angle from 0.2 deg off, with 0.001-deg noise."""
    t = np.arange(0.0, duration_s + PERIOD_S / 2, PERIOD_S)
    desired = np.tile(HOME, (len(t), 1))
    pose = desired.copy()
    for h in holds:
        inside = (t >= h.start_s) & (t <= h.end_s)
        desired[inside] = h.pose
        tau = t[inside] - h.start_s
        pose[inside] = h.pose
        pose[inside, 4] += math.radians(0.2) * np.exp(-tau / 0.1)
    pose[:, 4] += math.radians(0.001) * rng.standard_normal(len(t))
    wrench = np.tile([0.0, 0.0, -1.5, 0.0, 0.02, 0.0], (len(t), 1))
    return t, pose, desired, wrench


def _loads(wrench, q=150.0):
    """Per-sample loads as the log holds them; the coefficients stand in for the aero
    model's inverse: lift and pitching moment per q."""
    return {"wrench": wrench, "coefficients": {"C_L": -wrench[:, 2] / q,
                                               "C_m": wrench[:, 4] / q}}


def test_settling_time_is_the_last_exit_from_the_band():
    t = np.arange(10) * 0.1
    err = np.array([1, 1, 0, 0, 1, 0, 0, 0, 0, 0], dtype=float)
    # the error is last outside 0.5 at sample 4 (t = 0.4): settled from t = 0.5
    assert settling_time(t, err, 0.5, 0.0) == pytest.approx(0.5)
    assert settling_time(t, np.zeros(10), 0.5, 0.0) == 0.0
    assert math.isnan(settling_time(t, np.ones(10), 0.5, 0.0))


def test_rows_split_into_blocks_equal_one_block(rng):
    holds = [_hold(0, 1.0, 3.0, 1.0, 4.0), _hold(1, 3.5, 5.5, 1.0, 6.0)]
    t, pose, desired, wrench = _run(holds, 6.0, rng)
    whole = HoldPointAccumulator(holds, 0.05)
    whole.add(t, pose, desired, _loads(wrench))
    split = HoldPointAccumulator(holds, 0.05)
    for cut in np.split(np.arange(len(t)), [137, 2222, 2223, 4500]):
        split.add(t[cut], pose[cut], desired[cut], _loads(wrench[cut]))
    assert split.rows() == whole.rows()


def test_hold_figures_of_a_known_settling(rng):
    holds = [_hold(0, 1.0, 3.0, 1.0, 4.0)]
    t, pose, desired, wrench = _run(holds, 3.5, rng)
    acc = HoldPointAccumulator(holds, 0.05)
    acc.add(t, pose, desired, _loads(wrench))
    (row,) = acc.rows()
    assert row["reached"] and row["samples"] == 1001
    # 0.2 exp(-t / 0.1) = 0.05 at t = 0.1 ln 4 = 0.139 s; the noise (0.001 deg, 5 sigma
    # 0.005 deg) moves the crossing by at most 0.005 / (0.05 / 0.1) s = 0.01 s
    assert row["settling_time_s"] == pytest.approx(0.1 * math.log(4.0), abs=0.011)
    assert row["commanded_pose"]["pitch_deg"] == pytest.approx(4.0)
    # over the window the exponential is below 0.2 exp(-10) deg: the mean is the command
    # to within the noise's standard error (0.001 / sqrt(1001) deg, 5 sigma)
    assert row["mean_pose"]["pitch_deg"] == pytest.approx(4.0, abs=5 * 0.001 / math.sqrt(1001))
    assert row["pose_std"]["pitch_deg"] == pytest.approx(0.001, rel=0.1)
    assert_allclose(row["estimated_coefficients"]["C_L"], 1.5 / 150.0, rtol=1e-12)
    assert_allclose(row["estimated_coefficients"]["C_m"], 0.02 / 150.0, rtol=1e-12)


def test_a_hold_the_run_did_not_finish_is_not_reached(rng):
    holds = [_hold(0, 1.0, 3.0, 1.0, 4.0)]
    t, pose, desired, wrench = _run(holds, 2.5, rng)
    acc = HoldPointAccumulator(holds, 0.05)
    acc.add(t, pose, desired, _loads(wrench))
    (row,) = acc.rows()
    assert not row["reached"]


def test_applied_coefficients_and_differences(rng):
    holds = [_hold(0, 0.5, 1.5, 0.5, 2.0)]
    t, pose, desired, wrench = _run(holds, 2.0, rng)
    applied = {"wrench": wrench * 1.1,
               "coefficients": {"C_L": np.full(len(t), 0.011), "C_m": np.full(len(t), 0.0)}}
    acc = HoldPointAccumulator(holds, 0.05)
    acc.add(t, pose, desired, _loads(wrench), applied)
    (row,) = acc.rows()
    assert_allclose(row["applied_coefficients"]["C_L"], 0.011, rtol=1e-12)
    assert_allclose(row["coefficient_difference"]["C_L"], 0.01 - 0.011, rtol=1e-9)
    assert_allclose(row["applied_wrench"], [0.0, 0.0, -1.65, 0.0, 0.022, 0.0], rtol=1e-12)


def test_the_table_is_made_again_from_its_rows(rng):
    """A report rebuilds the holds from the summary's rows (the log alone): the same
    definitions give the same table."""
    holds = [_hold(0, 1.0, 3.0, 1.0, 4.0), _hold(1, 3.5, 5.5, 1.0, -6.0, q=90.0)]
    t, pose, desired, wrench = _run(holds, 6.0, rng)
    first = HoldPointAccumulator(holds, 0.05)
    first.add(t, pose, desired, _loads(wrench))
    again = HoldPointAccumulator(holds_from_rows(first.rows()), 0.05)
    again.add(t, pose, desired, _loads(wrench))
    for a, b in zip(again.rows(), first.rows()):
        # the pose goes through deg and back: rad -> deg -> rad rounds at 1e-16
        assert a.keys() == b.keys()
        assert_allclose(list(a["commanded_pose"].values()), list(b["commanded_pose"].values()),
                        rtol=1e-14)
        assert a["settling_time_s"] == b["settling_time_s"] and a["samples"] == b["samples"]
        assert a["estimated_coefficients"] == b["estimated_coefficients"]


def _verdicts(criteria):
    return {c["id"]: c["pass"] for c in criteria}


def test_hold_criteria_pass_fail_and_the_holds_a_short_run_skips(rng):
    holds = [_hold(0, 1.0, 3.0, 1.0, 4.0), _hold(1, 3.5, 5.5, 1.0, 6.0)]
    t, pose, desired, wrench = _run(holds, 6.0, rng)
    acc = HoldPointAccumulator(holds, 0.05)
    acc.add(t, pose, desired, _loads(wrench))
    rows = acc.rows()
    # settling 0.139 s, window errors ~0.005 deg (5 sigma of the noise), no position error
    loose = AcceptanceConfig(hold_attitude_error_max_deg=0.05, hold_position_error_max_m=1e-4,
                             hold_settling_time_max_s=0.5)
    assert _verdicts(hold_criteria(rows, loose, 6.0)) == {
        "holds_reached": True, "hold_attitude_error": True, "hold_position_error": True,
        "hold_settling_time": True}
    # a settling limit below 0.139 s fails that criterion only
    strict = dataclasses.replace(loose, hold_settling_time_max_s=0.1)
    assert _verdicts(hold_criteria(rows, strict, 6.0))["hold_settling_time"] is False
    assert sum(not c["pass"] for c in hold_criteria(rows, strict, 6.0)) == 1
    # a run of 4 s is judged on the first hold only; a run that stops inside hold 1
    # (its rows as a 5-s run made them: hold 1 not reached) fails holds_reached
    (reached,) = [c for c in hold_criteria(rows, loose, 4.0) if c["id"] == "holds_reached"]
    assert reached["limit"] == 1 and reached["value"] == 1 and reached["pass"]
    cut = HoldPointAccumulator(holds, 0.05)
    keep = t <= 5.0
    cut.add(t[keep], pose[keep], desired[keep])
    verdicts = _verdicts(hold_criteria(cut.rows(), loose, 6.0))
    assert verdicts["holds_reached"] is False
    # nothing to judge: no criteria at all (a sine trajectory, or a run ended before
    # the first hold's end)
    assert hold_criteria(rows, loose, 2.0) == []
    assert hold_criteria([], loose, 6.0) == []


def test_a_hold_that_never_settles_fails_with_an_infinite_value(rng):
    holds = [_hold(0, 1.0, 3.0, 1.0, 4.0)]
    t, pose, desired, wrench = _run(holds, 3.5, rng)
    pose[:, 4] += math.radians(0.1)      # 0.1 deg off for good: never within 0.05 deg
    acc = HoldPointAccumulator(holds, 0.05)
    acc.add(t, pose, desired)
    (settling,) = [c for c in hold_criteria(acc.rows(), AcceptanceConfig(), 3.5)
                   if c["id"] == "hold_settling_time"]
    assert settling["value"] == math.inf and not settling["pass"]


def test_loads_from_columns_splits_wrench_and_named_columns():
    names = ["fx_N", "fy_N", "fz_N", "mx_N_m", "my_N_m", "mz_N_m", "alpha_rad", "C_L"]
    values = np.arange(16.0).reshape(2, 8)
    loads = loads_from_columns(names, values)
    assert_allclose(loads["wrench"], values[:, :6], rtol=0)
    assert set(loads["coefficients"]) == {"alpha_rad", "C_L"}
    assert_allclose(loads["coefficients"]["C_L"], [7.0, 15.0], rtol=0)
    assert loads_from_columns(names, None) is None
