"""Equivalence of the optimised numba kernels with a frozen copy of the originals.

The kernels of ``wdpr_hil/model/kinematics.py``, ``wdpr_hil/model/nominal_model.py`` and
``wdpr_hil/model/plant_dynamics.py`` were rewritten for speed (scalarised loops,
no small temporaries, explicit 3x3 inverse).  They must compute exactly what
the original implementation computed.  The *reference* section below is a
verbatim copy of every original numba kernel of those three modules (only
the decorator is replaced; the names are the original ones, so the copy can
be diffed against the old files).  The tests call the new kernels through
their modules (``K.``, ``NM.``, ``PD.``) and the reference by its bare name.

By default the reference runs as plain numpy (``reference_kernel`` is the
identity), which makes it independent of numba.  With the environment
variable ``WDPR_REFERENCE_JIT=1`` set before import it is numba-compiled
instead (no cache), which is how ``benchmarks/kernel_speed.py`` times the
original code.

Tolerances
----------
The new code sums the same terms in a different order and replaces
``np.linalg.solve`` (LU with pivoting) by the adjugate inverse, so results
agree to rounding, not bit for bit.  Every array is compared with
``rtol = RTOL = 1e-10`` and ``atol = ATOL_REL * max|reference|`` with
``ATOL_REL = 1e-12`` (relative to the array's own scale, so that entries
that cancel to ~0 are compared in absolute terms).  The largest differences measured over these
samples, relative to the array's largest entry, are 4e-15 for the geometric
kernels, model matrices and rigid model, 5e-13 for the elastic wire
tensions (k * stretch with stretch ~1e-4 of the wire length, which
amplifies rounding of the lengths ~1e4-fold), 3e-13 after ten elastic
sub-steps and 2e-12 after 500; every comparison uses under 5 % of its
tolerance.  A changed formula, sign, ordering of the integrator updates or
stick/slip decision shows up as differences of 1e-6 or more (positions
updated with the old velocities: 4e-6 relative after ten sub-steps).

The NaN/inf tests pin down the behaviour on degenerate input, which the
scalarised code could otherwise change: IEEE nan/inf where the original
divided arrays, and ``np.linalg.LinAlgError`` where numba's
``np.linalg.solve`` rejected non-finite input.
"""

import os

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.model import kinematics as K
from wdpr_hil.model import nominal_model as NM
from wdpr_hil.model import plant_dynamics as PD

if os.environ.get("WDPR_REFERENCE_JIT", "0") == "1":
    from numba import njit

    reference_kernel = njit(cache=False)
else:
    def reference_kernel(f):
        """Plain numpy reference: the original code run by the interpreter."""
        return f

# Layout of the mechanism states (copied from the original plant_dynamics).
E_P, E_Q, E_V, E_W, E_TH, E_THD, E_SIZE = 0, 3, 7, 10, 13, 21, 29
R_X, R_XD, R_SIZE = 0, 6, 12


# =====================================================================
# Reference: the original kernels, frozen.  Do not edit.
# =====================================================================

# -------- frozen copy of wdpr_hil/model/kinematics.py
@reference_kernel
def rotation_zyx(rpy):
    """R_WP = Rz(yaw) Ry(pitch) Rx(roll) for ``rpy`` in rad; returns (3, 3)."""
    cr, sr = np.cos(rpy[0]), np.sin(rpy[0])
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    R = np.empty((3, 3))
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr
    return R


@reference_kernel
def euler_rate_matrix(rpy):
    """H(rpy): w_WP = H [roll_dot, pitch_dot, yaw_dot] (w in W, rad/s)."""
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    H = np.zeros((3, 3))
    H[0, 0] = cp * cy
    H[0, 1] = -sy
    H[1, 0] = cp * sy
    H[1, 1] = cy
    H[2, 0] = -sp
    H[2, 2] = 1.0
    return H


@reference_kernel
def euler_rate_matrix_dot(rpy, rpy_dot):
    """Time derivative of H for Euler rates ``rpy_dot`` (rad/s)."""
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    pd, yd = rpy_dot[1], rpy_dot[2]
    Hd = np.zeros((3, 3))
    Hd[0, 0] = -sp * pd * cy - cp * sy * yd
    Hd[0, 1] = -cy * yd
    Hd[1, 0] = -sp * pd * sy + cp * cy * yd
    Hd[1, 1] = -sy * yd
    Hd[2, 0] = -cp * pd
    return Hd


@reference_kernel
def pose_rate_matrix(X):
    """G(X) = blkdiag(I3, H): V = G X_dot."""
    G = np.eye(6)
    G[3:, 3:] = euler_rate_matrix(X[3:])
    return G


