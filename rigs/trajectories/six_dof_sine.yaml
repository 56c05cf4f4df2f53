# The paper's 6-DOF simulation trajectory, eq. (54): 0.2 sin t on x, y, z and (pi/6) sin t on every angle.
# Not statically wrench-feasible with positive tensions for part of its period, and wires 5/6 and
# 2/3 pass through each other: `wdpr-hil check-trajectory` fails it (see docs/preflight.md).
name: six_dof_sine
# Pose about which the axes oscillate, m and rad (eq. 54).
offset: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
# Amplitude per axis, m and rad (eq. 54: 0.2 m, pi/6 rad).
amplitude: [0.2, 0.2, 0.2, 0.5235987755982988, 0.5235987755982988, 0.5235987755982988]
# Angular frequency per axis, rad/s (sin t).
omega_rad_s: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
# Phase per axis, rad.
phase_rad: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# Fade-in, s (0: as the paper).
ramp_s: 0.0
# Run duration, s (the paper's figures span 10 s).
duration_s: 10.0
