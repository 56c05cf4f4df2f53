# Forced oscillation in pitch (dynamic derivatives): at a mean pitch of 5 deg with the wind on,
# +-3 deg at 1 Hz for 10 cycles, faded in and out over 2 cycles each; then wind off and home.
# Segments and their fields: wdpr_hil/config/program_file.py. Angles in deg; every move is the
# fastest jerk-limited move within the rig's motion_limits. Runs about 22 s.
# Name of the program.
name: forced_oscillation_pitch
# What the program is for.
description: "Forced oscillation at q = 150 Pa: pitch 5 +- 3 deg at 1 Hz, 10 cycles with fades of 2 cycles in and out."
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # To the mean angle, wind off.
  - !Move {attitude_deg: [0.0, 5.0, 0.0]}
  # Wind on at the mean angle: q = 150 Pa for now (about 16 m/s at sea level); the figure is to
  # be set from `wdpr-hil wind-envelope`, which says what q the rig carries at every pose.
  - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 5.0}
  # The oscillation: peak rate 0.33 rad/s, acceleration 2.07 rad/s^2, jerk 13 rad/s^3.
  - !Oscillate {axis: pitch, amplitude_deg: 3.0, frequency_hz: 1.0, cycles: 10, fade_cycles: 2}
  # Wind off at the last angle, then home (the compiler would append both; written here so
  # that the file says what runs).
  - !Wind {dynamic_pressure_Pa: 0.0, ramp_s: 5.0}
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
