"""Plant physics kernels: the mechanism that the controller's model simplifies.

Two models, both integrated with fixed sub-steps inside one call per control
period (numba-compiled, so one Drake callback covers a whole period):

``elastic`` (default)
    The platform is a rigid body with full rotational dynamics (world-frame
    inertia R I_P R^T, gyroscopic term w x I w), state p_WP, quaternion
    q_WP, v_WP, w_WP.  Each wire is a unilateral spring-damper between its
    drum and its attachment point: stretch = L_geo - L_rest with rest length
    L_rest = L_rest0 - mu theta_m and stiffness k = EA / (L_rest + l_drum);
    tension = max(0, k stretch + c stretch_rate) while stretched, 0 when slack.
    Each drive rotor (M0, C0, Coulomb friction) is driven by the applied
    torque against mu T.  Coulomb friction is integrated implicitly (stick
    when the impulse of the other torques cannot overcome it), so it does not
    need tiny steps.  Semi-implicit (symplectic) Euler: per sub-step the drive
    and platform velocities from the forces at the old positions (implicit
    Coulomb stick/slip per drive), then positions and quaternion with the new
    velocities.  ``elastic_step`` allocates its work arrays once per call and
    solves I_W w_dot = m - w x I_W w with the adjugate of the 3x3 I_W.

``bilateral_rigid``
    The paper's own assumption: rigid wires that can push as well as pull, so
    the motor angles follow the pose.  Integrates the consistent-sign eq. (16)
    ``A X_ddot = -J^T (tau + tau_f) - B X_dot - c_g - mu N`` with the drive
    Coulomb friction as tau_f, by semi-implicit Euler.

The rotor inertia sits in this integrator rather than in the drive system:
rotor and platform are coupled through stiff wires (modes of 200-900 rad/s),
and splitting them across a 1 ms exchange would integrate that coupling
explicitly and change its damping.  The servo electronics (torque loop,
saturation, encoders) are the ``MotorDrives`` system.
"""

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import (CACHE, cross3, dot3, euler_rate_matrix, matvec3,
                                 pose_rate_matrix_dot, solve3, wire_jacobian_dot_kernel,
                                 wire_vectors_into)
from wdpr_hil.model.nominal_model import inertia_world_into, model_matrices, platform_coriolis

# Layout of the elastic mechanism state.
E_P, E_Q, E_V, E_W, E_TH, E_THD, E_SIZE = 0, 3, 7, 10, 13, 21, 29
# Layout of the rigid mechanism state.
R_X, R_XD, R_SIZE = 0, 6, 12


@njit(cache=CACHE)
def quat_to_rotation_into(q, R):
    """Write R_WP of a unit quaternion q = (w, x, y, z) into R (3, 3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=CACHE)
def quat_to_rotation(q):
    """R_WP from a unit quaternion q = (w, x, y, z)."""
    R = np.empty((3, 3))
    quat_to_rotation_into(q, R)
    return R


@njit(cache=CACHE)
def rpy_to_quat(rpy):
    """Unit quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(rpy[0] / 2), np.sin(rpy[0] / 2)
    cp, sp = np.cos(rpy[1] / 2), np.sin(rpy[1] / 2)
    cy, sy = np.cos(rpy[2] / 2), np.sin(rpy[2] / 2)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q


@njit(cache=CACHE)
def rotation_to_rpy(R):
    """ZYX roll, pitch, yaw (rad) of R_WP (pitch in [-pi/2, pi/2])."""
    out = np.empty(3)
    s = -R[2, 0]
    s = min(1.0, max(-1.0, s))
    out[1] = np.arcsin(s)
    out[0] = np.arctan2(R[2, 1], R[2, 2])
    out[2] = np.arctan2(R[1, 0], R[0, 0])
    return out


