"""Checks of wdpr_hil.model.pose_estimation: forward kinematics from wire lengths,
wire lengths from encoder counts (with the plant's elastic wire model) and
the pose rate from wire-length rates.

Poses are drawn from the pitch-test range: pitch within +-35 deg of the home
pose, plus offsets of up to 5 mm in x, y, z and 3 deg in roll and yaw.
Throughout, ``A = dL/dX = J(X) G(X)`` (8 x 6) and ``A^+`` its pseudo-inverse;
``||A^+||_2 = 1 / sigma_min(A)`` is 8.1 at home and up to about 11 in this
range.

Measured figures (shipped rig, seeded draws; kept here so a change shows):

* warm start 1 mm / 0.5 deg away: 3 iterations, error <= 3e-15 m / rad;
  cold start from home: 3-5 iterations, error <= 6e-15; along the pitch
  sine at 1 kHz, warm-started from the last estimate: 2 iterations;
* noise of 1e-5 m on the lengths: the pose differs from the linearised
  least-squares solution by up to 1.1e-8 (second order) and from an
  independent Gauss-Newton minimiser by up to 5e-10;
* encoder quantisation (2^20 counts/rev, rounding): pose error up to 3.7e-7
  (attitude, rad; 4.6e-8 m in position), 0.6 of the bound
  sqrt(8) ||A^+|| (1 + T/EA) mu pi / counts_per_rev (5.4e-7 at home);
* stretch, tensions 5-20 N (EA = 4e4 N): ignoring it (zero tensions) gives
  pose errors up to 0.26 mm and 0.16 deg; assuming the home tensions 0.25 mm
  and 0.13 deg; with the true tensions 1e-14 (rounding).
"""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.model import kinematics as K
from wdpr_hil.model import pose_estimation as PE

N_POSES = 40
PITCH_RANGE_RAD = np.radians(35.0)
OFFSET_M = 0.005
OFFSET_RAD = np.radians(3.0)
EPS = 1e-5          # central-difference step (see tests/test_kinematics.py)
ATOL_FD = 1e-8      # central-difference tolerance, as in tests/test_kinematics.py
POSE_ATOL = 1e-9    # round-trip accuracy asked of the solver, m and rad
HOME_TENSION_N = 10.0   # uniform pretension used where the gain set does not matter


def random_pose(rig, rng, pitch=None):
    """Pose in the pitch-test range about the home pose."""
    X = np.array(rig.home_pose, dtype=float)
    X[:3] += rng.uniform(-OFFSET_M, OFFSET_M, 3)
    X[3] += rng.uniform(-OFFSET_RAD, OFFSET_RAD)
    X[5] += rng.uniform(-OFFSET_RAD, OFFSET_RAD)
    X[4] += rng.uniform(-PITCH_RANGE_RAD, PITCH_RANGE_RAD) if pitch is None else pitch
    return X


def warm_start(X, rng):
    """A pose 1 mm (position) and 0.5 deg (attitude) from X, random directions."""
    dp = rng.normal(size=3)
    da = rng.normal(size=3)
    return X + np.concatenate([1e-3 * dp / np.linalg.norm(dp),
                               np.radians(0.5) * da / np.linalg.norm(da)])


def lengths(rig, X):
    return K.cable_lengths(rig, X)


def solve(rig, L, X0, est=None):
    """forward_kinematics with the estimator's default settings."""
    max_it = PE.DEFAULT_MAX_ITERATIONS if est is None else est.max_iterations
    tol = PE.DEFAULT_TOLERANCE if est is None else est.tolerance
    return PE.forward_kinematics(np.asarray(L, float), np.asarray(X0, float),
                                 rig.p_PA, rig.p_WB, max_it, tol)


def counts_for_rest_lengths(est, L_rest):
    """Exact (non-integer) encoder counts that give the rest lengths L_rest."""
    theta = (est.L_rest0 - L_rest) / est.mu
    return theta * est.counts_per_rev / (2.0 * np.pi)


