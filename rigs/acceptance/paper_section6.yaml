# Pass/fail criteria of a run, from the paper's Section 6 prototype results and the issue's bounds.
# Errors are judged after this time, s (the issue: 1 s).
settle_s: 1.0
# Pitch error limit, deg (paper Section 6: about +-0.05 deg).
pitch_error_max_deg: 0.05
# Roll and yaw error limit, deg (the issue: other axes <= 0.05 deg).
attitude_error_max_deg: 0.05
# x, y, z error limit, m (the issue: other axes <= 0.5 mm).
position_error_max_m: 0.0005
# Motor #1 velocity error limit, rad/s (paper Section 6: +-0.1 rad/s).
motor1_velocity_error_max_rad_s: 0.1
# The paper's own bounds (Section 6), which reports show beside the limits above:
# pitch error, deg, and motor #1 velocity error, rad/s. (The torque's is the rig's rated torque.)
paper_pitch_error_max_deg: 0.05
paper_motor1_velocity_error_max_rad_s: 0.1
# Position-rate error bound of the paper's simulation, m/s (Section 5, Fig. 6; none in Section 6).
paper_position_rate_error_max_m_s: .nan
# Attitude-rate error bound of the paper's simulation, deg/s (Section 5, Fig. 6; none in Section 6).
paper_attitude_rate_error_max_deg_s: .nan
# Disturbance observation error bound of the paper's simulation (Section 5, Fig. 8; none in Section 6).
paper_disturbance_error_max: .nan
# Lowest acceptable wire tension, N (no wire goes slack).
tension_floor_N: 0.0
# Stop a run as diverged beyond this position error, m.
divergence_position_error_m: 0.05
# Stop a run as diverged beyond this attitude error, rad (20 deg).
divergence_attitude_error_rad: 0.35
# Test programs (rigs/programs): limit on the attitude error over a hold's averaging window,
# and the band of its settling time, deg (the paper's 0.05 deg, held where the balance reads).
hold_attitude_error_max_deg: 0.05
# Test programs: limit on the position error over a hold's averaging window, m (as above).
hold_position_error_max_m: 0.0005
# Test programs: longest settling time at a hold, s (estimate: a pitch-pause sweep holds each
# angle 2 s and averages over the last 1 s; settled within 1 s leaves the window clean).
hold_settling_time_max_s: 1.0
