"""Pose of the platform from the 8 drive encoders: forward kinematics and rates.

The HIL harness has no vision system on the real rig's CAN link; it measures
the motor angles.  This module turns them into the pose X and the pose rate
X_dot that the controller Diagram expects, with the conventions of
:mod:`wdpr_hil.model.kinematics` (pose ``X = (x, y, z, roll, pitch, yaw)`` in m and
rad, ZYX angles, ``L_dot = J G(X) X_dot``) and the motor-angle convention of
:mod:`drake_systems.cable_plant` (positive angle reels the wire in, zero at
home).

Wire model (the plant's elastic wire, ``wdpr_hil.model.plant_dynamics``)
--------------------------------------------------------------------
Motor angle from the encoder counts (signed, from the home pose)::

    theta = 2 pi counts / counts_per_rev                     (rad)

Rest (unstretched) length between the drum and the attachment point A_i,
counted like the geometric length, i.e. without the pulley-to-drum part::

    L_rest = L_rest0 - mu theta                              (m)

The plant's wire is a spring of stiffness ``k = EA / (L_rest + l_drum)``
(``l_drum`` = ``Rig.wire_extra_length_m``, the free length between pulley
and drum that stretches too), with tension ``T = k (L_geo - L_rest)`` while
taut.  Inverted for the geometric length A_i B_i::

    L_geo = L_rest + T (L_rest + l_drum) / EA                (m)

This is exactly the plant's static law.  The plant adds a damping term
``c_wire * stretch_rate`` to the tension, so the tensions passed here should
be the elastic part; passing the total tension errs by
``c_wire * stretch_rate / k`` per wire (2e-7 m at 5e-4 m/s of stretch rate
for the shipped rig, c_wire = 20 N s/m, k ~ 4.7e4 N/m).  A slack wire
(T = 0) only bounds its geometric length from above (``L_geo <= L_rest``);
the estimate then takes ``L_geo = L_rest``.

What the stretch is worth (shipped rig, EA = 4e4 N, poses of the pitch
test, tensions 5-20 N; ``tests/test_pose_estimation.py``): ignoring it
(zero tensions) errs by up to 0.26 mm in position and 0.16 deg in attitude
(medians 0.11 mm, 0.05 deg); assuming the home tensions instead of the true
ones barely helps (0.25 mm, 0.13 deg) because 5-20 N is far from the ~10 N
at home; with the true tensions the error is at rounding level (1e-14).
So pass the best tensions the caller has (the commanded tension
distribution, or tensions from the drive currents).

``L_rest0`` is set as :class:`drake_systems.cable_plant.CablePlant` sets it:
``L_rest0 = L_home - s(T0)`` with ``s`` the stretch of a wire of geometric
length ``L_home`` under the home tensions ``T0``
(``s = T0 (L_home + l_drum) / (EA + T0)``), i.e. the encoders read 0 at
home with the wires pretensioned to ``T0``.

Forward kinematics
------------------
Eight measured lengths, six unknowns: the pose minimises
``|r(X)|^2`` with ``r(X) = L(X) - L_meas`` (geometric lengths of
:func:`wdpr_hil.model.kinematics.wire_geometry`).  The solver is Levenberg-Marquardt
with Marquardt's diagonal scaling, ``(A^T A + lam diag(A^T A)) dX = -A^T r``
with ``A = dL/dX = J(X) G(X)``, starting from a damping ``lam`` so small
(``INITIAL_DAMPING``) that near the solution it is Gauss-Newton (quadratic
convergence for consistent lengths); a step that would raise the cost is
refused and ``lam`` is raised tenfold, an accepted step lowers it tenfold.
The 6x6 system is solved by a Cholesky factorisation written out in loops
(cond(A) is about 20 in the pitch-test range, so the normal equations lose
nothing that matters).  It stops when the Euclidean norm of an accepted step
(m and rad mixed; 1 rad moves the attachment points by about 0.2 m) falls
below ``tolerance``.  The error left after that step is far smaller than
the tolerance: Gauss-Newton contracts it to about ``c tol^2`` (c < 0.3
measured here) for consistent lengths and to about ``rho tol`` with
``rho ~ |r| |d2L/dX2| ||A^+||^2`` (~3e-3 at 1e-5 m of noise) for
inconsistent ones.  The default ``tolerance = 1e-7`` therefore leaves
errors of 1e-15 (consistent) to 5e-10 (1e-5 m noise), below the 3.7e-7 of
the encoder quantisation, and a warm start from the previous period takes 2
iterations at 1 kHz (3 from 1 mm / 0.5 deg, 3-5 from home across the pitch
range).  Refused steps count as iterations; a refused step below the
tolerance (cost at its rounding floor) also ends the solve.

Pose rate
---------
``L_dot = -mu theta_dot`` (the rest-length rate), and ``X_dot`` is the
least-squares solution of ``J(X) G(X) X_dot = L_dot``, by the same normal
equations.  The stretch rate is ignored: it is not measured, and it is
small only in steady motion.  While the drive-and-wire modes ring it reaches
~1e-3 m/s (in the test against the elastic plant after 30 ms of unbalanced
torques: 4e-3 rad/s error on 0.08 rad/s), bounded by
``||(J G)^+|| |stretch rate|``.

All numerical kernels are numba-compiled; :meth:`EncoderPoseEstimator.estimate`
makes one compiled call per control period (lengths, pose, rate).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np

from wdpr_hil.model.kinematics import (CACHE, cable_lengths, cross3, euler_rate_matrix_into,
                                 wire_geometry_into)

#: Levenberg-Marquardt damping of the first iteration (relative to diag(A^T A)).
INITIAL_DAMPING = 1e-9
#: Smallest damping the solver lowers to after successful steps.
MIN_DAMPING = 1e-15
#: Largest damping before the solver gives up (the step is then tiny anyway).
MAX_DAMPING = 1e12
#: Factor by which the damping is lowered after an accepted and raised after a refused step.
DAMPING_FACTOR = 10.0

#: Default iteration limit of the estimator (cold starts from home across the
#: pitch-test range take 3-5, warm starts 2-3; see the module docstring).
DEFAULT_MAX_ITERATIONS = 30
#: Default stopping tolerance on the step norm, m and rad (the error left is
#: far below it, see the module docstring; the encoder quantisation alone
#: gives pose errors of a few 1e-7).
DEFAULT_TOLERANCE = 1e-7


# ------------------------------------------------------------ linear algebra

@numba.njit(cache=CACHE, error_model="numpy")
def _pose_jacobian_into(u, r, H, A):
    """Write A = J G (n, 6), the derivative of the wire lengths with respect
    to the pose, from the unit vectors u (n, 3), lever arms r (n, 3) m and
    H (3, 3) of :func:`wdpr_hil.model.kinematics.euler_rate_matrix`."""
    for i in range(u.shape[0]):
        ux, uy, uz = u[i, 0], u[i, 1], u[i, 2]
        mx, my, mz = cross3(r[i, 0], r[i, 1], r[i, 2], ux, uy, uz)
        A[i, 0], A[i, 1], A[i, 2] = -ux, -uy, -uz
        for k in range(3):
            A[i, 3 + k] = -(mx * H[0, k] + my * H[1, k] + mz * H[2, k])


@numba.njit(cache=CACHE, error_model="numpy")
def _normal_equations_into(A, b, N, g):
    """N = A^T A (6, 6) and g = A^T b (6,) for A (n, 6), b (n,)."""
    n, m = A.shape
    for j in range(m):
        s = 0.0
        for i in range(n):
            s += A[i, j] * b[i]
        g[j] = s
        for k in range(j, m):
            s = 0.0
            for i in range(n):
                s += A[i, j] * A[i, k]
            N[j, k] = s
            N[k, j] = s


@numba.njit(cache=CACHE, error_model="numpy")
def _cholesky_solve_into(N, damping, g, C, x):
    """Solve (N + damping diag(N)) x = g for symmetric positive definite N.

    C (m, m) is work space (receives the Cholesky factor).  Returns False,
    leaving x undefined, if the damped matrix is not positive definite (or
    holds NaNs).  No allocation.
    """
    m = N.shape[0]
    for j in range(m):
        for k in range(j + 1):
            s = N[j, k]
            if k == j:
                s += damping * N[j, j]
            for p in range(k):
                s -= C[j, p] * C[k, p]
            if k == j:
                if not s > 0.0:  # also catches NaN
                    return False
                C[j, j] = np.sqrt(s)
            else:
                C[j, k] = s / C[k, k]
    for j in range(m):               # forward: C y = g
        s = g[j]
        for p in range(j):
            s -= C[j, p] * x[p]
        x[j] = s / C[j, j]
    for j in range(m - 1, -1, -1):   # backward: C^T x = y
        s = x[j]
        for p in range(j + 1, m):
            s -= C[p, j] * x[p]
        x[j] = s / C[j, j]
    return True


# ------------------------------------------------------------ kernels

@numba.njit(cache=CACHE, error_model="numpy")
def _residual_into(L, L_meas, res):
    """res = L - L_meas; returns |res|^2 (m^2)."""
    c = 0.0
    for i in range(L.shape[0]):
        d = L[i] - L_meas[i]
        res[i] = d
        c += d * d
    return c


@numba.njit(cache=CACHE, error_model="numpy")
def forward_kinematics(L_meas, X_guess, p_PA, p_WB, max_iterations, tolerance):
    """Pose whose wire lengths best match measured ones (least squares).

    Parameters
    ----------
    L_meas : (n,) measured geometric wire lengths A_i B_i, m (n = 8 >= 6)
    X_guess : (6,) starting pose (x, y, z m; roll, pitch, yaw rad), e.g. the
        last estimate
    p_PA : (n, 3) attachment points in P, m
    p_WB : (n, 3) pulley points in W, m
    max_iterations : int, at most this many iterations (linear solves)
    tolerance : float, stop when the norm of an accepted step is below it (m, rad)

    Returns
    -------
    X : (6,) the pose, m and rad
    residual_rms_m : float, sqrt(mean((L(X) - L_meas)^2)) at X, m
    iterations : int, iterations done (linear solves, refused steps included);
        ``iterations == max_iterations`` means the tolerance was not met
        within the limit: treat it as not converged (conservative: a solve
        that meets the tolerance on its very last allowed iteration reads the
        same, so set the limit above the iterations you expect)

    Notes
    -----
    Levenberg-Marquardt on r(X) = L(X) - L_meas with dL/dX = J(X) G(X); see
    the module docstring.  Allocates a dozen small work arrays per call,
    nothing per iteration.
    """
    n = p_PA.shape[0]
    X = X_guess.copy()
    Xt = np.empty(6)
    R = np.empty((3, 3))
    H = np.empty((3, 3))
    L = np.empty(n)
    u = np.empty((n, 3))
    r = np.empty((n, 3))
    Lt = np.empty(n)
    ut = np.empty((n, 3))
    rt = np.empty((n, 3))
    res = np.empty(n)
    A = np.empty((n, 6))
    N = np.empty((6, 6))
    C = np.empty((6, 6))
    g = np.empty(6)
    dx = np.empty(6)

    wire_geometry_into(p_PA, p_WB, X, R, L, u, r)
    cost = _residual_into(L, L_meas, res)
    damping = INITIAL_DAMPING
    iterations = 0
    need_jacobian = True
    while iterations < max_iterations:
        iterations += 1
        if need_jacobian:
            euler_rate_matrix_into(X[3:], H)
            _pose_jacobian_into(u, r, H, A)
            _normal_equations_into(A, res, N, g)
            need_jacobian = False
        if not _cholesky_solve_into(N, damping, g, C, dx):
            damping *= DAMPING_FACTOR
            if damping > MAX_DAMPING:
                iterations = max_iterations
                break
            continue
        step2 = 0.0
        for k in range(6):
            Xt[k] = X[k] - dx[k]
            step2 += dx[k] * dx[k]
        wire_geometry_into(p_PA, p_WB, Xt, R, Lt, ut, rt)
        cost_t = 0.0
        for i in range(n):
            d = Lt[i] - L_meas[i]
            cost_t += d * d
        if cost_t <= cost:
            # accept: swap the trial and current buffers (no copies)
            X, Xt = Xt, X
            L, Lt = Lt, L
            u, ut = ut, u
            r, rt = rt, r
            cost = _residual_into(L, L_meas, res)
            damping = max(damping / DAMPING_FACTOR, MIN_DAMPING)
            need_jacobian = True
            if np.sqrt(step2) < tolerance:
                break
        else:
            # refused: the step would raise the cost.  A refused step below the
            # tolerance means the cost is at its rounding floor: converged.
            if np.sqrt(step2) < tolerance:
                break
            damping *= DAMPING_FACTOR
            if damping > MAX_DAMPING:
                iterations = max_iterations
                break
    return X, np.sqrt(cost / n), iterations


@numba.njit(cache=CACHE)
def length_jacobian(X, p_PA, p_WB):
    """dL/dX = J(X) G(X) (n, 6) at pose X: the matrix the solver uses.

    Columns in m/m (position) and m/rad (roll, pitch, yaw).
    """
    n = p_PA.shape[0]
    R = np.empty((3, 3))
    H = np.empty((3, 3))
    L = np.empty(n)
    u = np.empty((n, 3))
    r = np.empty((n, 3))
    A = np.empty((n, 6))
    wire_geometry_into(p_PA, p_WB, X, R, L, u, r)
    euler_rate_matrix_into(X[3:], H)
    _pose_jacobian_into(u, r, H, A)
    return A


@numba.njit(cache=CACHE, error_model="numpy")
def _pose_rate_kernel(X, L_dot, p_PA, p_WB):
    """Least-squares X_dot of J(X) G(X) X_dot = L_dot; see pose_rate_from_wire_rates."""
    n = p_PA.shape[0]
    R = np.empty((3, 3))
    H = np.empty((3, 3))
    L = np.empty(n)
    u = np.empty((n, 3))
    r = np.empty((n, 3))
    A = np.empty((n, 6))
    N = np.empty((6, 6))
    C = np.empty((6, 6))
    g = np.empty(6)
    Xd = np.empty(6)
    wire_geometry_into(p_PA, p_WB, X, R, L, u, r)
    euler_rate_matrix_into(X[3:], H)
    _pose_jacobian_into(u, r, H, A)
    _normal_equations_into(A, L_dot, N, g)
    if not _cholesky_solve_into(N, 0.0, g, C, Xd):
        Xd[:] = np.nan
    return Xd


@numba.njit(cache=CACHE, error_model="numpy")
def _wire_lengths_kernel(counts, counts_per_rev, mu, L_rest0, extra_length, EA, tensions):
    """Geometric wire lengths (n,) m; see wire_lengths_from_encoders."""
    n = counts.shape[0]
    L = np.empty(n)
    rad_per_count = 2.0 * np.pi / counts_per_rev
    for i in range(n):
        L_rest = L_rest0[i] - mu * (rad_per_count * counts[i])
        L[i] = L_rest + tensions[i] * (L_rest + extra_length) / EA
    return L


@numba.njit(cache=CACHE, error_model="numpy")
def _estimate_kernel(counts, velocity_rad_s, X_last, tensions, counts_per_rev, mu,
                     L_rest0, extra_length, EA, p_PA, p_WB, max_iterations, tolerance):
    """Lengths, pose and pose rate in one compiled call (see EncoderPoseEstimator)."""
    L_meas = _wire_lengths_kernel(counts, counts_per_rev, mu, L_rest0, extra_length, EA,
                                  tensions)
    X, residual, iterations = forward_kinematics(L_meas, X_last, p_PA, p_WB,
                                                 max_iterations, tolerance)
    L_dot = np.empty(counts.shape[0])
    for i in range(counts.shape[0]):
        L_dot[i] = -mu * velocity_rad_s[i]
    X_dot = _pose_rate_kernel(X, L_dot, p_PA, p_WB)
    return X, X_dot, residual, iterations


@numba.njit(cache=CACHE, error_model="numpy")
def _state_from_angles_kernel(angles, counts_per_rad, velocity, previous_velocity, X_last,
                              tensions, counts_per_rev, mu, L_rest0, extra_length, EA, p_PA,
                              p_WB, max_iterations, tolerance):
    """[X; X_dot] (12,) from encoder angles and speeds one drive period apart (see
    EncoderPoseEstimator.state_from_encoder_angles): whole counts, the speeds at the
    sample (speed_at_sample with spacing 1, the same operations), the estimate."""
    n = angles.shape[0]
    counts = np.empty(n)
    speed = np.empty(n)
    for i in range(n):
        counts[i] = np.rint(angles[i] * counts_per_rad)
        speed[i] = velocity[i] + 0.5 * (velocity[i] - previous_velocity[i])
    X, X_dot, _, _ = _estimate_kernel(counts, speed, X_last, tensions, counts_per_rev, mu,
                                      L_rest0, extra_length, EA, p_PA, p_WB, max_iterations,
                                      tolerance)
    state = np.empty(12)
    state[:6] = X
    state[6:] = X_dot
    return state


# ------------------------------------------------------------ public wrappers

def _as_tensions(tensions, n):
    """tensions as a float (n,) array; None gives zeros."""
    if tensions is None:
        return np.zeros(n)
    T = np.asarray(tensions, dtype=float)
    if T.shape != (n,):
        raise ValueError(f"tensions must have shape ({n},), got {T.shape}")
    return T


def wire_lengths_from_encoders(counts, counts_per_rev, mu, L_rest0, extra_length, EA,
                               tensions):
    """Geometric wire lengths A_i B_i from the encoder counts.

    Parameters
    ----------
    counts : (n,) encoder counts from the home pose (positive reels in); may
        be non-integer (e.g. an angle converted to counts)
    counts_per_rev : encoder counts per motor revolution
    mu : transmission, m of wire per rad of motor angle
    L_rest0 : (n,) rest lengths at zero counts, m (see the module docstring)
    extra_length : pulley-to-drum wire length that stretches with the rest, m
    EA : axial stiffness of a wire, N
    tensions : (n,) elastic wire tensions, N, or None (no stretch: the
        rest lengths are returned)

    Returns
    -------
    (n,) geometric wire lengths, m:
    ``L_rest + T (L_rest + extra_length) / EA`` with
    ``L_rest = L_rest0 - mu 2 pi counts / counts_per_rev``.
    """
    counts = np.asarray(counts, dtype=float)
    L_rest0 = np.asarray(L_rest0, dtype=float)
    T = _as_tensions(tensions, counts.shape[0])
    return _wire_lengths_kernel(counts, float(counts_per_rev), float(mu), L_rest0,
                                float(extra_length), float(EA), T)


def pose_rate_from_wire_rates(X, L_dot, p_PA, p_WB):
    """Least-squares pose rate from wire-length rates.

    Parameters
    ----------
    X : (6,) pose, m and rad
    L_dot : (n,) wire-length rates, m/s
    p_PA, p_WB : (n, 3) attachment and pulley points, m

    Returns
    -------
    (6,) X_dot (m/s, rad/s) minimising |J(X) G(X) X_dot - L_dot|; NaN if
    J G is rank-deficient.
    """
    return _pose_rate_kernel(np.asarray(X, dtype=float), np.asarray(L_dot, dtype=float),
                             p_PA, p_WB)


def speed_at_sample(velocity_rad_s, previous_velocity_rad_s, spacing=1):
    """The drives' speeds (n,) rad/s at the sample instant, from their count-difference
    speeds.

    A drive's speed is the count difference over its last period, the mean speed over
    that period: half a period older than the counts.  Extrapolate linearly from the
    previous speeds used, ``spacing`` drive periods older (1 normally; more after
    periods without feedback on a rig link):
    ``v + (0.5 / spacing) (v - v_previous)``.  The CAN bridge and the simulation's
    encoder sensor both call this, so both hand the estimator the same speeds.

    Parameters
    ----------
    velocity_rad_s : (n,) the latest count-difference speeds, rad/s
    previous_velocity_rad_s : (n,) the speeds ``spacing`` periods before, rad/s
    spacing : int, drive periods between the two (>= 1)
    """
    v = np.asarray(velocity_rad_s, dtype=float)
    return v + (0.5 / spacing) * (v - previous_velocity_rad_s)


def home_rest_lengths(rig, home_tensions):
    """Rest lengths (8,) m at zero encoder counts, as CablePlant sets them.

    ``L_rest0 = L_home - T0 (L_home + l_drum) / (EA + T0)``: the home wire
    lengths less the stretch under the home tensions T0 (N).  The same
    formula as ``drake_systems.cable_plant.wire_stretch_for_tension``.
    """
    T0 = np.asarray(home_tensions, dtype=float)
    L_home = cable_lengths(rig, rig.home_pose)
    return L_home - T0 * (L_home + rig.wire_extra_length_m) / (rig.wire_EA_N + T0)


@dataclasses.dataclass(eq=False)  # array fields: compare by identity
class EncoderPoseEstimator:
    """Pose and pose rate from the drive encoders (and optionally tensions).

    Holds the rig constants; stateless otherwise (the caller keeps the last
    pose in its Drake Context and passes it back as the warm start).

    Attributes
    ----------
    p_PA, p_WB : (8, 3) attachment and pulley points, m
    mu : transmission, m/rad
    counts_per_rev : encoder counts per motor revolution
    L_rest0 : (8,) wire rest lengths at zero counts, m
    extra_length : pulley-to-drum wire length, m
    EA : wire axial stiffness, N
    reference_tensions : (8,) tensions used when ``estimate`` gets none, N
        (the home tensions: the estimate is then exact at home, and the
        stretch error grows with the tension change from home)
    max_iterations : iteration limit of the solver (default
        ``DEFAULT_MAX_ITERATIONS``)
    tolerance : step-norm tolerance of the solver, m and rad (default
        ``DEFAULT_TOLERANCE``)
    """

    p_PA: np.ndarray
    p_WB: np.ndarray
    mu: float
    counts_per_rev: float
    L_rest0: np.ndarray
    extra_length: float
    EA: float
    reference_tensions: np.ndarray
    max_iterations: int = DEFAULT_MAX_ITERATIONS
    tolerance: float = DEFAULT_TOLERANCE

    @classmethod
    def for_rig(cls, rig, home_tensions, max_iterations=DEFAULT_MAX_ITERATIONS,
                tolerance=DEFAULT_TOLERANCE) -> "EncoderPoseEstimator":
        """Estimator for a rig whose encoders read 0 at home under ``home_tensions``.

        Parameters
        ----------
        rig : wdpr_hil.config.rig.Rig
        home_tensions : (8,) wire tensions at home when the encoders read 0, N
            (sets L_rest0 as CablePlant does)
        """
        T0 = np.array(home_tensions, dtype=float)
        return cls(p_PA=np.ascontiguousarray(rig.p_PA, dtype=float),
                   p_WB=np.ascontiguousarray(rig.p_WB, dtype=float),
                   mu=float(rig.mu), counts_per_rev=float(rig.encoder_counts_per_rev),
                   L_rest0=home_rest_lengths(rig, T0),
                   extra_length=float(rig.wire_extra_length_m), EA=float(rig.wire_EA_N),
                   reference_tensions=T0, max_iterations=int(max_iterations),
                   tolerance=float(tolerance))

    def wire_lengths(self, counts, tensions=None):
        """Geometric wire lengths (8,) m from counts; ``tensions`` None uses
        ``reference_tensions`` (pass zeros to ignore the stretch)."""
        T = self.reference_tensions if tensions is None else tensions
        return wire_lengths_from_encoders(counts, self.counts_per_rev, self.mu, self.L_rest0,
                                          self.extra_length, self.EA, T)

    def estimate(self, counts, velocity_rad_s, X_last, tensions=None):
        """Pose and pose rate from encoder counts and velocities.

        Parameters
        ----------
        counts : (8,) encoder counts from home (positive reels in)
        velocity_rad_s : (8,) motor velocities, rad/s
        X_last : (6,) warm start, the last pose estimate (m, rad)
        tensions : (8,) elastic wire tensions, N; None uses
            ``reference_tensions`` (the home tensions); zeros ignore the stretch

        Returns
        -------
        X : (6,) pose, m and rad
        X_dot : (6,) pose rate, m/s and rad/s, least squares of
            ``J G X_dot = -mu velocity`` (stretch rate ignored)
        residual_rms_m : RMS wire-length residual of the pose, m
        iterations : solver iterations (== max_iterations: not converged)
        """
        T = self.reference_tensions if tensions is None else _as_tensions(tensions, 8)
        X, X_dot, residual, iterations = _estimate_kernel(
            np.asarray(counts, dtype=float), np.asarray(velocity_rad_s, dtype=float),
            np.asarray(X_last, dtype=float), np.asarray(T, dtype=float),
            self.counts_per_rev, self.mu, self.L_rest0, self.extra_length, self.EA,
            self.p_PA, self.p_WB, self.max_iterations, self.tolerance)
        return X, X_dot, float(residual), int(iterations)

    def state_from_encoder_angles(self, angles_rad, velocity_rad_s, previous_velocity_rad_s,
                                  X_last, tensions):
        """[X; X_dot] (12,) from the drives' encoder angles and speeds, in one compiled
        call: what :meth:`estimate` gives for the counts ``angles_rad`` stand for and the
        speeds :func:`speed_at_sample` extrapolates (spacing 1), operation for operation
        (the simulation's encoder sensor calls this each period; the CAN bridge, whose
        link hands it counts, the two separately).

        Parameters
        ----------
        angles_rad : (8,) encoder angles, whole counts times the resolution, rad
        velocity_rad_s : (8,) the drives' count-difference speeds, rad/s
        previous_velocity_rad_s : (8,) the same one drive period before, rad/s
        X_last : (6,) warm start, the last pose estimate (m, rad)
        tensions : (8,) elastic wire tensions, N
        """
        return _state_from_angles_kernel(
            angles_rad, self.counts_per_rev / (2.0 * np.pi), velocity_rad_s,
            previous_velocity_rad_s, X_last, tensions, self.counts_per_rev, self.mu,
            self.L_rest0, self.extra_length, self.EA, self.p_PA, self.p_WB,
            self.max_iterations, self.tolerance)
