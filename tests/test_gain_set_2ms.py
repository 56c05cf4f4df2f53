"""``rigs/gains/designed_sampled_2ms.yaml`` at its period, in simulation: it tracks within
the acceptance file's pitch bound without sensor latency, and stays stable with three
periods of it (the longest feedback age the paced loop's 3-period watchdog lets a run
reach).

The period is the one the gain file is named for; it is read from the file's name, so
this test and the file cannot drift apart."""

import json
import re

import pytest

from hil_support import ROOT, rig_file_variant
from wdpr_hil.cli import app as cli
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig

GAINS_2MS = ROOT / "rigs" / "gains" / "designed_sampled_2ms.yaml"
GAINS_1MS = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
# The simulated time of each run, s (as tests/test_hil_paced.py runs).
DURATION_S = 4.0


def _period_of(gains_path):
    """The control period a gain file is named for (``..._2ms.yaml``), s."""
    return int(re.search(r"_(\d+)ms\.yaml$", gains_path.name).group(1)) * 1e-3


def _pitch_test(tmp_path, name, gains, periods_late):
    out = tmp_path / name
    out.mkdir()
    rig = rig_file_variant(out, sensor={"latency_periods": periods_late})
    assert cli.main(["pitch-test", "--target", "sim", "--rig", str(rig), "--gains", str(gains),
                     "--period", repr(_period_of(GAINS_2MS)), "--duration", repr(DURATION_S),
                     "--out", str(out / "run"), "--quiet", "--no-report"]) == 0
    return json.loads((out / "run" / "summary.json").read_text())


@pytest.fixture(scope="module")
def watchdog_periods():
    """The sensor latency the paced loop's watchdog lets a completed run reach, periods:
    the shipped bus's 3 periods at the rig's own period (its feedback watchdog in
    seconds is 3 ms; a bus for a 2-ms run, `check-host --write-bus`, gives it in time)."""
    rig = load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml")
    return rig.can.feedback_timeout.periods_at(rig.period_s)


def _drive_side_speed_gain(gains):
    """Torque per rad/s of motor-speed error of both drive-side terms, N m s/rad."""
    return gains.drive_damping_N_m_s_per_rad + gains.joint_speed_gain_N_m_s_per_rad


def test_the_2ms_set_has_less_drive_side_speed_gain_than_the_1ms_set():
    two, one = load_gains(GAINS_2MS), load_gains(GAINS_1MS)
    assert _drive_side_speed_gain(two) < _drive_side_speed_gain(one)


def test_2ms_gains_track_at_2ms_and_hold_the_watchdogs_latency(tmp_path, watchdog_periods):
    ideal = _pitch_test(tmp_path, "ideal", GAINS_2MS, 0)
    assert ideal["stop_reason"] == "completed"
    pitch = next(c for c in ideal["criteria"] if c["id"] == "pitch_error")
    assert pitch["pass"], pitch
    late = _pitch_test(tmp_path, "late", GAINS_2MS, watchdog_periods)
    assert late["stop_reason"] == "completed", late["stop_reason"]
    assert not late["diverged"]
