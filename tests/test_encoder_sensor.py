"""The simulation measures what the rig measures: the ``encoders`` pose sensor.

- for identical counts, speeds and commanded tensions, the simulation's
  EncoderPoseSensor and the HIL CanBridge give identical estimates, period by period
  (one estimator, one speed extrapolation);
- in a short closed-loop pitch test measured by the encoders, the estimate's error is
  what the stretch model's tension error and the encoder quantisation predict: to
  first order ``A^+ dL`` with ``dL = (T_commanded - T_elastic) (L_rest + l_drum) / EA``
  per wire; with the true elastic tensions only the quantisation is left.
"""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator

from conftest import ROOT
from drake_systems.can_bridge import CanBridge
from drake_systems.encoder_pose_sensor import EncoderPoseSensor
from drake_systems.simulation_diagram import home_tensions
from test_can_bridge import ScriptedLink, _feedback
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.model.pose_estimation import EncoderPoseEstimator, length_jacobian
from wdpr_hil.runs.simulation import run_simulation

PERIODS = 12
RUN_S = 1.5          # the closed-loop run, s (the pitch test's first 1.5 s)
START_S = 0.2        # its start transient (commanded and true tensions 11 N apart)


def test_sim_sensor_gives_the_can_bridges_estimates(rig):
    """Same counts, speeds and tensions in, bit-identical estimates out: both call
    EncoderPoseEstimator.estimate with the same arrays (the same code path), warm-started
    from their own last estimates."""
    h = rig.period_s
    T0 = np.full(8, 10.0)
    estimator = EncoderPoseEstimator.for_rig(rig, T0)
    first = dataclasses.replace(_feedback(rig, estimator, 0.0, 0),
                                velocity_rad_s=np.zeros(8))   # at rest, as the sim starts
    assert np.all(first.position_counts == 0)
    replies = [_feedback(rig, estimator, k * h, k) for k in range(1, PERIODS + 1)]
    tensions = [T0 + np.linspace(-4.0, 6.0, 8) * np.sin(0.7 * k) for k in range(PERIODS)]

    bridge = CanBridge(rig, ScriptedLink(replies), estimator, first, rig.home_pose, True)
    bridge_context = bridge.CreateDefaultContext()
    bridge.motor_torque_command_input.FixValue(bridge_context, np.zeros(8))
    sensor = EncoderPoseSensor(rig, estimator, rig.home_pose)
    sensor_context = sensor.CreateDefaultContext()
    bridge_sim, sensor_sim = Simulator(bridge, bridge_context), Simulator(sensor, sensor_context)
    assert_array_equal(sensor.measured_state_output.Eval(sensor_context),
                       bridge.measured_state_output.Eval(bridge_context))
    for k, (fb, T) in enumerate(zip(replies, tensions)):
        bridge.commanded_tension_input.FixValue(bridge_context, T)
        sensor.commanded_tension_input.FixValue(sensor_context, T)
        sensor.motor_angle_input.FixValue(
            sensor_context, fb.position_counts * (2.0 * np.pi / rig.encoder_counts_per_rev))
        sensor.motor_velocity_input.FixValue(sensor_context, fb.velocity_rad_s)
        for simulator in (bridge_sim, sensor_sim):
            simulator.AdvanceTo((k + 0.75) * h)    # past both updates at (k + 0.5) h
        assert_array_equal(sensor.measured_state_output.Eval(sensor_context),
                           bridge.measured_state_output.Eval(bridge_context))
    # the motion moved the estimate (0.5 rad/s of pitch for 12 periods)
    assert abs(sensor.measured_state_output.Eval(sensor_context)[4]) > 5e-3


def test_sim_sensor_delays_by_whole_periods(rig):
    """latency_periods = 2: the output is the estimate of two periods before, the
    estimate at rest until then."""
    h = rig.period_s
    estimator = EncoderPoseEstimator.for_rig(rig, np.full(8, 10.0))
    replies = [_feedback(rig, estimator, k * h, k) for k in range(1, 6)]
    outputs = {}
    for latency in (0, 2):
        sensor = EncoderPoseSensor(rig, estimator, rig.home_pose, latency)
        context = sensor.CreateDefaultContext()
        sensor.commanded_tension_input.FixValue(context, np.full(8, 10.0))
        simulator = Simulator(sensor, context)
        out = [sensor.measured_state_output.Eval(context).copy()]
        for k, fb in enumerate(replies):
            sensor.motor_angle_input.FixValue(
                context, fb.position_counts * (2.0 * np.pi / rig.encoder_counts_per_rev))
            sensor.motor_velocity_input.FixValue(context, fb.velocity_rad_s)
            simulator.AdvanceTo((k + 0.75) * h)
            out.append(sensor.measured_state_output.Eval(context).copy())
        outputs[latency] = np.array(out)
    assert_array_equal(outputs[2][2:], outputs[0][:-2])
    assert_array_equal(outputs[2][:3], np.tile(outputs[0][0], (3, 1)))


