"""The controller identifies the drives' Coulomb friction on line from the observer.

The designed gains start from the rig file's level (0.01 N m); the plant's friction is
set above and below it, and after 8 s of the pitch test the estimate must have closed
most of the gap.  The identification runs only in a window after the start and after each
reversal (pausing ``friction_adaptation_hold_s`` first): between two windows the estimate
holds still, so that a slow load that is not friction cannot move it.
"""

import dataclasses

import numpy as np
import pytest

from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.config.trajectory import load_trajectory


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
    # frozen outside the windows: the last reversal before 3 pi/2 is that of drives 3 and
    # 4 (their reference speeds leave the slip band at 2.35 s, measured), so from its hold
    # plus window (3.48 s, measured) to the reversal of every drive at 3 pi/2 nothing moves
    t = result.times
    frozen_from = 2.35 + gains.friction_adaptation_hold_s + \
        gains.friction_identification_window_s + 0.05
    frozen = (t > frozen_from) & (t < 1.5 * np.pi - 0.05)
    assert frozen.sum() > 100
    np.testing.assert_array_equal(estimate[frozen], np.tile(estimate[frozen][0],
                                                           (frozen.sum(), 1)))
    # one common level for the 8 drives, always within the projection bounds
    np.testing.assert_allclose(estimate, estimate[:, :1] * np.ones((1, 8)), rtol=0, atol=1e-15)
    assert np.all(estimate >= 0) and np.all(estimate <= gains.friction_compensation_max_N_m)
