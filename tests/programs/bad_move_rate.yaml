# A program the rig cannot fly (tests): a pitch move of 20 deg in 0.2 s needs more rate than
# the rig's motion_limits allow.
# Name of the program.
name: bad_move_rate
# The segments.
segments:
  # Hold at home first, so the bad segment is not the first.
  - !Hold {duration_s: 0.5, window_s: 0.5}
  # 20 deg in 0.2 s: far above rate_max (1 rad/s) with the rig's acceleration and jerk limits.
  - !Move {attitude_deg: [0.0, 20.0, 0.0], duration_s: 0.2}
