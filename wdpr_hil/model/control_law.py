"""Backstepping sliding-mode law (eq. 40-48) and the sampled observer (eq. 25).

Both in the consistent-sign model of :mod:`wdpr_hil.model.nominal_model`:

    A X_ddot + B X_dot + c_g = -J^T tau + D,      c_g = -mu w_g.

Controller
----------
e = X - X_d, s1 = e_dot + vartheta e (vartheta = kappa + Gamma, eq. 43),
X_r_dot = X_d_dot - vartheta e, X_r_ddot = X_d_ddot - vartheta e_dot (eq. 44),

    F = A X_r_ddot + B X_r_dot + c_g - [K_P s1] - chi sw(s1) - D_hat     (eq. 48)

and the torques must satisfy -J^T tau = F.  ``sw`` is sgn (paper) or the
boundary layer sat(s1 / width).  The bracketed K_P term is what eq. (49)-(50)
need but the printed eq. (48) omits; it is on when
``sliding_feedback_in_law``.

* ``pseudo_inverse``: tau = -(J^T)^+ F, the paper's minimum-norm torques
  (asks for negative tensions at home: cables cannot push).
* ``tension_distribution``: F splits exactly into the platform wrench and the
  drives' own inertia and friction along the reference motion,
  F = mu (M X_r_ddot - w_g) + F_fb - J^T (M0 th_r_ddot + C0 th_r_dot), with
  th_r_dot = -(1/mu) J G X_r_dot.  The wires must give w = M X_r_ddot - w_g
  + F_fb / mu = -J^T T, solved with T in [T_min, T_max] in the null space of
  J^T; then tau = mu T + M0 th_r_ddot + C0 th_r_dot.  In the range of J^T this
  is the paper's law; it only adds pretension.  Optional drive-side terms:
  friction compensation theta_hat[0] tanh((th_r_dot_i + t_lead th_d_ddot_i) / slip)
  + theta_hat[1] th_r_dot_i (its direction a lead t_lead ahead along the plan, the delay
  from a command to its torque, th_d_ddot = -(1/mu) J G X_d_ddot; Coulomb level and
  viscous correction, identified on line from the observer:
  :func:`friction_identification_update`);
  drive-mode damping K_d (th_rigid_dot - th_meas_dot), th_rigid_dot =
  -(1/mu) J G X_dot, which damps the rotor-against-wire oscillation the rigid
  model ignores; and joint-speed feedback K_v (th_r_dot - th_meas_dot), which
  holds each drive to its reference speed at a bandwidth K_v / M0 that the
  pose loop cannot reach (a drive that sticks at a reversal is pushed on
  within a few periods instead of waiting for a pose error to build up),
  clipped so that it never moves a wire's tension out of [T_min, T_max].

Offline Jacobian tables
-----------------------
As the paper does, J, J_dot and (J^T)^+ can come from a table precomputed
offline (:mod:`wdpr_hil.model.jacobian_tables`): ``controller_step_tabulated`` and
``observer_step_tabulated`` take the table's arrays instead of the geometry
and also return ``in_range``.  Both variants share the law's body
(``control_law_from_jacobian``, ``observer_update``); without a table the
results are bit for bit those computed before tables existed.

Observer (sampled eq. 25)
-------------------------
With Q = P X_dot and K = P A^-1 the continuous error dynamics are
D_tilde_dot = -K D_tilde.  Sampled at period h, eq. (25) becomes

    D_hat_k = z_k + L_k X_dot_k,
    z_{k+1} = z_k + Phi_k (w_k - D_hat_k),   w_k = B X_dot_k + c_g + J^T tau_k

with ``forward_euler``: Phi = h K, L = P (eq. 25 with Euler steps; the
discrete error map I - h K diverges once h K exceeds 2), or
``backward_euler``: Phi = I - A (A + h P)^-1, L = Phi A / h, whose error map
(I + h K)^-1 is a contraction for any P with K's eigenvalues in the right
half-plane; both tend to eq. (25) as h -> 0 (Phi / h -> K, L -> P).
"""

import numpy as np
from numba import njit

from wdpr_hil.model.jacobian_tables import jacobian_table_lookup
from wdpr_hil.model.kinematics import CACHE
from wdpr_hil.model.nominal_model import (drive_reference_motion, jacobian_and_rate,
                                    model_matrices, model_matrices_from_jacobian,
                                    platform_mass_matrix)
