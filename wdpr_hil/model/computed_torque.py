"""Computed-torque PD law (CTC): the textbook baseline beside the backstepping law.

The law CASPR calls ``ComputedTorqueController`` (Lau et al., CASPR: the commanded
acceleration of a PD on the pose error, resolved by the inverse dynamics of the
rigid model), in the consistent-sign model of :mod:`wdpr_hil.model.nominal_model`
and with the backstepping law's own tension distribution and drive-side torque map
(:func:`wdpr_hil.model.control_law.control_law_from_jacobian`, ``tension_distribution``):

    e = X - X_d
    a = X_d_ddot - K_d e_dot - K_p e                     (commanded pose acceleration)
    w = M(X) a + N(X, X_dot) - w_g = -J^T T,  T in [T_min, T_max], nearest T_ref
    tau = mu T + M0 th_ddot + C0 th_dot,
    th_dot = -(1/mu) J G X_dot,  th_ddot = -(1/mu) (J G a + (J_dot G + J G_dot) X_dot)

so that, while the tension distribution is feasible, -J^T tau = A a + B X_dot + c_g
+ mu N: the full inverse dynamics of eq. (16) with D = -mu N (the platform's
Coriolis, centrifugal and Euler-rate terms, which the backstepping law leaves to the
observer), and on the rigid, friction-free model the error obeys
e_ddot + K_d e_dot + K_p e = 0.

What it leaves out, on purpose (it is the textbook baseline): no disturbance
observer (its estimate is not an input of the law), no friction compensation, no
drive-mode damping.  The gain file refuses those drive-side terms with
``controller: computed_torque`` (:mod:`wdpr_hil.config.gains`).

The reported error combination (the ``sliding_surface`` output) is
s = e_dot + K_d^-1 K_p e: the PD's feedback K_d e_dot + K_p e = K_d s, in the units
of the backstepping law's s1 (pose units per s).
"""

from numba import njit

from wdpr_hil.model.jacobian_tables import jacobian_table_lookup
from wdpr_hil.model.kinematics import CACHE, pose_rate_matrix
from wdpr_hil.model.nominal_model import (drive_reference_motion, jacobian_and_rate,
                                          platform_coriolis, platform_mass_matrix)
from wdpr_hil.model.tension_distribution import distribute_tensions


@njit(cache=CACHE)
def commanded_acceleration(X, Xd, Xdes, Xdes_d, Xdes_dd, K_p, K_d):
    """a = X_d_ddot + K_d (X_d_dot - X_dot) + K_p (X_d - X), m/s^2 and rad/s^2.

    ``K_p`` (6,) 1/s^2 and ``K_d`` (6,) 1/s are the diagonals of the PD gains.
    """
    return Xdes_dd - K_d * (Xd - Xdes_d) - K_p * (X - Xdes)


@njit(cache=CACHE)
def computed_torque_wrench(X, Xd, a, mass, I_P, weight_wrench):
    """w = M(X) a + N(X, X_dot) - w_g (6,), N and N m about P in W: the wrench the
    wires must give the platform (-J^T T = w) for the pose acceleration ``a``."""
    return (platform_mass_matrix(mass, I_P, X) @ a + platform_coriolis(I_P, X, Xd)
            - weight_wrench)


@njit(cache=CACHE)
def computed_torque_from_jacobian(J, Jd, X, Xd, Xdes, Xdes_d, Xdes_dd, mass, I_P,
                                  weight_wrench, M0, C0, mu, K_p, K_d, T_ref, T_min, T_max):
    """The body of the computed-torque law, given J and J_dot at pose X.

    ``J`` (8, 6) is the twist Jacobian and ``Jd`` (8, 6) its rate along Xd
    (1/s, m/s); :func:`computed_torque_step` computes them from the geometry,
    :func:`computed_torque_step_tabulated` takes them from a Jacobian table.  The
    other arguments and the returns are those of :func:`computed_torque_step`.
    """
    a = commanded_acceleration(X, Xd, Xdes, Xdes_d, Xdes_dd, K_p, K_d)
    wrench = computed_torque_wrench(X, Xd, a, mass, I_P, weight_wrench)
    T, feasible = distribute_tensions(J, wrench, T_ref, T_min, T_max)
    _, th_d, th_dd = drive_reference_motion(J, Jd, pose_rate_matrix(X), X, Xd, Xd, a, mu)
    tau = mu * T + M0 * th_dd + C0 * th_d
    s = (Xd - Xdes_d) + (K_p / K_d) * (X - Xdes)
    return tau, s, T, feasible


@njit(cache=CACHE)
def computed_torque_step(X, Xd, Xdes, Xdes_d, Xdes_dd, p_PA, p_WB, mass, I_P, weight_wrench,
                         M0, C0, mu, K_p, K_d, T_ref, T_min, T_max):
    """One sample of the computed-torque law.

    Parameters
    ----------
    X, Xd : (6,) measured pose (m, rad) and pose rate (m/s, rad/s)
    Xdes, Xdes_d, Xdes_dd : (6,) desired pose and its two derivatives
    p_PA, p_WB : (8, 3) wire anchors on the platform (in P) and the frame (in W), m
    mass, I_P, weight_wrench : platform mass (kg), inertia in P (kg m^2), weight
        wrench [f; m about P] in W (N, N m)
    M0, C0, mu : drive inertia (kg m^2), viscous friction (N m s/rad), transmission (m/rad)
    K_p, K_d : (6,) PD gain diagonals, 1/s^2 and 1/s
    T_ref, T_min, T_max : tension distribution's reference and bounds, N

    Returns
    -------
    tau : (8,) motor torque command, N m (positive reels in); all of it is the
        rigid model's (the ``model_torque`` the observer is fed)
    s : (6,) reported error combination e_dot + K_d^-1 K_p e, pose units per s
    T_cmd : (8,) wire tensions the law asks for, N
    feasible : bool, the tension distribution found T within bounds
    """
    J, Jd, _ = jacobian_and_rate(p_PA, p_WB, X, Xd)
    return computed_torque_from_jacobian(J, Jd, X, Xd, Xdes, Xdes_d, Xdes_dd, mass, I_P,
                                         weight_wrench, M0, C0, mu, K_p, K_d, T_ref, T_min,
                                         T_max)


@njit(cache=CACHE)
def computed_torque_step_tabulated(X, Xd, Xdes, Xdes_d, Xdes_dd, axes, grid_min, grid_step,
                                   n_points, interpolation, lower, upper, J_tab, dJ_tab,
                                   JTpinv_tab, dJTpinv_tab, mass, I_P, weight_wrench, M0, C0,
                                   mu, K_p, K_d, T_ref, T_min, T_max):
    """:func:`computed_torque_step` with J and J_dot from a Jacobian table.

    The table arguments (``axes`` ... ``dJTpinv_tab``, ``JacobianTable.kernel_args()``)
    replace p_PA and p_WB.  Returns the four results of :func:`computed_torque_step`
    and ``in_range`` (bool): False when the pose left the table, in which case the
    results must not be used (the caller raises).
    """
    J, Jd, _, in_range = jacobian_table_lookup(
        X, Xd, axes, grid_min, grid_step, n_points, interpolation, lower, upper,
        J_tab, dJ_tab, JTpinv_tab, dJTpinv_tab)
    tau, s, T, feasible = computed_torque_from_jacobian(
        J, Jd, X, Xd, Xdes, Xdes_d, Xdes_dd, mass, I_P, weight_wrench, M0, C0, mu, K_p, K_d,
        T_ref, T_min, T_max)
    return tau, s, T, feasible, in_range
