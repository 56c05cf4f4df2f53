"""Checks of the controller's nominal model (wdpr_hil.model.nominal_model) against
the physics it claims to condense, and against the rigid plant kernel.

The consistent-sign model (docs/model.md):
    A X_ddot + B X_dot + c_g + mu N = -J^T tau (+ D)
    A = mu M + J^T M0 J G / mu,   B = J^T (M0 (J_dot G + J G_dot) + C0 J G) / mu,
    c_g = -mu w_g,                theta_dot = -J G X_dot / mu.
"""

import itertools

import numpy as np
from numpy.testing import assert_allclose

from wdpr_hil.model import kinematics as K
from wdpr_hil.model import nominal_model as NM
from wdpr_hil.model import plant_dynamics as PD

# Central differences along a curve: step 1e-5 s gives truncation
# ~eps^2/6 |f'''| <= 1e-9 relative and rounding ~1e-11 relative (see
# test_kinematics.py); tolerances below are 1e-6 relative.
EPS = 1e-5


def random_pose(rig, rng):
    X = np.array(rig.home_pose, dtype=float)
    X[:3] += rng.uniform(-0.1, 0.1, 3)
    X[3:] += rng.uniform(-0.5, 0.5, 3)
    return X


def random_rate(rng, v=0.5, w=1.0):
    return np.concatenate([rng.uniform(-v, v, 3), rng.uniform(-w, w, 3)])


def grid_poses(rig):
    """3^6 = 729 poses: +-0.1 m and +-0.5 rad about home on every axis."""
    steps = [(-0.1, 0.0, 0.1)] * 3 + [(-0.5, 0.0, 0.5)] * 3
    return [np.asarray(rig.home_pose) + np.array(d) for d in itertools.product(*steps)]


def world_inertia(rig, X):
    R = K.rotation_zyx(X[3:])
    return R @ rig.inertia_P_kg_m2 @ R.T


def platform_momentum(rig, X, Xd):
    """[m v; I_W w] (Newton-Euler momentum about P, world frame)."""
    w = K.euler_rate_to_angular_velocity(X) @ Xd[3:]
    return np.concatenate([rig.mass_kg * Xd[:3], world_inertia(rig, X) @ w])


def motor_rates(rig, X, Xd):
    """theta_dot = -L_dot / mu (positive reels in)."""
    return -(K.wire_jacobian(rig, X) @ K.pose_rate_matrix(X) @ Xd) / rig.mu


def kinetic_energy(rig, X, Xd):
    """Platform plus rotor kinetic energy from the Newton-Euler ingredients."""
    w = K.euler_rate_to_angular_velocity(X) @ Xd[3:]
    th = motor_rates(rig, X, Xd)
    return (0.5 * rig.mass_kg * Xd[:3] @ Xd[:3] + 0.5 * w @ world_inertia(rig, X) @ w
            + 0.5 * rig.M0 * th @ th)


def rigid_step(rig, s, tau, n, h, C0=None):
    """plant_dynamics.rigid_step with the rig's parameters, no Coulomb friction."""
    return PD.rigid_step(s, np.asarray(tau, float), n, h, rig.p_PA, rig.p_WB, rig.mass_kg,
                         rig.inertia_P_kg_m2, rig.weight_wrench, np.zeros(6), rig.M0,
                         rig.C0 if C0 is None else C0, rig.mu, 0.0, 1e-3)


# (a) ------------------------------------------------------------------------
def test_effective_inertia_eigenvalues_have_positive_real_part(rig):
    poses = grid_poses(rig)
    assert len(poses) >= 200
    ev = np.array([np.linalg.eigvals(NM.effective_inertia(rig, X)) for X in poses])
    mags = np.abs(ev)
    msg = (f"over {len(poses)} poses: min Re(lambda) = {ev.real.min():.4g}, "
           f"|lambda| in [{mags.min():.4g}, {mags.max():.4g}], "
           f"max |Im(lambda)| = {np.abs(ev.imag).max():.3g}")
    assert ev.real.min() > 0.0, msg
    # all eigenvalues are real-dominated (A = S G with S SPD and G near I)
    assert np.abs(ev.imag).max() < 1e-2 * mags.max(), msg
    print(msg)


