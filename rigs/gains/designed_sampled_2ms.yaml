# Hand-set (not written by design-gains: at this period its joint-speed rule puts the
# crossover onto the drive mode, see docs/controller_design.md); joint-speed feedback off.
# The designed gain set for a control period of 2 ms (paced HIL on a slow host, e.g. inside
# user-mode-linux): designed_sampled, its P designed again for 2 ms (`wdpr-hil design-observer
# --rig <the rig at control.period_s 0.002> --bandwidth-max 30`: the same P and eta, the
# bandwidth bound sets P, not the period), with the drive-mode damping lowered to
# 0.01 N m s/rad.  At 2 ms the designed 0.025 tracks (pitch test in simulation, 4 s, max
# pitch error after 1 s: 0.008 deg) but rings with one period of sensor latency (3.0 deg) and
# diverges with three; 0.015 holds one and rings at three (5.8 deg); at 0.01 the simulation
# gives 0.009 deg without latency, 0.061 / 0.121 / 0.181 deg one / two / three periods late,
# which a paced run whose feedback now and then misses a period needs.  Rationale of the
# other fields in docs/controller_design.md.
name: designed_sampled_2ms
# Gamma, 1/s.
Gamma: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
# kappa, 1/s.
kappa: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
# chi, N m (boundary-layer switching).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, bound on ||A_dot||, N m s (measured along the trajectory by design-observer).
eta: 0.0016199055745372234
# P, observer matrix, written by design-observer.
P:
  - [0.5474930311574147, 0.0, -0.008569575009658284, 0.0, 0.0011269658080005716, 0.0]
  - [0.0, 0.5033162999568636, 0.0, -0.0009402853037281245, 0.0, -0.01329517568924743]
  - [-0.008569575009658284, 0.0, 1.5245858603884774, 0.0, 0.109640897419545, 0.0]
  - [0.0, -0.0009402853037281245, 0.0, 0.0027280899143537272, 0.0, 0.00048207405397331744]
  - [0.0011269658080005716, 0.0, 0.109640897419545, 0.0, 0.021471163396881456, 0.0]
  - [0.0, -0.01329517568924743, 0.0, 0.00048207405397331744, 0.0, 0.006965968385403471]
# Pi, observer convergence matrix diagonal.
Pi: [0.05, 0.07, 0.09, 0.08, 0.10, 0.15]
# K_P, sliding feedback, N m s per pose unit (about 60 rad/s on A's diagonal at home).
K_P: [1.4, 1.2, 3.1, 0.01, 0.06, 0.045]
# Use -K_P s1 in the law.
sliding_feedback_in_law: true
# Boundary-layer switching.
switching: boundary_layer
# Boundary-layer width, pose units/s.
boundary_layer_width: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
# Null-space tension distribution.
torque_map: tension_distribution
# Reference tension of the distribution, N.
tension_reference_N: 10.0
# Controller's initial estimate of drive Coulomb friction, N m (80 % of the rig's 0.01: a deliberate model error
# that the on-line identification below removes while the rig moves).
friction_compensation_N_m: 0.008
# Rate of the friction identification from the observer's estimate, 1/s (2.0 overshoots, see docs/controller_design.md).
friction_adaptation_rate_per_s: 1.0
# Identification pauses after a reversal while the observer's estimate still holds the old sign, s (~ its time constant).
friction_adaptation_hold_s: 0.1
# Upper bound of the adapted friction estimates, N m (twice the datasheet-based estimate).
friction_compensation_max_N_m: 0.02
# Identify a viscous-friction correction too (no: the Coulomb level alone).
identify_viscous_friction: false
# Bound of the viscous correction, N m s/rad (unused).
viscous_correction_max_N_m_s_per_rad: 0.0
# Friction compensation fades below this speed, rad/s.
friction_slip_speed_rad_s: 0.02
# Drive-mode damping, N m s/rad (lowered from 0.025 so that 2 ms holds up to three periods of feedback latency, see the top).
drive_damping_N_m_s_per_rad: 0.01
# Observer on.
observer_enabled: true
# Unconditionally stable discretisation.
observer_discretisation: backward_euler
# Joint-speed feedback, N m s/rad (none).
joint_speed_gain_N_m_s_per_rad: 0.0
