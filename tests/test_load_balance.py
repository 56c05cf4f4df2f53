"""The observer read as a balance (wdpr_hil.model.load_balance): a constant external
wrench on the model, held at home, is recovered by the mean reading within the bound the
observer's design gives (B3, friction-free mechanism) and within that plus the drives'
static friction (B2) on the shipped mechanism."""

import dataclasses

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.model.kinematics import wire_jacobian, wire_jacobian_kernel
from wdpr_hil.model.load_balance import (balance_reading, balance_reading_of_samples,
                                         external_wrench_from_observer,
                                         observer_settling_time, static_friction_bound,
                                         window_mean_bound)
from wdpr_hil.model.nominal_model import platform_coriolis
from wdpr_hil.runs.simulation import run_simulation

from conftest import ROOT

# A wind-on-like load, [f; m about P] in W (N, N m): drag along -x (the air moves along
# -x_W), lift up (-z: W's z axis points down), a nose-up pitching moment; all well inside
# what the wires carry at home (the pre-flight LP's margin stays above 4 N).
WRENCH_W = np.array([-0.5, 0.1, -2.0, 0.01, 0.03, -0.005])
HOLD_S = 3.5
# The window the balance averages over, s: the last second of the hold.
WINDOW = (2.5, 3.5)


def test_reading_inverts_the_model_disturbance(rig, rng):
    """D = mu (w_e - N) (what eq. 16' lumps into D of an external wrench, at any motion)
    reads back as w_e: (B1) against an independent evaluation of N."""
    n = 20
    X = np.tile(rig.home_pose, (n, 1)) + rng.normal(0, [0.02] * 3 + [0.2] * 3, (n, 6))
    Xd = rng.normal(0, 0.5, (n, 6))
    w = rng.normal(0, 2.0, (n, 6))
    N = np.array([platform_coriolis(rig.inertia_P_kg_m2, X[k], Xd[k]) for k in range(n)])
    D_hat = rig.mu * (w - N)
    # relative to |w| ~ 2: the division and the sum round to ~1e-15
    assert_allclose(external_wrench_from_observer(D_hat, X, Xd, rig.mu, rig.inertia_P_kg_m2),
                    w, rtol=0, atol=1e-12)


def test_static_friction_bound_is_the_column_sum_of_J(rig):
    J = wire_jacobian(rig, rig.home_pose)
    bound = static_friction_bound(J, 0.01, rig.mu)
    worst = np.sign(J) * 0.01            # each drive's friction at the sign that adds up
    for k in range(6):
        assert bound[k] == pytest.approx(abs(J[:, k] @ worst[:, k]) / rig.mu, rel=1e-12)


def _hold_at_home(tmp_path, rig):
    path = tmp_path / "hold_home.yaml"
    path.write_text(yaml.safe_dump({
        "name": "hold_home", "offset": [float(v) for v in rig.home_pose],
        "amplitude": [0.0] * 6, "omega_rad_s": [1.0] * 6, "phase_rad": [0.0] * 6,
        "ramp_s": 0.0, "duration_s": HOLD_S}))
    return load_trajectory(path)


@pytest.fixture(scope="module")
def gains():
    return load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml")


def _mean_reading(rig, gains, trajectory, plant_rig):
    """Simulate the hold with WRENCH_W on ``plant_rig``; the window's mean reading and the
    bound (B3) computed from the run's own signals at the window's ends."""
    acceptance = load_acceptance(ROOT / "rigs" / "acceptance" / "paper_section6.yaml")
    result = run_simulation(rig, gains, trajectory, HOLD_S, acceptance,
                            external_wrench=WRENCH_W, plant_rig=plant_rig, progress=None)
    assert result.stop_reason == "completed", result.stop_reason
    s, t = result.signals, result.times
    window = (t >= WINDOW[0] - 1e-9) & (t < WINDOW[1] - 1e-9)
    i0, i1 = np.flatnonzero(window)[[0, -1]]
    ms = s["measured_state"][window]
    J = np.array([wire_jacobian_kernel(rig.p_PA, rig.p_WB, np.ascontiguousarray(x))
                  for x in ms[:, :6]])
    reading = balance_reading(s["disturbance_estimate"][window], ms[:, :6], ms[:, 6:],
                              s["torque_command"][window], s["model_torque"][window], J,
                              rig.mu, rig.inertia_P_kg_m2)
    # the run's own reading (the log's /aero/estimated) is the same computation
    assert_allclose(balance_reading_of_samples(
        rig, s["disturbance_estimate"][window], ms, s["torque_command"][window],
        s["model_torque"][window]), reading, rtol=0, atol=1e-12)
    D, y = s["disturbance_estimate"], s["measured_state"]
    speeds = np.abs(s["motor_velocity_true"][[i0, i1]])
    bound = window_mean_bound(
        rig, gains.P, rig.home_pose, D[i1] - D[i0], y[i1, 6:] - y[i0, 6:], speeds,
        s["motor_angle_true"][i1] - s["motor_angle_true"][i0],
        s["applied_torque"][i1] - s["applied_torque"][i0], t[i1] - t[i0])
    return reading.mean(axis=0), bound


def test_the_window_starts_after_the_observer_settled(rig, gains):
    """The observer's slowest mode has shrunk a millionfold before the window opens, so
    the start transient is not part of the bound."""
    assert observer_settling_time(rig, gains.P, rig.home_pose, 1e-6) < WINDOW[0]


def test_a_constant_wrench_is_recovered_without_friction(rig, gains, tmp_path):
    """Friction-free drives: the mean reading is the applied wrench within (B3) of the
    run itself (a few hundredths of a newton against 2 N; a wrong sign or a missed term,
    e.g. the torque the compensation adds, is off by 0.4-4 N)."""
    plant = dataclasses.replace(rig, coulomb_N_m=0.0)
    mean, bound = _mean_reading(rig, gains, _hold_at_home(tmp_path, rig), plant)
    assert np.all(np.abs(mean - WRENCH_W) <= bound), (mean - WRENCH_W, bound)
    assert np.all(bound[:3] < 0.1) and np.all(bound[3:] < 0.01), bound


def test_a_constant_wrench_is_recovered_within_the_static_friction(rig, gains, tmp_path):
    """The shipped drives' Coulomb friction (0.01 N m) sticks the rotors at the hold: the
    reading is off by what they hold, within (B2) + (B3)."""
    mean, bound = _mean_reading(rig, gains, _hold_at_home(tmp_path, rig), rig)
    friction = static_friction_bound(wire_jacobian(rig, rig.home_pose), rig.coulomb_N_m,
                                     rig.mu)
    assert np.all(np.abs(mean - WRENCH_W) <= bound + friction), (mean - WRENCH_W, friction)
