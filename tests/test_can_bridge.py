"""CanBridge on a scripted link: what it outputs for fresh and for missing feedback.

The link replays the feedback of a constant pitch rate (0.5 rad/s about the home
pose), with one period's feedback missing.  The bridge must carry the pose and the
motor angles forward at their last rates over that period: holding them would leave
the estimate one period of motion (0.5 mrad at the rig's 1 ms) behind the rig.  On
the fresh period after the gap, the drives' speeds must be extrapolated over the two
rig periods that separate them from the last ones used.
"""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator

from drake_systems.can_bridge import CanBridge
from wdpr_hil.can.host_link import LINK_STATUS_FIELDS
from drake_systems.cable_plant import wire_stretch_for_tension
from wdpr_hil.model import kinematics as K
from wdpr_hil.can.protocol import NUM_AXES, FaultReason, RigFeedback, RigState
from wdpr_hil.can.host_link import LinkStatistics
from wdpr_hil.model.pose_estimation import EncoderPoseEstimator

PITCH_RATE_RAD_S = 0.5
HOME_TENSION_N = 10.0   # the estimator's reference tensions (no stretch compensation)
# encoder quantisation (2^20 counts/rev) leaves up to 3.7e-7 rad of pose error
# (tests/test_pose_estimation.py)
POSE_ATOL = 2e-6
# the estimator ignores the wires' stretch rate: the drums reel (1 - T / EA) of the
# geometric length rate, so its pose rate is that much slow, relatively (2.5e-4 here)
RATE_RTOL_PER_STRAIN = 1.5


class ScriptedLink:
    """Stands in for HostLink: one scripted reply a period (None: no fresh feedback)."""

    def __init__(self, replies):
        self.stats = LinkStatistics()
        self._replies = list(replies)
        self.disabled = False

    def step(self, t, torque):
        self.stats.periods += 1
        return self._replies.pop(0)

    def disable(self):
        self.disabled = True


def _pose_at(rig, t):
    X = np.array(rig.home_pose, dtype=float)
    X[4] += PITCH_RATE_RAD_S * t
    return X


def _motor_angles(rig, estimator, t):
    """(8,) motor angles, rad, of the constant pitch-rate motion at run time t (s)."""
    L = K.cable_lengths(rig, _pose_at(rig, t))
    L_rest = L - wire_stretch_for_tension(rig, L, estimator.reference_tensions)
    return (estimator.L_rest0 - L_rest) / estimator.mu


def _feedback(rig, estimator, t, counter):
    """The rig's feedback at run time t (s) of the constant pitch-rate motion: encoder
    counts, and speeds as the drives give them (the mean over the last period)."""
    h = rig.period_s
    theta = _motor_angles(rig, estimator, t)
    counts = np.round(theta * estimator.counts_per_rev / (2.0 * np.pi)).astype(np.int64)
    velocity = (theta - _motor_angles(rig, estimator, t - h)) / h
    zeros = np.zeros(NUM_AXES)
    return RigFeedback(counter=counter, position_counts=counts, velocity_rad_s=velocity,
                       applied_torque_N_m=zeros + counter, drive_status=zeros.astype(int),
                       state=RigState.ENABLED, fault=FaultReason.NONE, fault_axis=0,
                       commands_lost=0, checksum_errors=0, counter_errors=0, bad_frames=0)


def _estimator(rig):
    return EncoderPoseEstimator.for_rig(rig, np.full(8, HOME_TENSION_N))


def _fresh_missing_fresh(rig, estimator, speed_change=1.0):
    """Feedback of periods 1 and 3 (period 2's missing); period 3's drive speeds are
    ``speed_change`` times the motion's."""
    h = rig.period_s
    last = _feedback(rig, estimator, 3 * h, 3)
    last = dataclasses.replace(last, velocity_rad_s=speed_change * last.velocity_rad_s)
    return [_feedback(rig, estimator, h, 1), None, last]