@njit(cache=CACHE, error_model="numpy")
def quat_integrate_world_into(q, w, h, out):
    """Write q advanced by a world-frame angular velocity w (rad/s) over h (s)
    into out (4,); out may be q itself."""
    wx, wy, wz = w[0], w[1], w[2]
    w_norm = np.sqrt(dot3(wx, wy, wz, wx, wy, wz))
    angle = w_norm * h
    if angle < 1e-12:
        d0 = 1.0
        d1, d2, d3 = 0.5 * wx * h, 0.5 * wy * h, 0.5 * wz * h
    else:
        half = np.sin(angle / 2)
        d0 = np.cos(angle / 2)
        d1, d2, d3 = wx / w_norm * half, wy / w_norm * half, wz / w_norm * half
    # q_new = dq (x) q  (world-frame increment on the left)
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    o0 = d0 * q0 - d1 * q1 - d2 * q2 - d3 * q3
    o1 = d0 * q1 + d1 * q0 + d2 * q3 - d3 * q2
    o2 = d0 * q2 - d1 * q3 + d2 * q0 + d3 * q1
    o3 = d0 * q3 + d1 * q2 - d2 * q1 + d3 * q0
    norm = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2 + o3 * o3)
    out[0], out[1], out[2], out[3] = o0 / norm, o1 / norm, o2 / norm, o3 / norm


@njit(cache=CACHE)
def quat_integrate_world(q, w, h):
    """q advanced by a world-frame angular velocity w (rad/s) over h (s)."""
    out = np.empty(4)
    quat_integrate_world_into(q, w, h, out)
    return out


@njit(cache=CACHE)
def elastic_pose_and_rates(s):
    """Pose X (6,) and pose rate X_dot (6,) of an elastic mechanism state."""
    R = quat_to_rotation(s[E_Q:E_Q + 4])
    X = np.empty(6)
    X[:3] = s[E_P:E_P + 3]
    X[3:] = rotation_to_rpy(R)
    Xd = np.empty(6)
    Xd[:3] = s[E_V:E_V + 3]
    Xd[3:] = np.linalg.solve(euler_rate_matrix(X[3:]), s[E_W:E_W + 3])
    return X, Xd


@njit(cache=CACHE)
def wire_tensions_into(L_geo, L_geo_dot, theta, theta_dot, L_rest0, mu, EA, l_drum,
                       c_wire, T):
    """Write the tensions of :func:`wire_tensions` into T (n,)."""
    for i in range(L_geo.shape[0]):
        L_rest = L_rest0[i] - mu * theta[i]
        stretch = L_geo[i] - L_rest
        if stretch > 0.0:
            k = EA / (L_rest + l_drum)
            rate = L_geo_dot[i] + mu * theta_dot[i]
            T[i] = max(0.0, k * stretch + c_wire * rate)
        else:
            T[i] = 0.0


@njit(cache=CACHE)
def wire_tensions(L_geo, L_geo_dot, theta, theta_dot, L_rest0, mu, EA, l_drum, c_wire):
    """Unilateral spring-damper tensions (N) of the elastic wires."""
    T = np.empty(L_geo.shape[0])
    wire_tensions_into(L_geo, L_geo_dot, theta, theta_dot, L_rest0, mu, EA, l_drum, c_wire,
                       T)
    return T


@njit(cache=CACHE)
def elastic_wire_state_into(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire,
                            R, L, L_dot, T, u, r):
    """:func:`elastic_wire_state` written into L, T, u, r; R (3, 3) receives
    R_WP and L_dot (n,) the geometric length rates (m/s)."""
    n = p_PA.shape[0]
    quat_to_rotation_into(s[E_Q:E_Q + 4], R)
    wire_vectors_into(p_PA, p_WB, s[E_P], s[E_P + 1], s[E_P + 2], R, L, u, r)
    vx, vy, vz = s[E_V], s[E_V + 1], s[E_V + 2]
    wx, wy, wz = s[E_W], s[E_W + 1], s[E_W + 2]
    for i in range(n):
        # velocity of A_i: v + w x r_i; the wire shortens along u_i
        cx, cy, cz = cross3(wx, wy, wz, r[i, 0], r[i, 1], r[i, 2])
        L_dot[i] = dot3(-u[i, 0], -u[i, 1], -u[i, 2], vx + cx, vy + cy, vz + cz)
    wire_tensions_into(L, L_dot, s[E_TH:E_TH + n], s[E_THD:E_THD + n], L_rest0, mu, EA,
                       l_drum, c_wire, T)


@njit(cache=CACHE)
def elastic_wire_state(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire):
    """Geometric wire lengths (m) and tensions (N) of an elastic state."""
    n = p_PA.shape[0]
    R = np.empty((3, 3))
    L = np.empty(n)
    L_dot = np.empty(n)
    T = np.empty(n)
    u = np.empty((n, 3))
    r = np.empty((n, 3))
    elastic_wire_state_into(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire,
                            R, L, L_dot, T, u, r)
    return L, T, u, r


