# The paper's 6-DOF, 8-wire-driven parallel robot in the low-speed wind tunnel.
# Units are SI throughout (m, kg, s, rad, N, N m). Sources: "paper" means the
# paper's Table 1 / Table 2 / Section 6; "estimate" says why the value was chosen.
name: wind_tunnel_8w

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
    - [ 0.200,  0.415, -1.280]
    - [ 0.200, -0.415, -1.280]
    - [-0.300, -0.308, -1.250]
    - [-0.300,  0.308, -1.250]
    - [-0.315,  0.315, -0.070]
    - [ 0.160,  0.415, -0.070]
    - [ 0.160, -0.415, -0.070]
    - [-0.315, -0.315, -0.070]
  # Home pose (x, y, z m; roll, pitch, yaw rad) (paper Section 5/6: z = -0.582 m).
  home_pose: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
  # Refuse geometries whose J has a singular value below this at home, 1 (estimate: the paper's geometry has 0.12).
  min_jacobian_singular_value: 0.005

platform:
  # Mass of the aircraft model, kg (paper Section 5).
  mass_kg: 1.028
  # Principal moments of inertia about P, kg m^2 (estimate: 0.45 m long, 0.16 m wide body of 1.028 kg,
  # Iyy ~ Izz ~ m L^2 / 12 = 0.017, Ixx ~ m w^2 / 12 plus wing roots; the paper gives no A_G).
  inertia_diag_kg_m2: [0.003, 0.018, 0.020]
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
  coulomb_friction_N_m: 0.01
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
  # Wire model of the simulated plant unless a command names one (elastic: unilateral elastic
  # wires that go slack; bilateral_rigid: the paper's rigid wires that can push, see
  # paper_assumptions.yaml).
  model: elastic
  # E*A of one wire, N (estimate: 0.8 mm Dyneema, E ~ 80 GPa, A = 0.5 mm^2 -> 4e4 N;
  # gives k = EA / L of about 5e4 N/m at the 0.81 m mean free length at home).
  axial_stiffness_N: 4.0e4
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
  # What a wind-tunnel test program (rigs/programs/) may command; moves and sweeps are planned
  # within these limits, and a program that needs more is refused. The drives are not what
  # limits: a wire reaches the drives' 314 rad/s x mu = 2.47 m/s only at 2.9 m/s of heave or
  # 14.8 rad/s of pitch (J at home). The limits are estimates of what the controller
  # tracks: measured with designed_sampled on alpha_sweep_pitch_pause (simulate, q = 150 Pa),
  # pitch error 0.021 deg and 0.060 rad/s of motor #1 velocity error (bound 0.1). The start
  # of each 2-deg move from a hold is the hard part: without the gain set's breakaway offset
  # a drive that crept through the hold broke away 20-50 ms late while the jerk-limited plan
  # was already past 0.1 rad/s (0.20 rad/s; jerk_max 5 rad/s^3 on the attitude axes only
  # brought that to 0.16).
  # Largest rate per axis, m/s x 3 and rad/s x 3 (estimate: the pitch test's own peak
  # pi/6 rad/s = 0.52 rad/s with a margin of about 2 on the angles, 7 % of the drives' pitch
  # limit; translations twice yaw_heave's heave peak, 0.052 m/s).
  rate_max: [0.1, 0.1, 0.1, 1.0, 1.0, 1.0]
  # Largest acceleration per axis, m/s^2 x 3 and rad/s^2 x 3 (estimate: forced oscillation of
  # +-3 deg at 1 Hz needs 2.07 rad/s^2, four times the pitch test's 0.52 rad/s^2; 3 rad/s^2
  # covers it with a margin of 1.45, an inertial moment of I_yy x 3 = 0.054 N m; translations
  # 0.5 m/s^2, an inertial force of 5 % of the model's weight).
  acceleration_max: [0.5, 0.5, 0.5, 3.0, 3.0, 3.0]
  # Largest jerk per axis, m/s^3 x 3 and rad/s^3 x 3 (estimate: the forced oscillation's
  # A omega^3 = 13 rad/s^3 with a margin of 1.5, so a 2-deg step takes 0.38 s; translations
  # reach their 0.5 m/s^2 in 0.1 s).
  jerk_max: [5.0, 5.0, 5.0, 20.0, 20.0, 20.0]
  # Lowest pose a program may command, m and rad (estimate: pitch -30 deg and yaw -20 deg, the
  # ranges of pitch_sine and yaw_heave, which pass the pre-flight check; heave 0.04 m about
  # home as yaw_heave; x, y and roll, which no checked trajectory moves, 0.02 m and 10 deg).
  pose_min: [-0.02, -0.02, -0.622, -0.17453292519943295, -0.5235987755982988, -0.3490658503988659]
  # Highest pose a program may command, m and rad (the same ranges on the other side).
  pose_max: [0.02, 0.02, -0.542, 0.17453292519943295, 0.5235987755982988, 0.3490658503988659]
  # Time the tunnel takes to bring the wind off when a program ends with the wind on and
  # gives no wind_off_ramp_s of its own, s (estimate: a low-speed tunnel's fan run down; to be
  # set from the tunnel's own figure).
  wind_off_ramp_s: 5.0

