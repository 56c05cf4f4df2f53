"""The aerodynamic load on the aircraft model: coefficient tables to a wrench in W.

Frames (monogram notation: ``R_AB`` turns B components into A components; ``v_WP_W`` is
the velocity of P in W, expressed in W)
-------------------------------------------------------------------------------------
* W: the world (rig) frame; its z axis points down on the shipped rig (the rig file's
  gravity), the tunnel's air moves along the unit vector ``flow_W`` (the rig file's
  ``tunnel.flow_direction_W``).
* B: the body axes of the aircraft model, which are the platform axes P: x to the nose,
  y to the right wing, z down.  ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)`` of the pose's
  ZYX angles (:func:`wdpr_hil.model.kinematics.rotation_zyx_into`); at home it is I.
* A: the wind (aerodynamic) axes: x_A along the model's velocity relative to the air,
  z_A in the body's x-z plane, y_A = z_A x x_A.  In body components
  ``R_BA = [x_A  y_A  z_A]`` with

      x_A = ( cos a cos b,  sin b,  sin a cos b)
      y_A = (-cos a sin b,  cos b, -sin a sin b)
      z_A = (-sin a,        0,      cos a      )

  (a = alpha, b = beta), i.e. ``R_BA = Ry(-alpha) Rz(beta)`` in the sign convention of
  body rotations about +y and +z.

Angles
------
The air moves at the speed V = sqrt(2 q / rho) along ``flow_W``; the velocity of P
relative to the air is ``v_rel_W = v_WP_W - V flow_W``, in body axes
``(u, v, w) = R_WB^T v_rel_W``; ``alpha = atan2(w, u)``, ``beta = asin(v / |(u, v, w)|)``.
With the air along -x_W, a model pitched nose-up by theta (positive pitch: z_W points
down) has alpha = +theta; one yawed nose-right by psi has beta = -psi.  The model's own
speed (cm/s against the tunnel's m/s) turns the relative velocity by a fraction of a
degree: it is kept in the angles; the coefficients' q and V are the tunnel's.

Wrench
------
* Coefficients: bilinear interpolation of the tables in (alpha, beta), clamped at the
  grid's edges; C_L, C_D, C_Y in wind axes, C_l, C_m, C_n in body axes about the moment
  reference point R (``p_PR``, in P).
* Damping, body rates ``(p, q_r, r) = R_WB^T w_WP_W``:
  ``C_l += C_lp p b / (2 V)``, ``C_m += C_mq q_r c / (2 V)``, ``C_n += C_nr r b / (2 V)``;
  the pitch term is the moment ``C_mq q S c (c / (2 V)) q_r`` (negative C_mq damps).
* Force in wind axes ``f_A = q S (-C_D, C_Y, -C_L)`` (drag against x_A, lift against
  z_A), in body axes ``f_B = R_BA f_A``.
* Moment about R in body axes ``m_R_B = q S (b C_l, c C_m, b C_n)``, about P
  ``m_P_B = m_R_B + p_PR x f_B``.
* In W: ``[R_WB f_B; R_WB m_P_B]`` (N, N m), the plant's ``external_wrench``.
* ``q <= 0`` (or NaN): no load, and the whole state is zero (no division by V = 0).

The aero state (``AERO_STATE_SIZE`` = 15) a Drake system outputs and a run logs as
``/aero/applied`` (``wdpr_hil.log.channels.AERO_FIELDS``): ``[0:6]`` the wrench [f; m
about P] in W (N, N m), ``[6]`` alpha (rad), ``[7]`` beta (rad), ``[8]`` q (Pa, the one
the load was computed with, turbulence included), ``[9:15]`` C_L, C_D, C_Y, C_l, C_m,
C_n (damping included, so that the wrench follows from them alone).
"""

import math

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE, cross3, rotation_zyx_into
from wdpr_hil.model.turbulence import gauss_markov_next, unit_normal

