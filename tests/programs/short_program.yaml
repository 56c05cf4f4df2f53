# A short test program for the tests (a few seconds of run time): every kind of segment once,
# and it ends with the wind on away from home, so the compiler appends the wind-off ramp and
# the move home. Segments and their fields: wdpr_hil/config/program_file.py.
# Name of the program.
name: short_program
# What the program is for.
description: "Every kind of segment once, in about 4.5 s (tests)."
# Wind-off ramp the compiler appends, s (short, for the tests).
wind_off_ramp_s: 0.2
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # To pitch 2 deg, the fastest jerk-limited move.
  - !Move {attitude_deg: [0.0, 2.0, 0.0]}
  # Hold 0.4 s, the balance averaging over the last 0.2 s.
  - !Hold {duration_s: 0.4, window_s: 0.2}
  # Pitch 2 -> 6 deg at a constant 5 deg/s.
  - !Sweep {axis: pitch, from_deg: 2.0, to_deg: 6.0, rate_deg_s: 5.0}
  # Wind on: q = 100 Pa (a placeholder, as in rigs/programs/) over 0.3 s.
  - !Wind {dynamic_pressure_Pa: 100.0, ramp_s: 0.3}
  # Pitch 6 +- 1 deg at 1 Hz, 1.5 cycles with fades of 0.5 cycle.
  - !Oscillate {axis: pitch, amplitude_deg: 1.0, frequency_hz: 1.0, cycles: 1.5, fade_cycles: 0.5}
  # Hold 0.3 s at the mean angle, averaging over all of it.
  - !Hold {duration_s: 0.3, window_s: 0.3}