def test_symmetric_part_of_h_is_positive_definite_on_the_workspace(rig):
    """The reason for (a): A = S G with S = mu blkdiag(m I, I_W) + J^T M0 J / mu
    symmetric positive definite, so A is similar to S^1/2 G S^1/2, and if
    sym(G) = blkdiag(I, sym(H)) is positive definite every eigenvalue of A has
    a positive real part (field of values).  sym(H) depends on pitch and yaw
    only; check it on a dense grid of the +-0.5 rad box."""
    angles = np.linspace(-0.5, 0.5, 41)
    worst = min(np.linalg.eigvalsh(0.5 * (H + H.T)).min()
                for H in (K.euler_rate_matrix(np.array([0.0, p, y]))
                          for p in angles for y in angles))
    assert worst > 0.5, worst   # measured 0.617 at the corners
    X = np.asarray(rig.home_pose) + np.array([0.05, -0.05, 0.08, 0.4, -0.3, 0.2])
    R = K.rotation_zyx(X[3:])
    J = K.wire_jacobian(rig, X)
    S = np.zeros((6, 6))
    S[:3, :3] = rig.mu * rig.mass_kg * np.eye(3)
    S[3:, 3:] = rig.mu * R @ rig.inertia_P_kg_m2 @ R.T
    S += rig.M0 / rig.mu * J.T @ J
    assert_allclose(NM.effective_inertia(rig, X), S @ K.pose_rate_matrix(X),
                    rtol=1e-12, atol=1e-16)


def test_effective_inertia_at_home_is_symmetric_positive_definite(rig):
    # At home H = I, so G = I and A = mu M + J^T M0 J / mu is symmetric.
    A = NM.effective_inertia(rig, rig.home_pose)
    assert_allclose(A, A.T, rtol=0, atol=1e-15)
    assert np.linalg.eigvalsh(A).min() > 0


def test_effective_inertia_is_not_symmetric_away_from_home(rig):
    # Documents the property in docs/model.md: G (through H) makes A non-symmetric.
    X = np.asarray(rig.home_pose) + np.array([0, 0, 0, 0.3, 0.4, -0.3])
    A = NM.effective_inertia(rig, X)
    assert np.abs(A - A.T).max() > 1e-2 * np.abs(A).max()


# (b) ------------------------------------------------------------------------
def test_paper_printed_sign_is_not_positive_definite_at_home(rig):
    """The paper's eq. (7), A = -mu (M - J^T M0 J G / mu^2), is indefinite."""
    X = np.asarray(rig.home_pose, dtype=float)
    J = K.wire_jacobian(rig, X)
    G = K.pose_rate_matrix(X)
    M = NM.platform_mass_matrix(rig.mass_kg, rig.inertia_P_kg_m2, X)
    A_paper = -rig.mu * (M - J.T @ (rig.M0 * J @ G) / rig.mu ** 2)
    ev = np.linalg.eigvals(A_paper)
    assert ev.real.min() < 0, f"paper's A eigenvalues {ev}"
    # there is a direction with negative "kinetic energy" x^T A x < 0
    sym = np.linalg.eigh(0.5 * (A_paper + A_paper.T))
    x = sym.eigenvectors[:, 0]
    assert x @ A_paper @ x < 0
    # whereas the consistent model has positive energy in that direction
    A = NM.effective_inertia(rig, X)
    assert x @ A @ x > 0
    # the two differ exactly by twice the platform term
    assert_allclose(A - A_paper, 2 * rig.mu * M, rtol=0, atol=1e-15)


# (c) ------------------------------------------------------------------------
def test_rigid_step_motion_satisfies_inverse_dynamics(rig, rng):
    """X_ddot of rigid_step (coulomb = 0) makes the eq. (16) residual vanish.

    Semi-implicit Euler gives X_dot[k+1] = X_dot[k] + h a(s[k]), so the central
    difference (X_dot[k+1] - X_dot[k-1]) / 2h is the mean of a(s[k-1]) and
    a(s[k]): the residual at s[k] is first order in h, not zero.  We check it is
    small at h = 1e-7 and shrinks 10x when h does; a model mismatch (a wrong
    gravity sign gives 2 mu m g = 0.16 N m) would not shrink.
    """
    for _ in range(5):
        X, Xd = random_pose(rig, rng), random_rate(rng, 0.3, 1.0)
        tau = rng.uniform(-0.5, 0.5, 8)
        J = K.wire_jacobian(rig, X)
        scale = np.linalg.norm(J.T @ tau)
        rel = {}
        for h in (1e-6, 1e-7):
            s0 = np.concatenate([X, Xd])
            s1 = rigid_step(rig, s0, tau, 1, h)
            s2 = rigid_step(rig, s1, tau, 1, h)
            Xdd = (s2[6:] - s0[6:]) / (2 * h)
            res = NM.inverse_dynamics_torque_residual(rig, s1[:6], s1[6:], Xdd, tau)
            rel[h] = np.linalg.norm(res) / scale
            # the forward difference is exactly the acceleration used at s1
            Xdd_fwd = (s2[6:] - s1[6:]) / h
            res_fwd = NM.inverse_dynamics_torque_residual(rig, s1[:6], s1[6:], Xdd_fwd, tau)
            assert np.linalg.norm(res_fwd) < 1e-9 * scale, res_fwd
        assert rel[1e-7] < 1e-4, rel
        assert 5 < rel[1e-6] / rel[1e-7] < 20, rel


