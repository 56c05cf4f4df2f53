"""Finite-difference and identity checks of wdpr_hil.model.kinematics (and the
quaternion helpers of wdpr_hil.model.plant_dynamics).

Conventions under test (module docstring of wdpr_hil/model/kinematics.py):
R_WP = Rz(yaw) Ry(pitch) Rx(roll), z axis down, L_dot = J [v; w_world],
w_world = H rpy_dot, G = blkdiag(I, H), wrench of tensions = -J^T T.

Step size and tolerances of the central differences
---------------------------------------------------
A central difference (f(x + eps d) - f(x - eps d)) / (2 eps) has truncation
error eps^2 / 6 * |d^3 f / ds^3| and rounding error about 1e-16 |f| / eps.
Here f is a wire length (0.5-1.3 m), a Jacobian entry (|.| <= 1 for the
direction part, <= 0.25 m for the moment part), a rotation matrix entry or an
H entry (|.| <= 1); along our directions (|v| <= 0.5 m/s, |rates| <= 1 rad/s)
their third derivatives are at most O(10).  With EPS = 1e-5 the truncation
error is <= ~2e-10 and the rounding error ~1e-11; measured maximum errors over
the sampled poses are 5e-11 to 1.1e-10.  ATOL = 1e-8 is ~100x above that,
while any real defect (a sign, a missing H, a dropped term) gives errors of
order 1e-3 to 1 in these quantities.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.model import kinematics as K
from wdpr_hil.model import plant_dynamics as PD

N_POSES = 25
EPS = 1e-5
ATOL = 1e-8
RTOL = 1e-7


def random_pose(rig, rng):
    """Pose within the workspace: +-0.1 m about home, angles within +-0.5 rad."""
    X = np.array(rig.home_pose, dtype=float)
    X[:3] += rng.uniform(-0.1, 0.1, 3)
    X[3:] += rng.uniform(-0.5, 0.5, 3)
    return X


def random_rate(rng):
    """Pose rate: +-0.5 m/s, +-1 rad/s Euler rates."""
    return np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.0, 1.0, 3)])


def central(f, x, d, eps=EPS):
    """Central difference of f at x along direction d."""
    return (f(x + eps * d) - f(x - eps * d)) / (2 * eps)


def vee(W):
    """Axial vector of the skew-symmetric part of W."""
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


def Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.fixture
def samples(rig, rng):
    return [(random_pose(rig, rng), random_rate(rng)) for _ in range(N_POSES)]


# (a) ---------------------------------------------------------------- J
def test_jacobian_matches_central_difference_of_lengths(rig, samples):
    for X, Xd in samples:
        J = K.wire_jacobian(rig, X)
        G = K.pose_rate_matrix(X)
        L_dot_fd = central(lambda x: K.cable_lengths(rig, x), X, Xd)
        assert_allclose(J @ G @ Xd, L_dot_fd, rtol=RTOL, atol=ATOL,
                        err_msg=f"L_dot = J G X_dot fails at X = {X}, X_dot = {Xd}")


def test_jacobian_rows_are_minus_unit_vector_and_moment(rig, samples):
    # Row i = -[u_i, r_i x u_i] with u_i unit: the direction part has unit norm.
    for X, _ in samples:
        J = K.wire_jacobian(rig, X)
        assert_allclose(np.linalg.norm(J[:, :3], axis=1), 1.0, rtol=0, atol=1e-12)
        assert_allclose(np.einsum("ij,ij->i", J[:, :3], J[:, 3:]), 0.0, rtol=0,
                        atol=1e-12, err_msg="r x u must be orthogonal to u")


# (b) ---------------------------------------------------------------- J-dot
def test_jacobian_dot_matches_central_difference_of_jacobian(rig, samples):
    for X, Xd in samples:
        Jd = K.wire_jacobian_dot(rig, X, Xd)
        Jd_fd = central(lambda x: K.wire_jacobian(rig, x), X, Xd)
        assert_allclose(Jd, Jd_fd, rtol=RTOL, atol=ATOL,
                        err_msg=f"J_dot fails at X = {X}, X_dot = {Xd}")


# (c) ---------------------------------------------------------------- H
def test_euler_rate_matrix_gives_world_angular_velocity(rig, samples):
    for X, Xd in samples:
        rpy, rpy_dot = X[3:], Xd[3:]
        R = K.rotation_zyx(rpy)
        R_dot = central(K.rotation_zyx, rpy, rpy_dot)
        W = R_dot @ R.T
        # R_dot R^T (not R^T R_dot) is [w]x with w in the world frame W;
        # it is skew-symmetric to FD accuracy.
        assert_allclose(W + W.T, 0.0, rtol=0, atol=ATOL)
        w_fd = vee(W)
        H = K.euler_rate_to_angular_velocity(X)
        assert_allclose(H @ rpy_dot, w_fd, rtol=RTOL, atol=ATOL,
                        err_msg=f"w = H rpy_dot fails at rpy = {rpy}")


# (d) ---------------------------------------------------------------- H-dot, G-dot
def test_euler_rate_matrix_dot_matches_central_difference(rig, samples):
    for X, Xd in samples:
        Hd = K.euler_rate_to_angular_velocity_dot(X, Xd)
        Hd_fd = central(K.euler_rate_to_angular_velocity, X, Xd)
        assert_allclose(Hd, Hd_fd, rtol=RTOL, atol=ATOL, err_msg=f"H_dot at X = {X}")


def test_pose_rate_matrix_and_its_dot(rig, samples):
    for X, Xd in samples:
        G = K.pose_rate_matrix(X)
        assert_allclose(G[:3, :3], np.eye(3), rtol=0, atol=0)
        assert_allclose(G[:3, 3:], 0.0, rtol=0, atol=0)
        assert_allclose(G[3:, :3], 0.0, rtol=0, atol=0)
        assert_allclose(G[3:, 3:], K.euler_rate_to_angular_velocity(X), rtol=0, atol=0)
        Gd = K.pose_rate_matrix_dot(X, Xd)
        Gd_fd = central(K.pose_rate_matrix, X, Xd)
        assert_allclose(Gd, Gd_fd, rtol=RTOL, atol=ATOL, err_msg=f"G_dot at X = {X}")


# (e) ---------------------------------------------------------------- R
def test_rotation_zyx_is_rz_ry_rx_and_orthonormal(rig, rng):
    for _ in range(N_POSES):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        R = K.rotation_zyx(rpy)
        assert_allclose(R, Rz(rpy[2]) @ Ry(rpy[1]) @ Rx(rpy[0]), rtol=0, atol=1e-14)
        assert_allclose(R.T @ R, np.eye(3), rtol=0, atol=1e-14)
        assert_allclose(np.linalg.det(R), 1.0, rtol=0, atol=1e-14)
    # the order matters (Ry Rx != Rx Ry), so the check above pins ZYX down
    rpy = np.array([0.3, 0.4, 0.0])
    assert not np.allclose(K.rotation_zyx(rpy), Rx(0.3) @ Ry(0.4))


# (f) ---------------------------------------------------------------- wrench
def test_wrench_of_tensions_is_minus_j_transpose_t(rig, samples, rng):
    for X, _ in samples:
        T = rng.uniform(0.0, 60.0, 8)
        J = K.wire_jacobian(rig, X)
        assert_allclose(K.wrench_of_tensions(rig, X, T), -J.T @ T, rtol=1e-12, atol=1e-12)


def test_wrench_of_tensions_direction_and_power(rig, samples, rng):
    # Independent of J: a wire pulls the platform towards its pulley, and the
    # power of the tension wrench on the twist V is -T . L_dot (wires that
    # shorten under tension do positive work on the platform).
    X, _ = samples[0]
    for i in range(8):
        T = np.zeros(8)
        T[i] = 10.0
        f = K.wrench_of_tensions(rig, X, T)[:3]
        R = K.rotation_zyx(X[3:])
        towards = rig.p_WB[i] - X[:3] - R @ rig.p_PA[i]
        assert_allclose(f, 10.0 * towards / np.linalg.norm(towards), rtol=1e-12, atol=1e-12)
    for X, Xd in samples:
        T = rng.uniform(0.0, 60.0, 8)
        V = K.pose_rate_matrix(X) @ Xd
        L_dot_fd = central(lambda x: K.cable_lengths(rig, x), X, Xd)
        assert_allclose(K.wrench_of_tensions(rig, X, T) @ V, -T @ L_dot_fd,
                        rtol=1e-7, atol=60 * 8 * ATOL)


# (g) ---------------------------------------------------------------- quaternions
def test_quaternion_helpers_agree_with_rotation_zyx(rig, rng):
    for _ in range(N_POSES):
        rpy = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-1.4, 1.4),
                        rng.uniform(-np.pi, np.pi)])
        q = PD.rpy_to_quat(rpy)
        assert_allclose(np.linalg.norm(q), 1.0, rtol=0, atol=1e-14)
        R = K.rotation_zyx(rpy)
        assert_allclose(PD.quat_to_rotation(q), R, rtol=0, atol=1e-14)
        assert_allclose(PD.rotation_to_rpy(R), rpy, rtol=0, atol=1e-12)
        # -q is the same rotation
        assert_allclose(PD.quat_to_rotation(-q), R, rtol=0, atol=1e-14)


def test_quaternion_world_increment_is_left_multiplied_rotation(rig, rng):
    # quat_integrate_world(q, w, h) must give exp([w]x h) R(q): a rotation
    # about the *world* axis w (Rodrigues), applied on the left.
    for _ in range(10):
        rpy = rng.uniform(-0.5, 0.5, 3)
        q = PD.rpy_to_quat(rpy)
        w = rng.uniform(-3, 3, 3)
        h = 0.01
        angle = np.linalg.norm(w) * h
        k = w / np.linalg.norm(w)
        Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        dR = np.eye(3) + np.sin(angle) * Kx + (1 - np.cos(angle)) * Kx @ Kx
        q1 = PD.quat_integrate_world(q, w, h)
        assert_allclose(PD.quat_to_rotation(q1), dR @ K.rotation_zyx(rpy), rtol=0, atol=1e-13)


def test_elastic_pose_and_rates_inverts_h(rig, rng):
    # state -> (X, X_dot): the Euler rates must reproduce the world w via H.
    for _ in range(10):
        X = random_pose(rig, rng)
        w = rng.uniform(-1, 1, 3)
        s = np.zeros(PD.E_SIZE)
        s[PD.E_P:PD.E_P + 3] = X[:3]
        s[PD.E_Q:PD.E_Q + 4] = PD.rpy_to_quat(X[3:])
        s[PD.E_V:PD.E_V + 3] = [0.1, -0.2, 0.3]
        s[PD.E_W:PD.E_W + 3] = w
        Xo, Xdo = PD.elastic_pose_and_rates(s)
        assert_allclose(Xo, X, rtol=0, atol=1e-12)
        assert_allclose(Xdo[:3], [0.1, -0.2, 0.3], rtol=0, atol=0)
        assert_allclose(K.euler_rate_to_angular_velocity(Xo) @ Xdo[3:], w, rtol=0, atol=1e-12)
