# The computed-torque PD baseline (CTC, the law CASPR calls ComputedTorqueController), for
# the ablation campaign (docs/controller_design.md, "Computed-torque baseline"): commanded
# pose acceleration a = X_d_ddot + K_d (X_d_dot - X_dot) + K_p (X_d - X), wrench
# w = M(X) a + N(X, X_dot) - w_g from the wires by the same tension distribution as the
# backstepping sets (same T_ref, same bounds) and the same drive-side torque map
# tau = mu T + M0 th_ddot + C0 th_dot; no observer, no friction compensation, no drive-mode
# damping.  Gains: per axis the two real poles of designed_sampled's nominal error dynamics,
# -vartheta = -20 1/s and -K_P/A_ii = -60 1/s (A's diagonal at home), so the two laws have
# the same bandwidth: K_p = 20 * 60 = 1200 1/s^2, K_d = 20 + 60 = 80 1/s.  The
# backstepping-only fields below keep the shared schema (unused by this law).
name: computed_torque_pd
# Control law: the computed-torque PD baseline (wdpr_hil/model/computed_torque.py).
controller: computed_torque
# Position gain diagonal K_p, 1/s^2 (poles -20 and -60 1/s: their product; docs/controller_design.md).
ctc_K_p: [1200.0, 1200.0, 1200.0, 1200.0, 1200.0, 1200.0]
# Velocity gain diagonal K_d, 1/s (poles -20 and -60 1/s: their sum; damping ratio 1.15).
ctc_K_d: [80.0, 80.0, 80.0, 80.0, 80.0, 80.0]
# Gamma, 1/s (backstepping_smc only: unused here; paper_ndo_bsmc's value).
Gamma: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
# kappa, 1/s (backstepping_smc only: unused here; paper_ndo_bsmc's value).
kappa: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
# chi, N m (backstepping_smc only: unused here).
chi: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# eta, bound on ||A_dot||, N m s (observer design only: unused here; paper_ndo_bsmc's value).
eta: 0.0016199055745372234
# P, observer matrix (unused with the observer off; paper_ndo_bsmc's, so the observer can be switched on).
P:
  - [0.5474930311574147, 0.0, -0.008569575009658284, 0.0, 0.0011269658080005716, 0.0]
  - [0.0, 0.5033162999568636, 0.0, -0.0009402853037281245, 0.0, -0.01329517568924743]
  - [-0.008569575009658284, 0.0, 1.5245858603884774, 0.0, 0.109640897419545, 0.0]
  - [0.0, -0.0009402853037281245, 0.0, 0.0027280899143537272, 0.0, 0.00048207405397331744]
  - [0.0011269658080005716, 0.0, 0.109640897419545, 0.0, 0.021471163396881456, 0.0]
  - [0.0, -0.01329517568924743, 0.0, 0.00048207405397331744, 0.0, 0.006965968385403471]
# Pi, observer convergence matrix diagonal (observer design only: unused here).
Pi: [0.05, 0.07, 0.09, 0.08, 0.10, 0.15]
# K_P, N m s per pose unit (backstepping_smc only: unused here; paper_ndo_bsmc's value).
K_P: [1.4, 1.2, 3.1, 0.01, 0.06, 0.045]
# The -K_P s1 term (backstepping_smc only: unused here).
sliding_feedback_in_law: true
# Switching term (backstepping_smc only: unused here).
switching: boundary_layer
# Boundary-layer width, pose units/s (backstepping_smc only: unused here).
boundary_layer_width: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
# Null-space tension distribution: the same as the backstepping sets' (computed_torque requires it).
torque_map: tension_distribution
# Reference tension of the distribution, N (the backstepping sets' value: same tensions, same pretension).
tension_reference_N: 10.0
# No friction compensation, N m (the textbook baseline; computed_torque requires 0).
friction_compensation_N_m: 0.0
# No friction identification, 1/s (computed_torque requires 0).
friction_adaptation_rate_per_s: 0.0
# Pause of the identification after a reversal, s (unused: no identification; designed_sampled's value).
friction_adaptation_hold_s: 0.1
# Upper bound of the friction estimates, N m (0: no compensation).
friction_compensation_max_N_m: 0.0
# Friction compensation's fade-out speed, rad/s (unused: no compensation; designed_sampled's value).
friction_slip_speed_rad_s: 0.02
# No drive-mode damping, N m s/rad (computed_torque requires 0).
drive_damping_N_m_s_per_rad: 0.0
# The observer off: the computed-torque law ignores its estimate either way, so it is not run.
observer_enabled: false
# Observer discretisation (unused with the observer off; paper_ndo_bsmc's value).
observer_discretisation: backward_euler
