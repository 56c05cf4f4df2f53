"""The controller's nominal model, eq. (1)-(8) of the paper with consistent signs.

Derivation (the full text is ``docs/model.md``)
-----------------------------------------------
Convention: positive motor torque *reels the wire in*; tension opposes it.
The motor angle theta_m grows when the wire is reeled in, so

    L_dot = -mu theta_m_dot                                  (paper eq. 3: +mu)

Drive i (paper eq. 1, first line, unchanged):

    M0 theta_m_ddot + C0 theta_m_dot + mu T = tau + tau_1

Platform (paper eq. 1, second line, twist/wrench coordinates about P):

    M(X) X_ddot + N(X, X_dot) - w_g - w_e = -J^T T

with M(X) = blkdiag(m I, I_W H), I_W = R I_P R^T, and
N = [0; I_W H_dot Q_dot + w x (I_W w)].  Eliminating T with
theta_m_dot = -(1/mu) J G X_dot and multiplying by mu gives

    A(X) X_ddot + B(X, X_dot) X_dot + mu (N - w_g - w_e) = -J^T (tau + tau_1)

    A(X) = mu M(X) + (1/mu) J^T M0 J G
    B(X, X_dot) = (1/mu) J^T (M0 (J_dot G + J G_dot) + C0 J G)

The printed eq. (5)-(7) have ``M - J^T M0 J G / mu^2`` (drive inertia
*subtracting* from the platform's) because eq. (3) states L_dot = +mu
theta_m_dot while eq. (1) has tension opposing positive torque; the two cannot
hold together.  With one convention the drive inertia adds, A is positive
definite on the workspace (A is not symmetric: G and H are not), and the
torque enters as ``-J^T tau``.

In the form the observer and the controller use (the paper's eq. 16):

    A X_ddot + B X_dot + c_g = -J^T tau + D,   c_g = -mu w_g,

where D collects -mu N, mu w_e, -J^T tau_1, friction and all model errors
(the paper's tau_d = J^T tau_1 + mu N - mu w_e enters with the opposite sign).

The kernels are scalarised numba code that allocates only its results and a
little work space per call (see :mod:`wdpr_hil.model.kinematics`); the products
with G and G_dot use their block structure (identity / zero translational
blocks) instead of full 6x6 products.
"""

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import (CACHE, cross3, euler_rate_matrix_dot_into,
                                 euler_rate_matrix_into, jacobian_from_geometry_into,
                                 matvec3, pose_rate_matrix, pose_rate_matrix_dot,
                                 rotation_zyx_into, wire_geometry_into,
                                 wire_jacobian_dot_into)


@njit(cache=CACHE)
def inertia_world_into(R, I_P, I_W):
    """Write I_W = (R I_P) R^T (kg m^2, in W) into I_W (3, 3).

    All nine entries are computed (not mirrored), as ``R @ I_P @ R.T`` does,
    so I_W is symmetric to rounding only.
    """
    for j in range(3):
        a0 = R[j, 0] * I_P[0, 0] + R[j, 1] * I_P[1, 0] + R[j, 2] * I_P[2, 0]
        a1 = R[j, 0] * I_P[0, 1] + R[j, 1] * I_P[1, 1] + R[j, 2] * I_P[2, 1]
        a2 = R[j, 0] * I_P[0, 2] + R[j, 1] * I_P[1, 2] + R[j, 2] * I_P[2, 2]
        for k in range(3):
            I_W[j, k] = a0 * R[k, 0] + a1 * R[k, 1] + a2 * R[k, 2]


@njit(cache=CACHE)
def matmul3_into(A, B, C):
    """Write C = A @ B for (3, 3) arrays (C must not alias A or B)."""
    for j in range(3):
        for k in range(3):
            C[j, k] = A[j, 0] * B[0, k] + A[j, 1] * B[1, k] + A[j, 2] * B[2, k]


@njit(cache=CACHE)
def platform_mass_matrix(mass, I_P, X):
    """M(X) = blkdiag(m I3, I_W H): maps the pose acceleration to the
    wrench-space inertial force when the Euler-rate terms are in N (kg, kg m^2)."""
    work = np.empty((3, 3, 3))
    R, I_W, H = work[0], work[1], work[2]
    rotation_zyx_into(X[3:], R)
    inertia_world_into(R, I_P, I_W)
    euler_rate_matrix_into(X[3:], H)
    M = np.zeros((6, 6))
    for k in range(3):
        M[k, k] = mass
    matmul3_into(I_W, H, M[3:, 3:])
    return M


