# What is not known about the wind-tunnel rig (rigs/wind_tunnel_8w.yaml), as distributions
# (Drake schema: !Uniform {min, max}, !Gaussian {mean, stddev}, !UniformDiscrete {values},
# !Deterministic {value}, or a plain number). Scale factors multiply the rig file's value.
name: wind_tunnel_8w_uncertainty
# What measures the drawn plant's pose: encoders (the rig's 8 encoders through the HIL bridge's
# forward kinematics, what the rig measures), vision (the noise below, through the tracking
# filter) or ideal.
sensor_mode: encoders
# Seed of the draws; run k draws from (seed, k) alone (wdpr-hil campaign --seed overrides).
seed: 20261215
# Model mass, 1 (estimate: the 1.028 kg of Section 5 weighed, +-3 % for balsa moisture and paint).
mass_scale: !Uniform {min: 0.97, max: 1.03}
# Principal moments of inertia, 1 (estimate: the rig file's are estimates from the body's size; +-30 %).
inertia_scale: !Uniform {min: 0.7, max: 1.3}
# Wire axial stiffness E A, 1 (estimate: Dyneema's modulus spread and creep, +-30 %).
wire_stiffness_scale: !Uniform {min: 0.7, max: 1.3}
# Drive Coulomb friction, 1 (estimate: 0.005-0.02 N m, the 0.4-1.6 % of rated torque of servo datasheets).
coulomb_friction_scale: !Uniform {min: 0.5, max: 2.0}
# Drive viscous friction C0, 1 (estimate: +-50 % about Table 2's 0.005 N m s/rad).
viscous_friction_scale: !Uniform {min: 0.5, max: 1.5}
# Aerodynamic wrench [fx, fy, fz, mx, my, mz] in W, N and N m (estimate: a light breeze on the
# 0.45 m model: drag about 0.2 N along the flow (+x), lift +-0.3 N (z points down), a pitching
# moment of +-0.01 N m; the Section 6 test itself ran with the wind off).
aero_wrench_W:
  - !Gaussian {mean: 0.2, stddev: 0.05}
  - 0.0
  - !Gaussian {mean: 0.0, stddev: 0.3}
  - 0.0
  - !Gaussian {mean: 0.0, stddev: 0.01}
  - 0.0
# Position noise of the vision measurement, m (estimate: up to 10 um, a good motion-capture system;
# vision mode only: drawn in every mode, applied and recorded only in vision mode).
position_noise_m: !Uniform {min: 0.0, max: 1.0e-5}
# Attitude noise of the vision measurement, rad (estimate: up to 20 urad; vision mode only).
attitude_noise_rad: !Uniform {min: 0.0, max: 2.0e-5}
# Host jitter: the scale of each torque command's late arrival at the drives (half-normal, clipped
# to half a period), s (estimate: up to 20 us, an RT-Linux or IMAC interrupt).
period_jitter_s: !Uniform {min: 0.0, max: 2.0e-5}
# Factor on every coefficient and damping derivative of the aero model (rigs/aero/), runs of a
# program with the wind on only, 1 (estimate: +-20 %, the model's tables are handbook estimates
# with no balance data behind them, and its two lift-slope estimates differ by 21 %).
aero_coefficient_scale: !Uniform {min: 0.8, max: 1.2}
# Factor on the program's dynamic pressure q, runs of a program with the wind on only, 1
# (estimate: +-3 %, a low-speed tunnel's q set from its reference pressures, calibration and
# regulation together).
dynamic_pressure_scale: !Uniform {min: 0.97, max: 1.03}
