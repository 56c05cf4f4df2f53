"""The breakaway offset (wdpr_hil/model/breakaway.py): the kernel's rules, and the closed
loop of a wind-on pitch-pause program with and without it.

The kernel's figures are exact arithmetic on the inputs (products and one difference), so
they are checked to 1e-12 relative.  The closed-loop runs are judged by the acceptance
file's own criteria (paper_section6)."""

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.loading import ConfigError
from wdpr_hil.model import breakaway as ba

ROOT = Path(__file__).resolve().parents[1]
STEPS = ROOT / "tests" / "programs" / "wind_on_steps.yaml"
EXACT = 1e-12
F_C = 0.01          # Coulomb level of the compensation, N m
CREEP_FACTOR = 0.02  # h / tau_creep at 1 ms and 50 ms
CREEP_SPEED = 5e-4   # rad/s
DECAY = float(np.exp(-0.001 / 0.35))


def _step(state, planned, measured, compensation, torque=None):
    torque = np.zeros(8) if torque is None else np.asarray(torque, float)
    return ba.breakaway_offset_update(state, np.asarray(planned, float),
                                      np.asarray(measured, float), torque,
                                      np.asarray(compensation, float), F_C, CREEP_FACTOR,
                                      CREEP_SPEED, DECAY)


def _hold(state, measured, compensation, periods=300, torques=None):
    """``periods`` periods at rest; ``torques(k)``: the command of period k (0: none)."""
    for k in range(periods):
        offset, state = _step(state, np.zeros(8), measured, compensation,
                              None if torques is None else torques(k))
        assert not offset.any(), "no offset while the plan holds the drives"
    return state


def test_a_start_gets_the_edge_the_holds_creep_left_each_drive_at():
    creeps = np.array([2e-3, -2e-3, 1e-4, 0.0, 3e-3, -3e-3, 0.0, 0.0])
    c_hold = np.array([3e-3, -1e-3, 2e-3, 0.0, -4e-3, 5e-3, 1e-3, 0.0])
    state = _hold(ba.initial_state(), creeps, c_hold)
    # the low-pass has settled on each creep: beyond the creep speed on drives 0, 1, 4, 5
    direction = np.array([1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0])
    assert_allclose(state[ba.BREAKAWAY_DIRECTION:ba.BREAKAWAY_DIRECTION + 8], direction)
    planned = np.full(8, -0.01)
    offset, state = _step(state, planned, np.zeros(8), np.full(8, -F_C))
    expected = (c_hold - F_C * direction) * DECAY
    assert_allclose(offset, expected, rtol=EXACT, atol=0)
    # drive 0 crept against the move (+ against -): 2 f_c more push the move's way, less
    # what the compensation already gave at the hold; drive 1 crept with it: the
    # compensation's surplus is taken back
    assert offset[0] < -0.5 * F_C and offset[1] > 0.5 * F_C
    for k in range(1, 50):
        offset, state = _step(state, planned, np.full(8, -0.01), np.full(8, -F_C))
        assert_allclose(offset, expected * DECAY ** k, rtol=1e-9, atol=0)


def test_the_offset_ends_at_rest_and_each_hold_reads_its_own_creep():
    state = _hold(ba.initial_state(), np.full(8, 2e-3), np.zeros(8))
    offset, state = _step(state, np.full(8, -0.01), np.zeros(8), np.zeros(8))
    assert_allclose(offset, np.full(8, -F_C * DECAY), rtol=EXACT)
    # the next hold: no creep at all and a steady command, so the next start keeps what
    # the feedback gave
    c_hold = np.linspace(-2e-3, 2e-3, 8)
    state = _hold(state, np.zeros(8), c_hold)
    offset, state = _step(state, np.full(8, 0.01), np.zeros(8), np.zeros(8))
    assert_allclose(offset, c_hold * DECAY, rtol=EXACT, atol=0)


def test_a_stuck_drive_that_did_not_creep_takes_the_commands_drift_since_the_stop():
    """Without a creep the drive is stuck and its friction took every change of the
    command since the first period at rest (clipped to the band)."""
    stop = np.linspace(0.05, 0.09, 8)                      # N m, the command at the stop
    drift = np.array([5e-3, -5e-3, 2e-3, 0.0, 3e-2, -3e-2, 1e-3, -1e-3])
    periods = 500
    # the moving run before the hold, then the hold with the command drifting linearly
    state = ba.initial_state()
    _, state = _step(state, np.full(8, -0.01), np.full(8, -0.01), np.full(8, -F_C))
    state = _hold(state, np.zeros(8), np.zeros(8), periods,
                  lambda k: stop + drift * k / (periods - 1))
    offset, state = _step(state, np.full(8, -0.01), np.zeros(8), np.full(8, -F_C))
    held = np.clip(drift, -F_C, F_C)
    assert_allclose(offset, -held * DECAY, rtol=1e-9, atol=1e-15)

def test_a_motion_that_never_rests_gets_no_offset():
    state = ba.initial_state()
    t = np.arange(2000) * 1e-3
    for tk in t:
        planned = np.full(8, 0.5 * np.cos(2 * np.pi * 0.5 * tk) + 0.6)
        offset, state = _step(state, planned, planned, np.full(8, F_C))
        assert not offset.any()


def test_the_gain_file_needs_the_creep_fields_with_an_offset(tmp_path):
    text = (ROOT / "rigs" / "gains" / "designed_sampled.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("breakaway_creep_speed_rad_s: 0.000479",
                                "breakaway_creep_speed_rad_s: 0.0 #"))
    with pytest.raises(ConfigError, match="breakaway_creep_speed_rad_s"):
        load_gains(bad)


@pytest.fixture(scope="module")
def steps_runs(tmp_path_factory):
    """The wind-on steps program simulated (``wdpr-hil simulate``) with designed_sampled,
    with and without the breakaway offset: {True: summary, False: summary}."""
    from wdpr_hil.cli.app import main

    shipped = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
    off = tmp_path_factory.mktemp("gains") / "designed_sampled_no_breakaway.yaml"
    off.write_text(shipped.read_text().replace("breakaway_offset_time_constant_s: 0.35",
                                               "breakaway_offset_time_constant_s: 0.0"))
    assert load_gains(off).breakaway_offset_time_constant_s == 0.0
    runs = {}
    for with_offset, gains in ((True, shipped), (False, off)):
        out = tmp_path_factory.mktemp(f"steps_{with_offset}")
        main(["simulate", "--trajectory", str(STEPS), "--gains", str(gains), "--out", str(out),
              "--no-report", "--quiet"])
        runs[with_offset] = json.loads((out / "summary.json").read_text())
    return runs


def test_the_wind_on_steps_pass_every_criterion_with_the_offset(steps_runs):
    summary = steps_runs[True]
    failed = [c["name"] for c in summary["criteria"] if not c["pass"]]
    assert not failed, failed
    assert summary["holds"], "the program's holds are judged"


def test_without_the_offset_the_starts_from_rest_miss_the_speed_bound(steps_runs):
    """The mechanism the offset answers: a drive that crept through a hold breaks away
    late (or jumps) at the next step; measured 0.14-0.19 rad/s of motor #1 error against
    the 0.1 bound (the with-offset run's error is less than half of it)."""
    bound = steps_runs[True]["acceptance"]["motor1_velocity_error_max_rad_s"]
    without = steps_runs[False]["motor1_velocity_error_max_rad_s"]
    with_offset = steps_runs[True]["motor1_velocity_error_max_rad_s"]
    assert without > bound
    assert with_offset < 0.75 * without
