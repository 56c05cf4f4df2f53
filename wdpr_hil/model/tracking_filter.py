"""The vision measurement's tracking filter: a critically damped alpha-beta filter.

A vision system measures the pose with white noise of standard deviation sigma; the
pose rate as the difference of two noisy poses over the period h has the noise
``sqrt(2) sigma / h`` (10 um at 1 ms: 14 mm/s), far above what a controller can take.
So a controller fed by vision filters it by design: one alpha-beta tracker per pose
coordinate (the steady-state Kalman filter of a constant-velocity model), with both
closed-loop poles at ``theta = exp(-bandwidth h)`` (the fading-memory filter):
``alpha = 1 - theta^2``, ``beta = (1 - theta)^2``.

Per coordinate, with z_k the measured pose::

    predicted   x_p = x_{k-1} + h v_{k-1},     v_p = v_{k-1}
    residual    r   = z_k - x_p
    updated     x_k = x_p + alpha r,           v_k = v_p + (beta / h) r

Steady-state noise of the updated estimates for white measurement noise sigma
(Kalata, "The tracking index", IEEE Trans. AES 20(2), 1984)::

    var(x) / sigma^2 = (2 alpha^2 + 2 beta - 3 alpha beta) / (alpha (4 - 2 alpha - beta))
    var(v) / sigma^2 = 2 beta^2 / (h^2 alpha (4 - 2 alpha - beta))

It tracks a constant rate without bias; a constant acceleration a it lags by
``a h^2 (1 - alpha) / beta`` in pose and ``a h (alpha - beta / 2) / beta`` in rate.
The bandwidth trades the rate noise against these lags (docs/model.md, "Pose
measurement", has the rig's choice and a sweep of it in the pitch test).
"""

import numpy as np


def alpha_beta_gains(bandwidth_rad_s, period_s):
    """(alpha, beta) of the critically damped filter with both poles at
    exp(-bandwidth_rad_s * period_s) (bandwidth rad/s, period s)."""
    theta = np.exp(-bandwidth_rad_s * period_s)
    return 1.0 - theta * theta, (1.0 - theta) ** 2


def pose_noise_ratio(alpha, beta):
    """Steady-state std of the filtered pose over the measurement noise's std, 1."""
    return np.sqrt((2 * alpha ** 2 + 2 * beta - 3 * alpha * beta)
                   / (alpha * (4 - 2 * alpha - beta)))


def rate_noise_ratio(alpha, beta, period_s):
    """Steady-state std of the filtered rate over the measurement noise's std, 1/s."""
    return np.sqrt(2 * beta ** 2 / (alpha * (4 - 2 * alpha - beta))) / period_s


def difference_rate_noise_ratio(period_s):
    """Std of the rate as the difference of two noisy poses over the noise's std,
    sqrt(2) / h, 1/s (what the vision sensor's unfiltered rate carries)."""
    return np.sqrt(2.0) / period_s


def acceleration_lag(alpha, beta, period_s):
    """Pose lag per unit constant acceleration, s^2: h^2 (1 - alpha) / beta."""
    return period_s ** 2 * (1.0 - alpha) / beta


def rate_acceleration_lag(alpha, beta, period_s):
    """Rate lag per unit constant acceleration, s: h (alpha - beta / 2) / beta."""
    return period_s * (alpha - 0.5 * beta) / beta


def filter_matrices(bandwidth_rad_s, period_s, n=6):
    """State-space matrices (A, B, C, D) of ``n`` alpha-beta filters, one per pose
    coordinate, as a discrete system of period ``period_s``.

    State: the last updated estimates [x (n); v (n)].  Input: the measured state
    [X (n); X_dot (n)], of which only the pose is used (a vision rate is the pose's
    difference: it carries nothing more).  Output: the updated estimates of this
    sample [x (n); v (n)] (direct feedthrough, no added delay); the next state is
    that output.  So A = C = (I - K H) F and B = D = K [I 0].
    """
    alpha, beta = alpha_beta_gains(bandwidth_rad_s, period_s)
    h = period_s
    I, Z = np.eye(n), np.zeros((n, n))
    F = np.block([[I, h * I], [Z, I]])
    K = np.vstack([alpha * I, (beta / h) * I])
    H = np.hstack([I, Z])
    A = (np.eye(2 * n) - K @ H) @ F
    B = np.hstack([K, np.zeros((2 * n, n))])
    return A, B, A.copy(), B.copy()
