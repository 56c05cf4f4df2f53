# Gain set written by wdpr-hil design-gains (targets 'sampled_loop_paced') for rig 'wind_tunnel_8w' and trajectory 'pitch_sine' at a 5 ms period; the rules: docs/controller_design.md.
name: "designed_sampled_5ms"
# Gamma, 1/s: (1 - kappa_share) vartheta, vartheta = 4.279 1/s, lowered from 19.52 (0.1 x the 195.2 rad/s drive mode) so that the sampled loop keeps a damping ratio of 0.03 with feedback up to 1 periods old.
Gamma: [2.1397216366126335, 2.1397216366126335, 2.1397216366126335, 2.1397216366126335, 2.1397216366126335, 2.1397216366126335]
# kappa, 1/s: kappa_share = 0.5 of vartheta.
kappa: [2.1397216366126335, 2.1397216366126335, 2.1397216366126335, 2.1397216366126335, 2.1397216366126335, 2.1397216366126335]
# chi, N m: no switching (it excites the drive mode).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, N m s: 1.1 x max ||sym(A_dot)|| = 0.001473 measured along the trajectory.
eta: 0.0016199055745372234
# P, observer matrix: LMI of eq. (38) with rho(P A^-1) <= 10.89 rad/s (1.2 x the least bandwidth eq. (38) admits, above 1.5 x vartheta = 6.419).
P:
  - [0.19865747313116483, 0.0, -0.0031094697198146572, 0.0, 0.0004089187126648533, 0.0]
  - [0.0, 0.18262797030791547, 0.0, -0.0003411820216077299, 0.0, -0.004824145491309366]
  - [-0.0031094697198146572, 0.0, 0.5531949199616994, 0.0, 0.03978312257858464, 0.0]
  - [0.0, -0.0003411820216077299, 0.0, 0.0009898855184030885, 0.0, 0.00017492021184955457]
  - [0.0004089187126648533, 0.0, 0.03978312257858464, 0.0, 0.007790796432404351, 0.0]
  - [0.0, -0.004824145491309366, 0.0, 0.00017492021184955457, 0.0, 0.0025275971152552298]
# Pi, observer convergence matrix diagonal (design targets).
Pi: [0.05, 0.07, 0.09, 0.08, 0.1, 0.15]
# K_P, N m s per pose unit: 12.84 rad/s (3 x vartheta) x diag A at home.
K_P: [0.30076015246681903, 0.2619954141498394, 0.6636014178096705, 0.002029515154914193, 0.013243078162332977, 0.009566312205101176]
# Use -K_P s1 in the law (eq. 49-50 need it).
sliding_feedback_in_law: true
# Boundary-layer switching (unused: chi = 0).
switching: "boundary_layer"
# Boundary-layer width, pose units/s (unused).
boundary_layer_width: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
# Null-space tension distribution.
torque_map: "tension_distribution"
# Reference tension, N: 2 x the rig's tension_min_N.
tension_reference_N: 10.0
# Initial Coulomb level of the compensation, N m: the rig file's.
friction_compensation_N_m: 0.01
# Friction identification rate, 1/s: 0.1 x the observer bandwidth.
friction_adaptation_rate_per_s: 1.0885479167382648
# Pause after a reversal, s: 3 observer time constants.
friction_adaptation_hold_s: 0.2755965037340045
# Bound of the Coulomb level, N m: 2.5 x the rig file's.
friction_compensation_max_N_m: 0.025
# High-pass of the identification's regression, rad/s: 0.017 x the observer bandwidth.
friction_highpass_rad_s: 0.185053145845505
# Identification window after each reversal's pause, s: 30 observer time constants.
friction_identification_window_s: 2.755965037340045
# Identify a viscous correction too.
identify_viscous_friction: true
# Bound of the viscous correction, N m s/rad: 1 x the rig's C0.
viscous_correction_max_N_m_s_per_rad: 0.005
# Compensation fades below, rad/s: 3 encoder counts per period.
friction_slip_speed_rad_s: 0.0035952674716069714
# Lead of the compensation's direction, s: the delay from a command to its torque, 1.5 h + tau_i (it acts over the next period, through the torque loop).
friction_lead_s: 0.00766
# Identification runs while every drive's planned speed exceeds, rad/s: 5 slip speeds.
friction_identification_speed_rad_s: 0.017976337358034857
# Drive-mode damping, N m s/rad: none (the joint-speed loop damps the mode).
drive_damping_N_m_s_per_rad: 0.0
# Joint-speed gain, N m s/rad: M0 (pi/2 - 70 deg) / ((2 + 1) h + tau_i) = 0.001612, lowered so that the sampled loop keeps a damping ratio of 0.03 with feedback up to 1 periods old.
joint_speed_gain_N_m_s_per_rad: 4.7220164974492035e-06
# Decay of the breakaway offset at a start from rest, s (targets).
breakaway_offset_time_constant_s: 0.35
# Low-pass of the speed at rest that tells a creep, s (targets).
breakaway_creep_time_constant_s: 0.05
# A creep is faster than, rad/s: 4 encoder counts per low-pass time.
breakaway_creep_speed_rad_s: 0.00047936899621426287
# Observer on.
observer_enabled: true
# Unconditionally stable discretisation.
observer_discretisation: "backward_euler"