def stretch(rig, L_geo, T):
    """The plant's stretch of wires of geometric length L_geo under tension T."""
    from drake_systems.cable_plant import wire_stretch_for_tension
    return wire_stretch_for_tension(rig, L_geo, T)


def reference_gauss_newton(rig, L_meas, X0, iterations=8):
    """Plain Gauss-Newton with numpy's lstsq and the kinematics module's J, G:
    an independent reference for the least-squares pose."""
    X = np.array(X0, dtype=float)
    for _ in range(iterations):
        A = K.wire_jacobian(rig, X) @ K.pose_rate_matrix(X)
        dX, *_ = np.linalg.lstsq(A, lengths(rig, X) - L_meas, rcond=None)
        X -= dX
    return X


@pytest.fixture(scope="module")
def estimator(rig):
    return PE.EncoderPoseEstimator.for_rig(rig, np.full(8, HOME_TENSION_N))


def pinv_norm(rig, X):
    """||A^+||_2 = 1 / sigma_min(J G) at X."""
    return 1.0 / np.linalg.svd(PE.length_jacobian(X, rig.p_PA, rig.p_WB),
                               compute_uv=False)[-1]


# ------------------------------------------------------------ Jacobian

def test_length_jacobian_is_j_g_and_matches_central_difference(rig, rng):
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        A = PE.length_jacobian(X, rig.p_PA, rig.p_WB)
        JG = K.wire_jacobian(rig, X) @ K.pose_rate_matrix(X)
        assert_allclose(A, JG, rtol=0, atol=1e-15)
        for k in range(6):
            d = np.zeros(6)
            d[k] = 1.0
            fd = (lengths(rig, X + EPS * d) - lengths(rig, X - EPS * d)) / (2 * EPS)
            assert_allclose(A[:, k], fd, rtol=0, atol=ATOL_FD)


# ------------------------------------------------------------ round trip

def test_round_trip_from_warm_start(rig, rng):
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        Xe, residual, iterations = solve(rig, lengths(rig, X), warm_start(X, rng))
        assert_allclose(Xe, X, rtol=0, atol=POSE_ATOL)
        assert residual < 1e-13
        assert 1 <= iterations <= 4


def test_round_trip_from_cold_start_at_home_across_pitch_range(rig, rng):
    """Cold start from home: measured 3-5 iterations over the whole range."""
    iterations_seen = []
    for pitch in np.linspace(-PITCH_RANGE_RAD, PITCH_RANGE_RAD, 15):
        for _ in range(4):
            X = random_pose(rig, rng, pitch=pitch)
            Xe, residual, iterations = solve(rig, lengths(rig, X), rig.home_pose)
            assert_allclose(Xe, X, rtol=0, atol=POSE_ATOL)
            assert residual < 1e-13
            iterations_seen.append(iterations)
    assert max(iterations_seen) <= 6 < PE.DEFAULT_MAX_ITERATIONS


def test_one_kilohertz_warm_start_needs_two_iterations(rig, estimator):
    """Along the paper's pitch sine (pi/6 sin t, up to 0.52 rad/s) sampled at
    the control period, warm-started from the last estimate, with quantised
    encoders: two iterations per period."""
    X_last = rig.home_pose.copy()
    T = estimator.reference_tensions
    for t in np.arange(rig.period_s, 3.2, rig.period_s):
        X = rig.home_pose.copy()
        X[4] = np.pi / 6 * np.sin(t)
        L = lengths(rig, X)
        counts = np.round(counts_for_rest_lengths(estimator, L - stretch(rig, L, T)))
        X_last, _, _, iterations = estimator.estimate(counts, np.zeros(8), X_last)
        assert iterations <= 2
        assert_allclose(X_last, X, rtol=0, atol=1e-6)


def test_iteration_limit_is_reported(rig, rng):
    X = random_pose(rig, rng, pitch=PITCH_RANGE_RAD)
    _, _, iterations = PE.forward_kinematics(lengths(rig, X), rig.home_pose.copy(),
                                             rig.p_PA, rig.p_WB, 1, PE.DEFAULT_TOLERANCE)
    assert iterations == 1  # == max_iterations: not converged


