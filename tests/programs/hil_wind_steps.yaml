# A wind-on pitch-pause program short enough for lock-step HIL inside the user-mode-linux
# guest (about 5 s of run time): two 2-deg steps from home, each held 1 s, at q = 150 Pa, then
# home and wind off. Segments and their fields: wdpr_hil/config/program_file.py.
# Name of the program.
name: hil_wind_steps
# What the program is for.
description: "Two 2-deg pitch steps held 1 s at q = 150 Pa, home, wind off (HIL tests)."
# Wind-off ramp the compiler appends, s (short, for the tests).
wind_off_ramp_s: 0.3
# The segments, flown in order from the rig's home pose at rest with the wind off.
segments:
  # Wind on at home: q = 150 Pa (the bundled sweep's) over 0.5 s.
  - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 0.5}
  # Two 2-deg steps, each held 1 s with the balance averaging over its last 0.5 s.
  - !Move {attitude_deg: [0.0, 2.0, 0.0]}
  - !Hold {duration_s: 1.0, window_s: 0.5}
  - !Move {attitude_deg: [0.0, 4.0, 0.0]}
  - !Hold {duration_s: 1.0, window_s: 0.5}
  # Home with the wind on (the compiler then appends the wind-off).
  - !Move {attitude_deg: [0.0, 0.0, 0.0]}