@njit(cache=CACHE)
def platform_coriolis(I_P, X, Xd):
    """N(X, X_dot) = [0; I_W H_dot Q_dot + w x (I_W w)], N and N m."""
    work = np.empty((4, 3, 3))
    R, I_W, H, Hd = work[0], work[1], work[2], work[3]
    rotation_zyx_into(X[3:], R)
    inertia_world_into(R, I_P, I_W)
    euler_rate_matrix_into(X[3:], H)
    euler_rate_matrix_dot_into(X[3:], Xd[3:], Hd)
    rd, pd, yd = Xd[3], Xd[4], Xd[5]
    wx, wy, wz = matvec3(H, rd, pd, yd)
    Iwx, Iwy, Iwz = matvec3(I_W, wx, wy, wz)
    hx, hy, hz = matvec3(Hd, rd, pd, yd)
    ax, ay, az = matvec3(I_W, hx, hy, hz)
    gx, gy, gz = cross3(wx, wy, wz, Iwx, Iwy, Iwz)
    out = np.zeros(6)
    out[3], out[4], out[5] = ax + gx, ay + gy, az + gz
    return out


@njit(cache=CACHE)
def jacobian_and_rate(p_PA, p_WB, X, Xd):
    """J, J_dot and R_WP from one evaluation of the wire geometry.

    Returns
    -------
    J : (8, 6) twist Jacobian, 1 and m (L_dot = J [v; w])
    Jd : (8, 6) dJ/dt along the pose rate Xd, 1/s and m/s
    R : (3, 3) R_WP of pose X
    """
    n = p_PA.shape[0]
    R = np.empty((3, 3))
    L = np.empty(n)
    ur = np.empty((2, n, 3))
    u, r = ur[0], ur[1]
    wire_geometry_into(p_PA, p_WB, X, R, L, u, r)
    J = np.empty((n, 6))
    jacobian_from_geometry_into(u, r, J)
    Jd = np.empty((n, 6))
    wire_jacobian_dot_into(L, u, r, X, Xd, Jd)
    return J, Jd, R


@njit(cache=CACHE)
def model_matrices_given_rotation(J, Jd, R, mass, I_P, M0, C0, mu, X, Xd):
    """A, B and G of eq. (8) from J, J_dot and R_WP (see :func:`model_matrices`).

    The one implementation of the model matrices: :func:`model_matrices`
    (J, J_dot from the geometry) and :func:`model_matrices_from_jacobian`
    (J, J_dot given, e.g. from a Jacobian table) both end here.
    """
    n = J.shape[0]
    # work space, allocated once: 3x3 I_W, Hd, I_W H; rows of JG = J G and
    # E = M0 (J_dot G + J G_dot) + C0 J G
    m3 = np.empty((3, 3, 3))
    I_W, Hd, IH = m3[0], m3[1], m3[2]
    rows = np.empty((2, n, 6))
    JG, E = rows[0], rows[1]
    G = pose_rate_matrix(X)
    H = G[3:, 3:]
    euler_rate_matrix_dot_into(X[3:], Xd[3:], Hd)
    for i in range(n):
        for k in range(3):
            # translational columns: G = I, G_dot = 0 there
            JG[i, k] = J[i, k]
            E[i, k] = M0 * Jd[i, k] + C0 * J[i, k]
        for k in range(3):
            # rotational columns: G = H, G_dot = H_dot there
            jg = J[i, 3] * H[0, k] + J[i, 4] * H[1, k] + J[i, 5] * H[2, k]
            jdg = Jd[i, 3] * H[0, k] + Jd[i, 4] * H[1, k] + Jd[i, 5] * H[2, k]
            jgd = J[i, 3] * Hd[0, k] + J[i, 4] * Hd[1, k] + J[i, 5] * Hd[2, k]
            JG[i, 3 + k] = jg
            E[i, 3 + k] = M0 * (jdg + jgd) + C0 * jg
    # platform part mu M(X) = mu blkdiag(m I3, I_W H), then the sums over wires
    inertia_world_into(R, I_P, I_W)
    matmul3_into(I_W, H, IH)
    A = np.empty((6, 6))
    B = np.empty((6, 6))
    scale = M0 / mu
    for a in range(6):
        for b in range(6):
            jtjg = 0.0
            jte = 0.0
            for i in range(n):
                jtjg += J[i, a] * JG[i, b]
                jte += J[i, a] * E[i, b]
            if a < 3 and b < 3:
                Mab = mass if a == b else 0.0
            elif a >= 3 and b >= 3:
                Mab = IH[a - 3, b - 3]
            else:
                Mab = 0.0
            A[a, b] = mu * Mab + scale * jtjg
            B[a, b] = jte / mu
    return A, B, G


@njit(cache=CACHE)
def model_matrices(p_PA, p_WB, mass, I_P, M0, C0, mu, X, Xd):
    """A(X) and B(X, X_dot) of the consistent-sign eq. (8); also J and G.

    Returns
    -------
    A : (6, 6) effective inertia, N m s^2 per pose unit
    B : (6, 6) effective damping, N m s per pose unit
    J : (8, 6) twist Jacobian
    G : (6, 6) pose-rate matrix
    """
    J, Jd, R = jacobian_and_rate(p_PA, p_WB, X, Xd)
    A, B, G = model_matrices_given_rotation(J, Jd, R, mass, I_P, M0, C0, mu, X, Xd)
    return A, B, J, G


