"""The controller identifies the drives' Coulomb friction on line from the observer.

The designed gains start from the rig file's level (0.01 N m); the plant's friction is
set above and below it, and after 8 s of the pitch test the estimate must have closed
most of the gap.  The identification runs only while the planned motion moves every drive
faster than ``friction_identification_speed_rad_s``, in a window after they all got there
(the start, each reversal; pausing ``friction_adaptation_hold_s`` first): between two
windows the estimate holds still, so that a slow load that is not friction cannot move it.
"""

import dataclasses

import numpy as np
import pytest

from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.runs.summary import theoretical_motor_velocity


# the ends of the campaign's range (rigs/campaigns: 0.5-2 x the rig file's 0.01 N m)
@pytest.mark.parametrize("plant_friction_N_m", [0.005, 0.02])
def test_friction_estimate_converges_to_the_plant_friction(rig, plant_friction_N_m):
    gains = load_gains("rigs/gains/designed_sampled.yaml")
    assert gains.friction_adaptation_rate_per_s > 0
    trajectory = load_trajectory("rigs/trajectories/pitch_sine.yaml")
    acceptance = load_acceptance("rigs/acceptance/paper_section6.yaml")
    plant = dataclasses.replace(rig, coulomb_N_m=plant_friction_N_m)
    result = run_simulation(plant, gains, trajectory, 8.0, acceptance, progress=None)
    assert result.stop_reason == "completed"
    estimate = result.signals["friction_estimate"]
    start_gap = abs(gains.friction_compensation_N_m - plant_friction_N_m)
    end_gap = np.abs(estimate[-1] - plant_friction_N_m)
    assert np.all(end_gap < 0.25 * start_gap), estimate[-1]
    # frozen outside the windows: the step runs only while every drive's planned speed
    # exceeds friction_identification_speed_rad_s, from `hold` to `hold + window` after
    # they all got there (a reversal or the start).  The windows come here from the
    # theoretical motor speeds of the desired motion (J at the desired pose; the
    # controller's uses J at the measured one, a pose error of at most 0.05 deg away), so
    # the edges get a margin of 20 ms for where the two cross the threshold apart;
    # outside them nothing may move.
    t = result.times
    h = t[1] - t[0]
    planned = theoretical_motor_velocity(rig, result.signals["desired_state"])
    sliding = np.all(np.abs(planned) > gains.friction_identification_speed_rad_s, axis=1)
    since = np.zeros(len(t))
    for k in range(1, len(t)):
        same = sliding[k] and np.all(np.sign(planned[k]) == np.sign(planned[k - 1]))
        since[k] = since[k - 1] + h if same else 0.0
    running = sliding & (since >= gains.friction_adaptation_hold_s) & (
        since < gains.friction_adaptation_hold_s + gains.friction_identification_window_s)
    margin = int(round(0.02 / h))
    near_running = np.convolve(running, np.ones(2 * margin + 1), mode="same") > 0
    assert running.sum() > 100 and (~near_running).sum() > 1000
    step = np.abs(np.diff(estimate[:, 0])) > 0
    np.testing.assert_array_equal(step[~near_running[1:]], False)
    # one common level for the 8 drives, always within the projection bounds
    np.testing.assert_allclose(estimate, estimate[:, :1] * np.ones((1, 8)), rtol=0, atol=1e-15)
    assert np.all(estimate >= 0) and np.all(estimate <= gains.friction_compensation_max_N_m)