from wdpr_hil.model.tension_distribution import distribute_tensions

SWITCH_SGN, SWITCH_BOUNDARY = 0, 1
# Regularisation of the friction identification's normalisation, relative to
# ||J||_F^2: the update fades out when few drives move (a numerical constant,
# not a rig parameter).
REGRESSOR_FLOOR = 0.05
MAP_PINV, MAP_TENSION = 0, 1
NUM_DRIVES = 8
# The controller's friction regressor, (24,): [tanh(th_r_dot / slip) (8,); th_r_dot (8,) rad/s;
# th_d_dot (8,) rad/s], th_d_dot the drives' planned speeds (of X_d_dot alone, no feedback).
REGRESSOR_SIZE = 3 * NUM_DRIVES
# Layout of the friction identification's state (see friction_identification_update):
# [0:2] parameters, [2:14] filtered regressor (6 x 2, row-major), [14:20] filtered
# compensation, [20:28] signs of the planned speeds, [28] time since a reversal, s,
# [29:35] low-passed regression target, [35:47] low-passed filtered regressor.
ID_PARAMS, ID_PSI, ID_ZETA, ID_SIGNS, ID_SINCE = 0, 2, 14, 20, 28
ID_SLOW_Y, ID_SLOW_PSI = 29, 35
ID_STATE_SIZE = 47
OBS_FORWARD, OBS_BACKWARD = 0, 1


@njit(cache=CACHE)
def switching_term(s1, width, kind):
    """sgn(s1) or sat(s1 / width), elementwise."""
    out = np.empty(6)
    for k in range(6):
        if kind == SWITCH_SGN:
            out[k] = np.sign(s1[k])
        else:
            out[k] = min(1.0, max(-1.0, s1[k] / width[k]))
    return out


@njit(cache=CACHE)
def within_tension_bounds(extra, T, mu, T_min, T_max):
    """``extra`` (8,) N m of drive torque beyond the tension distribution's, clipped so
    that it never asks a wire for less than T_min or more than T_max beyond its tension
    T (8,) N (mu, m/rad: the transmission)."""
    return np.minimum(mu * (T_max - T), np.maximum(mu * (T_min - T), extra))