@reference_kernel
def pose_rate_matrix_dot(X, Xd):
    """dG/dt = blkdiag(0, H_dot)."""
    Gd = np.zeros((6, 6))
    Gd[3:, 3:] = euler_rate_matrix_dot(X[3:], Xd[3:])
    return Gd


@reference_kernel
def wire_geometry(p_PA, p_WB, X):
    """Wire vectors of pose X.

    Returns
    -------
    L : (8,) wire lengths A_i -> B_i, m
    u : (8, 3) unit vectors from A_i to B_i, in W
    r : (8, 3) r_i = R_WP p_PA_i, m, in W
    """
    R = rotation_zyx(X[3:])
    n = p_PA.shape[0]
    r = np.empty((n, 3))
    u = np.empty((n, 3))
    L = np.empty(n)
    for i in range(n):
        r[i] = R @ p_PA[i]
        li = p_WB[i] - X[:3] - r[i]
        L[i] = np.sqrt(li @ li)
        u[i] = li / L[i]
    return L, u, r


@reference_kernel
def cross(a, b):
    """a x b for 3-vectors."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@reference_kernel
def jacobian_from_geometry(u, r):
    """J (n x 6) from unit vectors and lever arms: row i = -[u_i, r_i x u_i]."""
    n = u.shape[0]
    J = np.empty((n, 6))
    for i in range(n):
        J[i, :3] = -u[i]
        J[i, 3:] = -cross(r[i], u[i])
    return J


@reference_kernel
def wire_jacobian_kernel(p_PA, p_WB, X):
    """J(X), 8x6, with L_dot = J [v_WP; w_WP]."""
    L, u, r = wire_geometry(p_PA, p_WB, X)
    return jacobian_from_geometry(u, r)


@reference_kernel
def wire_jacobian_dot_kernel(p_PA, p_WB, X, Xd):
    """dJ/dt along the pose rate Xd (pose coordinates, m/s and rad/s)."""
    L, u, r = wire_geometry(p_PA, p_WB, X)
    H = euler_rate_matrix(X[3:])
    w = H @ Xd[3:]
    v = Xd[:3]
    n = u.shape[0]
    Jd = np.empty((n, 6))
    for i in range(n):
        r_dot = cross(w, r[i])
        l_dot = -v - r_dot
        u_dot = (l_dot - u[i] * (u[i] @ l_dot)) / L[i]
        Jd[i, :3] = -u_dot
        Jd[i, 3:] = -(cross(r_dot, u[i]) + cross(r[i], u_dot))
    return Jd


# -------- frozen copy of wdpr_hil/model/nominal_model.py
@reference_kernel
def platform_mass_matrix(mass, I_P, X):
    """M(X) = blkdiag(m I3, I_W H): maps the pose acceleration to the
    wrench-space inertial force when the Euler-rate terms are in N (kg, kg m^2)."""
    R = rotation_zyx(X[3:])
    I_W = R @ I_P @ R.T
    M = np.zeros((6, 6))
    for k in range(3):
        M[k, k] = mass
    M[3:, 3:] = I_W @ euler_rate_matrix(X[3:])
    return M


@reference_kernel
def platform_coriolis(I_P, X, Xd):
    """N(X, X_dot) = [0; I_W H_dot Q_dot + w x (I_W w)], N and N m."""
    R = rotation_zyx(X[3:])
    I_W = R @ I_P @ R.T
    H = euler_rate_matrix(X[3:])
    Hd = euler_rate_matrix_dot(X[3:], Xd[3:])
    w = H @ Xd[3:]
    Iw = I_W @ w
    out = np.zeros(6)
    out[3:] = I_W @ (Hd @ Xd[3:]) + np.cross(w, Iw)
    return out


@reference_kernel
def model_matrices(p_PA, p_WB, mass, I_P, M0, C0, mu, X, Xd):
    """A(X) and B(X, X_dot) of the consistent-sign eq. (8); also J and G.

    Returns
    -------
    A : (6, 6) effective inertia, N m s^2 per pose unit
    B : (6, 6) effective damping, N m s per pose unit
    J : (8, 6) twist Jacobian
    G : (6, 6) pose-rate matrix
    """
    L, u, r = wire_geometry(p_PA, p_WB, X)
    J = jacobian_from_geometry(u, r)
    G = pose_rate_matrix(X)
    Gd = pose_rate_matrix_dot(X, Xd)
    Jd = wire_jacobian_dot_kernel(p_PA, p_WB, X, Xd)
    JG = J @ G
    A = mu * platform_mass_matrix(mass, I_P, X) + (M0 / mu) * (J.T @ JG)
    B = (J.T @ (M0 * (Jd @ G + J @ Gd) + C0 * JG)) / mu
    return A, B, J, G


# -------- frozen copy of wdpr_hil/model/plant_dynamics.py
@reference_kernel
def quat_to_rotation(q):
    """R_WP from a unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