def test_rigid_step_conserves_energy_without_friction(rig, rng):
    """C0 = 0, no Coulomb, constant tau: KE - m g.p + tau.L / mu is conserved.

    The constant torque has the potential sum(tau_i L_i) / mu because
    theta_dot = -L_dot / mu and its power is tau.theta_dot.  KE is computed
    from the Newton-Euler ingredients (m, I_W, M0, theta_dot), not from A.
    The drift of semi-implicit Euler is first order in h: it must be small
    against the energy exchanged and shrink 5x when h does.  Measured: drift /
    exchange ~1e-4 at h = 1e-5; dropping J_dot from B gives ~1e-2.
    """
    def energy(s, tau):
        X, Xd = s[:6], s[6:]
        return (kinetic_energy(rig, X, Xd) - rig.mass_kg * rig.gravity_W @ X[:3]
                + tau @ K.cable_lengths(rig, X) / rig.mu)

    for _ in range(3):
        X, Xd = random_pose(rig, rng), random_rate(rng, 0.3, 1.0)
        tau = rng.uniform(-0.05, 0.05, 8)
        s0 = np.concatenate([X, Xd])
        drift = {}
        for h, n in ((1e-5, 2000), (2e-6, 10000)):
            s1 = rigid_step(rig, s0, tau, n, h, C0=0.0)
            drift[h] = energy(s1, tau) - energy(s0, tau)
            exchange = abs(kinetic_energy(rig, s1[:6], s1[6:]) - kinetic_energy(rig, X, Xd))
        assert exchange > 1e-3, "trajectory too quiet to test anything"
        assert abs(drift[1e-5]) < 2e-3 * exchange, (drift, exchange)
        assert 3.5 < drift[1e-5] / drift[2e-6] < 6.5, drift


def test_rigid_step_dissipates_viscous_power(rig, rng):
    """With C0 > 0: E(t) - E(0) = -integral of C0 |theta_dot|^2 dt."""
    X, Xd = random_pose(rig, rng), random_rate(rng, 0.3, 1.0)
    tau = rng.uniform(-0.05, 0.05, 8)
    h, n = 1e-5, 1000
    s = np.concatenate([X, Xd])

    def energy(s):
        return (kinetic_energy(rig, s[:6], s[6:]) - rig.mass_kg * rig.gravity_W @ s[:3]
                + tau @ K.cable_lengths(rig, s[:6]) / rig.mu)

    def power(s):
        th = motor_rates(rig, s[:6], s[6:])
        return rig.C0 * th @ th

    E0, p_prev, dissipated = energy(s), power(s), 0.0
    for _ in range(n):
        s = rigid_step(rig, s, tau, 1, h)
        p = power(s)
        dissipated += 0.5 * h * (p + p_prev)
        p_prev = p
    assert dissipated > 1e-3
    assert_allclose(energy(s) - E0, -dissipated, rtol=1e-3, atol=0)


def test_model_is_newton_euler_with_drive_equation(rig, rng):
    """A X_ddot + B X_dot + mu N == mu d/dt[m v; I_W w] - J^T (M0 theta_ddot + C0 theta_dot).

    This is the elimination of T (docs/model.md) as an identity: it holds for
    any X, X_dot, X_ddot.  The time derivatives are central differences along
    X(t) = X + t X_dot + t^2/2 X_ddot.  Also checks M X_ddot + N = d/dt[m v; I_W w]
    (Euler's equation, including the sign of the gyroscopic term).
    """
    for _ in range(25):
        X, Xd = random_pose(rig, rng), random_rate(rng)
        Xdd = random_rate(rng, 2.0, 5.0)

        def along(t):
            return X + t * Xd + 0.5 * t * t * Xdd, Xd + t * Xdd

        dh = (platform_momentum(rig, *along(EPS)) - platform_momentum(rig, *along(-EPS))) / (2 * EPS)
        thd = motor_rates(rig, X, Xd)
        thdd = (motor_rates(rig, *along(EPS)) - motor_rates(rig, *along(-EPS))) / (2 * EPS)
        M = NM.platform_mass_matrix(rig.mass_kg, rig.inertia_P_kg_m2, X)
        N = NM.coriolis_term(rig, X, Xd)
        assert_allclose(M @ Xdd + N, dh, rtol=1e-6, atol=1e-9)

        A = NM.effective_inertia(rig, X)
        B = NM.effective_damping(rig, X, Xd)
        J = K.wire_jacobian(rig, X)
        lhs = A @ Xdd + B @ Xd + rig.mu * N
        rhs = rig.mu * dh - J.T @ (rig.M0 * thdd + rig.C0 * thd)
        assert_allclose(lhs, rhs, rtol=1e-6, atol=1e-9 * np.abs(rhs).max())