@njit(cache=CACHE)
def control_law_from_jacobian(J, Jd, JT_pinv, X, Xd, Xdes, Xdes_d, Xdes_dd, D_hat,
                              theta_dot_meas, friction_params, mass, I_P, weight_wrench, M0,
                              C0, mu, vartheta, chi, K_P, use_kp, switch_kind, width,
                              torque_map, T_ref, T_min, T_max, slip_speed, drive_damping,
                              joint_speed_gain, friction_lead):
    """The body of the control law, given J, J_dot and (J^T)^+ at pose X.

    ``J`` (8, 6) is the twist Jacobian, ``Jd`` (8, 6) its time derivative
    along Xd (1/s, m/s) and ``JT_pinv`` (8, 6) the pseudo-inverse of J^T,
    used by the ``pseudo_inverse`` torque map only (any array will do for
    the tension distribution).  :func:`controller_step` computes them from
    the geometry, :func:`controller_step_tabulated` takes them from a
    Jacobian table; the other arguments and the returns are those of
    :func:`controller_step`.
    """
    e = X - Xdes
    e_d = Xd - Xdes_d
    s1 = e_d + vartheta * e
    Xr_d = Xdes_d - vartheta * e
    Xr_dd = Xdes_dd - vartheta * e_d
    A, B, J, G = model_matrices_from_jacobian(J, Jd, mass, I_P, M0, C0, mu, X, Xd)
    F_fb = -chi * switching_term(s1, width, switch_kind) - D_hat
    if use_kp:
        F_fb -= K_P * s1
    regressor = np.zeros(REGRESSOR_SIZE)
    if torque_map == MAP_PINV:
        F = A @ Xr_dd + B @ Xr_d - mu * weight_wrench + F_fb
        tau = -JT_pinv @ F
        return tau, tau.copy(), s1, tau / mu, True, regressor
    JG, th_r_d, th_r_dd = drive_reference_motion(J, Jd, G, X, Xd, Xr_d, Xr_dd, mu)
    M = platform_mass_matrix(mass, I_P, X)
    wrench = M @ Xr_dd - weight_wrench + F_fb / mu
    T, feasible = distribute_tensions(J, wrench, T_ref, T_min, T_max)
    tau_model = mu * T + M0 * th_r_dd + C0 * th_r_d
    planned = -(JG @ Xdes_d) / mu
    # the compensation's direction a lead ahead (the delay from this command to its torque:
    # it acts over the next period, through the torque loop), so that at a reversal it
    # switches when the drive's speed does, not 1.5 periods later; the lead is the planned
    # acceleration's alone (-(1/mu) J G X_d_ddot): the feedback's own acceleration would
    # make the compensation dither at a hold, where the plan's is zero
    planned_accel = -(JG @ Xdes_dd) / mu
    direction = np.tanh((th_r_d + friction_lead * planned_accel) / slip_speed)
    regressor[:NUM_DRIVES] = direction
    regressor[NUM_DRIVES:2 * NUM_DRIVES] = th_r_d
    # the planned motion alone (no feedback): whether the program makes each drive slide
    regressor[2 * NUM_DRIVES:] = planned
    tau = tau_model + friction_params[0] * direction + friction_params[1] * th_r_d
    if drive_damping > 0.0:
        th_rigid_d = -(JG @ Xd) / mu
        tau += drive_damping * (th_rigid_d - theta_dot_meas)
    if joint_speed_gain > 0.0:
        # clipped so that it never asks a wire for less than T_min or more than T_max
        # beyond the distribution's tension (a drive that lags its reference at the start
        # of an abrupt trajectory would otherwise pull its wire slack)
        tau += within_tension_bounds(joint_speed_gain * (th_r_d - theta_dot_meas), T, mu,
                                     T_min, T_max)
    return tau, tau_model, s1, T, feasible, regressor


@njit(cache=CACHE)
def controller_step(X, Xd, Xdes, Xdes_d, Xdes_dd, D_hat, theta_dot_meas, friction_params,
                    p_PA, p_WB, mass, I_P, weight_wrench, M0, C0, mu, vartheta, chi, K_P,
                    use_kp, switch_kind, width, torque_map, T_ref, T_min, T_max, slip_speed,
                    drive_damping, joint_speed_gain, friction_lead):
    """One sample of the control law.

    Parameters are the measured pose X and pose rate Xd (m, rad, m/s, rad/s),
    the desired pose and its two derivatives, the observer estimate D_hat
    (N m), the drives' measured speeds (rad/s), the identified friction
    parameters (2,) [Coulomb level N m, viscous correction N m s/rad] (see
    :func:`friction_identification_update`), the nominal model and the gains
    (``friction_lead``, s: the compensation's direction is that of the reference
    speed this long ahead along the plan, th_r_dot + friction_lead th_d_ddot with
    th_d_ddot = -(1/mu) J G X_d_ddot).

    Returns
    -------
    tau : (8,) motor torque command, N m (positive reels in)
    tau_model : (8,) the part of tau that the rigid model explains
        (-J^T tau_model = F); the drive-side friction compensation, drive-mode
        damping and joint-speed feedback are left out, so the observer, which
        is fed tau_model, estimates the friction the compensation leaves and
        does not count the compensation twice
    s1 : (6,) switching function
    T_cmd : (8,) wire tensions the law asks for, N (NaN-free; the
        pseudo-inverse map reports mu^-1 tau, the rigid-model tension)
    feasible : bool, tension distribution found T within bounds
    regressor : (24,) the friction compensation's regressor per drive,
        [tanh(theta_r_dot / slip) (8,); theta_r_dot (8,) rad/s;
        theta_d_dot (8,) rad/s]: the torque it adds is
        friction_params[0] * first + friction_params[1] * second; the third
        block is the planned motion's (theta_d_dot = -(1/mu) J G X_d_dot, no
        feedback), which says when the program makes the drives slide (zeros
        for the pseudo-inverse map, which compensates no friction)
    """
    J, Jd, _ = jacobian_and_rate(p_PA, p_WB, X, Xd)
    if torque_map == MAP_PINV:
        JT_pinv = np.linalg.pinv(J.T)
    else:
        # unused by the tension distribution; Fortran order like pinv's result, so
        # that JT_pinv has one array type (a mixed layout would change the BLAS path)
        JT_pinv = np.asfortranarray(np.empty((0, 0)))
    return control_law_from_jacobian(
        J, Jd, JT_pinv, X, Xd, Xdes, Xdes_d, Xdes_dd, D_hat, theta_dot_meas, friction_params,
        mass, I_P, weight_wrench, M0, C0, mu, vartheta, chi, K_P, use_kp, switch_kind, width,
        torque_map, T_ref, T_min, T_max, slip_speed, drive_damping, joint_speed_gain,
        friction_lead)


