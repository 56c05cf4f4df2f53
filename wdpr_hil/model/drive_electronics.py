"""Kernels of the servo drives' electronics: torque limit, torque loop, encoders.

The drives' Drake system (``drake_systems.motor_drives.MotorDrives``) calls these once
per callback, so that a period costs a few numba calls instead of some twenty numpy
ones.  Each computes exactly what the numpy expressions it replaced computed, operation
for operation (``np.rint`` is ``np.round`` at 0 decimals: half to even).
"""

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE


@njit(cache=CACHE)
def saturated_torque(command, peak):
    """``command`` (8,) N m clipped to [-peak, peak] (peak N m)."""
    return np.minimum(np.maximum(command, -peak), peak)


@njit(cache=CACHE)
def torque_loop_response(command, start, peak, factor):
    """First-order torque loop from ``start`` (8,) N m towards the saturated ``command``:
    ``target + (start - target) * factor``, N m.  ``factor`` exp(-h / tau) gives the
    loop's state at the period's end; tau / h (1 - exp(-h / tau)) its mean over the
    period."""
    target = saturated_torque(command, peak)
    return target + (start - target) * factor


@njit(cache=CACHE)
def delayed_command_response(previous, command, start, peak, delay_s, period_s, tau_s):
    """The first-order torque loop over one period whose new command arrives late.

    From ``start`` (8,) N m, the loop follows the saturated ``previous`` command for
    ``delay_s`` s, then the saturated ``command`` for the rest of the period
    ``period_s`` s (time constant ``tau_s`` s).  Closed form, piece by piece:
    ``x(t) = u + (x0 - u) exp(-t / tau)`` and its integral
    ``u t + (x0 - u) tau (1 - exp(-t / tau))``.

    Returns
    -------
    (mean, end) : (8,) N m each, the loop's mean over the period (the impulse on the
        rotor divided by the period) and its state at the period's end.  With
        ``delay_s = 0`` these are :func:`torque_loop_response` with the factors
        tau / h (1 - exp(-h / tau)) and exp(-h / tau).
    """
    u1 = saturated_torque(previous, peak)
    u2 = saturated_torque(command, peak)
    e1 = np.exp(-delay_s / tau_s)
    rest = period_s - delay_s
    e2 = np.exp(-rest / tau_s)
    at_switch = u1 + (start - u1) * e1
    integral = (u1 * delay_s + (start - u1) * (tau_s * (1.0 - e1))
                + u2 * rest + (at_switch - u2) * (tau_s * (1.0 - e2)))
    return integral / period_s, u2 + (at_switch - u2) * e2


@njit(cache=CACHE)
def encoder_counts(rotor_angle, rad_per_count):
    """Whole encoder counts of rotor angles ``rotor_angle`` (rad), as floats."""
    return np.rint(rotor_angle / rad_per_count)


@njit(cache=CACHE)
def encoder_velocity(rotor_angle, previous_counts, rad_per_count, period_s):
    """Encoder speed, rad/s: the count difference since ``previous_counts`` over one
    period ``period_s`` (s)."""
    return (encoder_counts(rotor_angle, rad_per_count) - previous_counts) * rad_per_count \
        / period_s


def encoder_angle(rotor_angle, rad_per_count):
    """Encoder angles, rad, of true rotor angles ``rotor_angle`` (rad, any shape): the
    angle rounded to whole counts of ``rad_per_count`` rad (numpy: it runs on whole
    blocks of samples)."""
    return np.round(rotor_angle / rad_per_count) * rad_per_count
