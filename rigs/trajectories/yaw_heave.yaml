# Yaw plus heave: X_d = [0 0 -0.582 + 0.04 sin(1.3 t) 0 0 (pi/9) sin(0.9 t)] (a second test
# motion beside Section 6's pitch test: two axes at incommensurate frequencies, so the drives
# reverse at many different poses).
name: yaw_heave
# Pose about which the axes oscillate, m and rad (the home pose).
offset: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
# Amplitude per axis, m and rad (heave 4 cm, yaw pi/9 = 20 deg).
amplitude: [0.0, 0.0, 0.04, 0.0, 0.0, 0.3490658503988659]
# Angular frequency per axis, rad/s.
omega_rad_s: [1.0, 1.0, 1.3, 1.0, 1.0, 0.9]
# Phase per axis, rad.
phase_rad: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# Fade-in, s (0: start at full speed, as the pitch test).
ramp_s: 0.0
# Run duration, s.
duration_s: 10.0