@reference_kernel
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


@reference_kernel
def rotation_to_rpy(R):
    """ZYX roll, pitch, yaw (rad) of R_WP (pitch in [-pi/2, pi/2])."""
    out = np.empty(3)
    s = -R[2, 0]
    s = min(1.0, max(-1.0, s))
    out[1] = np.arcsin(s)
    out[0] = np.arctan2(R[2, 1], R[2, 2])
    out[2] = np.arctan2(R[1, 0], R[0, 0])
    return out


@reference_kernel
def quat_integrate_world(q, w, h):
    """q advanced by a world-frame angular velocity w (rad/s) over h (s)."""
    angle = np.sqrt(w @ w) * h
    dq = np.empty(4)
    if angle < 1e-12:
        dq[0] = 1.0
        dq[1:] = 0.5 * w * h
    else:
        axis = w / np.sqrt(w @ w)
        dq[0] = np.cos(angle / 2)
        dq[1:] = axis * np.sin(angle / 2)
    # q_new = dq (x) q  (world-frame increment on the left)
    out = np.empty(4)
    out[0] = dq[0] * q[0] - dq[1] * q[1] - dq[2] * q[2] - dq[3] * q[3]
    out[1] = dq[0] * q[1] + dq[1] * q[0] + dq[2] * q[3] - dq[3] * q[2]
    out[2] = dq[0] * q[2] - dq[1] * q[3] + dq[2] * q[0] + dq[3] * q[1]
    out[3] = dq[0] * q[3] + dq[1] * q[2] - dq[2] * q[1] + dq[3] * q[0]
    return out / np.sqrt(out @ out)


@reference_kernel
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


@reference_kernel
def wire_tensions(L_geo, L_geo_dot, theta, theta_dot, L_rest0, mu, EA, l_drum, c_wire):
    """Unilateral spring-damper tensions (N) of the elastic wires."""
    n = L_geo.shape[0]
    T = np.zeros(n)
    for i in range(n):
        L_rest = L_rest0[i] - mu * theta[i]
        stretch = L_geo[i] - L_rest
        if stretch > 0.0:
            k = EA / (L_rest + l_drum)
            rate = L_geo_dot[i] + mu * theta_dot[i]
            T[i] = max(0.0, k * stretch + c_wire * rate)
    return T


@reference_kernel
def elastic_wire_state(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire):
    """Geometric wire lengths (m) and tensions (N) of an elastic state."""
    R = quat_to_rotation(s[E_Q:E_Q + 4])
    n = p_PA.shape[0]
    p = s[E_P:E_P + 3]
    v = s[E_V:E_V + 3]
    w = s[E_W:E_W + 3]
    L = np.empty(n)
    L_dot = np.empty(n)
    u = np.empty((n, 3))
    r = np.empty((n, 3))
    for i in range(n):
        r[i] = R @ p_PA[i]
        li = p_WB[i] - p - r[i]
        L[i] = np.sqrt(li @ li)
        u[i] = li / L[i]
        L_dot[i] = -u[i] @ (v + cross(w, r[i]))
    T = wire_tensions(L, L_dot, s[E_TH:E_TH + n], s[E_THD:E_THD + n], L_rest0, mu, EA,
                      l_drum, c_wire)
    return L, T, u, r


@reference_kernel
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
    for _ in range(n_sub):
        L, T, u, r = elastic_wire_state(s, p_PA, p_WB, L_rest0, mu, EA, l_drum, c_wire)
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
        # platform
        f = mass * gravity + wrench_ext[:3]
        m = wrench_ext[3:].copy()
        for i in range(n):
            fi = T[i] * u[i]
            f += fi
            m += cross(r[i], fi)
        R = quat_to_rotation(s[E_Q:E_Q + 4])
        I_W = R @ I_P @ R.T
        w = s[E_W:E_W + 3].copy()
        w_dot = np.linalg.solve(I_W, m - cross(w, I_W @ w))
        s[E_V:E_V + 3] += h * f / mass
        s[E_W:E_W + 3] = w + h * w_dot
        # positions with the new velocities
        s[E_P:E_P + 3] += h * s[E_V:E_V + 3]
        s[E_Q:E_Q + 4] = quat_integrate_world(s[E_Q:E_Q + 4], s[E_W:E_W + 3], h)
        for i in range(n):
            s[E_TH + i] += h * s[E_THD + i]
    return s