def test_nan_lengths_are_reported_as_not_converged(rig):
    L = lengths(rig, rig.home_pose)
    L[3] = np.nan
    X, residual, iterations = solve(rig, L, rig.home_pose)
    assert iterations == PE.DEFAULT_MAX_ITERATIONS
    assert np.isnan(residual)
    assert_allclose(X, rig.home_pose, atol=0)  # the guess comes back untouched


# ------------------------------------------------------------ over-determined

def test_inconsistent_lengths_give_least_squares_residual_and_bounded_error(rig, rng):
    noise_m = 1e-5
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        n = rng.normal(0.0, noise_m, 8)
        Xe, residual, _ = solve(rig, lengths(rig, X) + n, warm_start(X, rng))
        A = PE.length_jacobian(X, rig.p_PA, rig.p_WB)
        dX_lin, *_ = np.linalg.lstsq(A, n, rcond=None)
        r_lin = A @ dX_lin - n
        rms_lin = np.sqrt(np.mean(r_lin ** 2))
        # second-order terms: |n|^2 times a curvature of O(1) per m -> ~1e-9 m
        assert_allclose(residual, rms_lin, rtol=1e-3, atol=1e-10)
        # the linearisation leaves |A^+| |d2L/dX2| |dX|^2 ~ 10 * 1 * (2e-4)^2 (measured
        # up to 1.1e-8, in roll, the least well determined coordinate)
        assert_allclose(Xe - X, dX_lin, rtol=0, atol=1e-7)
        assert np.linalg.norm(Xe - X) <= pinv_norm(rig, X) * np.linalg.norm(n) * (1 + 1e-3)
        # Xe is the least-squares pose to POSE_ATOL: with a residual, Gauss-Newton
        # converges linearly (factor ~ |r| |d2L/dX2| |A^+|^2 ~ 3e-3), so the error
        # left after the last step (< tolerance = 1e-7) is ~3e-10 (measured 5e-10).
        X_star = reference_gauss_newton(rig, lengths(rig, X) + n, X)
        assert_allclose(Xe, X_star, rtol=0, atol=POSE_ATOL)


# ------------------------------------------------------------ encoders

def test_wire_lengths_without_tensions_are_rest_lengths(rig, estimator, rng):
    counts = rng.integers(-200000, 200000, 8)
    L_rest = estimator.L_rest0 - rig.mu * 2 * np.pi * counts / rig.encoder_counts_per_rev
    for T in (None, np.zeros(8)):
        L = PE.wire_lengths_from_encoders(counts, rig.encoder_counts_per_rev, rig.mu,
                                          estimator.L_rest0, rig.wire_extra_length_m,
                                          rig.wire_EA_N, T)
        assert_allclose(L, L_rest, rtol=0, atol=1e-15)


def test_wire_lengths_invert_the_plant_stretch(rig, estimator, rng):
    """L_rest + T (L_rest + l_drum) / EA is the L_geo with stretch(L_geo, T) = L_geo - L_rest."""
    for _ in range(N_POSES):
        L = lengths(rig, random_pose(rig, rng))
        T = rng.uniform(5.0, 20.0, 8)
        counts = counts_for_rest_lengths(estimator, L - stretch(rig, L, T))
        assert_allclose(estimator.wire_lengths(counts, T), L, rtol=0, atol=1e-14)


def test_encoder_quantisation_error_is_below_its_bound(rig, estimator, rng):
    """Rounding to counts moves each rest length by at most mu pi / counts_per_rev,
    the geometric length by (1 + T / EA) times that, and the pose by at most
    ||A^+|| |dL| <= ||A^+|| sqrt(8) (1 + T / EA) mu pi / counts_per_rev."""
    T = estimator.reference_tensions
    dL_max = (1 + T.max() / rig.wire_EA_N) * rig.mu * np.pi / rig.encoder_counts_per_rev
    worst = 0.0
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        L = lengths(rig, X)
        counts = np.round(counts_for_rest_lengths(estimator, L - stretch(rig, L, T)))
        Xe, _, residual, iterations = estimator.estimate(counts, np.zeros(8), warm_start(X, rng))
        assert iterations < estimator.max_iterations
        bound = pinv_norm(rig, X) * np.sqrt(8) * dL_max
        err = np.linalg.norm(Xe - X)
        assert err <= bound * (1 + 1e-3)
        assert residual <= dL_max
        worst = max(worst, err / bound)
    assert worst > 0.02  # the test does see quantisation (not exact counts)


