"""The aerodynamic load on the aircraft model: coefficient tables to a wrench in W.

Conventions (``docs/model.md``, "Aerodynamic loads")
----------------------------------------------------
* Body axes are the platform axes P: x to the nose, y to the right wing, z down (world
  z is down too, so at home the body axes are the world axes).
* The air moves along the unit vector ``flow_W`` (W) at the speed V = sqrt(2 q / rho)
  of the dynamic pressure q; the model's velocity relative to the air, in body axes, is
  ``(u, v, w) = R_WP^T (v_WP - V flow_W)`` with v_WP the velocity of P (the twist's
  first half), so that moving the model changes alpha and beta a little.
* ``alpha = atan2(w, u)``, ``beta = asin(v / |(u, v, w)|)``: with the air along -x_W and
  the model pitched nose-up by theta (positive pitch), alpha = +theta; yawed nose-right
  by psi, beta = -psi.
* Wind axes: x_w along the relative velocity, ``x_w = (cos a cos b, sin b, sin a cos b)``,
  ``z_w = (-sin a, 0, cos a)``, ``y_w = z_w x x_w`` (body components).  Drag is along
  -x_w, side force along +y_w, lift along -z_w:
  ``f_B = q S (-C_D x_w + C_Y y_w - C_L z_w)``.
* Moments about the reference point R (``p_PR`` in P), body axes:
  ``m_R = q S (b C_l, c C_m, b C_n)``, with the damping terms in the coefficients:
  ``C_l += C_lp p b / (2 V)``, ``C_m += C_mq q_rate c / (2 V)``,
  ``C_n += C_nr r b / (2 V)``, (p, q_rate, r) = R_WP^T w_WP the body rates.
* Moved to P: ``m_P = m_R + (p_R - p_P) x f = m_R + p_PR x f_B``; the wrench
  ``[R_WP f_B; R_WP m_P]`` is in W (N, N m), as the plant takes it.
* The tables are interpolated bilinearly in (alpha, beta) and clamped at their edges
  (an angle outside a grid takes the grid's end value).
* ``q <= 0``: no load, and the whole state is zero (no division by V = 0).

The loads use the tunnel's q as given (the model's own speed, a few cm/s against the
tunnel's 10-30 m/s, turns the relative velocity by a fraction of a degree and changes
its magnitude by well under 1 %: only the turn is kept).

What the Drake system outputs and a run logs: the wrench ``wrench_W`` (6) [f; m about P]
in W (N, N m) and the aero state (``AERO_STATE_SIZE`` = 9): ``[0]`` alpha (rad), ``[1]``
beta (rad), ``[2]`` q (Pa, the turbulent q_eff the load was computed with), ``[3:9]``
C_D, C_Y, C_L (wind axes), C_l, C_m, C_n (body axes about R), the damping terms included,
so that the wrench follows from them alone.  The log's ``/aero/applied`` is the two
together (15 numbers, the wrench first).
"""

import math

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE, cross3, rotation_zyx_into

# The six coefficient tables, in the order of the aero state and of the model's arrays.
COEFFICIENT_NAMES = ("C_D", "C_Y", "C_L", "C_l", "C_m", "C_n")
_D, _Y, _L, _ROLL, _PITCH, _YAW = range(6)
# Layout of the aero state vector.
ALPHA, BETA, DYNAMIC_PRESSURE = 0, 1, 2
COEFFICIENTS = slice(3, 9)
AERO_STATE_SIZE = 9