# The six coefficient tables, in the order of the aero state and of the model's arrays.
COEFFICIENT_NAMES = ("C_L", "C_D", "C_Y", "C_l", "C_m", "C_n")
_LIFT, _DRAG, _SIDE, _ROLL, _PITCH, _YAW = range(6)
# Layout of the aero state vector.
WRENCH = slice(0, 6)
ALPHA, BETA, DYNAMIC_PRESSURE = 6, 7, 8
COEFFICIENTS = slice(9, 15)
AERO_STATE_SIZE = 15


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
def flow_angles(R_WB, twist, V, flow_W):
    """(alpha, beta), rad: the angles of the model's velocity relative to the air in its
    body axes (the module's conventions), for the attitude ``R_WB`` (3, 3), the twist
    ``twist`` (6,) [v_WP_W; w_WP_W] (m/s, rad/s) and the air moving at ``V`` (m/s) along
    the unit vector ``flow_W`` (3,)."""
    # v_rel_W = v_WP_W - V flow_W, then (u, v, w) = R_WB^T v_rel_W
    rx = twist[0] - V * flow_W[0]
    ry = twist[1] - V * flow_W[1]
    rz = twist[2] - V * flow_W[2]
    u = R_WB[0, 0] * rx + R_WB[1, 0] * ry + R_WB[2, 0] * rz
    v = R_WB[0, 1] * rx + R_WB[1, 1] * ry + R_WB[2, 1] * rz
    w = R_WB[0, 2] * rx + R_WB[1, 2] * ry + R_WB[2, 2] * rz
    speed = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    beta = math.asin(min(1.0, max(-1.0, v / speed))) if speed > 0.0 else 0.0
    return alpha, beta


@njit(cache=CACHE)
def aero_state_into(X, twist, q, air_density, flow_W, area, chord, span, p_PR, alpha_grid,
                    beta_grid, tables, damping, out):
    """The aerodynamic wrench and aero state of one pose (the module's conventions).

    Parameters
    ----------
    X : (6,) pose (x, y, z m; roll, pitch, yaw rad).
    twist : (6,) [v_WP_W; w_WP_W], m/s and rad/s.
    q : dynamic pressure, Pa (<= 0 or NaN: no load).
    air_density : rho, kg/m^3.
    flow_W : (3,) unit vector of the direction the air moves, in W.
    area : reference area S, m^2.
    chord, span : reference chord c and span b, m.
    p_PR : (3,) moment reference point R in P, m.
    alpha_grid, beta_grid : (na,), (nb,) strictly increasing grids, rad.
    tables : (6, na, nb) C_L, C_D, C_Y, C_l, C_m, C_n (``COEFFICIENT_NAMES``), 1.
    damping : (3,) C_lp, C_mq, C_nr, per rad.
    out : (15,) written: the aero state (wrench N, N m; alpha, beta rad; q Pa; C 1).
    """
    for k in range(AERO_STATE_SIZE):
        out[k] = 0.0
    if not q > 0.0:
        return
    R_WB = np.empty((3, 3))
    rotation_zyx_into(X[3:], R_WB)
    V = math.sqrt(2.0 * q / air_density)
    alpha, beta = flow_angles(R_WB, twist, V, flow_W)
    ia, wa = grid_cell(alpha_grid, alpha)
    ib, wb = grid_cell(beta_grid, beta)
    C = out[COEFFICIENTS]
    for k in range(6):
        C[k] = ((1.0 - wa) * ((1.0 - wb) * tables[k, ia, ib] + wb * tables[k, ia, ib + 1])
                + wa * ((1.0 - wb) * tables[k, ia + 1, ib] + wb * tables[k, ia + 1, ib + 1]))
    # body rates (p, q_r, r) = R_WB^T w_WP_W and the damping terms
    wx, wy, wz = twist[3], twist[4], twist[5]
    p_rate = R_WB[0, 0] * wx + R_WB[1, 0] * wy + R_WB[2, 0] * wz
    q_rate = R_WB[0, 1] * wx + R_WB[1, 1] * wy + R_WB[2, 1] * wz
    r_rate = R_WB[0, 2] * wx + R_WB[1, 2] * wy + R_WB[2, 2] * wz
    C[_ROLL] += damping[0] * p_rate * span / (2.0 * V)
    C[_PITCH] += damping[1] * q_rate * chord / (2.0 * V)
    C[_YAW] += damping[2] * r_rate * span / (2.0 * V)
    # f_A = q S (-C_D, C_Y, -C_L); f_B = R_BA f_A with R_BA = [x_A y_A z_A]
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    qS = q * area
    fAx, fAy, fAz = -qS * C[_DRAG], qS * C[_SIDE], -qS * C[_LIFT]
    fx = ca * cb * fAx - ca * sb * fAy - sa * fAz
    fy = sb * fAx + cb * fAy
    fz = sa * cb * fAx - sa * sb * fAy + ca * fAz
    # m_P_B = m_R_B + p_PR x f_B
    tx, ty, tz = cross3(p_PR[0], p_PR[1], p_PR[2], fx, fy, fz)
    mx = qS * span * C[_ROLL] + tx
    my = qS * chord * C[_PITCH] + ty
    mz = qS * span * C[_YAW] + tz
    for i in range(3):   # into W: R_WB f_B, R_WB m_P_B
        out[i] = R_WB[i, 0] * fx + R_WB[i, 1] * fy + R_WB[i, 2] * fz
        out[3 + i] = R_WB[i, 0] * mx + R_WB[i, 1] * my + R_WB[i, 2] * mz
    out[ALPHA] = alpha
    out[BETA] = beta
    out[DYNAMIC_PRESSURE] = q