# ------------------------------------------------------------ stretch

def stretch_errors(rig, estimator, rng, tensions_for_estimate):
    """Max position (m) and attitude (deg) errors over random poses with
    tensions of 5-20 N, estimated with the tensions tensions_for_estimate(T)."""
    pos, att = 0.0, 0.0
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        L = lengths(rig, X)
        T = rng.uniform(5.0, 20.0, 8)
        counts = counts_for_rest_lengths(estimator, L - stretch(rig, L, T))
        Xe, _, _, _ = estimator.estimate(counts, np.zeros(8), warm_start(X, rng),
                                         tensions=tensions_for_estimate(T))
        pos = max(pos, np.abs(Xe[:3] - X[:3]).max())
        att = max(att, np.degrees(np.abs(Xe[3:] - X[3:]).max()))
    return pos, att


def test_stretch_compensation(rig, estimator, rng):
    ignored = stretch_errors(rig, estimator, rng, lambda T: np.zeros(8))
    home = stretch_errors(rig, estimator, rng, lambda T: None)
    compensated = stretch_errors(rig, estimator, rng, lambda T: T)
    print(f"\nstretch, tensions 5-20 N: pose error ignored {ignored[0]:.3g} m "
          f"{ignored[1]:.3g} deg; home tensions {home[0]:.3g} m {home[1]:.3g} deg; "
          f"compensated {compensated[0]:.3g} m {compensated[1]:.3g} deg")
    assert ignored[0] > 1e-4 and ignored[1] > 0.05   # 0.26 mm, 0.12 deg measured
    assert home[0] < ignored[0]
    assert compensated[0] < POSE_ATOL
    assert compensated[1] < np.degrees(POSE_ATOL)


# ------------------------------------------------------------ against the plant

@pytest.fixture(scope="module")
def plant_and_tensions(rig):
    from drake_systems.cable_plant import CablePlant
    from drake_systems.simulation_diagram import home_tensions
    from wdpr_hil.config.gains import load_gains
    gains = load_gains(Path(__file__).resolve().parents[1] / "rigs" / "gains"
                       / "designed_sampled.yaml")
    T0 = home_tensions(rig, gains)
    return CablePlant(rig, T0), T0


def test_estimator_matches_elastic_plant_at_home(rig, plant_and_tensions):
    plant, T0 = plant_and_tensions
    est = PE.EncoderPoseEstimator.for_rig(rig, T0)
    context = plant.CreateDefaultContext()
    L_plant = plant.wire_lengths_output.Eval(context)
    assert_allclose(est.L_rest0, plant.wire_rest_lengths_at_home, rtol=0, atol=1e-15)
    assert_allclose(plant.tensions_output.Eval(context), T0, rtol=0, atol=1e-12)
    assert_allclose(plant.motor_angle_output.Eval(context), np.zeros(8), atol=0)
    L = PE.wire_lengths_from_encoders(np.zeros(8), rig.encoder_counts_per_rev, rig.mu,
                                      est.L_rest0, rig.wire_extra_length_m, rig.wire_EA_N, T0)
    assert_allclose(L, L_plant, rtol=0, atol=1e-15)
    X, X_dot, residual, iterations = est.estimate(np.zeros(8), np.zeros(8), rig.home_pose)
    assert_allclose(X, rig.home_pose, rtol=0, atol=1e-14)
    assert_allclose(X_dot, np.zeros(6), atol=1e-15)
    assert residual < 1e-15 and iterations == 1


