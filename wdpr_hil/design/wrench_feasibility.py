"""What the wires and drives must supply at each instant of a desired motion.

Conventions are those of :mod:`wdpr_hil.model.kinematics` and
:mod:`wdpr_hil.model.nominal_model` (W's z axis points down; wrenches
``[f; m_P]`` in N and N m, in W, about P; tensions T >= 0 apply ``-J^T T``).

Required wrench
    The platform equation (paper eq. 1, second line)
    ``M(X) X_ddot + N(X, X_dot) - w_g - w_e = -J^T T`` says the wires must
    supply ``w = M X_ddot + N - w_g - w_e``: the inertial part
    ``M X_ddot + N`` minus gravity ``w_g = [m g_W; 0]`` minus the aerodynamic
    load ``w_e``.  At rest ``w = -w_g - w_e`` (the *static* wrench).

Max-margin LP
    Over the variables ``(T_1..T_8, s)``: maximise ``s`` subject to
    ``-J^T T = w`` and ``T_min + s <= T_i <= T_max - s``.  The optimum ``s*``
    is the tension margin (N) of the best distribution: ``s* >= 0`` means the
    wrench is producible with every tension in [T_min, T_max] (wrench
    feasible), ``s* < 0`` is the shortfall.  The LP is bounded
    (``s <= (T_max - T_min) / 2``) and, as J^T has rank 6, always feasible,
    so it has a solution at every sample; a solver failure is recorded as
    infeasible with the solver's message.  Samples are solved in blocks: the
    LP of a block is block-diagonal with the sum of the margins as objective,
    so it separates into the per-sample LPs and its solution holds each
    sample's optimum (one HiGHS call per block instead of per sample).

Drives (paper eq. 1, first line, with ``L_dot = -mu theta_dot``)
    ``theta_dot = -(1/mu) J G X_dot``,
    ``theta_ddot = -(1/mu) (J G X_ddot + (J_dot G + J G_dot) X_dot)`` and
    ``tau = mu T + M0 theta_ddot + C0 theta_dot + tau_c sign(theta_dot)``
    (the Coulomb friction ``tau_c`` opposes the motion; the motor adds it).
"""

import dataclasses

import numpy as np

from wdpr_hil.model.kinematics import (euler_rate_matrix_dot_into, euler_rate_matrix_into,
                                 jacobian_from_geometry_into, wire_geometry_into,
                                 wire_jacobian_dot_into)
from wdpr_hil.model.nominal_model import platform_coriolis, platform_mass_matrix
from wdpr_hil.model.tension_distribution import distribute_tensions

# Samples per HiGHS call of the block-diagonal LP.  The time hardly depends on it
# between 25 and 1001 (0.24-0.32 s for 1001 samples on the 2-core CI machine, against
# 3.6 s for one call per sample; benchmarks/preflight_speed.py); blocks keep the
# sample-by-sample fallback after a failed block short.
LP_BLOCK_SAMPLES = 250
# A wire is "at" a bound of the LP when within this fraction of the tension
# range (T_max - T_min) of it (HiGHS's primal tolerance is 1e-7 absolute).
BOUND_TOLERANCE_FRACTION = 1e-6

# A margin this far below zero is the LP solver's rounding (HiGHS solves to about 1e-7
# relative), not a shortfall: a wrench exactly on the feasible set's boundary is feasible, N.
MARGIN_TOLERANCE_N = 1e-6


def margin_feasible(margin_N):
    """Whether LP margins (N, scalar or array) count as feasible: s* >= -MARGIN_TOLERANCE_N
    (NaN, a solver failure, does not)."""
    return np.asarray(margin_N) >= -MARGIN_TOLERANCE_N


