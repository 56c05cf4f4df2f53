"""Field names of the logged signal groups, with their units: one list per kind of
signal, shared by the writers (:mod:`wdpr_hil.runs.outputs`) and the readers
(:mod:`wdpr_hil.report`)."""

POSE_FIELDS = ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]
POSE_RATE_FIELDS = ["x_dot_m_s", "y_dot_m_s", "z_dot_m_s",
                    "roll_dot_rad_s", "pitch_dot_rad_s", "yaw_dot_rad_s"]
POSE_ACCEL_FIELDS = ["x_ddot_m_s2", "y_ddot_m_s2", "z_ddot_m_s2",
                     "roll_ddot_rad_s2", "pitch_ddot_rad_s2", "yaw_ddot_rad_s2"]
ERROR_FIELDS = ["x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg"]
TWIST_FIELDS = ["vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s"]
# The aerodynamic load applied (drake_systems.aero_loads.AeroLoads' output): the wrench
# [f; m about P] in W, the angles, the dynamic pressure and the six coefficients (roll,
# pitch, yaw moment coefficients named by axis: field names that differ only in case would
# collide in some tools), then the unit turbulence sample.
AERO_FIELDS = ["fx_N", "fy_N", "fz_N", "mx_N_m", "my_N_m", "mz_N_m", "alpha_rad", "beta_rad",
               "q_Pa", "C_L", "C_D", "C_Y", "C_roll", "C_pitch", "C_yaw", "turbulence"]
# Its topic (the simulation's aero_applied group, the rig emulator's log) and what it is.
AERO_TOPIC = "/aero/applied"
AERO_DESCRIPTION = ("aerodynamic load applied to the plant over the period: wrench [f; m about "
                    "P] in W, alpha and beta (rad), the dynamic pressure with turbulence (Pa), "
                    "C_L, C_D, C_Y (wind axes) and C_l, C_m, C_n (body axes about the moment "
                    "reference point, damping included), the unit turbulence sample n "
                    "(q = q_mean (1 + I n)^2)")
# D of eq. (17) lives in the mu-scaled pose equation (A = mu M + ...): N m for the three
# position rows, N m^2 for the three angle rows.
D_FIELDS = [f"D{i + 1}_N_m" for i in range(3)] + [f"D{i + 1}_N_m2" for i in range(3, 6)]


def per_wire(unit):
    """Field names of a per-wire signal: ``wire1_<unit>`` .. ``wire8_<unit>``."""
    return [f"wire{i + 1}_{unit}" for i in range(8)]


def per_motor(unit):
    """Field names of a per-drive signal: ``motor1_<unit>`` .. ``motor8_<unit>``."""
    return [f"motor{i + 1}_{unit}" for i in range(8)]