def run_bridge(rig, estimator, replies):
    """The bridge's outputs after each period of ``replies``."""
    h = rig.period_s
    first = _feedback(rig, estimator, 0.0, 0)
    link = ScriptedLink(replies)
    bridge = CanBridge(rig, link, estimator, first, rig.home_pose, compensate_stretch=False)
    context = bridge.CreateDefaultContext()
    bridge.motor_torque_command_input.FixValue(context, np.zeros(NUM_AXES))
    bridge.commanded_tension_input.FixValue(context, np.full(8, HOME_TENSION_N))
    simulator = Simulator(bridge, context)
    outputs = []
    for k in range(len(replies)):
        simulator.AdvanceTo((k + 0.75) * h)  # past the bridge's update at (k + 0.5) h
        outputs.append({name: port.Eval(context).copy() for name, port in [
            ("state", bridge.measured_state_output),
            ("angle", bridge.motor_angle_output),
            ("velocity", bridge.motor_velocity_output),
            ("torque", bridge.applied_torque_output),
            ("status", bridge.link_status_output)]})
    return outputs


@pytest.fixture
def bridge_run(rig):
    """Run the bridge over fresh, missing, fresh feedback; outputs after each period."""
    replies = _fresh_missing_fresh(rig, _estimator(rig))
    return rig, replies, run_bridge(rig, _estimator(rig), replies)


def test_fresh_feedback_gives_the_rigs_pose_and_rate(bridge_run):
    rig, replies, outputs = bridge_run
    h = rig.period_s
    for k in (0, 2):
        assert_allclose(outputs[k]["state"][:6], _pose_at(rig, (k + 1) * h), atol=POSE_ATOL)
        assert_allclose(outputs[k]["state"][10], PITCH_RATE_RAD_S,
                        rtol=RATE_RTOL_PER_STRAIN * HOME_TENSION_N / rig.wire_EA_N)
        assert_allclose(outputs[k]["velocity"], replies[k].velocity_rad_s, rtol=0, atol=0)
        assert outputs[k]["status"][LINK_STATUS_FIELDS.index("fresh")] == 1.0


def test_missing_feedback_carries_the_pose_and_angles_forward(bridge_run):
    rig, replies, outputs = bridge_run
    h = rig.period_s
    before, missing = outputs[0], outputs[1]
    # exactly one period at the last rates ...
    assert_allclose(missing["state"][:6], before["state"][:6] + h * before["state"][6:],
                    rtol=0, atol=1e-15)
    assert_allclose(missing["angle"], before["angle"] + h * before["velocity"],
                    rtol=0, atol=1e-15)
    # ... which is where the rig is (a held pose would be PITCH_RATE * h = 5e-4 rad behind)
    assert_allclose(missing["state"][:6], _pose_at(rig, 2 * h), atol=POSE_ATOL)
    assert PITCH_RATE_RAD_S * h > 100 * POSE_ATOL
    # rates and torques are held, and the status says the period had no fresh feedback
    for name in ("velocity", "torque"):
        assert_allclose(missing[name], before[name], rtol=0, atol=0)
    assert_allclose(missing["state"][6:], before["state"][6:], rtol=0, atol=0)
    assert missing["status"][LINK_STATUS_FIELDS.index("fresh")] == 0.0
    assert missing["status"][LINK_STATUS_FIELDS.index("feedback_counter")] == 1


def test_speeds_after_a_gap_are_extrapolated_over_the_counters_spacing(rig):
    """The drives' speeds are period means, half a period before the sample; the bridge
    extrapolates them from the last used ones, here two rig periods older (the counters
    1 and 3): v3 + (0.5 / 2) (v3 - v1), not v3 + 0.5 (v3 - v1)."""
    estimator = _estimator(rig)
    replies = _fresh_missing_fresh(rig, estimator, speed_change=1.2)
    outputs = run_bridge(rig, estimator, replies)
    v1, v3 = replies[0].velocity_rad_s, replies[2].velocity_rad_s
    X_before = outputs[1]["state"][:6]      # the warm start: the predicted pose

    def pose_rate(speeds):
        return estimator.estimate(replies[2].position_counts, speeds, X_before)[1]
    assert_allclose(outputs[2]["state"][6:], pose_rate(v3 + 0.25 * (v3 - v1)),
                    rtol=0, atol=1e-15)
    one_period = pose_rate(v3 + 0.5 * (v3 - v1))
    assert abs(one_period[4] - outputs[2]["state"][10]) > 0.01 * PITCH_RATE_RAD_S
