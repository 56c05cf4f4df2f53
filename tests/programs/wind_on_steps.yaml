# Pitch-pause steps with the wind on, for the breakaway tests (about 12 s of run time): every
# drive sticks through each hold and starts again from rest at the next step, as in
# rigs/programs/alpha_sweep_pitch_pause.yaml. Segments and their fields:
# wdpr_hil/config/program_file.py.
# Name of the program.
name: wind_on_steps
# What the program is for.
description: "Three 2-deg pitch steps from home with 2-s holds at q = 150 Pa (tests)."
# Wind-off ramp the compiler appends, s.
wind_off_ramp_s: 1.0
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # Wind on at home: q = 150 Pa (the bundled sweep's) over 1 s.
  - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 1.0}
  # Three 2-deg steps, each held 2 s (the holds' corrections make the drives creep).
  - !Move {attitude_deg: [0.0, 2.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 4.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  - !Move {attitude_deg: [0.0, 6.0, 0.0]}
  - !Hold {duration_s: 2.0, window_s: 1.0}
  # Home with the wind on (the compiler then appends the wind-off).
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