def test_gravity_term_and_static_hold(rig):
    """c_g = -mu w_g (z down); the torques that zero the residual at rest hold
    the weight in an independent force balance (wrench_of_tensions, T = tau/mu)."""
    c_g = NM.gravity_term(rig)
    assert_allclose(c_g, [0, 0, -rig.mu * rig.mass_kg * 9.82, 0, 0, 0], rtol=1e-12, atol=0)
    X = np.asarray(rig.home_pose, dtype=float)
    J = K.wire_jacobian(rig, X)
    tau = np.linalg.pinv(J.T) @ (rig.mu * rig.weight_wrench)
    res = NM.inverse_dynamics_torque_residual(rig, X, np.zeros(6), np.zeros(6), tau)
    assert_allclose(res, 0.0, rtol=0, atol=1e-13)
    T = tau / rig.mu  # static drive equation: mu T = tau
    assert_allclose(K.wrench_of_tensions(rig, X, T) + rig.weight_wrench, 0.0,
                    rtol=0, atol=1e-10)


# (d) ------------------------------------------------------------------------
def test_kinetic_energy_is_quadratic_form_of_g_transpose_a(rig, rng):
    """0.5 Xd^T G^T (A / mu) Xd = 0.5 m |v|^2 + 0.5 w^T I_W w + 0.5 M0 |theta_dot|^2.

    w and theta_dot are taken from finite differences of R and of the wire
    lengths, so neither H nor J enters the right side.  The pose-coordinate
    mass matrix G^T A / mu must be symmetric positive definite everywhere.
    """
    for _ in range(25):
        X, Xd = random_pose(rig, rng), random_rate(rng)
        R = K.rotation_zyx(X[3:])
        W = (K.rotation_zyx(X[3:] + EPS * Xd[3:]) - K.rotation_zyx(X[3:] - EPS * Xd[3:])) @ R.T / (2 * EPS)
        w = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        L_dot = (K.cable_lengths(rig, X + EPS * Xd) - K.cable_lengths(rig, X - EPS * Xd)) / (2 * EPS)
        th = -L_dot / rig.mu
        ke_ref = (0.5 * rig.mass_kg * Xd[:3] @ Xd[:3] + 0.5 * w @ world_inertia(rig, X) @ w
                  + 0.5 * rig.M0 * th @ th)
        A = NM.effective_inertia(rig, X)
        G = K.pose_rate_matrix(X)
        assert_allclose(0.5 * Xd @ G.T @ A @ Xd / rig.mu, ke_ref, rtol=1e-7, atol=0)
    for X in grid_poses(rig)[::7]:
        A = NM.effective_inertia(rig, X)
        Kq = K.pose_rate_matrix(X).T @ A / rig.mu
        assert_allclose(Kq, Kq.T, rtol=0, atol=1e-12 * np.abs(Kq).max())
        assert np.linalg.eigvalsh(0.5 * (Kq + Kq.T)).min() > 0


# (e) ------------------------------------------------------------------------
def test_damping_at_rest_is_viscous_term(rig, rng):
    for _ in range(25):
        X = random_pose(rig, rng)
        J = K.wire_jacobian(rig, X)
        G = K.pose_rate_matrix(X)
        assert_allclose(NM.effective_damping(rig, X, np.zeros(6)),
                        J.T @ (rig.C0 * J @ G) / rig.mu, rtol=1e-12, atol=1e-15)


def test_damping_velocity_part_is_linear_in_rate(rig, rng):
    X, Xd = random_pose(rig, rng), random_rate(rng)
    B0 = NM.effective_damping(rig, X, np.zeros(6))
    B1 = NM.effective_damping(rig, X, Xd) - B0
    B2 = NM.effective_damping(rig, X, 2.0 * Xd) - B0
    assert np.abs(B1).max() > 1e-6
    assert_allclose(B2, 2.0 * B1, rtol=1e-10, atol=1e-15)