@njit(cache=CACHE)
def grid_cell(grid, x):
    """(i, w): the cell [grid[i], grid[i + 1]] of a strictly increasing ``grid`` that
    holds ``x`` clamped into [grid[0], grid[-1]], and the weight w in [0, 1] of
    grid[i + 1] (linear interpolation: (1 - w) f[i] + w f[i + 1])."""
    n = grid.shape[0]
    if not x > grid[0]:          # below the grid (or NaN): its first value
        return 0, 0.0
    if x >= grid[n - 1]:
        return n - 2, 1.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if grid[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, (x - grid[lo]) / (grid[lo + 1] - grid[lo])


@njit(cache=CACHE)
def aero_loads_into(X, twist, q, air_density, flow_W, area, chord, span, p_PR, alpha_grid,
                    beta_grid, tables, damping, wrench, state):
    """The aerodynamic wrench and aero state of one pose (see the module's conventions).

    Parameters
    ----------
    X : (6,) pose (x, y, z m; roll, pitch, yaw rad).
    twist : (6,) [v_WP; w_WP] in W, m/s and rad/s.
    q : dynamic pressure, Pa (<= 0 or NaN: no load).
    air_density : rho, kg/m^3.
    flow_W : (3,) unit vector of the direction the air moves, in W.
    area : reference area S, m^2.
    chord, span : reference chord c and span b, m.
    p_PR : (3,) moment reference point R in P, m.
    alpha_grid, beta_grid : (na,), (nb,) strictly increasing grids, rad.
    tables : (6, na, nb) C_D, C_Y, C_L, C_l, C_m, C_n (``COEFFICIENT_NAMES``), 1.
    damping : (3,) C_lp, C_mq, C_nr, per rad.
    wrench : (6,) written: [f; m about P] in W, N and N m.
    state : (9,) written: alpha, beta (rad), q (Pa), the six coefficients (1).
    """
    for k in range(6):
        wrench[k] = 0.0
    for k in range(AERO_STATE_SIZE):
        state[k] = 0.0
    if not q > 0.0:
        return
    R = np.empty((3, 3))
    rotation_zyx_into(X[3:], R)
    V = math.sqrt(2.0 * q / air_density)
    # velocity of P relative to the air, in W, then in body axes (R^T)
    rx = twist[0] - V * flow_W[0]
    ry = twist[1] - V * flow_W[1]
    rz = twist[2] - V * flow_W[2]
    u = R[0, 0] * rx + R[1, 0] * ry + R[2, 0] * rz
    v = R[0, 1] * rx + R[1, 1] * ry + R[2, 1] * rz
    w = R[0, 2] * rx + R[1, 2] * ry + R[2, 2] * rz
    speed = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    beta = math.asin(min(1.0, max(-1.0, v / speed))) if speed > 0.0 else 0.0
    ia, wa = grid_cell(alpha_grid, alpha)
    ib, wb = grid_cell(beta_grid, beta)
    C = state[3:]
    for k in range(6):
        C[k] = ((1.0 - wa) * ((1.0 - wb) * tables[k, ia, ib] + wb * tables[k, ia, ib + 1])
                + wa * ((1.0 - wb) * tables[k, ia + 1, ib] + wb * tables[k, ia + 1, ib + 1]))
    # body rates (p, q_rate, r) = R^T w_WP and the damping terms
    wx, wy, wz = twist[3], twist[4], twist[5]
    p_rate = R[0, 0] * wx + R[1, 0] * wy + R[2, 0] * wz
    q_rate = R[0, 1] * wx + R[1, 1] * wy + R[2, 1] * wz
    r_rate = R[0, 2] * wx + R[1, 2] * wy + R[2, 2] * wz
    C[_ROLL] += damping[0] * p_rate * span / (2.0 * V)
    C[_PITCH] += damping[1] * q_rate * chord / (2.0 * V)
    C[_YAW] += damping[2] * r_rate * span / (2.0 * V)
    # wind axes in body components; forces q S (-C_D x_w + C_Y y_w - C_L z_w)
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    qS = q * area
    fx = qS * (-C[_D] * ca * cb - C[_Y] * ca * sb + C[_L] * sa)
    fy = qS * (-C[_D] * sb + C[_Y] * cb)
    fz = qS * (-C[_D] * sa * cb - C[_Y] * sa * sb - C[_L] * ca)
    # moments about R, then about P: m_P = m_R + p_PR x f
    tx, ty, tz = cross3(p_PR[0], p_PR[1], p_PR[2], fx, fy, fz)
    mx = qS * span * C[_ROLL] + tx
    my = qS * chord * C[_PITCH] + ty
    mz = qS * span * C[_YAW] + tz
    for i in range(3):
        wrench[i] = R[i, 0] * fx + R[i, 1] * fy + R[i, 2] * fz
        wrench[3 + i] = R[i, 0] * mx + R[i, 1] * my + R[i, 2] * mz
    state[ALPHA] = alpha
    state[BETA] = beta
    state[DYNAMIC_PRESSURE] = q


@njit(cache=CACHE)
def aero_loads_many(X, twist, q, air_density, flow_W, area, chord, span, p_PR, alpha_grid,
                    beta_grid, tables, damping, wrench, state):
    """:func:`aero_loads_into` for many poses: X, twist (n, 6), q (n,) -> wrench (n, 6),
    state (n, 9)."""
    for k in range(X.shape[0]):
        aero_loads_into(X[k], twist[k], q[k], air_density, flow_W, area, chord, span, p_PR,
                        alpha_grid, beta_grid, tables, damping, wrench[k], state[k])


def aero_wrench_W(X, twist, q_Pa, air_density, flow_W, area, chord, span, p_PR, alpha_grid,
                  beta_grid, tables, damping):
    """The aerodynamic wrench [f; m about P] in W, N and N m, of one pose: the arguments
    of :func:`aero_loads_into` (without its outputs), as a new (6,) array."""
    wrench, state = np.empty(6), np.empty(AERO_STATE_SIZE)
    aero_loads_into(np.asarray(X, float), np.asarray(twist, float), float(q_Pa),
                    float(air_density), np.asarray(flow_W, float), area, chord, span,
                    np.asarray(p_PR, float), alpha_grid, beta_grid, tables, damping,
                    wrench, state)
    return wrench
