# Test rig variant (not tuned to), built like the issue's held-back rig: heavier model, 40 % more
# Coulomb friction, pulleys moved by a few cm, another inertia, softer wires.
# The paper's 6-DOF, 8-wire-driven parallel robot in the low-speed wind tunnel.
# Units are SI throughout (m, kg, s, rad, N, N m). Sources: "paper" means the
# paper's Table 1 / Table 2 / Section 6; "estimate" says why the value was chosen.
name: unseen_like

geometry:
  # Attachment points P_i on the end effector, in the platform frame, m (paper Table 1, mm / 1000).
  p_PA:
    - [-0.208,  0.078,  -0.001]
    - [-0.208, -0.078,  -0.001]
    - [ 0.000, -0.0277, -0.0101]
    - [ 0.000,  0.0277, -0.0101]
    - [ 0.000,  0.0277,  0.0101]
    - [-0.208,  0.078,   0.001]
    - [-0.208, -0.078,   0.001]
    - [ 0.000, -0.0277,  0.0101]
  # Pulley hinge points B_i in the world frame, m (paper Table 1, mm / 1000).
  p_WB:
    - [ 0.170,  0.440, -1.300]
    - [ 0.225, -0.390, -1.280]
    - [-0.300, -0.308, -1.250]
    - [-0.300,  0.308, -1.250]
    - [-0.315,  0.315, -0.070]
    - [ 0.185,  0.395, -0.095]
    - [ 0.160, -0.415, -0.070]
    - [-0.315, -0.315, -0.070]
  # Home pose (x, y, z m; roll, pitch, yaw rad) (paper Section 5/6: z = -0.582 m).
  home_pose: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
  # Refuse geometries whose J has a singular value below this at home, 1 (estimate: the paper's geometry has 0.12).
  min_jacobian_singular_value: 0.005

platform:
  # Mass of the aircraft model, kg (paper Section 5).
  mass_kg: 1.25
  # Principal moments of inertia about P, kg m^2 (estimate: 0.45 m long, 0.16 m wide body of 1.028 kg,
  # Iyy ~ Izz ~ m L^2 / 12 = 0.017, Ixx ~ m w^2 / 12 plus wing roots; the paper gives no A_G).
  inertia_diag_kg_m2: [0.0036, 0.022, 0.021]
  # Gravity in the world frame, m/s^2 (paper Table 2: g = 9.82; z axis points down, w_g = (0, 0, m g)).
  gravity_W_m_s2: [0.0, 0.0, 9.82]

drives:
  # M0: rotor plus drum inertia per drive, kg m^2 (paper Table 2).
  rotor_inertia_kg_m2: 7.0e-5
  # C0: viscous friction per drive, N m s/rad (paper Table 2).
  viscous_friction_N_m_s_per_rad: 0.005
  # mu: wire length per motor angle, m/rad (paper Table 2: 0.0025 pi).
  transmission_m_per_rad: 0.007853981633974483
  # Coulomb friction per drive (motor bearings, seals, screw, pulleys), N m (estimate: 0.8 % of the
  # rated torque, the low end of the 0.5-2 % that 400 W AC servo datasheets give for friction torque).
  coulomb_friction_N_m: 0.014
  # Rated continuous torque, N m (paper Section 6: 1.27 N m).
  rated_torque_N_m: 1.27
  # Peak torque where the drive saturates, N m (estimate: 3 x rated, usual for 400 W AC servos).
  peak_torque_N_m: 3.81
  # Time constant of the drive's current/torque loop in torque mode, s (estimate: about 1 kHz loop bandwidth).
  torque_loop_time_constant_s: 0.00016
  # Encoder counts per motor revolution (estimate: 20-bit absolute encoder of a current AC servo).
  encoder_counts_per_rev: 1048576
  # Maximum motor speed, rad/s (estimate: 3000 rpm rated speed of a 400 W servo).
  max_speed_rad_s: 314.0

wires:
  # E*A of one wire, N (estimate: 0.8 mm Dyneema, E ~ 80 GPa, A = 0.5 mm^2 -> 4e4 N;
  # gives k = EA / L of about 5e4 N/m at the 0.81 m mean free length at home).
  axial_stiffness_N: 3.2e4
  # Wire length from pulley to drum that adds to the free length, m (estimate: drums beside the pulleys).
  pulley_to_drum_length_m: 0.05
  # Axial damping of one wire, N s/m (estimate: a few percent of critical for fibre rope).
  damping_N_s_per_m: 20.0
  # Lowest tension a controller may command, N (estimate: keeps every wire taut with margin).
  tension_min_N: 5.0
  # Highest tension a controller may command, N (estimate: under half the rated torque / mu = 162 N).
  tension_max_N: 60.0
  # Shortest wire length A_i B_i the drum can reel in to, m (estimate: a stop 0.15 m before the pulley).
  length_min_m: 0.15
  # Longest wire length A_i B_i the drum can pay out, m (estimate: 1.5 m of wire on each drum;
  # the home lengths are 0.66-0.88 m).
  length_max_m: 1.50

body:
  # The aircraft model as capsules for the wire-body clearance check, in P: each row is a
  # segment [x0, y0, z0, x1, y1, z1] and its radius, m (estimate from the attachment points
  # of Table 1 and the 0.45 m x 0.16 m body of Section 5: a fuselage of 20 mm diameter along
  # x, a wing of 10 mm thickness spanning 0.16 m at x = 0, a 4 mm horizontal tail at the rear
  # attachment points).
  capsules_P:
    - [-0.225,  0.000, 0.0,  0.225, 0.000, 0.0, 0.010]
    - [ 0.000, -0.080, 0.0,  0.000, 0.080, 0.0, 0.005]
    - [-0.208, -0.078, 0.0, -0.208, 0.078, 0.0, 0.002]

