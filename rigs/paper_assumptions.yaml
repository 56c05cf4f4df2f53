# The rig of wind_tunnel_8w.yaml under the assumptions of the paper's own simulation
# (Section 5, Figures 3-11): rigid wires that push as well as pull, no drive Coulomb
# friction, an ideal pose measurement. Geometry, mass, M0, C0 and mu are the shipped rig's
# (Tables 1 and 2); `wdpr-hil paper-simulation` runs it with the gain set
# rigs/gains/paper_simulation.yaml (torque map (J^T)^+, as eq. 48) and sets it beside the
# shipped rig. Units are SI (m, kg, s, rad, N, N m). "As shipped" means the value and the
# source of rigs/wind_tunnel_8w.yaml; "the paper's assumption" says what the paper assumes.
name: paper_assumptions

geometry:
  # Attachment points P_i on the end effector, in the platform frame, m (as shipped: paper Table 1).
  p_PA:
    - [-0.208,  0.078,  -0.001]
    - [-0.208, -0.078,  -0.001]
    - [ 0.000, -0.0277, -0.0101]
    - [ 0.000,  0.0277, -0.0101]
    - [ 0.000,  0.0277,  0.0101]
    - [-0.208,  0.078,   0.001]
    - [-0.208, -0.078,   0.001]
    - [ 0.000, -0.0277,  0.0101]
  # Pulley hinge points B_i in the world frame, m (as shipped: paper Table 1).
  p_WB:
    - [ 0.200,  0.415, -1.280]
    - [ 0.200, -0.415, -1.280]
    - [-0.300, -0.308, -1.250]
    - [-0.300,  0.308, -1.250]
    - [-0.315,  0.315, -0.070]
    - [ 0.160,  0.415, -0.070]
    - [ 0.160, -0.415, -0.070]
    - [-0.315, -0.315, -0.070]
  # Home pose (x, y, z m; roll, pitch, yaw rad) (as shipped: paper Section 5, eq. 54's offset).
  home_pose: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
  # Refuse geometries whose J has a singular value below this at home, 1 (as shipped).
  min_jacobian_singular_value: 0.005

platform:
  # Mass of the aircraft model, kg (as shipped: paper Section 5).
  mass_kg: 1.028
  # Principal moments of inertia about P, kg m^2 (as shipped: an estimate, the paper gives no A_G).
  inertia_diag_kg_m2: [0.003, 0.018, 0.020]
  # Gravity in the world frame, m/s^2 (as shipped: paper Table 2, g = 9.82, z down).
  gravity_W_m_s2: [0.0, 0.0, 9.82]

drives:
  # M0: rotor plus drum inertia per drive, kg m^2 (as shipped: paper Table 2).
  rotor_inertia_kg_m2: 7.0e-5
  # C0: viscous friction per drive, N m s/rad (as shipped: paper Table 2).
  viscous_friction_N_m_s_per_rad: 0.005
  # mu: wire length per motor angle, m/rad (as shipped: paper Table 2, 0.0025 pi).
  transmission_m_per_rad: 0.007853981633974483
  # Coulomb friction per drive, N m (the paper's assumption: its model, eq. 1 and 16, has only the
  # viscous C0; the shipped rig's 0.01 N m turns six_dof_sine's 0.0036 deg roll error into 0.41 deg).
  coulomb_friction_N_m: 0.0
  # Rated continuous torque, N m (as shipped: paper Section 6, 1.27 N m).
  rated_torque_N_m: 1.27
  # Peak torque where the drive saturates, N m (as shipped, an estimate; the paper's simulation
  # has no saturation, and six_dof_sine asks for at most 0.65 N m here, at its start).
  peak_torque_N_m: 3.81
  # Time constant of the torque loop, s (as shipped, an estimate; the paper applies tau exactly,
  # and 0.16 ms against the 1-ms period changes its figures by less than they show).
  torque_loop_time_constant_s: 0.00016
  # Encoder counts per motor revolution (as shipped, an estimate; the paper's law does not read the
  # encoders, so they only quantise the logged motor speeds).
  encoder_counts_per_rev: 1048576
  # Maximum motor speed, rad/s (as shipped, an estimate).
  max_speed_rad_s: 314.0

wires:
  # The plant's wire model (the paper's assumption: eq. 3 makes the wire lengths follow the motor
  # angles exactly, and (J^T)^+ of eq. 48 asks for pushing wires, so rigid wires that can push).
  model: bilateral_rigid
  # E*A of one wire, N (as shipped, an estimate; unused by the rigid wires, read only if a command
  # runs this rig with --wire-model elastic).
  axial_stiffness_N: 4.0e4
  # Wire length from pulley to drum that adds to the free length, m (as shipped, an estimate; unused
  # by the rigid wires).
  pulley_to_drum_length_m: 0.05
  # Axial damping of one wire, N s/m (as shipped, an estimate; unused by the rigid wires).
  damping_N_s_per_m: 20.0
  # Lowest tension a controller may command, N (as shipped, an estimate; (J^T)^+ does not read it,
  # the pre-flight check does).
  tension_min_N: 5.0
  # Highest tension a controller may command, N (as shipped, an estimate).
  tension_max_N: 60.0
  # Shortest wire length A_i B_i the drum can reel in to, m (as shipped, an estimate).
  length_min_m: 0.15
  # Longest wire length A_i B_i the drum can pay out, m (as shipped, an estimate).
  length_max_m: 1.50

body:
  # The aircraft model as capsules for the wire-body clearance check, in P: segment
  # [x0, y0, z0, x1, y1, z1] and radius, m (as shipped, an estimate from Table 1 and Section 5).
  capsules_P:
    - [-0.225,  0.000, 0.0,  0.225, 0.000, 0.0, 0.010]
    - [ 0.000, -0.080, 0.0,  0.000, 0.080, 0.0, 0.005]
    - [-0.208, -0.078, 0.0, -0.208, 0.078, 0.0, 0.002]

control:
  # Control period, s (as shipped: 1 kHz; the paper's Simulink model gives none, and the gain set
  # is designed for this period).
  period_s: 0.001
  # Plant integration sub-steps per control period (as shipped: 0.1 ms steps).
  plant_substeps: 10
  # HIL: largest RMS residual of the encoder wire lengths about their pose, m (as shipped; HIL only).
  pose_residual_max_m: 0.001

preflight:
  # Time between the instants the pre-flight check samples along a trajectory, s (as shipped).
  sample_period_s: 0.01
  # Aerodynamic load on the model, [f; m about P] in W, N and N m (the paper's assumption:
  # Section 5 simulates without wind, w_e = 0).
  aero_wrench_W: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  # Smallest distance allowed between two wires, or a wire and the body, m (as shipped, an estimate).
  clearance_m: 0.005
  # Length of each wire next to its attachment point left out of the clearance check, m (as shipped).
  attachment_exclusion_m: 0.02
  # Largest condition number of J allowed along a trajectory (as shipped, an estimate).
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
  # What measures the pose: the true pose and rate (the paper's assumption: ideal sensing).
  mode: ideal
  # Position noise of the pose measurement, m (the paper's assumption: the law is fed the exact X).
  position_noise_m: 0.0
  # Attitude noise of the pose measurement, rad (the paper's assumption: exact X).
  attitude_noise_rad: 0.0
  # Latency of the pose measurement, control periods (the paper's assumption: none).
  latency_periods: 0
  # Seed of the measurement noise (unused without noise).
  seed: 0

# The CAN bus of HIL runs, the shipped rig's (HIL only; this variant is meant for simulation).
bus: imac_fd
