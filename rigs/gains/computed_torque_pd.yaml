# The computed-torque PD baseline (CTC, the law CASPR calls ComputedTorqueController), for the
# ablation campaign (docs/controller_design.md, "Computed-torque baseline"): commanded pose
# acceleration a = X_d_ddot + K_d (X_d_dot - X_dot) + K_p (X_d - X), wrench
# w = M(X) a + N(X, X_dot) - w_g from the wires by the same tension distribution as the
# backstepping sets (same T_ref, same bounds) and the same drive-side torque map
# tau = mu T + M0 th_ddot + C0 th_dot; no observer, no friction compensation, no drive-mode
# damping, no joint-speed feedback.  Gains: per axis the poles -20 and -60 1/s, the two real
# poles of designed_sampled's nominal error dynamics (vartheta and K_P / A_ii at home,
# rounded), so both laws have the same bandwidth per axis.  The backstepping and observer
# fields keep designed_sampled's values (unused here).  Written by
# scripts/ablation_gain_sets.py.
# Name of the gain set.
name: "computed_torque_pd"
# Control law: the computed-torque PD baseline.
controller: computed_torque
# Position gain diagonal K_p, 1/s^2: the poles' product 20 x 60.
ctc_K_p: [1200.0, 1200.0, 1200.0, 1200.0, 1200.0, 1200.0]
# Velocity gain diagonal K_d, 1/s: their sum 20 + 60 (damping ratio 1.15).
ctc_K_d: [80.0, 80.0, 80.0, 80.0, 80.0, 80.0]
# Gamma, 1/s: (1 - kappa_share) vartheta, vartheta = 0.1 x the 195.2 rad/s drive mode. Unused here (the backstepping law's; designed_sampled's value).
Gamma: [9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588]
# kappa, 1/s: kappa_share = 0.5 of vartheta. Unused here (the backstepping law's; designed_sampled's value).
kappa: [9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588]
# chi, N m: no switching (it excites the drive mode). Unused here (the backstepping law's; designed_sampled's value).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, N m s: 1.1 x max ||sym(A_dot)|| = 0.001473 measured along the trajectory. Unused here (the observer's; designed_sampled's value).
eta: 0.0016199055745372234
# P, observer matrix: LMI of eq. (38) with rho(P A^-1) <= 29.28 rad/s (1.5 x vartheta). Unused here (the observer's; designed_sampled's value).
P:
  - [0.5343422124818794, 0.0, -0.008363727433014936, 0.0, 0.0010998957991059063, 0.0]
  - [0.0, 0.49122665722480147, 0.0, -0.0009176996425183205, 0.0, -0.012975823914889842]
  - [-0.008363727433014936, 0.0, 1.4879652114875954, 0.0, 0.10700731695964155, 0.0]
  - [0.0, -0.0009176996425183205, 0.0, 0.0026625610220045322, 0.0, 0.0004704946456813247]
  - [0.0010998957991059063, 0.0, 0.10700731695964155, 0.0, 0.02095542458449057, 0.0]
  - [0.0, -0.012975823914889842, 0.0, 0.0004704946456813247, 0.0, 0.006798644804116252]
# Pi, observer convergence matrix diagonal (design targets). Unused here (the observer's; designed_sampled's value).
Pi: [0.05, 0.07, 0.09, 0.08, 0.1, 0.15]
# K_P, N m s per pose unit: 58.56 rad/s (3 x vartheta) x diag A at home. Unused here (the backstepping law's; designed_sampled's value).
K_P: [1.3718414081337316, 1.1950258534050582, 3.0268501195416597, 0.009257120350254493, 0.0604049533996836, 0.04363431491324545]
# Use -K_P s1 in the law (eq. 49-50 need it). Unused here (the backstepping law's; designed_sampled's value).
sliding_feedback_in_law: true
# Boundary-layer switching (unused: chi = 0). Unused here (the backstepping law's; designed_sampled's value).
switching: "boundary_layer"
# Boundary-layer width, pose units/s (unused). Unused here (the backstepping law's; designed_sampled's value).
boundary_layer_width: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
# Null-space tension distribution.
torque_map: "tension_distribution"
# Reference tension, N: 2 x the rig's tension_min_N.
tension_reference_N: 10.0
# No friction compensation, N m (a drive-side addition of designed_sampled; the paper's law has none).
friction_compensation_N_m: 0.0
# No friction identification, 1/s (a drive-side addition).
friction_adaptation_rate_per_s: 0.0
# Pause after a reversal, s: 3 observer time constants. Unused here (no compensation).
friction_adaptation_hold_s: 0.10246112274542092
# Bound of the friction estimates, N m (0: no compensation).
friction_compensation_max_N_m: 0.0
# High-pass of the identification's regression, rad/s: 0.017 x the observer bandwidth.
friction_highpass_rad_s: 0.49774976726262
# Identification window after each reversal's pause, s: 30 observer time constants.
friction_identification_window_s: 1.0246112274542092
# No viscous friction identification (a drive-side addition).
identify_viscous_friction: false
# Bound of the viscous correction, N m s/rad (0: none).
viscous_correction_max_N_m_s_per_rad: 0.0
# Compensation fades below, rad/s: 3 encoder counts per period. Unused here (no compensation).
friction_slip_speed_rad_s: 0.017976337358034857
# Lead of the compensation's direction, s: the delay from a command to its torque, 1.5 h + tau_i (it acts over the next period, through the torque loop). Unused here (no compensation).
friction_lead_s: 0.00166
# Identification runs while every drive's planned speed exceeds, rad/s: 5 slip speeds. Unused here (no compensation).
friction_identification_speed_rad_s: 0.08988168679017429
# No drive-mode damping, N m s/rad (a drive-side addition).
drive_damping_N_m_s_per_rad: 0.0
# No joint-speed feedback, N m s/rad (a drive-side addition).
joint_speed_gain_N_m_s_per_rad: 0.0
# No breakaway offset, s (a drive-side addition).
breakaway_offset_time_constant_s: 0.0
# Low-pass of the speed at rest that tells a creep, s (targets). Unused here (no compensation).
breakaway_creep_time_constant_s: 0.05
# A creep is faster than, rad/s: 4 encoder counts per low-pass time. Unused here (no compensation).
breakaway_creep_speed_rad_s: 0.00047936899621426287
# Observer off: the computed-torque law ignores its estimate either way.
observer_enabled: false
# Unconditionally stable discretisation. Unused here (the observer's; designed_sampled's value).
observer_discretisation: "backward_euler"
