# Pass/fail criteria of the paper's own simulation (Section 5, Figures 3-11, trajectory eq. 54):
# the ranges the paper sets for its figures, used as the limits (`wdpr-hil paper-simulation`).
# Errors are judged after this time, s (as paper_section6: the trajectory of eq. 54 starts at
# 0.2 m/s and 30 deg/s on every axis while the platform is at rest, so the first instants
# are a start transient the paper's figures do not resolve).
settle_s: 1.0
# Pitch error limit, deg (paper Section 5, Fig. 4: pose error range +-0.05 deg).
pitch_error_max_deg: 0.05
# Roll and yaw error limit, deg (paper Section 5, Fig. 4: +-0.05 deg).
attitude_error_max_deg: 0.05
# x, y, z error limit, m (paper Section 5, Fig. 4: +-0.005 m).
position_error_max_m: 0.005
# Motor #1 velocity error limit, rad/s (Section 5 states none; Section 6's +-0.1 rad/s, as
# paper_section6).
motor1_velocity_error_max_rad_s: 0.1
# The paper's own Section 6 bounds, shown beside the limits: pitch error, deg (Section 5's
# Fig. 4 range is the same +-0.05 deg), and motor #1 velocity error, rad/s (none in Section 5).
paper_pitch_error_max_deg: 0.05
paper_motor1_velocity_error_max_rad_s: .nan
# Position-rate error bound, m/s (paper Section 5, Fig. 6: pose speed error range +-0.5 m/s).
paper_position_rate_error_max_m_s: 0.5
# Attitude-rate error bound, deg/s (paper Section 5, Fig. 6: +-5 deg/s).
paper_attitude_rate_error_max_deg_s: 5.0
# Disturbance observation error bound, in the units of D (paper Section 5, Fig. 8: +-0.05; the
# paper gives no unit; here D is N m on x, y, z and N m^2 on the angles, eq. 17 scaled by mu).
paper_disturbance_error_max: 0.05
# Lowest acceptable wire tension, N (as paper_section6: above it no wire goes slack; the
# paper's rigid wires push instead, which this criterion shows as a failure).
tension_floor_N: 0.0
# Stop a run as diverged beyond this position error, m (as paper_section6).
divergence_position_error_m: 0.05
# Stop a run as diverged beyond this attitude error, rad (as paper_section6: 20 deg).
divergence_attitude_error_rad: 0.35
