# A program the rig cannot fly (tests): an oscillation that leaves the rig's pose range
# (motion_limits.pose_max: pitch 30 deg).
# Name of the program.
name: bad_oscillate_range
# The segments.
segments:
  # To pitch 10 deg.
  - !Move {attitude_deg: [0.0, 10.0, 0.0]}
  # Hold there.
  - !Hold {duration_s: 1.0, window_s: 0.5}
  # Wind on (placeholder q).
  - !Wind {dynamic_pressure_Pa: 100.0, ramp_s: 1.0}
  # 10 +- 25 deg reaches 35 deg, above pose_max; slow enough for every rate limit.
  - !Oscillate {axis: pitch, amplitude_deg: 25.0, frequency_hz: 0.05, cycles: 2, fade_cycles: 0.5}
