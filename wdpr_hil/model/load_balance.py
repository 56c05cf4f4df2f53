"""The disturbance observer read as a load balance: the external wrench on the model.

A wire-suspension support in a wind tunnel is used as the balance: what the wires hold
beyond the model's weight and inertia is the aerodynamic load.  The observer of eq. (25)
estimates exactly that, lumped with the rest of D (``docs/model.md``, section 4):

    D = -J^T tau_1 - mu N(X, X_dot) + mu w_e  (+ friction left uncompensated and every
                                                model error)

so the external wrench on the platform, [f; m about P] in W (N, N m), reads

    w_e_hat = D_hat / mu + N(X, X_dot)                                          (B1)

with N the platform's Coriolis and gyroscopic wrench (zero at rest).  The friction the
compensation removes does not reach D_hat (the observer is fed the model torque, which
leaves it out), so during a motion with a well identified friction (B1) holds the
residual friction error only; at a hold it holds all of the static friction.

What bounds the reading at rest
-------------------------------
At rest the platform's equilibrium is ``J^T T = w_g + w_e`` (the true tensions T) and a
drive that is stuck carries ``tau_i = mu T_i - f_i`` with a static friction torque
``|f_i| <= F_c`` (the plant's Coulomb level: ``plant_dynamics.elastic_step`` sticks
while the torque on the rotor stays within it).  The observer's fixed point at rest is
``D_hat = c_g + J^T tau`` (its update ``z += Phi (w - D_hat)`` stops only there), so

    w_e_hat - w_e = -(1/mu) J^T f,    |(w_e_hat - w_e)_k| <= (F_c / mu) sum_i |J_ik|     (B2)

:func:`static_friction_bound` computes (B2).  Without friction the fixed point is exact
up to the pose measurement (J at the encoder pose, ~1e-6 m) and the torque resolution.
The approach to the fixed point is the observer's error map, whose slowest mode decays
as (1 + h lambda_min(K))^-k with K = P A^-1 (:func:`observer_settling_time`).

What bounds the mean over a window
----------------------------------
A balance averages.  The sampled observer ``z_{k+1} = z_k + Phi (w_k - D_hat_k)``,
``D_hat_k = z_k + L X_dot_k`` (``control_law``), summed over the N samples of a window
at a hold (Phi, L constant there), gives exactly

    mean(w_k - D_hat_k) = Phi^-1 (Delta D_hat - L Delta X_dot) / N                  (B3)

with the Deltas between the window's ends: the observer's lag costs only what D_hat
still drifts over the window.  The residual w_k differs from the true D by A X_ddot,
whose mean is A Delta X_dot / T_w, and with the reading's torque term the rotors' own
inertia and damping (elastic wires let them move against the rigid model): J^T (M0
Delta theta_dot + C0 Delta theta) / (mu T_w), and the torque loop's lag tau_t (its
mean shortfall is tau_t Delta tau / T_w).  :func:`window_mean_bound` adds these
up; without friction the mean reading is within it of the applied wrench, with
friction within it plus (B2).
"""

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE, wire_jacobian_kernel
from wdpr_hil.model.nominal_model import model_matrices, platform_coriolis


@njit(cache=CACHE)
def external_wrench_from_observer(D_hat, X, X_dot, mu, I_P):
    """(B1) for each sample: the external wrench the observer's estimate implies.

    Parameters
    ----------
    D_hat : (n, 6) observer estimates, N m (position rows) and N m^2 (angle rows): the
        torque-scaled generalized force of eq. (16')
    X : (n, 6) measured poses (m, rad)
    X_dot : (n, 6) measured pose rates (m/s, rad/s)
    mu : float, transmission ratio, m/rad
    I_P : (3, 3) inertia of the platform about P in P, kg m^2

    Returns
    -------
    (n, 6) ``[f; m about P]`` in W, N and N m (NaN where an input is not finite)
    """
    n = D_hat.shape[0]
    out = np.empty((n, 6))
    for k in range(n):
        finite = True
        for j in range(6):
            if not (np.isfinite(D_hat[k, j]) and np.isfinite(X[k, j])
                    and np.isfinite(X_dot[k, j])):
                finite = False
        if not finite:
            out[k, :] = np.nan
            continue
        N = platform_coriolis(I_P, np.ascontiguousarray(X[k]), np.ascontiguousarray(X_dot[k]))
        for j in range(6):
            out[k, j] = D_hat[k, j] / mu + N[j]
    return out


def balance_reading(D_hat, X, X_dot, torque_command, model_torque, J, mu, I_P):
    """The balance reading of each sample: (B1) plus the torque the controller added to
    its model torque (friction compensation, drive-mode damping, joint-speed feedback),
    which the drives apply but the observer is not told, mapped to the platform.

    Parameters
    ----------
    D_hat, X, X_dot : as :func:`external_wrench_from_observer`
    torque_command, model_torque : (n, 8) N m, the commanded torque and its rigid-model
        part (the controller's ``motor_torque_command`` and ``model_torque``)
    J : (n, 8, 6) twist Jacobians at the measured poses
    mu : float, m/rad
    I_P : (3, 3) kg m^2

    Returns
    -------
    (n, 6) ``[f; m about P]`` in W, N and N m
    """
    extra = np.einsum("nij,ni->nj", J, np.asarray(torque_command) - np.asarray(model_torque))
    return external_wrench_from_observer(D_hat, X, X_dot, mu, I_P) + extra / mu