control:
  # Control period, s (paper Section 6 runs the IMAC loop; 1 kHz assumed).
  period_s: 0.001
  # Plant integration sub-steps per control period (0.1 ms steps resolve the ~900 rad/s wire modes).
  plant_substeps: 10
  # HIL: largest RMS residual of the encoder wire lengths about the pose solved from them, m
  # (measured in the pitch test: below 1e-5 m after the first second, 7e-5 m at the start
  # at 1 ms, 2.1e-4 m at the start of a paced 5-ms run; one drum slipping 10 mm of wire
  # gives 1.26e-3 m, so slips above about 8 mm are caught).
  pose_residual_max_m: 0.001

preflight:
  # Time between the instants the pre-flight check samples along a trajectory, s.
  sample_period_s: 0.01
  # Aerodynamic load on the model, [f; m about P] in W, N and N m (0: wind off, as in Section 6).
  aero_wrench_W: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  # Smallest distance allowed between two wires, or between a wire and the body, m
  # (estimate: 5 mm, a few wire diameters).
  clearance_m: 0.005
  # Length of each wire next to its attachment point left out of the clearance check, m
  # (the wire leaves the body there; wires 1 and 6 attach 2 mm apart).
  attachment_exclusion_m: 0.02
  # Largest condition number of J allowed along a trajectory (estimate: the paper's
  # geometry has 18-27 along both trajectories of Section 6).
  max_jacobian_condition_number: 50.0

motion_limits:
  # What a wind-tunnel test program may command: as rigs/wind_tunnel_8w.yaml, whose comments
  # give the reasons (the controller's known envelope with a margin; the drives are not what
  # limits).
  # Largest rate per axis, m/s x 3 and rad/s x 3 (as shipped).
  rate_max: [0.1, 0.1, 0.1, 1.0, 1.0, 1.0]
  # Largest acceleration per axis, m/s^2 x 3 and rad/s^2 x 3 (as shipped).
  acceleration_max: [0.5, 0.5, 0.5, 3.0, 3.0, 3.0]
  # Largest jerk per axis, m/s^3 x 3 and rad/s^3 x 3 (as shipped).
  jerk_max: [5.0, 5.0, 5.0, 20.0, 20.0, 20.0]
  # Lowest pose a program may command, m and rad (as shipped, about the home pose z = -0.582 m).
  pose_min: [-0.02, -0.02, -0.622, -0.17453292519943295, -0.5235987755982988, -0.3490658503988659]
  # Highest pose a program may command, m and rad (as shipped).
  pose_max: [0.02, 0.02, -0.542, 0.17453292519943295, 0.5235987755982988, 0.3490658503988659]
  # Wind-off ramp time when a program ends with the wind on and gives none, s (as shipped).
  wind_off_ramp_s: 5.0

sensor:
  # Position noise of the vision measurement, m (ideal by default).
  position_noise_m: 0.0
  # Attitude noise of the vision measurement, rad (ideal by default).
  attitude_noise_rad: 0.0
  # Latency of the pose measurement, control periods (ideal by default).
  latency_periods: 0
  # Seed of the measurement noise.
  seed: 0

can:
  # CAN database of the IMAC-style torque-mode protocol, relative to this file.
  dbc: ../../rigs/can/imac_torque_mode.dbc
  # Protocol variant: fd (CAN FD, one command and two feedback frames a period) or classic.
  variant: fd
  # Nominal (arbitration) bit rate, bit/s (estimate: the usual 1 Mbit/s of a drive bus).
  bitrate: 1000000
  # CAN FD data-phase bit rate, bit/s (estimate: 5 Mbit/s, what IMAC-class FD controllers run).
  data_bitrate: 5000000
  # Highest bus load the harness accepts, fraction (the usual 80 % design ceiling).
  max_bus_load: 0.8
  # Heartbeat period each way, s (estimate: 20 Hz, as CANopen heartbeats are usually set).
  heartbeat_period_s: 0.05
  # Control periods without a valid command before the rig turns torque off (issue 3: 3).
  command_timeout_periods: 3
  # Control periods without fresh feedback before the harness stops the run (issue 3: 3).
  feedback_timeout_periods: 3
  # Consecutive checksum or counter errors before the rig turns torque off.
  max_consecutive_frame_errors: 3
  # Lock-step only: wall time to wait for the peer's frame before counting it lost, s.
  lockstep_timeout_s: 0.2
  # Lock-step only: wall time without a valid command before the rig turns torque off, s
  # (the mechanism waits for commands in lock-step, so this only catches a host that is gone;
  # long enough for a slow guest such as user-mode-linux).
  lockstep_command_timeout_s: 3.0

tunnel:
  # The wind tunnel: as rigs/wind_tunnel_8w.yaml, whose comments say where each value comes
  # from (the same aircraft model in the same tunnel).
  flow_direction_W: [-1.0, 0.0, 0.0]
  air_density_kg_m3: 1.2
  aero_model: wind_tunnel_model
  turbulence_intensity: 0.005
  turbulence_bandwidth_Hz: 16.0
  turbulence_seed: 20261220
  tension_margin_N: 1.0