@njit(cache=CACHE)
def controller_step_tabulated(X, Xd, Xdes, Xdes_d, Xdes_dd, D_hat, theta_dot_meas,
                              friction_params, axes, grid_min, grid_step, n_points,
                              interpolation, lower, upper, J_tab, dJ_tab, JTpinv_tab,
                              dJTpinv_tab, mass, I_P, weight_wrench, M0, C0, mu, vartheta, chi,
                              K_P, use_kp, switch_kind, width, torque_map, T_ref, T_min, T_max,
                              slip_speed, drive_damping, joint_speed_gain, friction_lead):
    """:func:`controller_step` with J, J_dot and (J^T)^+ from a Jacobian table.

    The table arguments (``axes`` ... ``dJTpinv_tab``) are those of
    :func:`wdpr_hil.model.jacobian_tables.jacobian_table_lookup`, in that order
    (``JacobianTable.kernel_args()``); they replace p_PA and p_WB.  Returns
    the six results of :func:`controller_step` and ``in_range`` (bool):
    False when the pose left the table's bounds, in which case the results
    were computed at the pose clamped into the table and must not be used
    (the caller raises).
    """
    J, Jd, JT_pinv, in_range = jacobian_table_lookup(
        X, Xd, axes, grid_min, grid_step, n_points, interpolation, lower, upper,
        J_tab, dJ_tab, JTpinv_tab, dJTpinv_tab)
    tau, tau_model, s1, T, feasible, regressor = control_law_from_jacobian(
        J, Jd, JT_pinv, X, Xd, Xdes, Xdes_d, Xdes_dd, D_hat, theta_dot_meas, friction_params,
        mass, I_P, weight_wrench, M0, C0, mu, vartheta, chi, K_P, use_kp, switch_kind, width,
        torque_map, T_ref, T_min, T_max, slip_speed, drive_damping, joint_speed_gain,
        friction_lead)
    return tau, tau_model, s1, T, feasible, regressor, in_range


@njit(cache=CACHE)
def observer_gains(A, P, h, discretisation):
    """(Phi, L) of the sampled observer for the current A (see module doc)."""
    if discretisation == OBS_FORWARD:
        return h * (P @ np.linalg.inv(A)), P.copy()
    Phi = np.eye(6) - A @ np.linalg.inv(A + h * P)
    return Phi, (Phi @ A) / h


@njit(cache=CACHE)
def observer_update(A, B, J, z, Xd, tau, weight_wrench, mu, P, h, discretisation):
    """The observer sample given the model matrices A, B and J at the measured
    pose: returns (D_hat_k, z_{k+1}, Phi_k) (see :func:`observer_step`); Phi_k
    (6, 6) is the gain of the estimate's error map, D_hat_{k+1} = D_hat_k +
    Phi_k (D_k - D_hat_k)."""
    Phi, L = observer_gains(A, P, h, discretisation)
    D_hat = z + L @ Xd
    w = B @ Xd - mu * weight_wrench + J.T @ tau
    return D_hat, z + Phi @ (w - D_hat), Phi


