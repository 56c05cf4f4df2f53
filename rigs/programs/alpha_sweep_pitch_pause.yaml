# Static alpha sweep, pitch-pause: pitch -10 to +20 deg in 2-deg steps, each held 2 s while the
# balance averages over its last second, with the wind on; then home and wind off.
# Segments and their fields: wdpr_hil/config/program_file.py. Angles in deg; every move is the
# fastest jerk-limited move within the rig's motion_limits. Runs about 49 s.
# Name of the program.
name: alpha_sweep_pitch_pause
# What the program is for.
description: "Pitch-pause alpha sweep at q = 150 Pa: pitch -10 to +20 deg in 2-deg steps, each held 2 s, the balance averaging over the last 1 s of each hold."
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # Wind on at home: q = 150 Pa for now (about 16 m/s at sea level); the figure is to be set
  # from `wdpr-hil wind-envelope`, which says what q the rig carries at every pose of the program.
  - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 5.0}
  # The sweep: from home to -10 deg, then 2-deg steps to +20 deg; each hold averages its last 1 s.
  - !Move {attitude_deg: [0.0, -10.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, -8.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, -6.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, -4.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, -2.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 2.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 4.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 6.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 8.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 10.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 12.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 14.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 16.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 18.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 20.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  # Home with the wind on, then wind off there (the compiler would append a wind-off and a move
  # home in the other order; written here so that the file says what runs). Home first: a wind-off
  # at +20 deg changes the loads on drives that stick through the ramp, and the move home then
  # broke away late (measured: 0.38 rad/s of motor #1 velocity error against the 0.1 bound).
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
  - !Wind {dynamic_pressure_Pa: 0.0, ramp_s: 5.0}