@reference_kernel
def rigid_accelerations(X, Xd, tau, p_PA, p_WB, mass, I_P, gravity_wrench, wrench_ext,
                        M0, C0, mu, coulomb, slip_speed):
    """X_ddot of the bilateral rigid model (consistent-sign eq. 16).

    Drive Coulomb friction enters as tau_f = -coulomb tanh(theta_dot / slip_speed).
    """
    A, B, J, G = model_matrices(p_PA, p_WB, mass, I_P, M0, C0, mu, X, Xd)
    theta_dot = -(J @ (G @ Xd)) / mu
    tau_f = -coulomb * np.tanh(theta_dot / slip_speed)
    N = platform_coriolis(I_P, X, Xd)
    rhs = -J.T @ (tau + tau_f) - B @ Xd + mu * (gravity_wrench + wrench_ext) - mu * N
    return np.linalg.solve(A, rhs), J, G, tau_f


@reference_kernel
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


@reference_kernel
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


# =====================================================================
# Tests: new kernels (K., NM., PD.) against the reference
# =====================================================================

N_SAMPLES = 25
RTOL = 1e-10
ATOL_REL = 1e-12


def assert_equivalent(new, ref, what, rtol=RTOL, atol_rel=ATOL_REL):
    """Same dtype and shape, equal to ``rtol`` and ``atol_rel * max|ref|``
    (max over the finite entries; NaNs must be at the same places)."""
    new, ref = np.asarray(new), np.asarray(ref)
    assert new.dtype == ref.dtype, f"{what}: dtype {new.dtype} != {ref.dtype}"
    assert new.shape == ref.shape, f"{what}: shape {new.shape} != {ref.shape}"
    finite = np.abs(ref[np.isfinite(ref)]) if ref.dtype.kind == "f" else np.abs(ref)
    scale = float(np.max(finite)) if finite.size else 0.0
    assert_allclose(new, ref, rtol=rtol, atol=atol_rel * scale, err_msg=what)


def assert_tuple_equivalent(new, ref, what, **tol):
    """Element-wise :func:`assert_equivalent` of two returned tuples."""
    assert isinstance(new, tuple) and len(new) == len(ref), what
    for k, (a, b) in enumerate(zip(new, ref)):
        assert_equivalent(a, b, f"{what}[{k}]", **tol)


def assert_elastic_state_equivalent(new, ref, what):
    """Compare an elastic state block by block (each with its own scale)."""
    assert new.shape == ref.shape == (E_SIZE,), what
    for name, a, b in [("p", E_P, E_Q), ("q", E_Q, E_V), ("v", E_V, E_W),
                       ("w", E_W, E_TH), ("theta", E_TH, E_THD),
                       ("theta_dot", E_THD, E_SIZE)]:
        assert_equivalent(new[a:b], ref[a:b], f"{what}: {name}")


def random_pose(rig, rng):
    """Pose within the workspace: +-0.1 m about home, angles within +-0.5 rad."""
    X = np.array(rig.home_pose, dtype=float)
    X[:3] += rng.uniform(-0.1, 0.1, 3)
    X[3:] += rng.uniform(-0.5, 0.5, 3)
    return X


def random_rate(rng):
    """Pose rate: +-0.5 m/s, +-1 rad/s Euler rates."""
    return np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.0, 1.0, 3)])


@pytest.fixture
def poses(rig, rng):
    """N_SAMPLES random (X, X_dot) in the workspace."""
    return [(random_pose(rig, rng), random_rate(rng)) for _ in range(N_SAMPLES)]


def model_args(rig):
    """The rig arguments of model_matrices after p_PA, p_WB."""
    return rig.mass_kg, rig.inertia_P_kg_m2, rig.M0, rig.C0, rig.mu


# ------------------------------------------------------------ kinematics
def test_rotation_and_rate_matrices_match_reference(poses):
    for X, Xd in poses:
        rpy, rpy_d = X[3:], Xd[3:]
        assert_equivalent(K.rotation_zyx(rpy), rotation_zyx(rpy), "rotation_zyx")
        assert_equivalent(K.euler_rate_matrix(rpy), euler_rate_matrix(rpy), "H")
        assert_equivalent(K.euler_rate_matrix_dot(rpy, rpy_d),
                          euler_rate_matrix_dot(rpy, rpy_d), "H_dot")
        assert_equivalent(K.pose_rate_matrix(X), pose_rate_matrix(X), "G")
        assert_equivalent(K.pose_rate_matrix_dot(X, Xd), pose_rate_matrix_dot(X, Xd), "G_dot")
        assert_equivalent(K.cross(X[:3], Xd[3:]), cross(X[:3], Xd[3:]), "cross")