@dataclasses.dataclass(frozen=True)
class SampledKinematics:
    """Wire geometry and Jacobians at n sampled poses (see :func:`sample_kinematics`).

    Attributes
    ----------
    L : (n, 8) wire lengths A_i B_i, m
    u : (n, 8, 3) unit vectors A_i -> B_i, in W
    r : (n, 8, 3) lever arms R_WP p_PA_i, m, in W
    R : (n, 3, 3) rotations R_WP
    J : (n, 8, 6) twist Jacobians (L_dot = J V), 1 and m
    Jd : (n, 8, 6) dJ/dt along the pose rate, 1/s and m/s
    G : (n, 6, 6) pose-rate matrices (V = G X_dot)
    Gd : (n, 6, 6) dG/dt, 1/s
    """

    L: np.ndarray
    u: np.ndarray
    r: np.ndarray
    R: np.ndarray
    J: np.ndarray
    Jd: np.ndarray
    G: np.ndarray
    Gd: np.ndarray


def sample_kinematics(rig, X, X_dot):
    """:class:`SampledKinematics` of poses X (n, 6; m, rad) moving with X_dot (m/s, rad/s)."""
    X, X_dot = np.asarray(X, dtype=float), np.asarray(X_dot, dtype=float)
    n, m = X.shape[0], rig.p_PA.shape[0]
    L, u, r = np.empty((n, m)), np.empty((n, m, 3)), np.empty((n, m, 3))
    R, J, Jd = np.empty((n, 3, 3)), np.empty((n, m, 6)), np.empty((n, m, 6))
    G, Gd = np.zeros((n, 6, 6)), np.zeros((n, 6, 6))
    G[:, :3, :3] = np.eye(3)
    for k in range(n):
        wire_geometry_into(rig.p_PA, rig.p_WB, X[k], R[k], L[k], u[k], r[k])
        jacobian_from_geometry_into(u[k], r[k], J[k])
        wire_jacobian_dot_into(L[k], u[k], r[k], X[k], X_dot[k], Jd[k])
        euler_rate_matrix_into(X[k, 3:], G[k, 3:, 3:])
        euler_rate_matrix_dot_into(X[k, 3:], X_dot[k, 3:], Gd[k, 3:, 3:])
    return SampledKinematics(L=L, u=u, r=r, R=R, J=J, Jd=Jd, G=G, Gd=Gd)


# ------------------------------------------------------------ required wrench

def inertial_wrench(rig, X, X_dot, X_ddot):
    """M(X) X_ddot + N(X, X_dot) (n, 6), N and N m about P in W, at each sample.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig (mass_kg, inertia_P_kg_m2)
    X, X_dot, X_ddot : (n, 6) pose (m, rad), its rate (m/s, rad/s) and
        acceleration (m/s^2, rad/s^2)
    """
    X, X_dot, X_ddot = (np.asarray(a, dtype=float) for a in (X, X_dot, X_ddot))
    out = np.empty_like(X)
    for k in range(X.shape[0]):
        M = platform_mass_matrix(rig.mass_kg, rig.inertia_P_kg_m2, X[k])
        out[k] = M @ X_ddot[k] + platform_coriolis(rig.inertia_P_kg_m2, X[k], X_dot[k])
    return out


def static_wrench(rig, aero_wrench_W):
    """-w_g - w_e (6,), N and N m: what the wires must supply with the platform at rest.

    Parameters
    ----------
    aero_wrench_W : (6,) aerodynamic wrench [f; m about P] in W, N and N m
    """
    return -rig.weight_wrench - np.asarray(aero_wrench_W, dtype=float)


def required_wrench(rig, X, X_dot, X_ddot, aero_wrench_W):
    """Wrench the wires must supply, w = M X_ddot + N - w_g - w_e.

    Returns
    -------
    w : (n, 6) required wrench, N and N m about P in W (-J^T T = w)
    inertial : (n, 6) its inertial part M X_ddot + N, N and N m
    """
    inertial = inertial_wrench(rig, X, X_dot, X_ddot)
    return inertial + static_wrench(rig, aero_wrench_W), inertial


# ------------------------------------------------------------ max-margin LP

