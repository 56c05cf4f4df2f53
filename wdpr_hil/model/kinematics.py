"""Kinematics of the 8-wire parallel robot: one implementation for all users.

Conventions (stated once, used everywhere; see ``docs/model.md``)
-----------------------------------------------------------------
* World frame W is fixed to the static frame; its z axis points *down*
  (the paper writes the weight as ``w_g = (0, 0, m g)``).  The gravity vector
  is a rig parameter, never assumed here.
* Platform frame P is fixed to the end effector at the point P of the paper.
* Pose ``X = (x, y, z, roll, pitch, yaw)`` in m and rad: ``p_WP = (x, y, z)``
  and ``R_WP = Rz(yaw) Ry(pitch) Rx(roll)`` (ZYX roll-pitch-yaw).
* Twist ``V = [v_WP; w_WP]`` (m/s, rad/s), both in W.  ``V = G(X) X_dot`` with
  ``G = blkdiag(I, H)`` and ``w_WP = H(X) [roll_dot, pitch_dot, yaw_dot]``.
* Wire i runs from attachment point A_i (``p_PA[i]`` in P, the paper's P_i)
  to pulley point B_i (``p_WB[i]`` in W).  ``l_i = p_WB_i - p_WP - R_WP p_PA_i``,
  length ``L_i = |l_i|``, unit vector ``u_i = l_i / L_i`` (platform to pulley).
* ``J`` is the 8x6 twist Jacobian, ``L_dot = J V``: row i is
  ``-[u_i^T, (r_i x u_i)^T]`` with ``r_i = R_WP p_PA_i``.  Tensions T >= 0
  apply the wrench ``sum_i T_i [u_i; r_i x u_i] = -J^T T`` to the platform.

All kernels are numba-compiled numpy code so the plant and the controller can
call them inside their compiled loops; the wrappers taking a ``Rig`` are for
everything else (tables, tests, checks).  The kernels returning arrays
allocate only their results; their ``*_into`` counterparts write into arrays
the caller owns, and ``cross3``/``dot3``/``matvec3``/``solve3`` do 3-vector
algebra on scalars, so that compiled loops need not allocate per wire or per
step.  (IEEE semantics: no ``fastmath``.)
"""

from __future__ import annotations

import numpy as np
from numba import njit

CACHE = True
# Names of the pose coordinates, in the order of X.
POSE_AXES = ("x", "y", "z", "roll", "pitch", "yaw")


# ------------------------------------------- allocation-free building blocks
# Small 3-vector helpers take and return scalars (numba keeps tuples of floats
# in registers), and the ``*_into`` kernels write into arrays the caller
# allocated once, so the compiled loops of the plant and the model allocate
# nothing per wire or per sub-step.  Kernels whose scalar divisions replace
# numpy array divisions use ``error_model="numpy"`` so that a zero divisor
# gives inf/nan as before instead of raising ZeroDivisionError.