@njit(cache=CACHE)
def aero_states_many(X, twist, q, air_density, flow_W, area, chord, span, p_PR, alpha_grid,
                     beta_grid, tables, damping, out):
    """:func:`aero_state_into` for many poses: X, twist (n, 6), q (n,) -> out (n, 15)."""
    for k in range(X.shape[0]):
        aero_state_into(X[k], twist[k], q[k], air_density, flow_W, area, chord, span, p_PR,
                        alpha_grid, beta_grid, tables, damping, out[k])


@njit(cache=CACHE)
def read_aero_state_into(X, twist, q, wrench_W, air_density, flow_W, area, chord, span, p_PR,
                         out):
    """The inverse of :func:`aero_state_into`: the aero state that a wrench ``wrench_W``
    measured at the pose ``X`` implies (the balance's reading of its coefficients).

    The angles come from the pose and twist as the load's do; the coefficients undo the
    wrench's frames: ``f_B = R_WB^T f_W``, ``m_P_B = R_WB^T m_W``, ``f_A = R_BA^T f_B``
    gives ``C_D = -f_A,x / (q S)``, ``C_Y = f_A,y / (q S)``, ``C_L = -f_A,z / (q S)``;
    ``m_R_B = m_P_B - p_PR x f_B`` gives ``C_l = m_R,x / (q S b)``, ``C_m = m_R,y / (q S
    c)``, ``C_n = m_R,z / (q S b)`` (damping included, as the load's are).

    Parameters
    ----------
    X, twist : (6,) the pose (m, rad) and twist [v_WP_W; w_WP_W] (m/s, rad/s).
    q : the dynamic pressure the coefficients are referred to, Pa (<= 0 or NaN: the
        wrench only; angles and coefficients NaN).
    wrench_W : (6,) [f; m about P] in W, N and N m.
    air_density, flow_W, area, chord, span, p_PR : as :func:`aero_state_into`.
    out : (15,) written, laid out as the load's aero state.
    """
    for k in range(6):
        out[k] = wrench_W[k]
    out[DYNAMIC_PRESSURE] = q
    if not q > 0.0:
        for k in range(ALPHA, AERO_STATE_SIZE):
            if k != DYNAMIC_PRESSURE:
                out[k] = np.nan
        return
    R_WB = np.empty((3, 3))
    rotation_zyx_into(X[3:], R_WB)
    alpha, beta = flow_angles(R_WB, twist, math.sqrt(2.0 * q / air_density), flow_W)
    f_B = R_WB.T @ np.ascontiguousarray(wrench_W[:3])
    m_B = R_WB.T @ np.ascontiguousarray(wrench_W[3:])
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    # f_A = R_BA^T f_B, the rows of R_BA^T being x_A, y_A, z_A in body components
    fAx = ca * cb * f_B[0] + sb * f_B[1] + sa * cb * f_B[2]
    fAy = -ca * sb * f_B[0] + cb * f_B[1] - sa * sb * f_B[2]
    fAz = -sa * f_B[0] + ca * f_B[2]
    tx, ty, tz = cross3(p_PR[0], p_PR[1], p_PR[2], f_B[0], f_B[1], f_B[2])
    qS = q * area
    C = out[COEFFICIENTS]
    C[_LIFT] = -fAz / qS
    C[_DRAG] = -fAx / qS
    C[_SIDE] = fAy / qS
    C[_ROLL] = (m_B[0] - tx) / (qS * span)
    C[_PITCH] = (m_B[1] - ty) / (qS * chord)
    C[_YAW] = (m_B[2] - tz) / (qS * span)
    out[ALPHA] = alpha
    out[BETA] = beta


