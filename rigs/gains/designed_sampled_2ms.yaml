# Gain set written by wdpr-hil design-gains (targets 'sampled_loop_paced') for rig 'wind_tunnel_8w' and trajectory 'pitch_sine' at a 2 ms period; the rules: docs/controller_design.md.
name: "designed_sampled_2ms"
# Gamma, 1/s: (1 - kappa_share) vartheta, vartheta = 8.759 1/s, lowered from 19.52 (0.1 x the 195.2 rad/s drive mode) so that the sampled loop keeps a damping ratio of 0.03 with feedback up to 1 periods old.
Gamma: [4.379519340861938, 4.379519340861938, 4.379519340861938, 4.379519340861938, 4.379519340861938, 4.379519340861938]
# kappa, 1/s: kappa_share = 0.5 of vartheta.
kappa: [4.379519340861938, 4.379519340861938, 4.379519340861938, 4.379519340861938, 4.379519340861938, 4.379519340861938]
# chi, N m: no switching (it excites the drive mode).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, N m s: 1.1 x max ||sym(A_dot)|| = 0.001473 measured along the trajectory.
eta: 0.0016199055745372234
# P, observer matrix: LMI of eq. (38) with rho(P A^-1) <= 13.14 rad/s (1.5 x vartheta).
P:
  - [0.23977563490485554, 0.0, -0.003753058280067402, 0.0, 0.0004935567316381237, 0.0]
  - [0.0, 0.2204283554191115, 0.0, -0.0004117999562523924, 0.0, -0.00582264665398291]
  - [-0.003753058280067402, 0.0, 0.6676953271744895, 0.0, 0.04801744363218323, 0.0]
  - [0.0, -0.0004117999562523924, 0.0, 0.00119477226289212, 0.0, 0.00021112527731568934]
  - [0.0004935567316381237, 0.0, 0.04801744363218323, 0.0, 0.009403337380295473, 0.0]
  - [0.0, -0.00582264665398291, 0.0, 0.00021112527731568934, 0.0, 0.0030507591049953285]
# Pi, observer convergence matrix diagonal (design targets).
Pi: [0.05, 0.07, 0.09, 0.08, 0.1, 0.15]
# K_P, N m s per pose unit: 26.28 rad/s (3 x vartheta) x diag A at home.
K_P: [0.6155870381225094, 0.5362445113668205, 1.3582398729779226, 0.0041539519540448626, 0.027105543053861928, 0.019580046584605746]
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
friction_adaptation_rate_per_s: 1.3138558022585816
# Pause after a reversal, s: 3 observer time constants.
friction_adaptation_hold_s: 0.22833555971993696
# Bound of the Coulomb level, N m: 2.5 x the rig file's.
friction_compensation_max_N_m: 0.025
# High-pass of the identification's regression, rad/s: 0.017 x the observer bandwidth.
friction_highpass_rad_s: 0.22335548638395886
# Identification window after each reversal's pause, s: 30 observer time constants.
friction_identification_window_s: 2.2833555971993698
# Identify a viscous correction too.
identify_viscous_friction: true
# Bound of the viscous correction, N m s/rad: 1 x the rig's C0.
viscous_correction_max_N_m_s_per_rad: 0.005
# Compensation fades below, rad/s: 3 encoder counts per period.
friction_slip_speed_rad_s: 0.008988168679017429
# Lead of the compensation's direction, s: the delay from a command to its torque, 1.5 h + tau_i (it acts over the next period, through the torque loop).
friction_lead_s: 0.00316
# Identification runs while every drive's planned speed exceeds, rad/s: 5 slip speeds.
friction_identification_speed_rad_s: 0.044940843395087145
# Drive-mode damping, N m s/rad: none (the joint-speed loop damps the mode).
drive_damping_N_m_s_per_rad: 0.0
# Joint-speed gain, N m s/rad: M0 (pi/2 - 70 deg) / ((2 + 1) h + tau_i) = 0.003967, lowered so that the sampled loop keeps a damping ratio of 0.03 with feedback up to 1 periods old.
joint_speed_gain_N_m_s_per_rad: 2.9052666437228056e-06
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
