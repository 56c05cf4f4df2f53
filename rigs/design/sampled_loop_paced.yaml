# Design targets for paced HIL (issue 21): sampled_loop's rules plus the sampled-loop check
# (wdpr_hil/design/sampled_loop.py) with feedback a period old.  `design-gains --period 0.002
# --targets sampled_loop_paced` wrote rigs/gains/designed_sampled_2ms.yaml and _5ms.yaml.
# Not the default yet: at 1 ms it lowers the joint-speed gain from 0.0113 to 0.0018 N m s/rad
# (docs/controller_design.md, "Slow and late feedback").
# Design targets of `wdpr-hil design-gains`: the rules that turn a rig file and a trajectory
# into a gain set (docs/controller_design.md derives each).  Ratios and margins, not gains:
# the gains follow from the rig's physics (rotor inertia, wire stiffness, encoder, friction).
name: sampled_loop_paced
# Phase margin of each drive's joint-speed loop, deg.  The loop is the rotor inertia M0 behind
# the loop delay 2 h + tau_i (speed by count difference, computation and hold, torque loop);
# 70 deg leaves a gain margin of 4.5: with the pose measured from the same encoders the pose
# loop closes around the same rotors; 40 deg rang in simulation and 60 deg on the heavier
# variant of tests/rigs (0.11 rad/s on motor #1).
joint_speed_phase_margin_deg: 70.0
# Bandwidth of the pose error dynamics vartheta = kappa + Gamma as a fraction of the lowest
# rotor-against-wire mode sqrt(k mu^2 / M0), 1 (a decade below the mode the rigid model ignores).
error_bandwidth_fraction_of_drive_mode: 0.1
# kappa's share of vartheta (Gamma gets the rest), 1 (the paper's Table 2 splits 5 : 15).
kappa_share: 0.5
# Bandwidth of the -K_P s1 loop (K_P = that x diag A at home) over vartheta, 1.
sliding_bandwidth_over_error_bandwidth: 3.0
# Largest observer bandwidth rho(P A^-1) over vartheta, 1 (the LMI of eq. 38 with this bound).
observer_bandwidth_over_error_bandwidth: 1.5
# eta of eq. (38) = this x the ||sym(A_dot)|| measured along the trajectory, 1.
eta_factor: 1.1
# Pi of eq. (34), diagonal (paper Table 2: 0.01 diag[5 7 9 8 10 15]).
Pi: [0.05, 0.07, 0.09, 0.08, 0.10, 0.15]
# Reference tension of the tension distribution over the rig's tension_min_N, 1.
tension_reference_over_minimum: 2.0
# Rate of the friction identification over the observer bandwidth, 1 (slow enough that the
# observer's estimate has settled at the rate the parameters move).
friction_identification_rate_over_observer_bandwidth: 0.1
# Identification pause after a reversal, in observer time constants 1 / bandwidth, 1.
friction_hold_observer_time_constants: 3.0
# Corner of the high-pass on the identification's regression over the observer bandwidth, 1
# (0.5 rad/s: below the motion, so that a slow load that is not friction does not pass).
friction_highpass_over_observer_bandwidth: 0.017
# The identification runs this many observer time constants after each reversal's pause, 1
# (about 1 s: the reversal's step is then in the regression; later drifts are not).
friction_window_observer_time_constants: 30.0
# Bound of the identified Coulomb level over the rig file's value, 1 (campaigns draw 0.5-2x).
friction_max_over_rig: 2.5
# Bound of the identified viscous correction over the rig file's C0 (either sign), 1.
viscous_correction_max_over_rig: 1.0
# Speed below which the friction compensation fades (tanh), in encoder counts per period, 1
# (a few counts: the speed a drive can still tell from zero).
slip_speed_counts_per_period: 3.0
# The identification runs only while the program moves every drive faster than this many slip
# speeds, 1 (a drive planned at a few encoder counts a period sticks and slips: its friction is
# then static, not its Coulomb level; measured on alpha_sweep_pitch_pause at q = 150 Pa, a
# gate at 1 slip speed let the wind's load on the creeping drives pull the estimate from the
# plant's 0.01 to 0.004 N m; the pitch test moves every drive past 5 slip speeds).
friction_identification_speed_over_slip: 5.0
# Identify the friction in a test program that runs the wind (false: design-gains writes a rate
# of 0 for such a program). The load of the air changes along every move as the regressor does
# (its direction is the move's), and the identification takes it for friction: measured on
# alpha_sweep_pitch_pause at q = 5 kPa, the estimate ran from 0.01 to 0.025 N m (motor #1
# 0.95 rad/s); with the identification off, 0.38 rad/s (at 150 Pa: 0.20 and 0.18 rad/s).
friction_identification_with_wind: false
# Decay time of the breakaway offset at each start from rest, s (wdpr_hil/model/breakaway.py: a
# drive that crept against the coming move gets the 2 f_c it lacks at once, one that crept with
# it loses the compensation's surplus). Measured on alpha_sweep_pitch_pause (q = 150 Pa,
# designed_sampled): 0.2 s gives motor #1 0.064 rad/s, 0.35 s 0.060 (without the offset 0.197);
# on a shorter sweep 0.05 s left 0.114 (the correction gone before the observer took it over).
breakaway_offset_time_constant_s: 0.35
# Low-pass time of a drive's measured speed at rest that tells a creep, s (a hold's creep is a
# few counts every few periods: 1-4 mrad/s measured at the holds of that sweep).
breakaway_creep_time_constant_s: 0.05
# A creep is more than this many encoder counts per low-pass time, 1 (4 counts of the shipped
# rig's 2^20 per revolution in 0.05 s: 0.48 mrad/s, below the measured creeps, above one count).
breakaway_creep_counts: 4.0
# Age of the drives' feedback the set must be stable with, control periods (it is stable at
# every age from 0 to this): a paced HIL run's feedback that missed its period is one period
# old; the linearised loop puts the 1-ms rule's set at a damping ratio of -0.075 with it, and in
# simulation it rang at 459 rad/s with two periods (pitch 0.48 deg, motor #1 12.4 rad/s).
feedback_age_periods: 1
# Smallest damping ratio of the least damped mode of the sampled loop linearised at home, at
# every feedback age up to the one above, 1 (wdpr_hil/design/sampled_loop.py; the modes are the
# rotors and the platform on the wires, 200-750 rad/s, whose own damping, C0 and the wires',
# gives them about 0.12 with no feedback; the sets that rang in simulation had -0.05 to -0.2).
sampled_loop_damping_ratio_min: 0.03
# Observer bandwidth over the least that eq. (38) admits with the trajectory's eta, where the
# sampled loop lowered vartheta so far that the ratio above falls below it, 1 (at 5 ms: 1.5 x
# vartheta = 6.4 rad/s against the 9.1 rad/s eq. (38) needs; a lower crossover, more observer).
observer_bandwidth_floor_margin: 1.2