def test_wire_geometry_matches_reference(rig, poses):
    for X, _ in poses:
        assert_tuple_equivalent(K.wire_geometry(rig.p_PA, rig.p_WB, X),
                                wire_geometry(rig.p_PA, rig.p_WB, X),
                                f"wire_geometry at X = {X}")


def test_wire_jacobian_kernel_matches_reference(rig, poses):
    for X, _ in poses:
        _, u, r = wire_geometry(rig.p_PA, rig.p_WB, X)
        assert_equivalent(K.jacobian_from_geometry(u, r), jacobian_from_geometry(u, r),
                          f"jacobian_from_geometry at X = {X}")
        assert_equivalent(K.wire_jacobian_kernel(rig.p_PA, rig.p_WB, X),
                          wire_jacobian_kernel(rig.p_PA, rig.p_WB, X),
                          f"wire_jacobian_kernel at X = {X}")


def test_wire_jacobian_dot_kernel_matches_reference(rig, poses):
    for X, Xd in poses:
        assert_equivalent(K.wire_jacobian_dot_kernel(rig.p_PA, rig.p_WB, X, Xd),
                          wire_jacobian_dot_kernel(rig.p_PA, rig.p_WB, X, Xd),
                          f"wire_jacobian_dot_kernel at X = {X}, X_dot = {Xd}")


def test_kernels_accept_non_contiguous_views(rig, poses):
    # Callers pass slices of state vectors (e.g. X[3:], s[R_X:R_X + 6]).
    X, Xd = poses[0]
    buf = np.zeros(2 * 6)
    buf[::2] = X
    Xv = buf[::2]
    assert not Xv.flags.c_contiguous
    assert_equivalent(K.wire_jacobian_kernel(rig.p_PA, rig.p_WB, Xv),
                      wire_jacobian_kernel(rig.p_PA, rig.p_WB, X), "J of a strided X")
    assert_tuple_equivalent(
        NM.model_matrices(rig.p_PA, rig.p_WB, *model_args(rig), Xv, Xd),
        model_matrices(rig.p_PA, rig.p_WB, *model_args(rig), X, Xd),
        "model_matrices of a strided X")


# --------------------------------------------------------- nominal model
def test_platform_mass_matrix_and_coriolis_match_reference(rig, poses):
    I_P = rig.inertia_P_kg_m2
    for X, Xd in poses:
        assert_equivalent(NM.platform_mass_matrix(rig.mass_kg, I_P, X),
                          platform_mass_matrix(rig.mass_kg, I_P, X),
                          f"platform_mass_matrix at X = {X}")
        assert_equivalent(NM.platform_coriolis(I_P, X, Xd), platform_coriolis(I_P, X, Xd),
                          f"platform_coriolis at X = {X}, X_dot = {Xd}")


def test_model_matrices_match_reference(rig, poses):
    for X, Xd in poses + [(rig.home_pose.copy(), np.zeros(6))]:
        assert_tuple_equivalent(
            NM.model_matrices(rig.p_PA, rig.p_WB, *model_args(rig), X, Xd),
            model_matrices(rig.p_PA, rig.p_WB, *model_args(rig), X, Xd),
            f"model_matrices at X = {X}, X_dot = {Xd}")


def test_model_matrices_with_full_inertia_match_reference(rig, poses, rng):
    # The kernels take any symmetric positive definite I_P, not only the
    # rig's diagonal one: check a full one too (off-diagonal products).
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    I_P = Q @ np.diag([0.003, 0.018, 0.020]) @ Q.T
    args = (rig.mass_kg, I_P, rig.M0, rig.C0, rig.mu)
    for X, Xd in poses:
        assert_tuple_equivalent(NM.model_matrices(rig.p_PA, rig.p_WB, *args, X, Xd),
                                model_matrices(rig.p_PA, rig.p_WB, *args, X, Xd),
                                f"model_matrices (full I_P) at X = {X}")
        assert_equivalent(NM.platform_coriolis(I_P, X, Xd), platform_coriolis(I_P, X, Xd),
                          f"platform_coriolis (full I_P) at X = {X}")


# ------------------------------------------------------- quaternion helpers
def test_quaternion_helpers_match_reference(poses, rng):
    h = 1e-4
    for X, Xd in poses:
        q = rpy_to_quat(X[3:])
        assert_equivalent(PD.rpy_to_quat(X[3:]), q, "rpy_to_quat")
        R = quat_to_rotation(q)
        assert_equivalent(PD.quat_to_rotation(q), R, "quat_to_rotation")
        assert_equivalent(PD.rotation_to_rpy(R), rotation_to_rpy(R), "rotation_to_rpy")
        w = rng.uniform(-3.0, 3.0, 3)
        assert_equivalent(PD.quat_integrate_world(q, w, h), quat_integrate_world(q, w, h),
                          "quat_integrate_world")
    # the small-angle branch (angle < 1e-12) and w = 0
    for w in (np.zeros(3), np.array([1e-9, -2e-9, 3e-9])):
        assert_equivalent(PD.quat_integrate_world(q, w, h), quat_integrate_world(q, w, h),
                          f"quat_integrate_world, small angle w = {w}")