@njit(cache=CACHE)
def friction_identification_update(state, Phi, J, D_hat, regressor, rate, hold, window,
                                   coulomb_max, viscous_max, identify_viscous, highpass,
                                   sliding_speed, h):
    """One sample of the on-line friction identification; returns the next state.

    The controller adds theta_hat[0] tanh(th_r_dot / slip) + theta_hat[1]
    th_r_dot to every drive's torque (``regressor`` (16,) holds both factors,
    see :func:`controller_step`) and feeds the observer only the model torque.
    What the compensation leaves of the drives' true Coulomb level f_c and
    viscous error dc therefore shows in the disturbance the observer
    estimates, D_k = phi_k (theta - theta_hat_k) + (the rest), with
    phi_k = J^T [tanh(th_r_dot / slip), th_r_dot] (6, 2).  The estimate
    follows D through the observer's own error map, D_hat_{k+1} = D_hat_k +
    Phi_k (D_k - D_hat_k) (:func:`observer_update`), so comparing D_hat with
    phi theta directly would see the observer's lag as a parameter error
    (an on-line identification on the raw regressor overshoots).  Instead both
    the regressor and the applied compensation pass through the same map
    (filtered regressor, the swapping lemma of adaptive control):

        psi_{k+1} = psi_k + Phi_k (phi_k - psi_k),
        zeta_{k+1} = zeta_k + Phi_k (phi_k theta_hat_k - zeta_k),

    and y_k = D_hat_k + zeta_k = psi_k theta + (filtered rest), a linear
    regression with no lag.  A damped Gauss-Newton step,
    theta_hat += h rate (psi^T psi + floor I)^-1 psi^T (y - psi theta_hat),
    projected onto [0, coulomb_max] x [-viscous_max, viscous_max], converges at
    ``rate`` (1/s) where the motion excites both columns; the floor
    (``REGRESSOR_FLOOR`` ||J||_F^2) stops it where it does not.  After any
    drive's reference speed changes sign the drive sticks for a few periods
    and tanh(...) is not its friction's direction, so the step pauses for
    ``hold`` s (the filters keep running), and with ``window`` > 0 it runs only for
    ``window`` s after that, so that what drifts between two reversals does not move
    the estimate.  Reversals, and whether the drives slide at all, are read from the
    planned motion (``regressor``'s third block): the step runs only while the
    program moves every drive faster than ``sliding_speed`` (rad/s), so a hold of a
    test program, where the drives stick and the feedback dithers about zero, never
    moves the estimate, and a start from rest counts as a reversal.  ``identify_viscous`` False keeps
    theta_hat[1] at its initial value and steps theta_hat[0] alone.

    ``highpass`` in [0, 1): when > 0, y and psi are high-passed before the step
    (x - lowpass(x), lowpass x_{k+1} = x_k + highpass (x_k' - x_k), i.e. a corner
    at -ln(1 - highpass) / h rad/s).  A slow disturbance that is not friction
    (an aerodynamic load, a mass or inertia error) lies along the regressor between
    two reversals and would be taken for friction; high-passed, the regression sees
    what changes at the start and at each reversal, where the friction's direction
    flips and the rest does not.

    ``regressor`` (REGRESSOR_SIZE,) is the controller's (:func:`controller_step`).
    ``state`` (ID_STATE_SIZE,) is laid out as the ``ID_*`` offsets say;
    ``Phi`` (6, 6) and ``D_hat`` (6,) N m are the observer's of this sample,
    ``J`` (8, 6) the Jacobian at the measured pose, ``h`` the period, s.
    """
    nxt = state.copy()
    theta = state[ID_PARAMS:ID_PARAMS + 2].copy()
    psi = state[ID_PSI:ID_ZETA].copy().reshape((6, 2))
    zeta = state[ID_ZETA:ID_SIGNS].copy()
    phi = np.empty((6, 2))
    phi[:, 0] = J.T @ regressor[:NUM_DRIVES]
    phi[:, 1] = J.T @ regressor[NUM_DRIVES:2 * NUM_DRIVES]
    # The drives slide when the planned motion moves each of them faster than
    # ``sliding_speed`` (third block of the regressor: the program's speeds, not the
    # feedback's).  A drive that the program holds still (a hold, near a reversal) or
    # creeps (a few encoder counts a period: stick-slip) does not follow its Coulomb
    # level times tanh(th_r_dot / slip): its friction is static, of any value up to
    # breakaway, while tanh(...) follows the feedback's dither, so the regression would
    # read the stuck drive's load (the wind's) as friction.  The clock restarts while any
    # drive is below the speed and when one passes it the other way (a reversal), so a
    # start from rest counts as a reversal.
    planned = regressor[2 * NUM_DRIVES:]
    signs = state[ID_SIGNS:ID_SINCE].copy()
    all_sliding = True
    for i in range(NUM_DRIVES):
        if abs(planned[i]) > sliding_speed:
            signs[i] = np.sign(planned[i])
        else:
            all_sliding = False
    if not all_sliding or np.any(signs != state[ID_SIGNS:ID_SINCE]):
        nxt[ID_SINCE] = 0.0
    else:
        nxt[ID_SINCE] = state[ID_SINCE] + h
    nxt[ID_SIGNS:ID_SINCE] = signs
    y = D_hat + zeta
    regression = psi.copy()
    if highpass > 0.0:
        slow_y = state[ID_SLOW_Y:ID_SLOW_PSI].copy()
        slow_psi = state[ID_SLOW_PSI:ID_STATE_SIZE].copy().reshape((6, 2))
        nxt[ID_SLOW_Y:ID_SLOW_PSI] = slow_y + highpass * (y - slow_y)
        nxt[ID_SLOW_PSI:ID_STATE_SIZE] = (slow_psi + highpass * (psi - slow_psi)).ravel()
        y = y - slow_y
        regression = psi - slow_psi
    updated = theta.copy()
    since = nxt[ID_SINCE]
    if rate > 0.0 and since >= hold and (window <= 0.0 or since < hold + window):
        residual = y - regression @ theta
        floor = REGRESSOR_FLOOR * np.sum(J * J)
        if identify_viscous:
            N = regression.T @ regression + floor * np.eye(2)
            updated += h * rate * np.linalg.solve(N, regression.T @ residual)
        else:
            column = np.ascontiguousarray(regression[:, 0])
            updated[0] += h * rate * (column @ residual) / (column @ column + floor)
        updated[0] = min(coulomb_max, max(0.0, updated[0]))
        updated[1] = min(viscous_max, max(-viscous_max, updated[1]))
    nxt[ID_PARAMS:ID_PARAMS + 2] = updated
    # the filters advance with the compensation applied from this sample on (theta)
    nxt[ID_PSI:ID_ZETA] = (psi + Phi @ (phi - psi)).ravel()
    nxt[ID_ZETA:ID_SIGNS] = zeta + Phi @ (phi @ theta - zeta)
    return nxt


