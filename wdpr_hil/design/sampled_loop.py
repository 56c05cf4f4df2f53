"""The sampled closed loop linearised at home: drives, elastic wires, platform, encoders,
the pose estimate, the law and the observer, with the feedback a whole number of periods
old.  Its eigenvalues say whether a gain set is stable at a period, and how damped.

Why a model of our own: the loop mixes a continuous plant (rotors on elastic wires on
the platform, the drives' torque loop) with the controller's discrete timing (the
count-difference speed, one period of computation, the zero-order hold, the pose
estimate half a period after the counts, the observer's estimate one period late), and
neither python-control nor Drake's linearisation gives that hybrid map in one step;
its pieces are standard (``scipy.linalg.expm`` for the exact zero-order-hold
discretisation, ``numpy.linalg.eigvals`` for the closed loop).

The plant, linearised about rest at the home pose with the wires at their home
tensions (the consistent-sign convention of docs/model.md: positive torque reels in):

    M0 th_dd = tau_a - mu dT - C0 th_d,      M x_dd = -J^T dT,
    dT = k (J x + mu th) + c (J x_d + mu th_d),      tau_i tau_a_d = tau_c - tau_a,

k the wires' stiffness EA / (L + l_drum) at home, c their damping; Coulomb friction,
encoder quantisation, the wires' geometric stiffness and the slack bound are left out
(the law's friction compensation and identification are slow or constant, the
breakaway offset is zero in a motion that never rests).  Sample k (t_k = k h):

* the drives' speed is the count difference (th_k - th_{k-1}) / h, the feedback the
  controller gets at t_k is that of t_{k-N} (N the feedback age, periods);
* the pose estimate solves the wire lengths -mu th + T_cmd / k (stretch from the
  commanded tensions of the last sample) in least squares, its rate from the speeds
  extrapolated half a period (:func:`wdpr_hil.model.pose_estimation.speed_at_sample`);
* the law (:func:`wdpr_hil.model.control_law.control_law_from_jacobian`, tension
  distribution inside its bounds: dT = -(J^T)^+ dw) gives tau_k and tau_model,k, which
  act from t_{k+1} over one period (computation latency and zero-order hold);
* the observer (backward Euler, :func:`wdpr_hil.model.control_law.observer_gains`)
  is fed the measured state and the model torque in effect, and its estimate of
  sample k is read by the law at k + 1.
"""

import numpy as np
import scipy.linalg

from wdpr_hil.model.control_law import OBS_BACKWARD, OBS_FORWARD, observer_gains
from wdpr_hil.model.kinematics import wire_geometry
from wdpr_hil.model.nominal_model import model_matrices, platform_mass_matrix

N_DRIVES, N_POSE = 8, 6


def home_linearisation(rig):
    """The plant's matrices at the home pose: a dict of J (8, 6), M (6, 6), A and B
    (6, 6) of the controller's model, and the wires' stiffness k (8,) N/m."""
    X0 = np.ascontiguousarray(rig.home_pose, dtype=float)
    A, B, J, _ = model_matrices(rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                rig.M0, rig.C0, rig.mu, X0, np.zeros(6))
    M = platform_mass_matrix(rig.mass_kg, np.asarray(rig.inertia_P_kg_m2, float), X0)
    L, _, _ = wire_geometry(rig.p_PA, rig.p_WB, X0)
    k = rig.wire_EA_N / (L + rig.wire_extra_length_m)
    return {"J": np.asarray(J), "M": np.asarray(M), "A": np.asarray(A),
            "B": np.asarray(B), "k": k}


def _continuous_plant(rig, lin):
    """(F, G): s_dot = F s + G tau_c, s = [th (8), x (6), th_d (8), x_d (6), tau_a (8)]."""
    J, M, k = lin["J"], lin["M"], lin["k"]
    mu, c = rig.mu, rig.wire_damping_N_s_m
    n, m = N_DRIVES, N_POSE
    # dT = K_th th + K_x x + C_th th_d + C_x x_d
    K_th, K_x = np.diag(k * mu), k[:, None] * J
    C_th, C_x = np.eye(n) * c * mu, c * J
    size = 2 * (n + m) + n
    F = np.zeros((size, size))
    q, qd, ta = slice(0, n + m), slice(n + m, 2 * (n + m)), slice(2 * (n + m), size)
    F[q, qd] = np.eye(n + m)
    th_dd, x_dd = slice(n + m, 2 * n + m), slice(2 * n + m, 2 * (n + m))
    force = np.hstack([K_th, K_x, C_th, C_x])   # dT of [th, x, th_d, x_d]
    F[th_dd, :2 * (n + m)] = -mu * force / rig.M0
    F[th_dd, n + m:2 * n + m] -= np.eye(n) * rig.C0 / rig.M0
    F[th_dd, ta] = np.eye(n) / rig.M0
    Minv = np.linalg.inv(M)
    F[x_dd, :2 * (n + m)] = -Minv @ J.T @ force
    F[ta, ta] = -np.eye(n) / rig.torque_tau_s
    G = np.zeros((size, n))
    G[ta, :] = np.eye(n) / rig.torque_tau_s
    return F, G


def _zoh(F, G, h):
    """Exact zero-order-hold discretisation over h: (Phi, Gamma)."""
    size, inputs = G.shape
    block = np.zeros((size + inputs, size + inputs))
    block[:size, :size], block[:size, size:] = F * h, G * h
    E = scipy.linalg.expm(block)
    return E[:size, :size], E[:size, size:]


