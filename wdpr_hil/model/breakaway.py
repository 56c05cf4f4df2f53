"""The breakaway offset: what a drive that sticks through a hold needs at the next start.

Why
---
At a hold of a test program the plan stops every drive.  The drives stick (Coulomb
friction f_c, stick/slip) and the pose loop and the observer then correct the hold's
last error by letting some drives *creep*: their torque beyond the wire's load grows
until it reaches f_c, and the drive slides a few encoder counts at a time.  A drive
that crept in the direction +d is pressed against its friction from that side: the
torque beyond the load is +f_c d.  When the next move starts, the friction compensation
switches to f_c sign(theta_d_dot) within a few periods (tanh(th_r_dot / slip)), which
is right for a drive in the middle of its friction band and wrong by f_c at either
edge:

* crept against the move (d = -sign): the drive needs 2 f_c more than it has; the
  feedback builds that only from the drive's growing speed error, and the drive breaks
  away 20-50 ms late (the rotor's inertia is 7e-5 kg m^2: the jerk-limited plan is past
  0.1 rad/s by then; measured 0.18-0.20 rad/s of motor #1 error on
  ``alpha_sweep_pitch_pause``);
* crept with the move (d = +sign): the drive was already at breakaway, the
  compensation's f_c is a surplus, and the rotor jumps ahead (-0.16 rad/s).

What
----
The torque the drive holds beyond the load at the hold's end, p, is estimated from what
the encoder and the command say, and at the start from rest the offset

    o = c_hold - p_hat,          c_hold: the compensation applied at the hold's end

is added to the drive's torque, decaying with ``decay`` per period: with the
compensation's own switch to f_c sign(theta_d_dot), the drive's torque beyond the load
becomes f_c sign at once, as a sliding drive needs, wherever in its band it was.  The
estimate p_hat:

* a drive that crept during the hold (its speed at rest, low-passed, beyond a few counts
  per filter time) is at the edge the creep pressed it to: p_hat = f_c d, d the last
  creep's direction;
* one that did not is stuck, and a stuck drive's friction takes every change of the
  command since it stopped (its wire's length, and so its tension, does not change while
  the platform is held): p_hat = clip(tau - tau_stop, -f_c, f_c), the command's drift since
  the first period at rest (the torque at the stop itself taken as the band's middle).
  A short hold ends before the drift reaches the edge: measured on the second of two
  1-s holds at 150 Pa (2 and 4 deg), 0.005 N m of drift and no creep.

The decay hands the correction over to the observer, which meanwhile re-estimates the
disturbance that the stuck drives held.  At rest the offset is zero, so the holds and
the balance read there are untouched; a sine trajectory never rests, so the offset is
zero all along.

State
-----
``STATE_SIZE`` values, in ``BREAKAWAY_*`` blocks of ``NUM_DRIVES``: the low-passed speed
at rest (rad/s), the last creep direction of the hold (-1, 0, 1), the compensation at the
last period at rest (N m), the offset (N m), whether the plan moved the drive in the last
period (0, 1; :func:`initial_state` starts it at 1, so that a run that starts at rest
takes its first period as the stop), the command at the first period at rest (N m) and
its drift since then at the last period at rest (N m).
"""

import numpy as np
from numba import njit

from wdpr_hil.model.control_law import NUM_DRIVES
from wdpr_hil.model.kinematics import CACHE

BREAKAWAY_CREEP, BREAKAWAY_DIRECTION, BREAKAWAY_HOLD_COMPENSATION = 0, 8, 16
BREAKAWAY_OFFSET, BREAKAWAY_MOVING = 24, 32
BREAKAWAY_STOP_TORQUE, BREAKAWAY_DRIFT = 40, 48
STATE_SIZE = 56
# A drive is at rest while the plan's speed for it is below this, rad/s.  The program's
# holds are constant polynomial pieces, whose derivative is exactly 0; the threshold is a
# floating-point guard, not a rig parameter (a sine's zero crossings pass it in one period
# and are no rest: the drive slides through them).
AT_REST_RAD_S = 1e-9


def initial_state():
    """The state at a run's start, (STATE_SIZE,): the drives as if they had just moved."""
    state = np.zeros(STATE_SIZE)
    state[BREAKAWAY_MOVING:BREAKAWAY_MOVING + NUM_DRIVES] = 1.0
    return state


@njit(cache=CACHE)
def breakaway_offset_update(state, planned, measured, torque, compensation, coulomb,
                            creep_factor, creep_speed, decay):
    """One period of the breakaway offset (module docstring).

    Parameters
    ----------
    state : (STATE_SIZE,)
        This system's state at the period's start (the layout of the module docstring).
    planned : (8,)
        The drives' planned speeds theta_d_dot = -(1/mu) J G X_d_dot, rad/s (the
        controller's regressor's third block: the program's motion, no feedback).
    measured : (8,)
        The drives' measured speeds, rad/s.
    torque : (8,)
        The law's torque command of this period (the offset not included), N m.
    compensation : (8,)
        The friction compensation the law applied this period, N m.
    coulomb : float
        The compensation's Coulomb level f_c, N m (the identified one).
    creep_factor : float
        Factor of the low-pass on the speed at rest per period, h / tau_creep, in (0, 1].
    creep_speed : float
        A low-passed speed at rest beyond this is a creep, rad/s.
    decay : float
        Factor on the offset per period while the drive moves, exp(-h / tau), in [0, 1).

    Returns
    -------
    (offset (8,) N m, next state (STATE_SIZE,))
    """
    nxt = state.copy()
    offset = np.zeros(NUM_DRIVES)
    for i in range(NUM_DRIVES):
        moving = abs(planned[i]) > AT_REST_RAD_S
        if not moving:
            if state[BREAKAWAY_MOVING + i] != 0.0:
                # the first period at rest: the stop
                nxt[BREAKAWAY_STOP_TORQUE + i] = torque[i]
            nxt[BREAKAWAY_DRIFT + i] = torque[i] - nxt[BREAKAWAY_STOP_TORQUE + i]
            creep = state[BREAKAWAY_CREEP + i] + creep_factor * (
                measured[i] - state[BREAKAWAY_CREEP + i])
            nxt[BREAKAWAY_CREEP + i] = creep
            if abs(creep) > creep_speed:
                nxt[BREAKAWAY_DIRECTION + i] = np.sign(creep)
            nxt[BREAKAWAY_HOLD_COMPENSATION + i] = compensation[i]
            nxt[BREAKAWAY_OFFSET + i] = 0.0
            nxt[BREAKAWAY_MOVING + i] = 0.0
            continue
        o = state[BREAKAWAY_OFFSET + i]
        if state[BREAKAWAY_MOVING + i] == 0.0:
            # a start from rest: where in its band the hold left the drive
            d = state[BREAKAWAY_DIRECTION + i]
            held = (coulomb * d if d != 0.0 else
                    min(coulomb, max(-coulomb, state[BREAKAWAY_DRIFT + i])))
            o = state[BREAKAWAY_HOLD_COMPENSATION + i] - held
            nxt[BREAKAWAY_DIRECTION + i] = 0.0
            nxt[BREAKAWAY_CREEP + i] = 0.0
        o *= decay
        offset[i] = o
        nxt[BREAKAWAY_OFFSET + i] = o
        nxt[BREAKAWAY_MOVING + i] = 1.0
    return offset, nxt