@njit(cache=CACHE)
def observer_step(z, X, Xd, tau, p_PA, p_WB, mass, I_P, weight_wrench, M0, C0, mu,
                  P, h, discretisation):
    """One observer sample: returns (D_hat_k, z_{k+1}, Phi_k, J_k), the last two for
    :func:`friction_identification_update`.

    ``tau`` (8,) N m is the model torque (see :func:`controller_step`) of the
    command applied from this sample to the next.
    """
    A, B, J, G = model_matrices(p_PA, p_WB, mass, I_P, M0, C0, mu, X, Xd)
    D_hat, z_next, Phi = observer_update(A, B, J, z, Xd, tau, weight_wrench, mu, P, h,
                                         discretisation)
    return D_hat, z_next, Phi, J


@njit(cache=CACHE)
def observer_step_tabulated(z, X, Xd, tau, axes, grid_min, grid_step, n_points,
                            interpolation, lower, upper, J_tab, dJ_tab, JTpinv_tab,
                            dJTpinv_tab, mass, I_P, weight_wrench, M0, C0, mu, P, h,
                            discretisation):
    """:func:`observer_step` with J and J_dot from a Jacobian table.

    The table arguments replace p_PA and p_WB as in
    :func:`controller_step_tabulated`.  Returns (D_hat_k, z_{k+1}, Phi_k, J_k, in_range);
    when ``in_range`` is False the pose left the table and the results must
    not be used.
    """
    J, Jd, _, in_range = jacobian_table_lookup(
        X, Xd, axes, grid_min, grid_step, n_points, interpolation, lower, upper,
        J_tab, dJ_tab, JTpinv_tab, dJTpinv_tab)
    A, B, J, G = model_matrices_from_jacobian(J, Jd, mass, I_P, M0, C0, mu, X, Xd)
    D_hat, z_next, Phi = observer_update(A, B, J, z, Xd, tau, weight_wrench, mu, P, h,
                                         discretisation)
    return D_hat, z_next, Phi, J, in_range