@njit(cache=CACHE)
def model_matrices_from_jacobian(J, Jd, mass, I_P, M0, C0, mu, X, Xd):
    """:func:`model_matrices` with J and J_dot given instead of computed.

    Parameters
    ----------
    J : (8, 6) twist Jacobian at pose X (e.g. from a Jacobian table)
    Jd : (8, 6) dJ/dt along the pose rate Xd, 1/s and m/s
    mass, I_P, M0, C0, mu : nominal model (kg, kg m^2 in P, kg m^2, N m s/rad, m/rad)
    X, Xd : (6,) pose (m, rad) and pose rate (m/s, rad/s)

    Returns
    -------
    A, B, J, G as :func:`model_matrices` (J is the given array); identical
    to :func:`model_matrices` when J and Jd are the geometric ones.
    """
    R = np.empty((3, 3))
    rotation_zyx_into(X[3:], R)
    A, B, G = model_matrices_given_rotation(J, Jd, R, mass, I_P, M0, C0, mu, X, Xd)
    return A, B, J, G


@njit(cache=CACHE)
def drive_reference_motion(J, Jd, G, X, Xd, Xr_d, Xr_dd, mu):
    """The motor speeds and accelerations of a reference pose motion (rigid wires).

    With theta_m_dot = -(1/mu) J G X_dot (the drives' side of eq. 3):

        th_r_dot = -(1/mu) J G X_r_dot
        th_r_ddot = -(1/mu) (J G X_r_ddot + (J_dot G + J G_dot) X_r_dot)

    the time derivative taken along the measured motion (J_dot, G_dot along X_dot).
    The drive-side half of the torque map ``tau = mu T + M0 th_r_ddot + C0 th_r_dot``
    that the backstepping law (X_r: its reference motion) and the computed-torque
    law (X_r_dot = X_dot, X_r_ddot = its commanded acceleration) share.

    Parameters
    ----------
    J, Jd : (8, 6) twist Jacobian (1, m) and its rate along Xd (1/s, m/s)
    G : (6, 6) pose-rate matrix at X (:func:`pose_rate_matrix`)
    X, Xd : (6,) measured pose (m, rad) and pose rate (m/s, rad/s)
    Xr_d, Xr_dd : (6,) reference pose rate (m/s, rad/s) and acceleration
        (m/s^2, rad/s^2)
    mu : transmission, m/rad

    Returns
    -------
    JG : (8, 6) J G, wire-length rate per pose rate (m per pose unit)
    th_r_d : (8,) reference motor speeds, rad/s (positive reels in)
    th_r_dd : (8,) reference motor accelerations, rad/s^2
    """
    JG = J @ G
    Gd = pose_rate_matrix_dot(X, Xd)
    th_r_d = -(JG @ Xr_d) / mu
    th_r_dd = -(JG @ Xr_dd + (Jd @ G + J @ Gd) @ Xr_d) / mu
    return JG, th_r_d, th_r_dd


def gravity_term(rig):
    """c_g = -mu w_g (6,), N m: the gravity term on the left of eq. (16)."""
    return -rig.mu * rig.weight_wrench


def effective_inertia(rig, X):
    """A(X) (6, 6) of the consistent-sign model at pose X."""
    X = np.asarray(X, dtype=float)
    A, _, _, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, X, np.zeros(6))
    return A


def effective_damping(rig, X, X_dot):
    """B(X, X_dot) (6, 6) of the consistent-sign model."""
    _, B, _, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, np.asarray(X, dtype=float),
                                np.asarray(X_dot, dtype=float))
    return B


def coriolis_term(rig, X, X_dot):
    """N(X, X_dot) (6,), N and N m."""
    return platform_coriolis(rig.inertia_P_kg_m2, np.asarray(X, dtype=float),
                             np.asarray(X_dot, dtype=float))


def inverse_dynamics_torque_residual(rig, X, X_dot, X_ddot, tau):
    """Residual of eq. (16) with D = -mu N (no other disturbance): A X_ddot + B X_dot + c_g + mu N + J^T tau.

    Zero (to rounding) for a motion of the rigid, friction-free model driven
    by ``tau`` (N m); used by tests to check the plant against the model.
    """
    X, Xd, Xdd = (np.asarray(a, dtype=float) for a in (X, X_dot, X_ddot))
    A, B, J, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, X, Xd)
    return (A @ Xdd + B @ Xd + gravity_term(rig) + rig.mu * coriolis_term(rig, X, Xd)
            + J.T @ np.asarray(tau, dtype=float))
