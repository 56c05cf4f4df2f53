# The paper's Table 2 gain set, exactly as printed, with the paper's law structure:
# eq. (48) as printed (no K_P term in the law), sgn() switching, tau = (J^T)^+ (...).
name: paper_table2
# Gamma, 1/s (Table 2: 15 I).
Gamma: [15.0, 15.0, 15.0, 15.0, 15.0, 15.0]
# kappa, 1/s (Table 2: 5 I).
kappa: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
# chi, N m (Table 2: 5 I).
chi: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
# eta, bound on ||A_dot|| (Table 2: 2).
eta: 2.0
# P, observer matrix (Table 2: 7.3361 I).
P:
  - [7.3361, 0.0, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 7.3361, 0.0, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 7.3361, 0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 7.3361, 0.0, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 7.3361, 0.0]
  - [0.0, 0.0, 0.0, 0.0, 0.0, 7.3361]
# Pi (Table 2: 0.01 diag[5 7 9 8 10 15]).
Pi: [0.05, 0.07, 0.09, 0.08, 0.10, 0.15]
# K_P (Table 2: 1e3 diag[3 11 12 0.15 0.12 0.25]).
K_P: [3000.0, 11000.0, 12000.0, 150.0, 120.0, 250.0]
# The printed eq. (48) has no K_P term.
sliding_feedback_in_law: false
# sgn() as in eq. (48).
switching: sgn
# Unused with sgn (boundary-layer width, pose units/s).
boundary_layer_width: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
# (J^T)^+ as in eq. (48).
torque_map: pseudo_inverse
# Unused with pseudo_inverse, N.
tension_reference_N: 10.0
# The paper has no friction model, N m.
friction_compensation_N_m: 0.0
# No friction identification, 1/s.
friction_adaptation_rate_per_s: 0.0
# Unused without identification, s.
friction_adaptation_hold_s: 0.0
# Bound of the friction estimate, N m.
friction_compensation_max_N_m: 0.0
# Unused without friction compensation, rad/s.
friction_slip_speed_rad_s: 1.0
# The paper has no drive-mode damping, N m s/rad.
drive_damping_N_m_s_per_rad: 0.0
# The observer of eq. (25) is on.
observer_enabled: true
# Plain Euler discretisation of the continuous eq. (25).
observer_discretisation: forward_euler
# Identify a viscous-friction correction too (no).
identify_viscous_friction: false
# Bound of the viscous correction, N m s/rad (unused).
viscous_correction_max_N_m_s_per_rad: 0.0
# Joint-speed feedback, N m s/rad (none).
joint_speed_gain_N_m_s_per_rad: 0.0