@njit(cache=CACHE)
def read_aero_states_many(X, twist, q, wrench_W, air_density, flow_W, area, chord, span, p_PR,
                          out):
    """:func:`read_aero_state_into` for many samples: X, twist, wrench_W (n, 6), q (n,)
    -> out (n, 15)."""
    for k in range(X.shape[0]):
        read_aero_state_into(X[k], twist[k], q[k], wrench_W[k], air_density, flow_W, area,
                             chord, span, p_PR, out[k])


# ----------------------------------------------- one control period of the Drake system
# Layout of the parameter vector of aero_period_into.
P_AIR_DENSITY = 0                 # rho, kg/m^3
P_FLOW = slice(1, 4)              # flow_W, unit vector in W
P_AREA, P_CHORD, P_SPAN = 4, 5, 6  # S m^2, c m, b m
P_REFERENCE_POINT = slice(7, 10)  # p_PR, m in P
P_DAMPING = slice(10, 13)         # C_lp, C_mq, C_nr, per rad
P_PERIOD = 13                     # control period h, s
P_INTENSITY = 14                  # turbulence intensity I, 1
P_POLE, P_GAIN = 15, 16           # Gauss-Markov pole a and innovation gain sqrt(1 - a^2), 1
P_SEED = 17                       # turbulence seed (an integer below 2^53)
P_Q_SCALE = 18                    # factor on the input q, 1
P_COEFFICIENT_SCALE = 19          # factor on every coefficient (damping included), 1
PARAMETER_SIZE = 20
# Layout of the Drake system's discrete state (and output): the aero state, then the unit
# turbulence sample it was computed with.
TURBULENCE = AERO_STATE_SIZE
SYSTEM_STATE_SIZE = AERO_STATE_SIZE + 1
# Layout of its input: q, pose, twist.
U_Q = 0
U_POSE = slice(1, 7)
U_TWIST = slice(7, 13)
INPUT_SIZE = 13