@njit(cache=CACHE)
def twist_jacobians(p_PA, p_WB, X):
    """The twist Jacobian (8, 6) at each pose of X (n, 6) m and rad: (n, 8, 6) (NaN where
    a pose is not finite)."""
    n = X.shape[0]
    out = np.empty((n, p_PA.shape[0], 6))
    for k in range(n):
        if np.all(np.isfinite(X[k])):
            out[k] = wire_jacobian_kernel(p_PA, p_WB, np.ascontiguousarray(X[k]))
        else:
            out[k] = np.nan
    return out


def balance_reading_of_samples(rig, D_hat, measured_state, torque_command, model_torque):
    """:func:`balance_reading` of a run's samples, with J at the measured poses.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig, the nominal model (geometry, mu, I_P)
    D_hat : (n, 6) observer estimates (see :func:`external_wrench_from_observer`)
    measured_state : (n, 12) the pose (m, rad) and pose rate (m/s, rad/s) the
        controller was given
    torque_command, model_torque : (n, 8) N m

    Returns
    -------
    (n, 6) ``[f; m about P]`` in W, N and N m
    """
    y = np.ascontiguousarray(measured_state, dtype=float)
    X, X_dot = np.ascontiguousarray(y[:, :6]), np.ascontiguousarray(y[:, 6:12])
    J = twist_jacobians(rig.p_PA, rig.p_WB, X)
    return balance_reading(np.ascontiguousarray(D_hat, dtype=float), X, X_dot,
                           torque_command, model_torque, J, rig.mu, rig.inertia_P_kg_m2)


def window_mean_bound(rig, P, X, dD_hat, dX_dot, rotor_speeds, dtheta, dtorque, window_s):
    """(B3) and the terms beside it: how far the mean balance reading over a window at
    a hold can be from the applied wrench on a friction-free mechanism.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig, the nominal model (its period, M0, C0, mu, torque lag)
    P : (6, 6) the observer's gain matrix (backward Euler)
    X : (6,) the hold pose, m and rad
    dD_hat : (6,) D_hat at the window's end minus at its start
    dX_dot : (6,) the same of the measured pose rate
    rotor_speeds : (2, 8) |theta_dot| of the drives at the window's two ends, rad/s
    dtheta : (8,) rotor angle change over the window, rad
    dtorque : (8,) applied torque change over the window, N m
    window_s : float, the window's length, s

    Returns
    -------
    (6,) N and N m
    """
    X = np.asarray(X, dtype=float)
    A, _, J, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, X, np.zeros(6))
    h, mu = rig.period_s, rig.mu
    P = np.asarray(P, dtype=float)
    Phi = np.eye(6) - A @ np.linalg.inv(A + h * P)
    L = Phi @ A / h
    n = window_s / h
    lag = np.abs(np.linalg.solve(Phi, np.asarray(dD_hat) - L @ np.asarray(dX_dot))) / n
    inertia = np.abs(A @ np.asarray(dX_dot)) / window_s
    rotors = np.abs(J).T @ (rig.M0 * np.sum(np.abs(rotor_speeds), axis=0)
                            + rig.C0 * np.abs(dtheta)
                            + rig.torque_tau_s * np.abs(dtorque)) / window_s
    return (lag + inertia) / mu + rotors / mu


def static_friction_bound(J, coulomb_N_m, mu):
    """(B2): the largest error of each component of the balance reading at rest that the
    drives' static friction can cause.

    Parameters
    ----------
    J : (8, 6) twist Jacobian at the hold pose
    coulomb_N_m : float, the drives' Coulomb (break-away) friction torque, N m
    mu : float, transmission ratio, m/rad

    Returns
    -------
    (6,) N (force rows) and N m (moment rows about P)
    """
    return float(coulomb_N_m) / float(mu) * np.abs(np.asarray(J, dtype=float)).sum(axis=0)


def observer_settling_time(rig, P, X, tolerance):
    """Time the sampled observer (backward Euler, as the shipped gain sets) needs at pose
    ``X`` at rest to bring an error in a constant disturbance down to ``tolerance`` of
    its initial size along its slowest mode, s.

    The error map of :mod:`wdpr_hil.model.control_law` is ``(I + h K)^-1`` with
    ``K = P A^-1``; its slowest mode shrinks by ``|1 + h lambda|`` each period, lambda
    the eigenvalue of K with the smallest ``|1 + h lambda|``.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig (its nominal model and period)
    P : (6, 6) the observer's gain matrix
    X : (6,) pose, m and rad
    tolerance : float in (0, 1)
    """
    X = np.asarray(X, dtype=float)
    A, _, _, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, X, np.zeros(6))
    K = np.asarray(P, dtype=float) @ np.linalg.inv(A)
    shrink = np.min(np.abs(1.0 + rig.period_s * np.linalg.eigvals(K)))
    if not shrink > 1.0:
        return np.inf
    return float(np.log(1.0 / tolerance) / np.log(shrink) * rig.period_s)