# -------------------------------------------------------------- elastic
ELASTIC_KINDS = ("home_at_rest", "taut", "slack_wires", "stuck_drives", "slack_and_stuck")


def wire_stretch_for_tension(rig, L_geo, T):
    """Import here: drake_systems.cable_plant needs pydrake."""
    from drake_systems.cable_plant import wire_stretch_for_tension as stretch
    return stretch(rig, L_geo, T)


def elastic_case(rig, rng, kind):
    """(s, tau, L_rest0, wrench_ext) of an elastic mechanism state.

    Built as ``CablePlant`` builds its initial state (position, quaternion of
    the Euler angles, rest lengths from ``wire_stretch_for_tension`` of
    pretensions T0), then perturbed: random pose, velocities, motor angles
    and speeds, torques ``mu * U(5, 15) N``.  ``slack_*`` gives 1-3 wires a
    rest length 0.1-2 mm longer than the wire (zero tension); ``*stuck*``
    sets 2-4 drives at rest with a torque within +-coulomb/2 of mu T, so they
    stick (at least in the first sub-step).
    """
    n = rig.p_PA.shape[0]
    mu = rig.mu
    if kind == "home_at_rest":
        X = rig.home_pose.copy()
    else:
        X = random_pose(rig, rng)
    s = np.zeros(E_SIZE)
    s[E_P:E_P + 3] = X[:3]
    s[E_Q:E_Q + 4] = rpy_to_quat(X[3:])
    T0 = rng.uniform(2.0, 30.0, n)
    theta = np.zeros(n)
    if kind != "home_at_rest":
        s[E_V:E_V + 3] = rng.uniform(-0.2, 0.2, 3)
        s[E_W:E_W + 3] = rng.uniform(-1.0, 1.0, 3)
        theta = rng.uniform(-0.05, 0.05, n)
        s[E_TH:E_TH + n] = theta
        s[E_THD:E_THD + n] = rng.uniform(-5.0, 5.0, n)
    L_geo, _, _ = wire_geometry(rig.p_PA, rig.p_WB, X)
    L_rest = L_geo - wire_stretch_for_tension(rig, L_geo, T0)
    slack = np.zeros(n, dtype=bool)
    if kind in ("slack_wires", "slack_and_stuck"):
        slack[rng.choice(n, rng.integers(1, 4), replace=False)] = True
        L_rest[slack] = L_geo[slack] + rng.uniform(1e-4, 2e-3, slack.sum())
    L_rest0 = L_rest + mu * theta  # L_rest = L_rest0 - mu theta
    tau = mu * rng.uniform(5.0, 15.0, n)
    wrench_ext = np.zeros(6)
    if kind != "home_at_rest":
        wrench_ext = np.concatenate([rng.uniform(-1.0, 1.0, 3), rng.uniform(-0.1, 0.1, 3)])
    if kind in ("stuck_drives", "slack_and_stuck"):
        candidates = np.flatnonzero(slack) if kind == "slack_and_stuck" else np.arange(n)
        stuck = list(candidates[:1]) + list(rng.choice(n, rng.integers(1, 4), replace=False))
        s[E_THD + np.array(stuck)] = 0.0
        _, T, _, _ = elastic_wire_state(s, rig.p_PA, rig.p_WB, L_rest0, mu, rig.wire_EA_N,
                                        rig.wire_extra_length_m, rig.wire_damping_N_s_m)
        for i in stuck:
            tau[i] = mu * T[i] + rig.coulomb_N_m * rng.uniform(-0.5, 0.5)
    return s, tau, L_rest0, wrench_ext


def elastic_args(rig, tau, L_rest0, wrench_ext, n_sub):
    """Arguments of elastic_step after the state, as CablePlant passes them."""
    h = rig.period_s / rig.plant_substeps
    return (tau, n_sub, h, rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
            rig.gravity_W, wrench_ext, rig.M0, rig.C0, rig.mu, rig.coulomb_N_m, L_rest0,
            rig.wire_EA_N, rig.wire_extra_length_m, rig.wire_damping_N_s_m)