sensor:
  # What measures the pose, one of ideal / vision / encoders (encoders: the rig has no vision
  # system on its link; the HIL bridge solves the pose from the 8 encoder counts, and so does
  # the simulation; see docs/model.md, "Pose measurement").
  mode: encoders
  # Position noise of the vision measurement, m (vision mode only; 0: no noise).
  position_noise_m: 0.0
  # Attitude noise of the vision measurement, rad (vision mode only; 0: no noise).
  attitude_noise_rad: 0.0
  # Latency of the pose measurement, control periods (any mode; 0: the estimate of the counts
  # at the sample, as the HIL bridge gives it).
  latency_periods: 0
  # Age of the drives' feedback (encoder counts and speeds) in a simulation, control periods
  # (0: fresh, as lock-step gives it; 1: a paced HIL run whose feedback missed its period, the
  # case design-gains designs for; `pitch-test --feedback-age N` overrides it).
  feedback_age_periods: 0
  # Seed of the vision measurement noise.
  seed: 0
  # Bandwidth of the vision tracking filter, rad/s (vision mode; estimate: at 300 rad/s the
  # alpha-beta filter turns the campaign's largest vision noise, 10 um and 20 urad, into 0.81 mm/s
  # and 1.6 mrad/s of rate noise instead of the raw differences' 14 mm/s and 28 mrad/s, and lags
  # the pitch test's 0.52 rad/s^2 by 4e-6 rad and 3.2e-3 rad/s; 100 rad/s has a fifth of the noise but
  # its 0.010 rad/s of rate lag nearly trebles the pitch error (docs/model.md, "Pose measurement")).
  vision_filter_bandwidth_rad_s: 300.0

# The CAN bus of HIL runs: a bundled bus file (rigs/can/imac_fd.yaml: the IMAC-style
# controller's protocol in CAN FD on one channel) or a path relative to this file; --bus
# picks another (e.g. cia402_4x2: CiA 402 drives on 4 channels).
bus: imac_fd

# The wind tunnel (a rig file without this section runs with the wind off only).
tunnel:
  # Direction the air moves, unit vector in W: the model's nose (P's +x at home) points
  # upstream, so the air moves along -x_W (the harness's convention for this rig).
  flow_direction_W: [-1.0, 0.0, 0.0]
  # Air density, kg/m^3 (typical value: sea level at about 20 C; ISA's 15 C gives 1.225).
  air_density_kg_m3: 1.2
  # The aircraft model's aerodynamics: a bundled aero model (rigs/aero/) or a file relative to
  # this one (estimates from the geometry of body.capsules_P; every number's source is in it).
  aero_model: wind_tunnel_model
  # Turbulence intensity, RMS longitudinal fluctuation over the mean speed, 1 (estimate: 0.5 %,
  # the upper half of the 0.05-1 % that low-speed tunnels quote; no measurement of this tunnel).
  turbulence_intensity: 0.005
  # Bandwidth (corner frequency) of the fluctuation, Hz (estimate: V / (2 pi L_u) with
  # V = 20 m/s and an integral length scale L_u = 0.2 m, of the order of the test section's
  # screens and of the model: 15.9 Hz).
  turbulence_bandwidth_Hz: 16.0
  # Seed of the fluctuation (any integer below 2^53; a run or a campaign may give its own).
  turbulence_seed: 20261220
  # Smallest wire tension margin above wires.T_min that the wind envelope and the wind-on
  # pre-flight check keep, N (estimate: 1 N, a fifth of the 5 N minimum, for the tension
  # control's error and the load model's error).
  tension_margin_N: 1.0