@njit(cache=CACHE)
def aero_period_into(u, t, state, params, alpha_grid, beta_grid, tables, first, out):
    """One control period of ``drake_systems.aero_loads.AeroLoads``: the next turbulence
    sample and the load it goes with.

    The update at t_k = k h gives the sample n_{k+1} = a n_k + sqrt(1 - a^2) e_{k+1}
    (:mod:`wdpr_hil.model.turbulence`) and the aero state of the period that starts at
    t_{k+1}, from the input at t_k and q_eff = s q (1 + I n_{k+1})^2, the coefficients
    and the wrench times the coefficient scale.  ``first`` (the initialization at t_0):
    n_0 = e_0 and the load of period 0 from the input at t_0.

    Parameters
    ----------
    u : (13,) [q Pa; pose (6) m, rad; twist (6) m/s, rad/s] (``U_*``).
    t : float, time of the update, s.
    state : (16,) the system's state before the update: [aero state (15); n_k].
    params : (20,) the parameter vector (``P_*``).
    alpha_grid, beta_grid, tables : as :func:`aero_state_into`.
    first : bool, the initialization (t_0) rather than a periodic update.
    out : (16,) written: the state after it, [aero state of the next period; its n].
        It may be ``state`` itself (the system updates in place): ``state`` is read (its
        n_k) before anything is written.
    """
    intensity = params[P_INTENSITY]
    seed = np.int64(params[P_SEED])
    if intensity > 0.0:
        if first:
            n = unit_normal(seed, 0)
        else:
            k = np.int64(round(t / params[P_PERIOD]))
            n = gauss_markov_next(state[TURBULENCE], k, params[P_POLE], params[P_GAIN], seed)
    else:
        n = 0.0
    gust = 1.0 + intensity * n
    q = params[P_Q_SCALE] * u[U_Q] * gust * gust
    aero_state_into(u[U_POSE], u[U_TWIST], q, params[P_AIR_DENSITY], params[P_FLOW],
                    params[P_AREA], params[P_CHORD], params[P_SPAN], params[P_REFERENCE_POINT],
                    alpha_grid, beta_grid, tables, params[P_DAMPING], out)
    scale = params[P_COEFFICIENT_SCALE]
    if scale != 1.0:
        for i in range(6):
            out[i] *= scale
            out[COEFFICIENTS.start + i] *= scale
    out[TURBULENCE] = n


# Layout of the packed arguments of aero_period_packed: the parameter vector, the sizes
# na, nb of the grids, the alpha grid, the beta grid, the tables (6, na, nb) in C order.
PACKED_NA, PACKED_NB = PARAMETER_SIZE, PARAMETER_SIZE + 1
PACKED_GRIDS = PARAMETER_SIZE + 2


def pack_period_arguments(params, alpha_grid, beta_grid, tables):
    """The arguments of :func:`aero_period_into` after the state, in one contiguous
    float64 array (the ``PACKED_*`` layout) for :func:`aero_period_packed`.

    Why: numba types and unboxes every array argument at every call (a MemInfo each);
    one array instead of four makes the Drake system's call about 0.25 us cheaper.

    Parameters
    ----------
    params : (20,) the parameter vector (``P_*``).
    alpha_grid, beta_grid, tables : as :func:`aero_state_into`.
    """
    tables = np.asarray(tables, float)
    na, nb = np.shape(alpha_grid)[0], np.shape(beta_grid)[0]
    if tables.shape != (6, na, nb):
        raise ValueError(f"coefficient tables of shape {tables.shape}, the grids give "
                         f"(6, {na}, {nb})")
    return np.concatenate([np.asarray(params, float), [na, nb],
                           np.asarray(alpha_grid, float), np.asarray(beta_grid, float),
                           tables.ravel()])


@njit(cache=CACHE)
def aero_period_packed(u, t, state, packed, first):
    """:func:`aero_period_into` in place on ``state`` (16,), its parameter vector, grids
    and tables taken from ``packed`` (:func:`pack_period_arguments`)."""
    na = np.int64(packed[PACKED_NA])
    nb = np.int64(packed[PACKED_NB])
    beta_start = PACKED_GRIDS + na
    tables_start = beta_start + nb
    tables = packed[tables_start:tables_start + 6 * na * nb].reshape((6, na, nb))
    aero_period_into(u, t, state, packed[:PARAMETER_SIZE], packed[PACKED_GRIDS:beta_start],
                     packed[beta_start:tables_start], tables, first, state)
