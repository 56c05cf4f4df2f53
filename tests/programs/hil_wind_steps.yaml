# A wind-on pitch-pause program short enough for lock-step HIL inside the user-mode-linux
# guest (about 2.7 s of run time; a lock-step period takes some 12 ms there): a 2-deg step
# from home held 1 s at q = 150 Pa, then home from that hold (a start from rest with the
# drives stuck through the hold) and wind off. Segments and their fields: wdpr_hil/config/program_file.py.
# Name of the program.
name: hil_wind_steps
# What the program is for.
description: "A 2-deg pitch step held 1 s at q = 150 Pa, home, wind off (HIL tests)."
# Wind-off ramp the compiler appends, s (short, for the tests).
wind_off_ramp_s: 0.3
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # Wind on at home: q = 150 Pa (the bundled sweep's) over 0.5 s.
  - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 0.5}
  # A 2-deg step, held 1 s with the balance averaging over its last 0.5 s.
  - !Move {attitude_deg: [0.0, 2.0, 0.0]}
  - !Hold {duration_s: 1.0, window_s: 0.5}
  # Home with the wind on (the compiler then appends the wind-off).
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
