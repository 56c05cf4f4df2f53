"""Host jitter where it acts: the drives' commands arrive late; the drives' clock is uniform.

- ``PeriodJitter.command_delay`` is reproducible from (seed, k), in [0, h/2], zero at
  the start;
- the torque loop's mean and end state with a late command are the exact solution of
  the first-order loop (checked against an ODE solver), and the plain loop's when the
  command is on time;
- MotorDrives applies that mean, the previous command holding for j_k;
- in a closed-loop run with 20 us of jitter the drives' reported (encoder) speed is the
  mean speed over the drives' own period within one count, and the true speed within
  a few counts' worth (the rest is half a period of acceleration).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from scipy.integrate import solve_ivp

from conftest import ROOT
from drake_systems.motor_drives import MotorDrives
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.model import drive_electronics as de
from wdpr_hil.model.period_jitter import PeriodJitter
from wdpr_hil.runs.simulation import run_simulation


def test_command_delays_are_reproducible_late_only_and_start_on_time():
    period = 1e-3
    jitter = PeriodJitter(std_s=2e-3, seed=7)     # far above the period: clipping shows
    delays = np.array([jitter.command_delay(k, period) for k in range(1, 400)])
    assert np.all(delays >= 0) and np.all(delays <= period / 2)
    assert np.any(delays == period / 2)
    assert_allclose(delays, [jitter.command_delay(k, period) for k in range(1, 400)], rtol=0)
    assert jitter.command_delay(0, period) == 0.0
    assert PeriodJitter().command_delay(5, period) == 0.0 and not PeriodJitter().active
    other = PeriodJitter(std_s=2e-3, seed=8)
    assert np.any(delays != [other.command_delay(k, period) for k in range(1, 400)])
    with pytest.raises(ValueError):
        PeriodJitter(std_s=-1.0)
    # unclipped, the delay is half-normal: its RMS is std_s (2000 draws: the RMS's
    # relative standard error is about 1.1 %, so 5 % is more than 4 sigma)
    small = PeriodJitter(std_s=2e-5, seed=3)
    rms = np.sqrt(np.mean([small.command_delay(k, period) ** 2 for k in range(1, 2001)]))
    assert_allclose(rms, 2e-5, rtol=0.05)


def _loop_by_ode(previous, command, start, delay, period, tau):
    """(mean, end) of dx/dt = (u(t) - x) / tau, u = previous on [0, delay), command
    after, integrated numerically with the integral of x as a second state."""
    def rhs(u):
        return lambda t, y: [(u - y[0]) / tau, y[0]]
    y = [start, 0.0]
    for u, span in ((previous, (0.0, delay)), (command, (delay, period))):
        if span[1] > span[0]:
            y = solve_ivp(rhs(u), span, y, method="DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
    return y[1] / period, y[0]


def test_late_command_torque_loop_is_exact(rig):
    h, tau, peak = rig.period_s, rig.torque_tau_s, rig.peak_torque_N_m
    previous = np.array([0.1, -0.2, 0.3, 5.0, -5.0, 0.0, 0.05, 1.0])  # two saturate
    command = np.array([0.3, 0.1, -0.2, 0.2, 4.0, 0.0, 0.05, -1.0])
    start = np.linspace(-0.4, 0.4, 8)
    for delay in (0.0, 1.7e-5, 1.6e-4, 0.5 * h):
        mean, end = de.delayed_command_response(previous, command, start, peak, delay, h, tau)
        for i in range(8):
            u1, u2 = np.clip([previous[i], command[i]], -peak, peak)
            ode_mean, ode_end = _loop_by_ode(u1, u2, start[i], delay, h, tau)
            # the solver's tolerances (rtol 1e-12) on torques of order 1 N m
            assert_allclose([mean[i], end[i]], [ode_mean, ode_end], rtol=0, atol=1e-10)
    # on time, the plain loop's closed form (the same expression, regrouped: rounding)
    mean, end = de.delayed_command_response(previous, command, start, peak, 0.0, h, tau)
    decay = np.exp(-h / tau)
    assert_allclose(mean, de.torque_loop_response(command, start, peak, tau / h * (1 - decay)),
                    rtol=0, atol=1e-15)
    assert_allclose(end, de.torque_loop_response(command, start, peak, decay), rtol=0,
                    atol=1e-15)


def test_drives_apply_the_late_command_mean(rig):
    """A command step at period k: the drives apply the loop's mean with the previous
    command holding for j_k, and end the period where the loop does."""
    h = rig.period_s
    jitter = PeriodJitter(std_s=1e-4, seed=5)
    u0, u1 = np.full(8, 0.08), np.full(8, 0.2)
    drives = MotorDrives(rig, u0, jitter)
    context = drives.CreateDefaultContext()
    drives.rotor_angle_input.FixValue(context, np.zeros(8))
    command = drives.torque_command_input.FixValue(context, u0)
    simulator = Simulator(drives, context)
    k_step = 3
    simulator.AdvanceTo((k_step - 0.5) * h)
    command.GetMutableData().get_mutable_value().SetFromVector(u1)
    start = context.get_discrete_state().value(drives._torque_index).copy()  # loop at t_k
    simulator.AdvanceTo(k_step * h)    # at t_k, before its update: the period's torque
    j = jitter.command_delay(k_step, h)
    assert j > 0
    expected, _ = de.delayed_command_response(u0, u1, start, rig.peak_torque_N_m, j, h,
                                              rig.torque_tau_s)
    assert_allclose(drives.applied_torque_output.Eval(context), expected, rtol=0, atol=0)
    on_time = de.torque_loop_response(u1, start, rig.peak_torque_N_m,
                                      rig.torque_tau_s / h * (1 - np.exp(-h / rig.torque_tau_s)))
    # the late arrival costs (u1 - u0) j / h of mean torque, less the loop's smoothing
    assert np.all(expected < on_time - 0.5 * (u1 - u0) * j / h)


@pytest.fixture(scope="module")
def jittered_run(rig):
    gains = load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml")
    acceptance = load_acceptance(ROOT / "rigs" / "acceptance" / "paper_section6.yaml")
    trajectory = load_trajectory(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml")
    result = run_simulation(rig, gains, trajectory, 1.5, acceptance, progress=None,
                            period_jitter=PeriodJitter(std_s=2e-5, seed=11))
    assert result.stop_reason == "completed"
    return result


def test_encoder_speed_is_the_drives_own_period_mean(rig, jittered_run):
    s, t = jittered_run.signals, jittered_run.times
    h = rig.period_s
    step = 2.0 * np.pi / rig.encoder_counts_per_rev / h      # one count a period, rad/s
    after = t >= 0.2
    # the count difference over h is the true angle difference over h within one count
    # (each end rounds by half a count); rounding of the division adds ~1e-13
    mean_speed = np.diff(s["motor_angle_true"], axis=0) / h
    assert np.abs(s["motor_velocity"][1:] - mean_speed).max() <= step * (1 + 1e-9)
    # and the true speed at the period's end within a few counts: the mean lags it by
    # half a period of acceleration (measured 3.3 counts' worth, 0.02 rad/s, with or
    # without jitter; the old stretched-period model erred by up to 0.96 rad/s at 17 us)
    error = np.abs(s["motor_velocity"] - s["motor_velocity_true"])[after]
    assert error.max() <= 5 * step