# The plant's output signals, in the order :func:`elastic_outputs` packs them, with
# their sizes for a mechanism of n wires (n = 8 here).
ELASTIC_OUTPUTS = ("pose", "pose_rate", "twist", "wire_lengths", "tensions",
                   "motor_angle", "motor_velocity")


@njit(cache=CACHE)
def elastic_outputs(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire):
    """Every output signal of an elastic state in one array (18 + 4 n,): pose X (6,)
    m and rad, pose rate X_dot (6,), twist [v_WP; w_WP] (6,) m/s and rad/s, wire
    lengths (n,) m, tensions (n,) N, rotor angles (n,) rad and speeds (n,) rad/s, in
    the order of :data:`ELASTIC_OUTPUTS`: one call where the plant made four."""
    n = p_PA.shape[0]
    out = np.empty(18 + 4 * n)
    X, Xd = elastic_pose_and_rates(s)
    L, T, _, _ = elastic_wire_state(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire)
    out[0:6] = X
    out[6:12] = Xd
    out[12:18] = s[E_V:E_W + 3]
    out[18:18 + n] = L
    out[18 + n:18 + 2 * n] = T
    out[18 + 2 * n:18 + 3 * n] = s[E_TH:E_TH + n]
    out[18 + 3 * n:18 + 4 * n] = s[E_THD:E_THD + n]
    return out


@njit(cache=CACHE)
def elastic_step(s, tau, n_sub, h, p_PA, p_WB, mass, I_P, gravity, wrench_ext,
                 M0, C0, mu, coulomb, L_rest0, EA, l_drum, c_wire):
    """Advance the elastic mechanism state ``s`` by n_sub steps of h seconds.

    ``tau`` (8,) N m is the motor torque applied over the interval (positive
    reels in); ``wrench_ext`` (6,) is an external wrench [f; m] on the
    platform about P in W (N, N m).  Returns the new state.
    """
    s = s.copy()
    n = p_PA.shape[0]
    stick = h * coulomb / M0
    # work space, allocated once per call
    m3 = np.empty((2, 3, 3))
    R, I_W = m3[0], m3[1]
    w1 = np.empty((3, n))
    L, L_dot, T = w1[0], w1[1], w1[2]
    w3 = np.empty((2, n, 3))
    u, r = w3[0], w3[1]
    for _ in range(n_sub):
        # wires at the old positions and velocities (R = R_WP of the old q)
        elastic_wire_state_into(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire,
                                R, L, L_dot, T, u, r)
        # drives: implicit Coulomb friction
        for i in range(n):
            thd = s[E_THD + i]
            v_trial = thd + h * (tau[i] - C0 * thd - mu * T[i]) / M0
            if abs(v_trial) <= stick:
                v_new = 0.0
            elif v_trial > 0:
                v_new = v_trial - stick
            else:
                v_new = v_trial + stick
            s[E_THD + i] = v_new
        # platform: wrench of the tensions about P, plus weight and external
        fx = mass * gravity[0] + wrench_ext[0]
        fy = mass * gravity[1] + wrench_ext[1]
        fz = mass * gravity[2] + wrench_ext[2]
        mx, my, mz = wrench_ext[3], wrench_ext[4], wrench_ext[5]
        for i in range(n):
            fix, fiy, fiz = T[i] * u[i, 0], T[i] * u[i, 1], T[i] * u[i, 2]
            fx += fix
            fy += fiy
            fz += fiz
            cx, cy, cz = cross3(r[i, 0], r[i, 1], r[i, 2], fix, fiy, fiz)
            mx += cx
            my += cy
            mz += cz
        # w_dot = I_W^-1 (m - w x I_W w), I_W = R I_P R^T (R of the old q)
        inertia_world_into(R, I_P, I_W)
        wx, wy, wz = s[E_W], s[E_W + 1], s[E_W + 2]
        Iwx, Iwy, Iwz = matvec3(I_W, wx, wy, wz)
        gx, gy, gz = cross3(wx, wy, wz, Iwx, Iwy, Iwz)
        wdx, wdy, wdz = solve3(I_W, mx - gx, my - gy, mz - gz)
        s[E_V] += h * fx / mass
        s[E_V + 1] += h * fy / mass
        s[E_V + 2] += h * fz / mass
        s[E_W] = wx + h * wdx
        s[E_W + 1] = wy + h * wdy
        s[E_W + 2] = wz + h * wdz
        # positions with the new velocities
        for k in range(3):
            s[E_P + k] += h * s[E_V + k]
        quat_integrate_world_into(s[E_Q:E_Q + 4], s[E_W:E_W + 3], h, s[E_Q:E_Q + 4])
        for i in range(n):
            s[E_TH + i] += h * s[E_THD + i]
    return s