def wire_args(rig, L_rest0):
    return (rig.p_PA, rig.p_WB, L_rest0, rig.mu, rig.wire_EA_N, rig.wire_extra_length_m,
            rig.wire_damping_N_s_m)


@pytest.mark.parametrize("kind", ELASTIC_KINDS)
def test_elastic_wire_state_and_pose_match_reference(rig, rng, kind):
    for _ in range(N_SAMPLES):
        s, tau, L_rest0, _ = elastic_case(rig, rng, kind)
        ref = elastic_wire_state(s, *wire_args(rig, L_rest0))
        assert_tuple_equivalent(PD.elastic_wire_state(s, *wire_args(rig, L_rest0)), ref,
                                f"elastic_wire_state ({kind})")
        if kind.startswith("slack"):
            assert np.any(ref[1] == 0.0), "case must have a slack wire"
        assert_tuple_equivalent(PD.elastic_pose_and_rates(s), elastic_pose_and_rates(s),
                                f"elastic_pose_and_rates ({kind})")
        n = rig.p_PA.shape[0]
        L_dot = np.linspace(-0.3, 0.3, n)
        targs = (ref[0], L_dot, s[E_TH:E_TH + n], s[E_THD:E_THD + n], L_rest0, rig.mu,
                 rig.wire_EA_N, rig.wire_extra_length_m, rig.wire_damping_N_s_m)
        assert_equivalent(PD.wire_tensions(*targs), wire_tensions(*targs),
                          f"wire_tensions ({kind})")


@pytest.mark.parametrize("n_sub", [1, 10])
@pytest.mark.parametrize("kind", ELASTIC_KINDS)
def test_elastic_step_matches_reference(rig, rng, kind, n_sub):
    n = rig.p_PA.shape[0]
    n_stuck_after = 0
    for _ in range(N_SAMPLES):
        s, tau, L_rest0, wrench_ext = elastic_case(rig, rng, kind)
        s_before = s.copy()
        args = elastic_args(rig, tau, L_rest0, wrench_ext, n_sub)
        ref = elastic_step(s, *args)
        new = PD.elastic_step(s, *args)
        assert_elastic_state_equivalent(new, ref, f"elastic_step ({kind}, n_sub={n_sub})")
        assert_allclose(s, s_before, rtol=0, atol=0, err_msg="elastic_step modified s")
        n_stuck_after += int(np.sum(ref[E_THD:E_THD + n] == 0.0))
    if "stuck" in kind:
        assert n_stuck_after > 0, "no drive stuck: the case does not test sticking"


def test_elastic_step_zero_substeps_returns_a_copy(rig, rng):
    s, tau, L_rest0, wrench_ext = elastic_case(rig, rng, "taut")
    out = PD.elastic_step(s, *elastic_args(rig, tau, L_rest0, wrench_ext, 0))
    assert out is not s
    assert_allclose(out, s, rtol=0, atol=0)


def test_elastic_trajectory_matches_reference(rig, rng):
    # 50 control periods (500 sub-steps) from home, torque changing every
    # period: rounding differences must not grow beyond the tolerance.
    s_ref, _, L_rest0, wrench_ext = elastic_case(rig, rng, "home_at_rest")
    s_new = s_ref.copy()
    for k in range(50):
        tau = rig.mu * rng.uniform(5.0, 15.0, 8)
        args = elastic_args(rig, tau, L_rest0, wrench_ext, rig.plant_substeps)
        s_ref = elastic_step(s_ref, *args)
        s_new = PD.elastic_step(s_new, *args)
    assert_elastic_state_equivalent(s_new, s_ref, "elastic trajectory after 50 periods")


# ---------------------------------------------------------------- rigid
def rigid_args(rig, wrench_ext):
    """Arguments of the rigid kernels after the state and torque, as CablePlant."""
    h = rig.period_s / rig.plant_substeps
    slip_speed = h * max(rig.coulomb_N_m, 1e-12) / rig.M0
    return (rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.weight_wrench,
            wrench_ext, rig.M0, rig.C0, rig.mu, rig.coulomb_N_m, slip_speed)