@njit(cache=CACHE, inline="always")
def cross3(ax, ay, az, bx, by, bz):
    """Components (3-tuple) of a x b for 3-vectors given by their components."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=CACHE, inline="always")
def dot3(ax, ay, az, bx, by, bz):
    """a . b for 3-vectors given by their components."""
    return ax * bx + ay * by + az * bz


@njit(cache=CACHE, inline="always")
def matvec3(M, x, y, z):
    """Components (3-tuple) of M @ (x, y, z) for a (3, 3) array M."""
    return (M[0, 0] * x + M[0, 1] * y + M[0, 2] * z,
            M[1, 0] * x + M[1, 1] * y + M[1, 2] * z,
            M[2, 0] * x + M[2, 1] * y + M[2, 2] * z)


@njit(cache=CACHE, inline="always")
def solve3(M, b0, b1, b2):
    """Components (3-tuple) of M^-1 b for a non-singular (3, 3) array M.

    Cramer's rule with the adjugate (cofactor expansion along the first
    row); accurate to a few ulps times cond(M) for well-conditioned M such
    as an inertia matrix, and no allocation (unlike ``np.linalg.solve``).
    Raises ``np.linalg.LinAlgError`` as ``np.linalg.solve`` does in numba:
    for infs or NaNs in M or b, and for a singular M (here: det(M) == 0).
    """
    finite = np.isfinite(b0) and np.isfinite(b1) and np.isfinite(b2)
    for j in range(3):
        for k in range(3):
            finite = finite and np.isfinite(M[j, k])
    if not finite:
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    c10 = M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]
    c11 = M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
    c12 = M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]
    c20 = M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]
    c21 = M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]
    c22 = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    det = M[0, 0] * c00 + M[0, 1] * c01 + M[0, 2] * c02
    if det == 0.0:
        raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
    # M^-1 = adj(M) / det, adj(M)[j, k] = c[k, j]
    return ((c00 * b0 + c10 * b1 + c20 * b2) / det,
            (c01 * b0 + c11 * b1 + c21 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det)


@njit(cache=CACHE)
def rotation_zyx_into(rpy, R):
    """Write R_WP = Rz(yaw) Ry(pitch) Rx(roll) of ``rpy`` (rad) into R (3, 3)."""
    cr, sr = np.cos(rpy[0]), np.sin(rpy[0])
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr


@njit(cache=CACHE)
def euler_rate_matrix_into(rpy, H):
    """Write H(rpy) (see :func:`euler_rate_matrix`) into H (3, 3)."""
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    H[0, 0] = cp * cy
    H[0, 1] = -sy
    H[0, 2] = 0.0
    H[1, 0] = cp * sy
    H[1, 1] = cy
    H[1, 2] = 0.0
    H[2, 0] = -sp
    H[2, 1] = 0.0
    H[2, 2] = 1.0


@njit(cache=CACHE)
def euler_rate_matrix_dot_into(rpy, rpy_dot, Hd):
    """Write dH/dt (see :func:`euler_rate_matrix_dot`) into Hd (3, 3)."""
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    pd, yd = rpy_dot[1], rpy_dot[2]
    Hd[0, 0] = -sp * pd * cy - cp * sy * yd
    Hd[0, 1] = -cy * yd
    Hd[0, 2] = 0.0
    Hd[1, 0] = -sp * pd * sy + cp * cy * yd
    Hd[1, 1] = -sy * yd
    Hd[1, 2] = 0.0
    Hd[2, 0] = -cp * pd
    Hd[2, 1] = 0.0
    Hd[2, 2] = 0.0


@njit(cache=CACHE, error_model="numpy")
def wire_vectors_into(p_PA, p_WB, px, py, pz, R, L, u, r):
    """Wire vectors of the platform at p_WP = (px, py, pz) m with rotation R.

    Writes L (n,) lengths in m, u (n, 3) unit vectors A_i -> B_i in W and
    r (n, 3) = R p_PA_i in m, in W (as :func:`wire_geometry`).
    """
    for i in range(p_PA.shape[0]):
        r0, r1, r2 = matvec3(R, p_PA[i, 0], p_PA[i, 1], p_PA[i, 2])
        l0 = p_WB[i, 0] - px - r0
        l1 = p_WB[i, 1] - py - r1
        l2 = p_WB[i, 2] - pz - r2
        Li = np.sqrt(dot3(l0, l1, l2, l0, l1, l2))
        L[i] = Li
        u[i, 0], u[i, 1], u[i, 2] = l0 / Li, l1 / Li, l2 / Li
        r[i, 0], r[i, 1], r[i, 2] = r0, r1, r2


@njit(cache=CACHE)
def wire_geometry_into(p_PA, p_WB, X, R, L, u, r):
    """:func:`wire_geometry` of pose X written into L, u, r; R (3, 3) is work
    space and holds R_WP on return."""
    rotation_zyx_into(X[3:], R)
    wire_vectors_into(p_PA, p_WB, X[0], X[1], X[2], R, L, u, r)


@njit(cache=CACHE)
def jacobian_from_geometry_into(u, r, J):
    """Write J (n, 6), row i = -[u_i, r_i x u_i], into J."""
    for i in range(u.shape[0]):
        ux, uy, uz = u[i, 0], u[i, 1], u[i, 2]
        mx, my, mz = cross3(r[i, 0], r[i, 1], r[i, 2], ux, uy, uz)
        J[i, 0], J[i, 1], J[i, 2] = -ux, -uy, -uz
        J[i, 3], J[i, 4], J[i, 5] = -mx, -my, -mz


@njit(cache=CACHE, error_model="numpy")
def wire_jacobian_dot_into(L, u, r, X, Xd, Jd):
    """Write dJ/dt (n, 6) along the pose rate Xd into Jd, from the wire
    geometry (L, u, r) of pose X (see :func:`wire_jacobian_dot_kernel`)."""
    cp, sp = np.cos(X[4]), np.sin(X[4])
    cy, sy = np.cos(X[5]), np.sin(X[5])
    # w = H(X) rpy_dot, the rows of H as in euler_rate_matrix
    rd, pd, yd = Xd[3], Xd[4], Xd[5]
    wx = cp * cy * rd - sy * pd
    wy = cp * sy * rd + cy * pd
    wz = -sp * rd + yd
    vx, vy, vz = Xd[0], Xd[1], Xd[2]
    for i in range(u.shape[0]):
        ux, uy, uz = u[i, 0], u[i, 1], u[i, 2]
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        rdx, rdy, rdz = cross3(wx, wy, wz, rx, ry, rz)          # r_dot = w x r
        ldx, ldy, ldz = -vx - rdx, -vy - rdy, -vz - rdz        # l_dot = -v - r_dot
        ul = dot3(ux, uy, uz, ldx, ldy, ldz)
        Li = L[i]
        udx = (ldx - ux * ul) / Li                              # u_dot
        udy = (ldy - uy * ul) / Li
        udz = (ldz - uz * ul) / Li
        ax, ay, az = cross3(rdx, rdy, rdz, ux, uy, uz)
        bx, by, bz = cross3(rx, ry, rz, udx, udy, udz)
        Jd[i, 0], Jd[i, 1], Jd[i, 2] = -udx, -udy, -udz
        Jd[i, 3], Jd[i, 4], Jd[i, 5] = -(ax + bx), -(ay + by), -(az + bz)


# ------------------------------------------------------------ kernels

@njit(cache=CACHE)
def rotation_zyx(rpy):
    """R_WP = Rz(yaw) Ry(pitch) Rx(roll) for ``rpy`` in rad; returns (3, 3)."""
    R = np.empty((3, 3))
    rotation_zyx_into(rpy, R)
    return R


@njit(cache=CACHE)
def euler_rate_matrix(rpy):
    """H(rpy): w_WP = H [roll_dot, pitch_dot, yaw_dot] (w in W, rad/s)."""
    H = np.empty((3, 3))
    euler_rate_matrix_into(rpy, H)
    return H


@njit(cache=CACHE)
def euler_rate_matrix_dot(rpy, rpy_dot):
    """Time derivative of H for Euler rates ``rpy_dot`` (rad/s)."""
    Hd = np.empty((3, 3))
    euler_rate_matrix_dot_into(rpy, rpy_dot, Hd)
    return Hd


@njit(cache=CACHE)
def pose_rate_matrix(X):
    """G(X) = blkdiag(I3, H): V = G X_dot."""
    G = np.zeros((6, 6))
    for k in range(3):
        G[k, k] = 1.0
    euler_rate_matrix_into(X[3:], G[3:, 3:])
    return G


@njit(cache=CACHE)
def pose_rate_matrix_dot(X, Xd):
    """dG/dt = blkdiag(0, H_dot)."""
    Gd = np.zeros((6, 6))
    euler_rate_matrix_dot_into(X[3:], Xd[3:], Gd[3:, 3:])
    return Gd


@njit(cache=CACHE)
def wire_geometry(p_PA, p_WB, X):
    """Wire vectors of pose X.

    Returns
    -------
    L : (8,) wire lengths A_i -> B_i, m
    u : (8, 3) unit vectors from A_i to B_i, in W
    r : (8, 3) r_i = R_WP p_PA_i, m, in W
    """
    n = p_PA.shape[0]
    R = np.empty((3, 3))
    r = np.empty((n, 3))
    u = np.empty((n, 3))
    L = np.empty(n)
    wire_geometry_into(p_PA, p_WB, X, R, L, u, r)
    return L, u, r


@njit(cache=CACHE)
def cross(a, b):
    """a x b for 3-vectors."""
    out = np.empty(3)
    out[0], out[1], out[2] = cross3(a[0], a[1], a[2], b[0], b[1], b[2])
    return out


@njit(cache=CACHE)
def jacobian_from_geometry(u, r):
    """J (n x 6) from unit vectors and lever arms: row i = -[u_i, r_i x u_i]."""
    J = np.empty((u.shape[0], 6))
    jacobian_from_geometry_into(u, r, J)
    return J


@njit(cache=CACHE)
def wire_jacobian_kernel(p_PA, p_WB, X):
    """J(X), 8x6, with L_dot = J [v_WP; w_WP]."""
    L, u, r = wire_geometry(p_PA, p_WB, X)
    return jacobian_from_geometry(u, r)


@njit(cache=CACHE)
def wire_jacobian_dot_kernel(p_PA, p_WB, X, Xd):
    """dJ/dt along the pose rate Xd (pose coordinates, m/s and rad/s)."""
    L, u, r = wire_geometry(p_PA, p_WB, X)
    Jd = np.empty((u.shape[0], 6))
    wire_jacobian_dot_into(L, u, r, X, Xd, Jd)
    return Jd


# --------------------------------------------------------------- wrappers

def cable_lengths(rig, X):
    """Wire lengths (8,) in m between attachment and pulley points at pose X."""
    L, _, _ = wire_geometry(rig.p_PA, rig.p_WB, np.asarray(X, dtype=float))
    return L


def wire_jacobian(rig, X):
    """Twist Jacobian J (8, 6) at pose X: L_dot = J [v; w], w in W."""
    return wire_jacobian_kernel(rig.p_PA, rig.p_WB, np.asarray(X, dtype=float))


def wire_jacobian_dot(rig, X, X_dot):
    """dJ/dt (8, 6) at pose X moving with pose rate X_dot."""
    return wire_jacobian_dot_kernel(rig.p_PA, rig.p_WB, np.asarray(X, dtype=float),
                                    np.asarray(X_dot, dtype=float))


def euler_rate_to_angular_velocity(X):
    """H(X) (3, 3): w_WP = H [roll_dot, pitch_dot, yaw_dot]."""
    return euler_rate_matrix(np.asarray(X, dtype=float)[3:])


def euler_rate_to_angular_velocity_dot(X, X_dot):
    """dH/dt (3, 3)."""
    return euler_rate_matrix_dot(np.asarray(X, dtype=float)[3:],
                                 np.asarray(X_dot, dtype=float)[3:])


def wrench_of_tensions(rig, X, T):
    """Wrench [f; m_P] (N, N m, in W, about P) of wire tensions T (N) at pose X.

    Computed from the wire directions, independently of J, so that tests can
    check the identity ``wrench = -J^T T``.
    """
    _, u, r = wire_geometry(rig.p_PA, rig.p_WB, np.asarray(X, dtype=float))
    T = np.asarray(T, dtype=float)
    f = (T[:, None] * u).sum(axis=0)
    m = np.cross(r, T[:, None] * u).sum(axis=0)
    return np.concatenate([f, m])


@njit(cache=CACHE)
def twists_from_pose_rates(X, X_dot):
    """Twists [v_WP_W; w_WP_W] (n, 6), m/s and rad/s, of the poses ``X`` (n, 6) (m, rad)
    moving at the pose rates ``X_dot`` (n, 6) (m/s, rad/s): V = G(X) X_dot each."""
    out = np.empty_like(X)
    for k in range(X.shape[0]):
        out[k] = pose_rate_matrix(X[k]) @ X_dot[k]
    return out
