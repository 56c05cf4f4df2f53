# The paper's own simulation (Section 5, Figures 3-11), as far as it runs at the rig's 1-ms period:
# the paper's structure, the NDO of eq. (25) and the BSMC of eq. (40)-(48) with tau = (J^T)^+ (...),
# Table 2's values where they can run sampled, and the sampled design of designed_sampled.yaml
# where they cannot (docs/controller_design.md, "Why Table 2 cannot run as printed": P, chi with
# sgn, K_P). Meant for rigs/paper_assumptions.yaml (rigid bilateral wires, no Coulomb friction,
# ideal sensing): `wdpr-hil paper-simulation` runs it there on six_dof_sine (docs/paper_simulation.md).
name: paper_simulation
# Gamma, 1/s (Table 2: 15 I; the law only reads vartheta = kappa + Gamma = 20 1/s, as in designed_sampled).
Gamma: [15.0, 15.0, 15.0, 15.0, 15.0, 15.0]
# kappa, 1/s (Table 2: 5 I).
kappa: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
# chi, N m (deviation from Table 2's 5 I with sgn: 4x the rated torque every period; 0 as designed_sampled).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, bound on ||A_dot||, N m s (deviation from Table 2's 2: the bound the LMI of eq. 38 was solved
# with for P below, designed_sampled's, 1.1 x its value measured along pitch_sine).
eta: 0.0016199055745372234
# P, observer matrix (deviation from Table 2's 7.3361 I, whose forward-Euler observer diverges at
# 1 ms: designed_sampled's, the LMI of eq. 38 with rho(P A^-1) <= 30 rad/s along pitch_sine, by
# `wdpr-hil design-observer`; along six_dof_sine it reaches 36 rad/s and eq. 38 needs eta 0.0104,
# but a P designed there (--bandwidth-max 60) tracks worse: 8.4 um and 0.0045 deg against 5.0 um
# and 0.0036 deg).
P:
  - [0.5474930311574147, 0.0, -0.008569575009658284, 0.0, 0.0011269658080005716, 0.0]
  - [0.0, 0.5033162999568636, 0.0, -0.0009402853037281245, 0.0, -0.01329517568924743]
  - [-0.008569575009658284, 0.0, 1.5245858603884774, 0.0, 0.109640897419545, 0.0]
  - [0.0, -0.0009402853037281245, 0.0, 0.0027280899143537272, 0.0, 0.00048207405397331744]
  - [0.0011269658080005716, 0.0, 0.109640897419545, 0.0, 0.021471163396881456, 0.0]
  - [0.0, -0.01329517568924743, 0.0, 0.00048207405397331744, 0.0, 0.006965968385403471]
# Pi, observer convergence matrix diagonal (Table 2: 0.01 diag[5 7 9 8 10 15]).
Pi: [0.05, 0.07, 0.09, 0.08, 0.10, 0.15]
# K_P, N m s per pose unit (deviation from Table 2's 1e3 diag[3 11 12 0.15 0.12 0.25], s1-loop
# bandwidths of 1e5 rad/s: designed_sampled's, about 60 rad/s on A's diagonal at home).
K_P: [1.4, 1.2, 3.1, 0.01, 0.06, 0.045]
# Use -K_P s1 in the law (eq. 49-50 need it; the printed eq. 48 omits it, and without it nothing
# but chi's switching would feed s1 back).
sliding_feedback_in_law: true
# Switching term (deviation from eq. 48's sgn: the boundary layer of designed_sampled; with chi 0 it
# contributes nothing).
switching: boundary_layer
# Boundary-layer width, pose units/s (as designed_sampled; unused with chi 0).
boundary_layer_width: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
# (J^T)^+ as in eq. (48): the minimum-norm torques, which ask the wires to push.
torque_map: pseudo_inverse
# Reference tension, N (pseudo_inverse does not read it; the drives' and controller's state at home
# is set from the tension distribution with it: 10 N as designed_sampled).
tension_reference_N: 10.0
# The paper has no friction model, N m.
friction_compensation_N_m: 0.0
# No friction identification, 1/s.
friction_adaptation_rate_per_s: 0.0
# Unused without identification, s.
friction_adaptation_hold_s: 0.0
# Bound of the friction estimate, N m (none).
friction_compensation_max_N_m: 0.0
# Unused without friction compensation, rad/s (must be > 0).
friction_slip_speed_rad_s: 0.02
# The paper has no drive-mode damping, N m s/rad (the pseudo-inverse map reads no encoder anyway).
drive_damping_N_m_s_per_rad: 0.0
# The observer of eq. (25) is on.
observer_enabled: true
# Backward Euler (deviation from a plain Euler step of eq. 25: its error map (I + hK)^-1 is a
# contraction for any P; as designed_sampled).
observer_discretisation: backward_euler
