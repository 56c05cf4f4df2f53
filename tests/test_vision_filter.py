"""The vision mode's tracking filter: what it does to the noise and to a motion.

The vision sensor's rate is the difference of noisy poses (rate noise sqrt(2) sigma /
h, 14 mm/s at 10 um and 1 ms); the alpha-beta filter between it and the controller
must bring the noise to Kalata's steady-state figures
(:mod:`wdpr_hil.model.tracking_filter`) and lag a constant acceleration by the
formula's amounts, in the Drake Diagram the simulation builds.
"""

import dataclasses

import numpy as np
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_systems.pose_sensor import add_pose_sensor
from drake_systems.vision_filter import vision_tracking_filter
from wdpr_hil.model import tracking_filter as tf

SIGMA_M, SIGMA_RAD = 1e-5, 2e-5     # the campaign's largest vision noise
PERIODS = 20000
SKIP = 200                          # the filter's start (poles at 0.74: settled in ~30)


def test_filter_brings_the_vision_noise_to_the_formula(rig):
    h = rig.period_s
    bandwidth = rig.sensor.vision_filter_bandwidth_rad_s
    config = dataclasses.replace(rig.sensor, mode="vision", position_noise_m=SIGMA_M,
                                 attitude_noise_rad=SIGMA_RAD, seed=4)
    builder = DiagramBuilder()
    ports = add_pose_sensor(builder, config, h, rig.home_pose)
    for port, value in ((ports.pose_input, rig.home_pose), (ports.pose_rate_input, np.zeros(6))):
        builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(), port)
    raw_system = builder.GetMutableSystems()[0]        # the PoseSensor, before its filter
    raw_log = LogVectorOutput(raw_system.measured_state_output, builder, h)
    filtered_log = LogVectorOutput(ports.measured_state_output, builder, h)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo((PERIODS - 1) * h)
    context = simulator.get_context()
    raw = raw_log.FindLog(context).data().T[SKIP:]
    filtered = filtered_log.FindLog(context).data().T[SKIP:]
    sigma = np.array([SIGMA_M] * 3 + [SIGMA_RAD] * 3)
    alpha, beta = tf.alpha_beta_gains(bandwidth, h)

    def std(x):   # per coordinate about the true value (home at rest)
        return np.sqrt(np.mean(x ** 2, axis=0))
    # Sample std of ~2e4 correlated samples: the filtered ones decorrelate in ~10
    # periods, so about 2000 independent ones per coordinate, a relative standard
    # error of 1.6 %; 8 % is 5 of them.  The raw difference is 1-step correlated.
    assert_allclose(std(raw[:, 6:]) / sigma, tf.difference_rate_noise_ratio(h), rtol=0.08)
    assert_allclose(std(filtered[:, :6] - rig.home_pose) / sigma,
                    tf.pose_noise_ratio(alpha, beta), rtol=0.08)
    assert_allclose(std(filtered[:, 6:]) / sigma, tf.rate_noise_ratio(alpha, beta, h),
                    rtol=0.08)
    # the documented figure: 10 um at 1 ms is ~14 mm/s raw, and the filter removes most
    assert_allclose(tf.difference_rate_noise_ratio(h) * SIGMA_M, 0.01414, rtol=1e-3)
    assert tf.rate_noise_ratio(alpha, beta, h) < 0.1 * tf.difference_rate_noise_ratio(h)


def test_filter_tracks_a_rate_and_lags_an_acceleration_by_the_formula(rig):
    """Feed the Drake LinearSystem a pitch ramp and a pitch parabola (no noise)."""
    h = rig.period_s
    bandwidth = rig.sensor.vision_filter_bandwidth_rad_s
    alpha, beta = tf.alpha_beta_gains(bandwidth, h)
    system = vision_tracking_filter(bandwidth, h, rig.home_pose)
    # it starts at home at rest
    assert_allclose(system.CreateDefaultContext().get_discrete_state_vector().CopyToVector(),
                    np.concatenate([rig.home_pose, np.zeros(6)]), rtol=0, atol=0)
    rate, acceleration = 0.3, 0.52      # rad/s, rad/s^2 (the pitch test's peak)
    out = {}
    for name, pitch in (("ramp", lambda t: rate * t),
                        ("parabola", lambda t: 0.5 * acceleration * t * t)):
        simulator = Simulator(system)
        context = simulator.get_mutable_context()
        for k in range(1000):
            t = k * h
            u = np.concatenate([rig.home_pose, np.zeros(6)])
            u[4] += pitch(t)
            system.get_input_port().FixValue(context, u)
            y = system.get_output_port().Eval(context)     # x_k (before t_k's update), u_k
            # past the update at t_k (with u_k), clear of the event times' rounding
            simulator.AdvanceTo((k + 0.5) * h)
        out[name] = (y[4] - rig.home_pose[4] - pitch(t), y[10])
    # after 1000 periods (poles ^1000 ~ 1e-130) only the steady state is left; the
    # filter's arithmetic on poses of ~0.3 rad rounds at ~1e-16 a step
    assert_allclose(out["ramp"], [0.0, rate], rtol=0, atol=1e-12)
    lag_pose, rate_out = out["parabola"]
    assert_allclose(-lag_pose, acceleration * tf.acceleration_lag(alpha, beta, h),
                    rtol=1e-9)
    assert_allclose(acceleration * 999 * h - rate_out,
                    acceleration * tf.rate_acceleration_lag(alpha, beta, h), rtol=1e-9)