@pytest.fixture(scope="module")
def encoder_run(rig):
    """RUN_S s of the pitch test with the shipped rig (sensor mode encoders)."""
    assert rig.sensor.mode == "encoders"
    gains = load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml")
    acceptance = load_acceptance(ROOT / "rigs" / "acceptance" / "paper_section6.yaml")
    trajectory = load_trajectory(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml")
    result = run_simulation(rig, gains, trajectory, RUN_S, acceptance, progress=None)
    assert result.stop_reason == "completed"
    return rig, gains, acceptance, result


def _elastic_tensions(rig, estimator, signals):
    """The wires' elastic tensions (n, 8) N from the logged true rotor angles and wire
    lengths: the plant's static law (the logged tensions add the wire damping)."""
    L_rest = estimator.L_rest0 - rig.mu * signals["motor_angle_true"]
    return (rig.wire_EA_N * (signals["wire_lengths"] - L_rest)
            / (L_rest + rig.wire_extra_length_m)), L_rest


def test_encoder_estimate_errs_by_the_stretch_model_and_the_quantisation(encoder_run):
    rig, gains, _, result = encoder_run
    s = result.signals
    estimator = EncoderPoseEstimator.for_rig(rig, home_tensions(rig, gains))
    T_elastic, L_rest = _elastic_tensions(rig, estimator, s)
    counts = np.rint(s["motor_angle"] * rig.encoder_counts_per_rev / (2.0 * np.pi))
    X, measured = s["pose"], s["measured_state"][:, :6]
    # one encoder count is rig.mu * 2 pi / 2^20 = 4.7e-8 m of wire: rounding errs by
    # half of it per wire, sqrt(8) of that at most in norm
    quantisation_m = np.sqrt(8) * 0.5 * rig.mu * 2.0 * np.pi / rig.encoder_counts_per_rev
    for k in range(1, len(result.times), 7):
        A_pinv = np.linalg.pinv(length_jacobian(X[k], rig.p_PA, rig.p_WB))
        gain = np.linalg.norm(A_pinv, 2)     # m (or rad) of pose per m of wire, ~10
        # the tensions the sensor used are the commanded ones logged at the same sample
        dL = ((s["commanded_tension"][k] - T_elastic[k]) * (L_rest[k] + rig.wire_extra_length_m)
              / rig.wire_EA_N)
        # (1) with the true elastic tensions, only the quantisation is left
        X_true_T = estimator.estimate(counts[k], s["motor_velocity"][k], X[k], T_elastic[k])[0]
        assert np.linalg.norm(X_true_T - X[k]) <= gain * quantisation_m
        # (2) the run's estimate: A^+ dL to first order; what is left is the
        # quantisation and the second-order term (|dL| up to 2.6e-4 m at the start:
        # second order ~ gain^2 |d2L/dX2| |dL|^2 < 1e-7)
        assert_allclose(measured[k] - X[k], A_pinv @ dL, rtol=0,
                        atol=gain * quantisation_m + 1e-7)
        # (3) hence the bound, sample by sample
        assert np.linalg.norm(measured[k] - X[k]) <= gain * (np.linalg.norm(dL)
                                                            + quantisation_m) + 1e-7


def test_closed_loop_on_the_encoders_tracks(encoder_run):
    rig, _, acceptance, result = encoder_run
    s, t = result.signals, result.times
    after = t >= START_S
    # the estimate after the start: measured 2.6e-5 m and 7.3e-5 rad (0.004 deg) at
    # most, the stretch of commanded-minus-true tensions (previous test)
    error = np.abs(s["measured_state"][after, :6] - s["pose"][after])
    assert error[:, :3].max() < 5e-5 and error[:, 3:].max() < np.radians(0.01)
    # the pitch tracks within the acceptance bound after the settle time
    settled = t >= acceptance.settle_s
    pitch_error = np.degrees(np.abs(s["pose"][settled, 4] - s["desired_state"][settled, 4]))
    assert pitch_error.max() < acceptance.pitch_error_max_deg
    # the pose rate from the drives' speeds ignores the wires' stretch rate: measured
    # 1.3e-3 rad/s of pitch rate at most after the start, 0.25 % of the 0.52 rad/s
    # amplitude; 2e-3 leaves room for the trajectory's other phases
    rate_error = np.abs(s["measured_state"][after, 6:] - s["pose_rate"][after])
    assert rate_error.max() < 2e-3