@njit(cache=CACHE, error_model="numpy")
def rigid_accelerations(X, Xd, tau, p_PA, p_WB, mass, I_P, gravity_wrench, wrench_ext,
                        M0, C0, mu, coulomb, slip_speed):
    """X_ddot of the bilateral rigid model (consistent-sign eq. 16).

    Drive Coulomb friction enters as tau_f = -coulomb tanh(theta_dot / slip_speed).
    """
    A, B, J, G = model_matrices(p_PA, p_WB, mass, I_P, M0, C0, mu, X, Xd)
    n = J.shape[0]
    # twist V = G X_dot = [v; H rpy_dot]
    V0, V1, V2 = Xd[0], Xd[1], Xd[2]
    V3 = G[3, 3] * Xd[3] + G[3, 4] * Xd[4] + G[3, 5] * Xd[5]
    V4 = G[4, 3] * Xd[3] + G[4, 4] * Xd[4] + G[4, 5] * Xd[5]
    V5 = G[5, 3] * Xd[3] + G[5, 4] * Xd[4] + G[5, 5] * Xd[5]
    # drive speeds theta_dot = -(J V) / mu and their Coulomb torques
    tau_f = np.empty(n)
    for i in range(n):
        JV = (J[i, 0] * V0 + J[i, 1] * V1 + J[i, 2] * V2
              + J[i, 3] * V3 + J[i, 4] * V4 + J[i, 5] * V5)
        tau_f[i] = -coulomb * np.tanh(-JV / mu / slip_speed)
    N = platform_coriolis(I_P, X, Xd)
    # rhs = -J^T (tau + tau_f) - B X_dot + mu (w_g + w_e) - mu N
    rhs = np.empty(6)
    for a in range(6):
        JtT = 0.0
        for i in range(n):
            JtT += J[i, a] * (tau[i] + tau_f[i])
        BXd = 0.0
        for k in range(6):
            BXd += B[a, k] * Xd[k]
        rhs[a] = -JtT - BXd + mu * (gravity_wrench[a] + wrench_ext[a]) - mu * N[a]
    return np.linalg.solve(A, rhs), J, G, tau_f


@njit(cache=CACHE)
def rigid_step(s, tau, n_sub, h, p_PA, p_WB, mass, I_P, gravity_wrench, wrench_ext,
               M0, C0, mu, coulomb, slip_speed):
    """Advance the rigid state [X, X_dot] by n_sub semi-implicit Euler steps."""
    s = s.copy()
    for _ in range(n_sub):
        Xdd, J, G, tau_f = rigid_accelerations(
            s[R_X:R_X + 6], s[R_XD:R_XD + 6], tau, p_PA, p_WB, mass, I_P,
            gravity_wrench, wrench_ext, M0, C0, mu, coulomb, slip_speed)
        s[R_XD:R_XD + 6] += h * Xdd
        s[R_X:R_X + 6] += h * s[R_XD:R_XD + 6]
    return s


@njit(cache=CACHE)
def rigid_tensions(X, Xd, Xdd, tau, p_PA, p_WB, mass, I_P, gravity_wrench, wrench_ext,
                   M0, C0, mu, coulomb, slip_speed):
    """Wire tensions (N, may be negative) of the rigid model from the drive equation."""
    _, B, J, G = model_matrices(p_PA, p_WB, mass, I_P, M0, C0, mu, X, Xd)
    from_pose = J @ G
    theta_dot = -(from_pose @ Xd) / mu
    Jd = wire_jacobian_dot_kernel(p_PA, p_WB, X, Xd)
    Gd = pose_rate_matrix_dot(X, Xd)
    theta_ddot = -(from_pose @ Xdd + (Jd @ G + J @ Gd) @ Xd) / mu
    tau_f = -coulomb * np.tanh(theta_dot / slip_speed)
    return (tau + tau_f - M0 * theta_ddot - C0 * theta_dot) / mu, theta_dot
