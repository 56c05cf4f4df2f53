"""``rigs/gains/designed_sampled_2ms.yaml`` at its period, in simulation: it tracks within
the acceptance file's pitch bound with fresh feedback, and with the drives' feedback one
period old and the campaign file's largest host jitter (20 us) it stays stable and keeps
motor #1 within its bound (its pitch error then, 0.13 deg over 10 s, is above the bound:
docs/controller_design.md, "Slow and late feedback").

The period is the one the gain file is named for; it is read from the file's name, so
this test and the file cannot drift apart."""

import json
import re

import pytest

from hil_support import ROOT
from wdpr_hil.cli import app as cli
from wdpr_hil.config.gains import load_gains

GAINS_2MS = ROOT / "rigs" / "gains" / "designed_sampled_2ms.yaml"
GAINS_1MS = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
# The simulated time of each run, s (as tests/test_hil_paced.py runs).
DURATION_S = 4.0


def _period_of(gains_path):
    """The control period a gain file is named for (``..._2ms.yaml``), s."""
    return int(re.search(r"_(\d+)ms\.yaml$", gains_path.name).group(1)) * 1e-3


# The campaign file's largest host jitter, s (rigs/campaigns/wind_tunnel_8w_uncertainty.yaml).
JITTER_S = 2.0e-5


def _pitch_test(tmp_path, name, gains, feedback_age, *extra):
    out = tmp_path / name
    out.mkdir()
    assert cli.main(["pitch-test", "--target", "sim", "--gains", str(gains),
                     "--period", repr(_period_of(GAINS_2MS)), "--duration", repr(DURATION_S),
                     "--feedback-age", str(feedback_age), *extra,
                     "--out", str(out / "run"), "--quiet", "--no-report"]) == 0
    return json.loads((out / "run" / "summary.json").read_text())


def _drive_side_speed_gain(gains):
    """Torque per rad/s of motor-speed error of both drive-side terms, N m s/rad."""
    return gains.drive_damping_N_m_s_per_rad + gains.joint_speed_gain_N_m_s_per_rad


def test_the_2ms_set_has_less_drive_side_speed_gain_than_the_1ms_set():
    two, one = load_gains(GAINS_2MS), load_gains(GAINS_1MS)
    assert _drive_side_speed_gain(two) < _drive_side_speed_gain(one)


def test_2ms_gains_track_at_2ms_and_stay_stable_with_feedback_a_period_old(tmp_path):
    ideal = _pitch_test(tmp_path, "ideal", GAINS_2MS, 0)
    assert ideal["stop_reason"] == "completed"
    criteria = {c["id"]: c for c in ideal["criteria"]}
    assert criteria["pitch_error"]["pass"], criteria["pitch_error"]
    late = _pitch_test(tmp_path, "late", GAINS_2MS, 1, "--period-jitter", repr(JITTER_S))
    assert late["stop_reason"] == "completed", late["stop_reason"]
    assert not late["diverged"]
    motor = next(c for c in late["criteria"] if c["id"].startswith("motor"))
    assert motor["pass"], motor