def test_estimator_matches_elastic_plant_in_motion(rig, plant_and_tensions):
    """After 30 ms of unbalanced torques the plant is moving: the lengths from
    its rotor angles and elastic tensions (tension minus the damping part
    c_wire * stretch_rate) are its geometric lengths, the pose its pose."""
    from pydrake.systems.analysis import Simulator
    plant, T0 = plant_and_tensions
    est = PE.EncoderPoseEstimator.for_rig(rig, T0)
    context = plant.CreateDefaultContext()
    # imbalance of 0.5 T0 mu ~ 0.04 N m per drive, above the 0.01 N m of Coulomb friction
    tau = rig.mu * T0 * np.linspace(0.5, 1.5, 8)
    plant.motor_torque_input.FixValue(context, tau)
    Simulator(plant, context).AdvanceTo(0.03)
    X = plant.pose_output.Eval(context)
    theta = plant.motor_angle_output.Eval(context)
    theta_dot = plant.motor_velocity_output.Eval(context)
    T = plant.tensions_output.Eval(context)
    L_plant = plant.wire_lengths_output.Eval(context)
    L_dot = K.wire_jacobian(rig, X) @ plant.twist_output.Eval(context)
    assert np.abs(theta).max() > 1e-3 and np.all(T > 0)   # moved, taut
    T_elastic = T - rig.wire_damping_N_s_m * (L_dot + rig.mu * theta_dot)
    counts = theta * rig.encoder_counts_per_rev / (2 * np.pi)
    assert_allclose(est.wire_lengths(counts, T_elastic), L_plant, rtol=0, atol=1e-13)
    Xe, Xe_dot, residual, _ = est.estimate(counts, theta_dot, rig.home_pose, T_elastic)
    assert_allclose(Xe, X, rtol=0, atol=POSE_ATOL)
    assert residual < 1e-12
    # the rate ignores the stretch rate: error bounded by ||A^+|| |stretch rate|
    stretch_rate = L_dot + rig.mu * theta_dot
    err = np.linalg.norm(Xe_dot - plant.pose_rate_output.Eval(context))
    assert err <= pinv_norm(rig, X) * np.linalg.norm(stretch_rate) * (1 + 1e-6) + 1e-12


# ------------------------------------------------------------ pose rate

def test_pose_rate_is_exact_for_consistent_rates(rig, rng):
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        X_dot = np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.0, 1.0, 3)])
        L_dot = K.wire_jacobian(rig, X) @ K.pose_rate_matrix(X) @ X_dot
        assert_allclose(PE.pose_rate_from_wire_rates(X, L_dot, rig.p_PA, rig.p_WB), X_dot,
                        rtol=0, atol=1e-12)


def test_pose_rate_matches_central_difference_of_lengths(rig, rng):
    """(L(X + X_dot dt) - L(X - X_dot dt)) / 2 dt = A X_dot + O(dt^2); the rate
    recovered from it differs from X_dot by at most ||A^+|| times that error."""
    dt = EPS
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        X_dot = np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.0, 1.0, 3)])
        L_dot = (lengths(rig, X + X_dot * dt) - lengths(rig, X - X_dot * dt)) / (2 * dt)
        Xe_dot = PE.pose_rate_from_wire_rates(X, L_dot, rig.p_PA, rig.p_WB)
        assert_allclose(Xe_dot, X_dot, rtol=0, atol=pinv_norm(rig, X) * np.sqrt(8) * ATOL_FD)


def test_estimate_pose_rate_from_motor_velocities(rig, estimator, rng):
    """velocity = -L_dot / mu (positive reels in) gives back X_dot."""
    for _ in range(N_POSES):
        X = random_pose(rig, rng)
        X_dot = np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.0, 1.0, 3)])
        L = lengths(rig, X)
        T = estimator.reference_tensions
        counts = counts_for_rest_lengths(estimator, L - stretch(rig, L, T))
        velocity = -(PE.length_jacobian(X, rig.p_PA, rig.p_WB) @ X_dot) / rig.mu
        Xe, Xe_dot, _, _ = estimator.estimate(counts, velocity, warm_start(X, rng))
        assert_allclose(Xe, X, rtol=0, atol=POSE_ATOL)
        assert_allclose(Xe_dot, X_dot, rtol=0, atol=1e-9)