def test_rigid_kernels_match_reference(rig, poses, rng):
    h = rig.period_s / rig.plant_substeps
    for X, Xd in poses:
        tau = rig.mu * rng.uniform(5.0, 15.0, 8)
        wrench_ext = np.concatenate([rng.uniform(-1.0, 1.0, 3), rng.uniform(-0.1, 0.1, 3)])
        args = rigid_args(rig, wrench_ext)
        ref = rigid_accelerations(X, Xd, tau, *args)
        assert_tuple_equivalent(PD.rigid_accelerations(X, Xd, tau, *args), ref,
                                f"rigid_accelerations at X = {X}")
        assert_tuple_equivalent(PD.rigid_tensions(X, Xd, ref[0], tau, *args),
                                rigid_tensions(X, Xd, ref[0], tau, *args),
                                f"rigid_tensions at X = {X}")
        s = np.concatenate([X, Xd])
        s_before = s.copy()
        ref_s = rigid_step(s, tau, 10, h, *args)
        new_s = PD.rigid_step(s, tau, 10, h, *args)
        assert_equivalent(new_s[R_X:R_X + 6], ref_s[R_X:R_X + 6], "rigid_step X")
        assert_equivalent(new_s[R_XD:R_XD + 6], ref_s[R_XD:R_XD + 6], "rigid_step X_dot")
        assert_allclose(s, s_before, rtol=0, atol=0, err_msg="rigid_step modified s")


# ------------------------------------------------- degenerate inputs
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy reference: 0/0, x/0
def test_degenerate_inputs_give_the_same_nan_and_inf(rig, rng):
    # The original divided arrays (IEEE: 0/0 -> nan, x/0 -> inf, no error);
    # the scalarised kernels must not raise ZeroDivisionError instead.
    # Wire 0 of zero length: A_0 on B_0 (dyadic numbers, so l_0 is exactly 0).
    p_PA = rig.p_PA.copy()
    p_WB = rig.p_WB.copy()
    p_PA[0] = [0.25, 0.5, 0.125]
    X = np.array([0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    p_WB[0] = [0.25, 0.5, -0.375]
    Xd = random_rate(rng)
    L, u, _ = K.wire_geometry(p_PA, p_WB, X)
    assert L[0] == 0.0 and np.all(np.isnan(u[0])) and np.all(np.isfinite(u[1:]))
    assert_tuple_equivalent(K.wire_geometry(p_PA, p_WB, X), wire_geometry(p_PA, p_WB, X),
                            "wire_geometry, zero-length wire")
    assert_equivalent(K.wire_jacobian_dot_kernel(p_PA, p_WB, X, Xd),
                      wire_jacobian_dot_kernel(p_PA, p_WB, X, Xd),
                      "wire_jacobian_dot_kernel, zero-length wire")
    assert_tuple_equivalent(NM.model_matrices(p_PA, p_WB, *model_args(rig), X, Xd),
                            model_matrices(p_PA, p_WB, *model_args(rig), X, Xd),
                            "model_matrices, zero-length wire")
    # zero quaternion: 0/0 in the normalisation
    q0 = np.zeros(4)
    w = np.array([0.1, 0.2, 0.3])
    assert_equivalent(PD.quat_integrate_world(q0, w, 1e-4),
                      quat_integrate_world(q0, w, 1e-4), "quat_integrate_world, q = 0")
    # slip_speed = 0: theta_dot / 0 = +-inf, tanh = +-1
    Xr, Xdr = random_pose(rig, rng), random_rate(rng)
    tau = rig.mu * rng.uniform(5.0, 15.0, 8)
    args = rigid_args(rig, np.zeros(6))[:-1] + (0.0,)
    assert_tuple_equivalent(PD.rigid_accelerations(Xr, Xdr, tau, *args),
                            rigid_accelerations(Xr, Xdr, tau, *args),
                            "rigid_accelerations, slip_speed = 0")


@pytest.mark.parametrize("block", [E_Q, E_V, E_W])
def test_elastic_step_with_non_finite_state_raises_as_before(rig, rng, block):
    # The original solved for w_dot with numba's np.linalg.solve, which raises
    # LinAlgError("Array must not contain infs or NaNs.") when a NaN reaches
    # it (checked against the numba-compiled reference; the plain numpy
    # reference does not check).  The adjugate solve must raise the same.
    s, tau, L_rest0, wrench_ext = elastic_case(rig, rng, "taut")
    s[block] = np.nan
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        PD.elastic_step(s, *elastic_args(rig, tau, L_rest0, wrench_ext, 10))


@pytest.mark.parametrize("block", [E_TH, E_THD])
def test_elastic_step_with_nan_drive_state_matches_reference(rig, rng, block):
    # A NaN motor angle or speed does not reach the w_dot solve: the wire
    # then counts as slack (stretch > 0 and max(0, nan) are False / 0), and
    # the NaN stays in the drive state.  Same NaN pattern as the original.
    s, tau, L_rest0, wrench_ext = elastic_case(rig, rng, "taut")
    s[block] = np.nan
    args = elastic_args(rig, tau, L_rest0, wrench_ext, 10)
    assert_elastic_state_equivalent(PD.elastic_step(s, *args), elastic_step(s, *args),
                                    "elastic_step with a NaN drive state")
