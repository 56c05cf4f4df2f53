# Continuous alpha sweep: with the wind on, pitch swept from -10 to +20 deg and back at a constant
# 2 deg/s (jerk-limited blends into and out of the rate); then wind off and home.
# Segments and their fields: wdpr_hil/config/program_file.py. Angles in deg; every move is the
# fastest jerk-limited move within the rig's motion_limits. Runs about 43 s.
# Name of the program.
name: alpha_sweep_continuous
# What the program is for.
description: "Continuous alpha sweep at q = 150 Pa: pitch -10 to +20 deg and back to -10 deg at 2 deg/s."
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # Wind on at home: q = 150 Pa for now (about 16 m/s at sea level); the figure is to be set
  # from `wdpr-hil wind-envelope`, which says what q the rig carries at every pose of the program.
  - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 5.0}
  # To the start of the sweep, and a second for the platform to settle there.
  - !Move {attitude_deg: [0.0, -10.0, 0.0]}
  - !Hold {duration_s: 1.0, window_s: 0.5}
  # Up and back at 2 deg/s (1 deg/s would double the 30 s of sweeping; the rate is the lab's choice).
  - !Sweep {axis: pitch, from_deg: -10.0, to_deg: 20.0, rate_deg_s: 2.0}
  - !Sweep {axis: pitch, to_deg: -10.0, rate_deg_s: 2.0}
  # Wind off at the last angle, then home (the compiler would append both; written here so
  # that the file says what runs).
  - !Wind {dynamic_pressure_Pa: 0.0, ramp_s: 5.0}
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
