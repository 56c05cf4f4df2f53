# The ablation of the observer on the reference controller: designed_sampled.yaml with
# observer_enabled false, everything else equal (docs/controller_design.md, "Ablation").  The
# observer's estimate stays zero and so does its friction identification: the compensation
# keeps its initial Coulomb level.  Written by scripts/ablation_gain_sets.py from
# designed_sampled.yaml.
# Name of the gain set.
name: "designed_sampled_no_observer"
# Control law: the backstepping law of eq. (40)-(48).
controller: backstepping_smc
# Gamma, 1/s: (1 - kappa_share) vartheta, vartheta = 0.1 x the 195.2 rad/s drive mode.
Gamma: [9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588]
# kappa, 1/s: kappa_share = 0.5 of vartheta.
kappa: [9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588, 9.759799358090588]
# chi, N m: no switching (it excites the drive mode).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, N m s: 1.1 x max ||sym(A_dot)|| = 0.001473 measured along the trajectory.
eta: 0.0016199055745372234
# P, observer matrix: LMI of eq. (38) with rho(P A^-1) <= 29.28 rad/s (1.5 x vartheta).
P:
  - [0.5343422124818794, 0.0, -0.008363727433014936, 0.0, 0.0010998957991059063, 0.0]
  - [0.0, 0.49122665722480147, 0.0, -0.0009176996425183205, 0.0, -0.012975823914889842]
  - [-0.008363727433014936, 0.0, 1.4879652114875954, 0.0, 0.10700731695964155, 0.0]
  - [0.0, -0.0009176996425183205, 0.0, 0.0026625610220045322, 0.0, 0.0004704946456813247]
  - [0.0010998957991059063, 0.0, 0.10700731695964155, 0.0, 0.02095542458449057, 0.0]
  - [0.0, -0.012975823914889842, 0.0, 0.0004704946456813247, 0.0, 0.006798644804116252]
# Pi, observer convergence matrix diagonal (design targets).
Pi: [0.05, 0.07, 0.09, 0.08, 0.1, 0.15]
# K_P, N m s per pose unit: 58.56 rad/s (3 x vartheta) x diag A at home.
K_P: [1.3718414081337316, 1.1950258534050582, 3.0268501195416597, 0.009257120350254493, 0.0604049533996836, 0.04363431491324545]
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
friction_adaptation_rate_per_s: 2.927939807427176
# Pause after a reversal, s: 3 observer time constants.
friction_adaptation_hold_s: 0.10246112274542092
# Bound of the Coulomb level, N m: 2.5 x the rig file's.
friction_compensation_max_N_m: 0.025
# High-pass of the identification's regression, rad/s: 0.017 x the observer bandwidth.
friction_highpass_rad_s: 0.49774976726262
# Identification window after each reversal's pause, s: 30 observer time constants.
friction_identification_window_s: 1.0246112274542092
# Identify a viscous correction too.
identify_viscous_friction: true
# Bound of the viscous correction, N m s/rad: 1 x the rig's C0.
viscous_correction_max_N_m_s_per_rad: 0.005
# Compensation fades below, rad/s: 3 encoder counts per period.
friction_slip_speed_rad_s: 0.017976337358034857
# Lead of the compensation's direction, s: the delay from a command to its torque, 1.5 h + tau_i (it acts over the next period, through the torque loop).
friction_lead_s: 0.00166
# Identification runs while every drive's planned speed exceeds, rad/s: 5 slip speeds.
friction_identification_speed_rad_s: 0.08988168679017429
# Drive-mode damping, N m s/rad: none (the joint-speed loop damps the mode).
drive_damping_N_m_s_per_rad: 0.0
# Joint-speed gain, N m s/rad: M0 (pi/2 - 70 deg) / (2 h + tau_i).
joint_speed_gain_N_m_s_per_rad: 0.011312319225889175
# Decay of the breakaway offset at a start from rest, s (targets).
breakaway_offset_time_constant_s: 0.35
# Low-pass of the speed at rest that tells a creep, s (targets).
breakaway_creep_time_constant_s: 0.05
# A creep is faster than, rad/s: 4 encoder counts per low-pass time.
breakaway_creep_speed_rad_s: 0.00047936899621426287
# Observer off: its estimate stays zero (the ablation). The friction identification, which learns from it, stops too.
observer_enabled: false
# Unconditionally stable discretisation.
observer_discretisation: "backward_euler"