@dataclasses.dataclass(frozen=True)
class MarginSolution:
    """Solutions of the max-margin LP at n samples.

    Attributes
    ----------
    margin_N : (n,) optimum s*, N (NaN where the solver failed)
    tensions_N : (n, 8) the LP's tensions, N (NaN where the solver failed)
    solved : (n,) bool, whether the solver returned an optimum
    messages : tuple of n str, the solver's message where it failed ('' elsewhere)
    """

    margin_N: np.ndarray
    tensions_N: np.ndarray
    solved: np.ndarray
    messages: tuple

    @property
    def feasible(self):
        """(n,) bool: s* >= -MARGIN_TOLERANCE_N (a solver failure counts as infeasible)."""
        return self.solved & margin_feasible(self.margin_N)


def _block_lp(J, w, T_min, T_max):
    """The block-diagonal max-margin LP of samples J (b, 8, 6), w (b, 6) in
    linprog's form (c, A_ub, b_ub, A_eq, b_eq); variables per sample (T_1..T_m, s)."""
    from scipy.sparse import csr_matrix

    b, m = J.shape[0], J.shape[1]
    nv = m + 1
    c = np.zeros(b * nv)
    c[m::nv] = -1.0
    k = np.arange(b)[:, None, None]
    a = np.arange(6)[None, :, None]
    i = np.arange(m)[None, None, :]
    rows = np.broadcast_to(6 * k + a, (b, 6, m)).ravel()
    cols = np.broadcast_to(nv * k + i, (b, 6, m)).ravel()
    A_eq = csr_matrix((-np.transpose(J, (0, 2, 1)).ravel(), (rows, cols)), shape=(6 * b, nv * b))
    # rows 2m k + i: T_i + s <= T_max;  rows 2m k + m + i: -T_i + s <= -T_min
    kk = np.arange(b)[:, None]
    j = np.arange(2 * m)[None, :]
    ub_rows = np.broadcast_to(2 * m * kk + j, (b, 2 * m)).ravel()
    t_cols = np.broadcast_to(nv * kk + j % m, (b, 2 * m)).ravel()
    s_cols = np.broadcast_to(nv * kk + m, (b, 2 * m)).ravel()
    t_vals = np.tile(np.where(np.arange(2 * m) < m, 1.0, -1.0), b)
    A_ub = csr_matrix((np.concatenate([t_vals, np.ones(2 * m * b)]),
                       (np.concatenate([ub_rows, ub_rows]), np.concatenate([t_cols, s_cols]))),
                      shape=(2 * m * b, nv * b))
    b_ub = np.tile(np.concatenate([np.full(m, float(T_max)), np.full(m, -float(T_min))]), b)
    return c, A_ub, b_ub, A_eq, np.asarray(w, dtype=float).ravel()


def _solve_block(J, w, T_min, T_max):
    """scipy's OptimizeResult of the block LP of samples J (b, 8, 6), w (b, 6)."""
    from scipy.optimize import linprog

    c, A_ub, b_ub, A_eq, b_eq = _block_lp(J, w, T_min, T_max)
    return linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=(None, None),
                   method="highs")


def max_margin_tensions(J, w, T_min, T_max, block_samples=LP_BLOCK_SAMPLES):
    """Solve the max-margin LP (module docstring) at each of n samples.

    Parameters
    ----------
    J : (n, 8, 6) twist Jacobians
    w : (n, 6) required wrenches, N and N m about P in W
    T_min, T_max : tension bounds, N
    block_samples : samples per solver call; a block the solver does not
        solve is solved again sample by sample, and a sample that fails alone
        is recorded as unsolved with the solver's message

    Returns
    -------
    MarginSolution
    """
    J, w = np.asarray(J, dtype=float), np.asarray(w, dtype=float)
    n, m = J.shape[0], J.shape[1]
    x = np.full((n, m + 1), np.nan)
    messages = [""] * n
    for start in range(0, n, block_samples):
        stop = min(n, start + block_samples)
        result = _solve_block(J[start:stop], w[start:stop], T_min, T_max)
        if result.status == 0:
            x[start:stop] = result.x.reshape(stop - start, m + 1)
            continue
        for k in range(start, stop):
            single = _solve_block(J[k:k + 1], w[k:k + 1], T_min, T_max)
            if single.status == 0:
                x[k] = single.x
            else:
                messages[k] = f"LP solver failed (status {single.status}): {single.message}"
    return MarginSolution(margin_N=x[:, m], tensions_N=x[:, :m], solved=np.isfinite(x[:, m]),
                          messages=tuple(messages))


