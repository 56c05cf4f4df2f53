# Single-DOF pitch test of the paper's Section 6: X_d = [0 0 -0.582 0 (pi/6) sin t 0].
name: pitch_sine
# Pose about which the axes oscillate, m and rad (paper Section 6).
offset: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
# Amplitude per axis, m and rad (pitch: pi/6).
amplitude: [0.0, 0.0, 0.0, 0.0, 0.5235987755982988, 0.0]
# Angular frequency per axis, rad/s (sin t).
omega_rad_s: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
# Phase per axis, rad.
phase_rad: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# Fade-in, s (0: as the paper, which starts at full speed).
ramp_s: 0.0
# Run duration, s (the paper's figures span 10 s).
duration_s: 10.0
