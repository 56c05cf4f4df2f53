"""Closed-loop runs through the CLI: the Section 6 pitch test and what the summary says.

The pitch test is the issue's acceptance run: 10 s of ``pitch_sine`` with the
designed gains on the elastic, unilateral plant, judged after 1 s.
"""

import inspect
import json
import re
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from wdpr_hil.cli.app import main
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.log.mcap_log import read_run_mcap
from wdpr_hil.runs.simulation import run_simulation

SUMMARY_KEYS = {"rig", "gains", "trajectory", "target", "duration_s", "control_period_s",
                "settle_s", "pose_error_max", "pose_error_rms",
                "motor1_velocity_error_max_rad_s", "torque_abs_max_Nm", "tension_min_N",
                "tension_max_N", "diverged", "wall_time_s", "realtime_factor", "criteria",
                "pass"}
AXES = {"x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg"}


def run_cli(out, *args):
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def pitch_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pitch")
    return out, run_cli(out, "pitch-test", "--target", "sim")


@pytest.fixture(scope="module")
def pitch_log(pitch_run):
    """The pitch run's MCAP log, read once: (topic -> SignalGroup, metadata)."""
    out, _ = pitch_run
    return read_run_mcap(out / "run.mcap")


def criterion(summary, prefix):
    (c,) = [c for c in summary["criteria"] if c["name"].startswith(prefix)]
    return c


def test_summary_has_the_documented_keys(pitch_run):
    _, s = pitch_run
    assert SUMMARY_KEYS <= set(s)
    assert set(s["pose_error_max"]) == AXES and set(s["pose_error_rms"]) == AXES
    assert s["target"] == "sim" and s["settle_s"] == 1.0 and s["duration_s"] == 10.0
    for c in s["criteria"]:
        assert set(c) == {"id", "name", "limit", "value", "pass", "paper_limit"}
    assert s["pass"] == all(c["pass"] for c in s["criteria"])


def test_pitch_test_meets_the_paper_bounds(pitch_run):
    _, s = pitch_run
    assert not s["diverged"] and s["stop_reason"] == "completed"
    assert s["pose_error_max"]["pitch_deg"] <= 0.05
    for axis in ("x_m", "y_m", "z_m"):
        assert s["pose_error_max"][axis] <= 0.0005
    for axis in ("roll_deg", "yaw_deg"):
        assert s["pose_error_max"][axis] <= 0.05
    assert s["torque_abs_max_Nm"] <= 1.27
    # no wire goes slack (the summary reports the minimum against T_min)
    assert s["tension_min_N"] > 0.0
    assert s["tension_min_limit_N"] == 5.0
    assert criterion(s, "pitch error")["pass"] and criterion(s, "|torque|")["pass"]


def test_pitch_test_motor1_velocity_error_within_paper_bound(pitch_run):
    _, s = pitch_run
    assert s["motor1_velocity_error_max_rad_s"] <= 0.1


def test_motor1_velocity_error_is_small_away_from_reversals(pitch_log):
    groups, _ = pitch_log
    t = groups["/motor/velocity_error"].times_s
    err = groups["/motor/velocity_error"].values[:, 0]
    theory = groups["/motor/velocity_theoretical"].values[:, 0]
    away = (t >= 1.0) & (np.abs(theory) > 2.0)   # motor #1 faster than 2 rad/s
    assert away.sum() > 3000
    assert np.max(np.abs(err[away])) <= 0.1


def test_mcap_has_every_signal_at_the_control_period(pitch_run, pitch_log):
    out, s = pitch_run
    expected_topics = {"/pose/desired", "/pose/actual", "/pose_rate/actual", "/pose_error",
                       "/motor/torque_command", "/motor/torque_applied", "/motor/angle",
                       "/motor/velocity", "/wire/length", "/wire/tension",
                       "/disturbance/estimate", "/disturbance/actual"}
    n_expected = int(round(s["duration_s"] / s["control_period_s"])) + 1
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {ch.topic: ch for ch in summary.channels.values()}
        counts = summary.statistics.channel_message_counts
        assert expected_topics <= set(topics)
        for topic in expected_topics:
            ch = topics[topic]
            assert ch.message_encoding == "json"
            assert summary.schemas[ch.schema_id].encoding == "jsonschema"
            assert counts[ch.id] == n_expected, topic
    groups, metadata = pitch_log
    assert metadata["target"] == "sim" and json.loads(metadata["summary"])["pass"] == s["pass"]
    # the logged pose error is the summary's
    e = groups["/pose_error"].values
    judged = groups["/pose_error"].times_s >= 1.0
    np.testing.assert_allclose(np.max(np.abs(e[judged, 4])), s["pose_error_max"]["pitch_deg"],
                               rtol=1e-9)