def wires_at_bounds(tensions_N, margin_N, T_min, T_max):
    """Wires of one LP solution at its lower (T_min + s) and upper (T_max - s) bound.

    Parameters
    ----------
    tensions_N : (8,) the LP's tensions, N
    margin_N : its margin s*, N
    T_min, T_max : tension bounds, N

    Returns
    -------
    lower, upper : lists of 0-based wire indices
    """
    tol = BOUND_TOLERANCE_FRACTION * (T_max - T_min)
    T = np.asarray(tensions_N, dtype=float)
    lower = np.flatnonzero(T <= T_min + margin_N + tol)
    upper = np.flatnonzero(T >= T_max - margin_N - tol)
    return [int(i) for i in lower], [int(i) for i in upper]


# ------------------------------------------------------------ drives

def controller_tensions(J, w, T_ref, T_min, T_max):
    """The controller's tension distribution at each sample.

    Given the wrench the motion needs (``required_wrench``: with the Coriolis term N and
    the aerodynamic load), this is the distribution at perfect tracking.  In the loop
    the controller hands it its own law's wrench instead, M X_ddot - w_g + F_fb / mu
    (``control_law``), where N and the load reach it only through the feedback and the
    disturbance estimate.

    Parameters
    ----------
    J : (n, 8, 6) twist Jacobians
    w : (n, 6) required wrenches, N and N m
    T_ref, T_min, T_max : reference tension and bounds, N

    Returns
    -------
    T : (n, 8) tensions, N, within [T_min, T_max]
    feasible : (n,) bool, whether -J^T T = w holds within the bounds
    """
    n, m = J.shape[0], J.shape[1]
    T, ok = np.empty((n, m)), np.empty(n, dtype=bool)
    for k in range(n):
        T[k], ok[k] = distribute_tensions(J[k], w[k], float(T_ref), float(T_min), float(T_max))
    return T, ok


def motor_rates(kin, X_dot, X_ddot, mu):
    """Motor speeds and accelerations of the desired motion.

    Parameters
    ----------
    kin : SampledKinematics of the poses
    X_dot, X_ddot : (n, 6) pose rate (m/s, rad/s) and acceleration (m/s^2, rad/s^2)
    mu : wire length per motor angle, m/rad

    Returns
    -------
    theta_dot : (n, 8) motor speeds, rad/s (= -(1/mu) J G X_dot)
    theta_ddot : (n, 8) motor accelerations, rad/s^2
        (= -(1/mu) (J G X_ddot + (J_dot G + J G_dot) X_dot))
    """
    JG = kin.J @ kin.G
    JG_rate = kin.Jd @ kin.G + kin.J @ kin.Gd
    theta_dot = -np.einsum("nij,nj->ni", JG, X_dot) / mu
    theta_ddot = -(np.einsum("nij,nj->ni", JG, X_ddot)
                   + np.einsum("nij,nj->ni", JG_rate, X_dot)) / mu
    return theta_dot, theta_ddot


def drive_torques(rig, tensions_N, theta_dot, theta_ddot, coulomb=True):
    """Motor torques tau = mu T + M0 theta_ddot + C0 theta_dot (+ tau_c sign(theta_dot)).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig (mu m/rad, M0 kg m^2, C0 N m s/rad, coulomb_N_m N m)
    tensions_N : (n, 8) wire tensions, N
    theta_dot, theta_ddot : (n, 8) motor speeds (rad/s) and accelerations (rad/s^2)
    coulomb : add the Coulomb friction the motor must overcome

    Returns
    -------
    tau : (n, 8) torques, N m (positive reels in)
    """
    tau = rig.mu * tensions_N + rig.M0 * theta_ddot + rig.C0 * theta_dot
    if coulomb:
        tau = tau + rig.coulomb_N_m * np.sign(theta_dot)
    return tau