def closed_loop_matrix(rig, gains, period_s, feedback_age_periods=0, lin=None):
    """The map of the sampled closed loop's state from t_k to t_{k+1} (square array).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    gains : object with the gain set's fields (``vartheta``, ``K_P``, ``P``,
        ``joint_speed_gain_N_m_s_per_rad``, ``drive_damping_N_m_s_per_rad``,
        ``sliding_feedback_in_law``, ``observer_enabled``, ``observer_discretisation``)
    period_s : float, control period h, s
    feedback_age_periods : int, N (>= 0)
    lin : dict, optional, :func:`home_linearisation` of ``rig`` (computed when None)
    """
    lin = home_linearisation(rig) if lin is None else lin
    J, M, A, B, k = lin["J"], lin["M"], lin["A"], lin["B"], lin["k"]
    h, mu, N = float(period_s), rig.mu, int(feedback_age_periods)
    n, m = N_DRIVES, N_POSE
    Phi_p, Gam_p = _zoh(*_continuous_plant(rig, lin), h)
    ns = Phi_p.shape[0]
    n_hist = N + 2                      # th_{k-1} ... th_{k-N-2}
    # state layout: plant, th history, held torque, last T_cmd, last model torque, z, D_hat
    o_h = ns
    o_u = o_h + n * n_hist
    o_T = o_u + n
    o_tm = o_T + n
    o_z = o_tm + n
    o_D = o_z + m
    size = o_D + m

    def sel(offset, width):
        S = np.zeros((width, size))
        S[:, offset:offset + width] = np.eye(width)
        return S

    th_now = sel(0, n)

    def th_ago(j):   # th_{k-j} as a map of the state
        return th_now if j == 0 else sel(o_h + n * (j - 1), n)

    th_m, th_m1, th_m2 = th_ago(N), th_ago(N + 1), th_ago(N + 2)
    v = (th_m - th_m1) / h                        # the drives' speeds the controller gets
    v_prev = (th_m1 - th_m2) / h
    v_s = v + 0.5 * (v - v_prev)                  # extrapolated to the sample instant
    Jp = np.linalg.pinv(J)                        # least-squares pose of 8 lengths
    x_m = Jp @ (-mu * th_m + np.diag(1.0 / k) @ sel(o_T, n))
    xd_m = Jp @ (-mu * v_s)
    vt = np.asarray(gains.vartheta, float)
    KP = np.diag(np.asarray(gains.K_P, float)) if gains.sliding_feedback_in_law else 0.0
    s1 = xd_m + vt[:, None] * x_m
    D_prev = sel(o_D, m)
    F_fb = -(KP @ s1 if gains.sliding_feedback_in_law else 0.0) - D_prev
    wrench = M @ (-vt[:, None] * xd_m) + F_fb / mu
    dT = -np.linalg.pinv(J.T) @ wrench
    th_r_d = (J @ (vt[:, None] * x_m)) / mu       # -(1/mu) J X_r_dot, X_r_dot = -vartheta e
    th_r_dd = (J @ (vt[:, None] * xd_m)) / mu
    tau_model = mu * dT + rig.M0 * th_r_dd + rig.C0 * th_r_d
    tau = (tau_model + gains.joint_speed_gain_N_m_s_per_rad * (th_r_d - v)
           + gains.drive_damping_N_m_s_per_rad * (-(J @ xd_m) / mu - v))
    Phi_o, L_o = observer_gains(np.ascontiguousarray(A), np.asarray(gains.P, float), h,
                                OBS_FORWARD if gains.observer_discretisation ==
                                "forward_euler" else OBS_BACKWARD)
    D_hat = sel(o_z, m) + L_o @ xd_m
    z_next = sel(o_z, m) + Phi_o @ (B @ xd_m + J.T @ sel(o_tm, n) - D_hat)
    if not gains.observer_enabled:
        D_hat, z_next = np.zeros((m, size)), np.zeros((m, size))
    T_map = np.zeros((size, size))
    T_map[:ns] = Phi_p @ sel(0, ns) + Gam_p @ sel(o_u, n)
    T_map[o_h:o_h + n] = th_now
    for j in range(1, n_hist):
        T_map[o_h + n * j:o_h + n * (j + 1)] = th_ago(j)
    T_map[o_u:o_u + n] = tau
    T_map[o_T:o_T + n] = dT
    T_map[o_tm:o_tm + n] = tau_model
    T_map[o_z:o_z + m] = z_next
    T_map[o_D:o_D + m] = D_hat
    return T_map


def loop_modes(rig, gains, period_s, feedback_age_periods=0, lin=None):
    """The closed loop's modes: a dict of the spectral radius (1), and of the least
    damped mode its damping ratio (1) and frequency (rad/s), from the eigenvalues z of
    :func:`closed_loop_matrix` as s = ln(z) / h (a real negative z, the period-2
    oscillation, at the Nyquist rate pi / h)."""
    h = float(period_s)
    z = np.linalg.eigvals(closed_loop_matrix(rig, gains, h, feedback_age_periods, lin))
    z = z[np.abs(z) > 1e-9]                       # pure delays (z = 0) have no mode
    s = np.log(z.astype(complex)) / h
    zeta = -s.real / np.maximum(np.abs(s), 1e-12)
    worst = int(np.argmin(zeta))
    return {"spectral_radius": float(np.max(np.abs(z))), "min_damping_ratio": float(zeta[worst]),
            "least_damped_rad_s": float(abs(s[worst].imag)),
            "feedback_age_periods": int(feedback_age_periods)}