def test_observer_tracks_the_realised_disturbance(tmp_path):
    # With the friction identification off and the compensation started 20 % below the
    # rig's friction, 20 % of the drive friction is left for the observer (the designed
    # set starts at the rig file's level and identifies the rest: too little to judge).
    gains = Path("rigs/gains/designed_sampled.yaml").read_text()
    gains = re.sub(r"^friction_adaptation_rate_per_s: .*$", "friction_adaptation_rate_per_s: 0.0",
                   gains, flags=re.M)
    gains = re.sub(r"^friction_compensation_N_m: .*$", "friction_compensation_N_m: 0.008",
                   gains, flags=re.M)
    gains = re.sub(r"^identify_viscous_friction: .*$", "identify_viscous_friction: false",
                   gains, flags=re.M)
    (tmp_path / "gains.yaml").write_text(gains)
    run_cli(tmp_path, "pitch-test", "--gains", str(tmp_path / "gains.yaml"), "--duration", "4")
    groups, _ = read_run_mcap(tmp_path / "run.mcap")
    t = groups["/disturbance/actual"].times_s
    D = groups["/disturbance/actual"].values[:, 4]
    D_hat = groups["/disturbance/estimate"].values[:, 4]
    steady = (t > 1.0) & (np.abs(groups["/pose_rate/desired"].values[:, 4]) > 0.2)
    # pitch disturbance is dominated by drive friction (~6e-3 N m); the estimate follows it
    assert np.median(np.abs(D[steady])) > 1e-3
    assert np.median(np.abs(D[steady] - D_hat[steady])) < 0.1 * np.median(np.abs(D[steady]))


# The divergence check's period in every CLI run (run_simulation's default).
CHECK_EVERY_S = inspect.signature(run_simulation).parameters["check_every_s"].default
# The stop reason prints the error with 3 significant digits: within half a unit of
# the third digit, 5e-3 relative.
REASON_DIGITS_RTOL = 5e-3
STOP_REASON = re.compile(r"diverged: (?P<kind>position|attitude) error (?P<value>\S+) "
                         r"(?P<unit>m|deg) > (?P<limit>\S+) (?P=unit) at t = (?P<t>\S+) s")


def _pose_errors(groups, k):
    """(position error m, attitude error deg) of logged sample k: max |X - X_d|."""
    e = groups["/pose/actual"].values[k] - groups["/pose/desired"].values[k]
    return np.max(np.abs(e[:3])), np.degrees(np.max(np.abs(e[3:])))


def test_paper_table2_gains_stop_cleanly_and_say_why(tmp_path):
    """The paper's Table 2 set diverges at 1 kHz (its forward-Euler observer has h K far
    above 2, see tests/test_observer_design.py; measured: the command grows about 45-fold
    a period and leaves the position bound at 0.3 s).  The run must stop cleanly: exit 0,
    a failing summary that says which bound was left, when and by how much -- and that
    is what the log shows: the stated error at the stated time, inside both bounds at
    the check before, and every period logged up to the stop."""
    s = run_cli(tmp_path, "pitch-test", "--gains", "rigs/gains/paper_table2.yaml",
                "--duration", "2")
    assert s["diverged"] is True and s["pass"] is False
    assert not criterion(s, "run completed")["pass"]
    m = STOP_REASON.fullmatch(s["stop_reason"])
    assert m, s["stop_reason"]
    t_stop = float(m["t"])
    assert t_stop < s["duration_s"]
    np.testing.assert_allclose(s["simulated_s"], t_stop, rtol=0, atol=0.5e-3)  # "%.3f" s
    acceptance = load_acceptance("rigs/acceptance/paper_section6.yaml")
    limits = {"position": acceptance.divergence_position_error_m,
              "attitude": np.degrees(acceptance.divergence_attitude_error_rad)}
    np.testing.assert_allclose(float(m["limit"]), limits[m["kind"]], rtol=REASON_DIGITS_RTOL)
    groups, _ = read_run_mcap(tmp_path / "run.mcap")
    n_periods = int(round(s["simulated_s"] / s["control_period_s"]))
    for topic, group in groups.items():
        assert len(group.times_s) == n_periods + 1, topic
    errors = {"position": 0, "attitude": 1}
    stop = _pose_errors(groups, n_periods)
    np.testing.assert_allclose(stop[errors[m["kind"]]], float(m["value"]),
                               rtol=REASON_DIGITS_RTOL)
    assert stop[errors[m["kind"]]] > limits[m["kind"]]
    before = _pose_errors(groups, n_periods - int(round(CHECK_EVERY_S / s["control_period_s"])))
    assert before[0] <= limits["position"] and before[1] <= limits["attitude"], before


@pytest.fixture(scope="module")
def six_dof_runs(tmp_path_factory):
    runs = {}
    for model in ("elastic", "bilateral_rigid"):
        out = tmp_path_factory.mktemp(model)
        runs[model] = run_cli(out, "simulate", "--trajectory",
                              "rigs/trajectories/six_dof_sine.yaml", "--duration", "6",
                              "--wire-model", model)
    return runs


def test_six_dof_wire_models_differ_as_physics_says(six_dof_runs):
    elastic, rigid = six_dof_runs["elastic"], six_dof_runs["bilateral_rigid"]
    assert elastic["wire_model"] == "elastic" and rigid["wire_model"] == "bilateral_rigid"
    # eq. (54) needs pushing wires for part of its period: the rigid model pushes ...
    assert rigid["tension_min_N"] < 0.0
    # ... the unilateral wires cannot, they go slack instead
    assert elastic["tension_min_N"] == 0.0 and elastic["slack_wire_fraction"] > 0.0
    assert elastic["tension_distribution_infeasible_fraction"] > 0.0
    assert not elastic["pass"]
