"""Rig description: schema of ``rigs/*.yaml`` and the validated ``Rig``.

The YAML schema is a tree of dataclasses loaded with Drake's
``yaml_load_typed`` (one field, one comment, as in Drake's
``examples/hardware_sim``).  :func:`load_rig` validates every value and
returns a :class:`Rig` whose arrays are ready for the numeric kernels.
"""


import dataclasses
import typing
from pathlib import Path

import numpy as np

from wdpr_hil import defaults
from wdpr_hil.config.aero import AeroModel, load_aero_model
from wdpr_hil.config.bus import Bus, bus_from_can_section, load_bus
from wdpr_hil.config.loading import (ConfigError, file_sha256, load_typed,
                                     require_positive, require_shape)
from wdpr_hil.model.kinematics import POSE_AXES, jacobian_from_geometry, wire_geometry

NUM_WIRES = 8
# The plant's wire models: unilateral elastic wires, or the paper's rigid wires that push too.
WIRE_MODELS = ("elastic", "bilateral_rigid")


@dataclasses.dataclass
class GeometryConfig:
    # Attachment points A_i in the platform frame P, m (Table 1, "P_i"), 8 x 3.
    p_PA: list[list[float]] = dataclasses.field(default_factory=list)
    # Pulley hinge points B_i in the world frame W, m (Table 1), 8 x 3.
    p_WB: list[list[float]] = dataclasses.field(default_factory=list)
    # Home pose (x, y, z, roll, pitch, yaw), m and rad.
    home_pose: list[float] = dataclasses.field(default_factory=list)
    # Smallest singular value of J at the home pose below which the rig is refused.
    min_jacobian_singular_value: float = 0.0


@dataclasses.dataclass
class PlatformConfig:
    # Mass of the end effector (aircraft model), kg.
    mass_kg: float = 0.0
    # Principal moments of inertia about P in frame P (Ixx, Iyy, Izz), kg m^2.
    inertia_diag_kg_m2: list[float] = dataclasses.field(default_factory=list)
    # Gravity acceleration in W, m/s^2 (W's z axis points down in the paper).
    gravity_W_m_s2: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class DriveConfig:
    # Rotor plus drum inertia per drive, M0, kg m^2.
    rotor_inertia_kg_m2: float = 0.0
    # Viscous friction per drive, C0, N m s/rad.
    viscous_friction_N_m_s_per_rad: float = 0.0
    # Transmission ratio mu: wire length per motor angle, m/rad.
    transmission_m_per_rad: float = 0.0
    # Coulomb friction torque per drive, N m.
    coulomb_friction_N_m: float = 0.0
    # Rated (continuous) torque, N m.
    rated_torque_N_m: float = 0.0
    # Peak torque at which the drive saturates, N m.
    peak_torque_N_m: float = 0.0
    # Time constant of the first-order torque loop, s.
    torque_loop_time_constant_s: float = 0.0
    # Encoder resolution, counts per motor revolution.
    encoder_counts_per_rev: int = 0
    # Maximum motor speed, rad/s.
    max_speed_rad_s: float = 0.0


@dataclasses.dataclass
class WireConfig:
    # Wire model of the simulated plant when a command names none: "elastic" (unilateral,
    # elastic) or "bilateral_rigid" (the paper's rigid wires, which can push).
    model: str = "elastic"
    # Axial stiffness E*A of one wire, N (wire stiffness k_i = EA / free length).
    axial_stiffness_N: float = 0.0
    # Wire length from the pulley to the drum, added to the free length, m.
    pulley_to_drum_length_m: float = 0.0
    # Axial damping of one wire, N s/m.
    damping_N_s_per_m: float = 0.0
    # Lowest tension a controller may command, N.
    tension_min_N: float = 0.0
    # Highest tension a controller may command, N.
    tension_max_N: float = 0.0
    # Shortest wire length A_i B_i the drum can reel in to, m.
    length_min_m: float = 0.0
    # Longest wire length A_i B_i the drum can pay out, m.
    length_max_m: float = 0.0


    # Rig files written before this field load with elastic wires (the shipped model).
    OPTIONAL_FIELDS: typing.ClassVar = ("model",)

@dataclasses.dataclass
class BodyConfig:
    # Capsules making up the end effector for clearance checks, in P: rows of
    # [x0, y0, z0, x1, y1, z1, radius], m.
    capsules_P: list[list[float]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class PreflightConfig:
    # Time between the instants the pre-flight check samples, s.
    sample_period_s: float = 0.0
    # Aerodynamic wrench on the platform, [f; m about P] in W, N and N m.
    aero_wrench_W: list[float] = dataclasses.field(default_factory=list)
    # Smallest distance allowed between two wires or a wire and the body, m.
    clearance_m: float = 0.0
    # Length of each wire next to its attachment point left out of the clearance check, m.
    attachment_exclusion_m: float = 0.0
    # Largest condition number of J allowed along a trajectory.
    max_jacobian_condition_number: float = 0.0


@dataclasses.dataclass
class ControlConfig:
    # Control period (sample time of controller and observer), s.
    period_s: float = 0.0
    # Integration sub-steps of the plant per control period.
    plant_substeps: int = 0
    # HIL: largest RMS residual of the 8 encoder wire lengths about the pose solved from
    # them before the run stops (a slipping drum, a broken wire or encoder), m.
    pose_residual_max_m: float = 0.0


# What the controller's pose measurement is (SensorConfig.mode): the true pose and rate,
# a vision system's, or the drive encoders' forward kinematics (what the HIL bridge does).
SENSOR_MODES = ("ideal", "vision", "encoders")


@dataclasses.dataclass
class SensorConfig:
    # What measures the pose in a simulation: "ideal" (the true pose and rate), "vision"
    # (noisy pose, rate as its difference, through the tracking filter) or "encoders"
    # (forward kinematics of the 8 encoder counts, as the HIL bridge measures).
    mode: str = "encoders"
    # Standard deviation of position noise of the vision measurement, m (vision mode).
    position_noise_m: float = 0.0
    # Standard deviation of attitude noise of the vision measurement, rad (vision mode).
    attitude_noise_rad: float = 0.0
    # Latency of the pose measurement, whole control periods (every mode).
    latency_periods: int = 0
    # Age of the drives' feedback in a simulation, whole control periods: the encoder counts
    # and speeds reach the controller (its joint-speed feedback and, in encoders mode, the
    # pose solved from them) this many periods late, as in a paced HIL run whose feedback
    # missed its period (0: fresh, as lock-step gives it).
    feedback_age_periods: int = 0
    # Seed of the noise generator (vision mode).
    seed: int = 0
    # Bandwidth of the vision tracking filter (both poles of each axis's alpha-beta filter
    # at exp(-bandwidth * period)), rad/s (vision mode).
    vision_filter_bandwidth_rad_s: float = 0.0

    # Rig files written before these fields load with encoders (what the rig measures)
    # and no vision filter (it is only read, and required, in vision mode).
    OPTIONAL_FIELDS: typing.ClassVar = ("mode", "vision_filter_bandwidth_rad_s",
                                        "feedback_age_periods")


@dataclasses.dataclass
class CanConfig:
    # The schema of a rig file's ``can:`` section before bus files (``bus:``) replaced it;
    # still read, as the IMAC-style bus it describes (wdpr_hil.config.bus.bus_from_can_section).
    # CAN database (DBC) of the IMAC-style drive protocol, relative to the rig file.
    dbc: str = ""
    # Protocol variant: "fd" (CAN FD frames, fits 1 kHz) or "classic" (8-byte frames).
    variant: str = ""
    # Nominal (arbitration-phase) bit rate, bit/s.
    bitrate: int = 0
    # Data-phase bit rate of CAN FD with bit-rate switching, bit/s (ignored for classic).
    data_bitrate: int = 0
    # Highest bus load the harness accepts, fraction of the bus capacity (0-1).
    max_bus_load: float = 0.0
    # Period of the heartbeat frames sent each way, s.
    heartbeat_period_s: float = 0.0
    # Control periods without a valid command after which the rig turns torque off.
    command_timeout_periods: int = 0
    # Control periods without fresh feedback after which the harness stops the run.
    feedback_timeout_periods: int = 0
    # Consecutive checksum or counter errors after which the rig turns torque off.
    max_consecutive_frame_errors: int = 0
    # Wall time a lock-step peer waits for the other's frame before counting it lost, s.
    lockstep_timeout_s: float = 0.0
    # Lock-step only: wall time without a valid command before the rig turns torque off, s.
    lockstep_command_timeout_s: float = 0.0


@dataclasses.dataclass
class MotionLimitsConfig:
    # Largest rate a test program may command per pose axis (x, y, z m/s; roll, pitch,
    # yaw rad/s).
    rate_max: list[float] = dataclasses.field(default_factory=list)
    # Largest acceleration per pose axis (m/s^2 x 3, rad/s^2 x 3).
    acceleration_max: list[float] = dataclasses.field(default_factory=list)
    # Largest jerk per pose axis (m/s^3 x 3, rad/s^3 x 3).
    jerk_max: list[float] = dataclasses.field(default_factory=list)
    # Lowest pose a program may command (x, y, z m; roll, pitch, yaw rad).
    pose_min: list[float] = dataclasses.field(default_factory=list)
    # Highest pose a program may command (x, y, z m; roll, pitch, yaw rad).
    pose_max: list[float] = dataclasses.field(default_factory=list)
    # Time over which the tunnel brings the wind off when a program ends with it on and
    # names no wind_off_ramp_s of its own, s.
    wind_off_ramp_s: float = 0.0


@dataclasses.dataclass(frozen=True)
class MotionLimits:
    """The validated ``motion_limits`` section: arrays (6,) in the units of
    :class:`MotionLimitsConfig`, and the wind-off ramp time (s)."""

    rate_max: np.ndarray
    acceleration_max: np.ndarray
    jerk_max: np.ndarray
    pose_min: np.ndarray
    pose_max: np.ndarray
    wind_off_ramp_s: float


@dataclasses.dataclass
class TunnelConfig:
    # Direction the air moves, unit vector in W (the shipped rig: the model's nose, P's +x at
    # home, points upstream, so the air moves along -x_W).
    flow_direction_W: list[float] = dataclasses.field(default_factory=list)
    # Density of the tunnel's air, kg/m^3.
    air_density_kg_m3: float = 0.0
    # Aerodynamic model of the aircraft model: a bundled aero model (rigs/aero/NAME.yaml) or
    # a file relative to this rig file (wdpr_hil.config.aero).
    aero_model: str = ""
    # Turbulence intensity: RMS of the longitudinal velocity fluctuation over the mean
    # speed, 1 (0: none; wdpr_hil.model.turbulence).
    turbulence_intensity: float = 0.0
    # Bandwidth (corner frequency) of the first-order Gauss-Markov fluctuation, Hz.
    turbulence_bandwidth_Hz: float = 0.0
    # Seed of the fluctuation (a run or a campaign may give its own), >= 0.
    turbulence_seed: int = 0
    # Smallest margin of every wire tension above the minimum tension that the wind
    # envelope and the wind-on pre-flight check keep, N.
    tension_margin_N: float = 0.0


@dataclasses.dataclass
class RigConfig:
    # Name of the rig.
    name: str = ""
    # Where the wires attach, on the platform and on the frame.
    geometry: GeometryConfig = dataclasses.field(default_factory=GeometryConfig)
    # End effector mass properties and gravity.
    platform: PlatformConfig = dataclasses.field(default_factory=PlatformConfig)
    # The 8 drives (all equal).
    drives: DriveConfig = dataclasses.field(default_factory=DriveConfig)
    # The 8 wires (all equal).
    wires: WireConfig = dataclasses.field(default_factory=WireConfig)
    # Shape of the end effector (clearance checks).
    body: BodyConfig = dataclasses.field(default_factory=BodyConfig)
    # Limits and loads of the pre-flight trajectory check.
    preflight: PreflightConfig = dataclasses.field(default_factory=PreflightConfig)
    # Sampling of the loop.
    control: ControlConfig = dataclasses.field(default_factory=ControlConfig)
    # Pose measurement (ideal, vision system or encoders).
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)
    # The default CAN bus of HIL runs: a bundled bus name (rigs/can/NAME.yaml) or a bus file
    # relative to this file (wdpr_hil.config.bus; --bus picks another).
    bus: str = ""
    # Rig files written before bus files: the CAN link to the IMAC-style controller.
    can: CanConfig = dataclasses.field(default_factory=CanConfig)
    # What a wind-tunnel test program may command: per-axis rate, acceleration and jerk
    # limits and the pose range (wdpr_hil.config.program_compiler).
    motion_limits: MotionLimitsConfig = dataclasses.field(default_factory=MotionLimitsConfig)
    # The wind tunnel: flow direction, air density, the model's aerodynamics.
    tunnel: TunnelConfig = dataclasses.field(default_factory=TunnelConfig)

    # A rig file names its bus, or (the schema before bus files) carries a can: section,
    # which loads as the IMAC-style bus it describes; with neither it has the default bus
    # (wdpr_hil.defaults.DEFAULT_BUS, what every rig file of that schema described).
    # A rig file without motion_limits (written before test programs) loads; its Rig has
    # motion_limits None and compiling a test program for it is refused.  A rig file
    # without a tunnel section (written before it) runs with the wind off only.
    OPTIONAL_FIELDS: typing.ClassVar = ("bus", "can", "motion_limits", "tunnel")


@dataclasses.dataclass(frozen=True)
class Tunnel:
    """A validated ``tunnel:`` section of a rig file.

    Attributes
    ----------
    flow_direction_W : numpy.ndarray
        (3,) unit vector of the direction the air moves, in W.
    air_density_kg_m3 : float
        rho, kg/m^3.
    aero_model : wdpr_hil.config.aero.AeroModel
        The aircraft model's aerodynamics (the file the section names).
    turbulence_intensity : float
        RMS longitudinal velocity fluctuation over the mean speed, 1.
    turbulence_bandwidth_Hz : float
        Corner frequency of the fluctuation, Hz.
    turbulence_seed : int
        Seed of the fluctuation.
    tension_margin_N : float
        Smallest wire tension margin above the minimum that a wind-on check keeps, N.
    """

    flow_direction_W: np.ndarray
    air_density_kg_m3: float
    aero_model: AeroModel
    turbulence_intensity: float
    turbulence_bandwidth_Hz: float
    turbulence_seed: int
    tension_margin_N: float


@dataclasses.dataclass(frozen=True)
class Rig:
    """A validated rig.  Arrays in SI units; see :class:`RigConfig` fields."""

    path: str
    name: str
    sha256: str
    p_PA: np.ndarray            # (8, 3) m, in P
    p_WB: np.ndarray            # (8, 3) m, in W
    home_pose: np.ndarray       # (6,) m, rad
    mass_kg: float
    inertia_P_kg_m2: np.ndarray  # (3, 3) about P, in P
    gravity_W: np.ndarray       # (3,) m/s^2
    M0: float                   # kg m^2
    C0: float                   # N m s/rad
    mu: float                   # m/rad
    coulomb_N_m: float
    rated_torque_N_m: float
    peak_torque_N_m: float
    torque_tau_s: float
    encoder_counts_per_rev: int
    max_speed_rad_s: float
    wire_model: str             # the plant's default wire model, one of WIRE_MODELS
    wire_EA_N: float
    wire_extra_length_m: float
    wire_damping_N_s_m: float
    tension_min_N: float
    tension_max_N: float
    wire_length_min_m: float
    wire_length_max_m: float
    body_capsules_P: np.ndarray  # (k, 7): segment ends in P and radius, m
    aero_wrench_W: np.ndarray   # (6,) N, N m, about P in W
    period_s: float
    plant_substeps: int
    pose_residual_max_m: float
    preflight: PreflightConfig
    sensor: SensorConfig
    bus: Bus                    # the CAN bus of HIL runs (the file's, or --bus: with_bus)
    config: RigConfig
    motion_limits: typing.Optional[MotionLimits] = None   # None: no motion_limits section
    tunnel: Tunnel = None       # None: a rig file without a tunnel section (wind off only)

    @property
    def can(self):
        """The IMAC-style bus (variant, bit rates, heartbeat, timeouts, load ceiling): what
        the IMAC-style code paths read; ValueError for a bus of another profile."""
        if self.bus.profile != "imac":
            raise ValueError(f"{self.bus.path}: the {self.bus.profile} bus {self.bus.name!r} "
                             "is not an IMAC-style bus (profile imac)")
        return self.bus

    @property
    def dbc_path(self):
        """Absolute path of the IMAC-style bus's CAN database (ValueError for another
        profile)."""
        return self.can.dbc_path

    @property
    def weight_wrench(self):
        """Gravity wrench w_g = [m g_W; 0] (N, N m) on the platform about P."""
        return np.concatenate([self.mass_kg * self.gravity_W, np.zeros(3)])


def with_period(rig, period_s):
    """``rig`` with its control period replaced (None: unchanged).

    The rig's hash still names the file; runs record the override.
    """
    if period_s is None:
        return rig
    if not period_s > 0:
        raise ValueError(f"control period must be > 0 s, got {period_s}")
    return dataclasses.replace(rig, period_s=float(period_s))


def with_feedback_age(rig, periods):
    """``rig`` with its simulated drive-feedback age ``sensor.feedback_age_periods``
    replaced, whole control periods (None: unchanged)."""
    if periods is None:
        return rig
    if int(periods) != periods or periods < 0:
        raise ValueError(f"feedback age must be a whole number of periods >= 0, got {periods}")
    return dataclasses.replace(rig, sensor=dataclasses.replace(
        rig.sensor, feedback_age_periods=int(periods)))


def with_bus(rig, bus):
    """``rig`` with its bus replaced (None: unchanged).

    Parameters
    ----------
    rig : Rig
    bus : wdpr_hil.config.bus.Bus, str, os.PathLike or None
        A loaded bus, or a bus file (``load_bus``).  The rig's hash still names the rig
        file; runs record the bus file and its hash.
    """
    if bus is None:
        return rig
    if not isinstance(bus, Bus):
        bus = load_bus(bus)
    return dataclasses.replace(rig, bus=bus)


def load_rig(path) -> Rig:
    """Load and validate a rig file.

    Raises
    ------
    ConfigError
        Naming the file and the field for a missing or unknown field, a wrong
        shape, NaN, a non-positive physical quantity, inconsistent limits, or a
        geometry whose Jacobian is rank-deficient at the home pose.
    """
    path = Path(path)
    cfg = load_typed(path, RigConfig)
    g, pf, d, w, c = cfg.geometry, cfg.platform, cfg.drives, cfg.wires, cfg.control
    p_PA = require_shape(path, "geometry.p_PA", g.p_PA, (NUM_WIRES, 3))
    p_WB = require_shape(path, "geometry.p_WB", g.p_WB, (NUM_WIRES, 3))
    home = require_shape(path, "geometry.home_pose", g.home_pose, (6,))
    inertia = require_shape(path, "platform.inertia_diag_kg_m2", pf.inertia_diag_kg_m2, (3,))
    if np.any(inertia <= 0):
        raise ConfigError(path, "platform.inertia_diag_kg_m2", "moments must be > 0")
    Ix, Iy, Iz = inertia
    if Ix + Iy < Iz or Iy + Iz < Ix or Iz + Ix < Iy:
        raise ConfigError(path, "platform.inertia_diag_kg_m2",
                          "violates the triangle inequality of principal moments")
    gravity = require_shape(path, "platform.gravity_W_m_s2", pf.gravity_W_m_s2, (3,))
    pos = {}
    for field, value in [
            ("platform.mass_kg", pf.mass_kg),
            ("drives.rotor_inertia_kg_m2", d.rotor_inertia_kg_m2),
            ("drives.transmission_m_per_rad", d.transmission_m_per_rad),
            ("drives.rated_torque_N_m", d.rated_torque_N_m),
            ("drives.peak_torque_N_m", d.peak_torque_N_m),
            ("drives.torque_loop_time_constant_s", d.torque_loop_time_constant_s),
            ("drives.encoder_counts_per_rev", d.encoder_counts_per_rev),
            ("drives.max_speed_rad_s", d.max_speed_rad_s),
            ("wires.axial_stiffness_N", w.axial_stiffness_N),
            ("wires.tension_max_N", w.tension_max_N),
            ("wires.length_min_m", w.length_min_m),
            ("wires.length_max_m", w.length_max_m),
            ("preflight.sample_period_s", cfg.preflight.sample_period_s),
            ("preflight.max_jacobian_condition_number",
             cfg.preflight.max_jacobian_condition_number),
            ("control.period_s", c.period_s),
            ("control.plant_substeps", c.plant_substeps),
            ("control.pose_residual_max_m", c.pose_residual_max_m),
            ("geometry.min_jacobian_singular_value", g.min_jacobian_singular_value)]:
        pos[field] = require_positive(path, field, value)
    for field, value in [
            ("drives.viscous_friction_N_m_s_per_rad", d.viscous_friction_N_m_s_per_rad),
            ("drives.coulomb_friction_N_m", d.coulomb_friction_N_m),
            ("wires.pulley_to_drum_length_m", w.pulley_to_drum_length_m),
            ("wires.damping_N_s_per_m", w.damping_N_s_per_m),
            ("wires.tension_min_N", w.tension_min_N),
            ("preflight.clearance_m", cfg.preflight.clearance_m),
            ("preflight.attachment_exclusion_m", cfg.preflight.attachment_exclusion_m),
            ("sensor.position_noise_m", cfg.sensor.position_noise_m),
            ("sensor.attitude_noise_rad", cfg.sensor.attitude_noise_rad),
            ("sensor.latency_periods", cfg.sensor.latency_periods),
            ("sensor.feedback_age_periods", cfg.sensor.feedback_age_periods)]:
        pos[field] = require_positive(path, field, value, allow_zero=True)
    _validated_sensor(path, cfg.sensor, c.period_s)
    if w.model not in WIRE_MODELS:
        raise ConfigError(path, "wires.model", f"must be one of {WIRE_MODELS}, got {w.model!r}")
    if w.tension_min_N >= w.tension_max_N:
        raise ConfigError(path, "wires.tension_min_N", "must be below wires.tension_max_N")
    if w.length_min_m >= w.length_max_m:
        raise ConfigError(path, "wires.length_min_m", "must be below wires.length_max_m")
    capsules = np.asarray(cfg.body.capsules_P, dtype=float) if cfg.body.capsules_P else None
    if capsules is None or capsules.ndim != 2:
        raise ConfigError(path, "body.capsules_P", "expected rows of 7 numbers, at least one")
    capsules = require_shape(path, "body.capsules_P", capsules, (capsules.shape[0], 7))
    if np.any(capsules[:, 6] <= 0):
        raise ConfigError(path, "body.capsules_P", "every capsule radius (7th number) must be > 0")
    aero = require_shape(path, "preflight.aero_wrench_W", cfg.preflight.aero_wrench_W, (6,))
    if d.peak_torque_N_m < d.rated_torque_N_m:
        raise ConfigError(path, "drives.peak_torque_N_m", "must be >= drives.rated_torque_N_m")
    L_home, u_home, r_home = wire_geometry(p_PA, p_WB, home)
    if np.any(L_home < 1e-6):
        raise ConfigError(path, "geometry.p_WB",
                          f"wire(s) {list(np.flatnonzero(L_home < 1e-6) + 1)} have zero length "
                          "at the home pose (attachment point on its pulley)")
    J = jacobian_from_geometry(u_home, r_home)
    sv = np.linalg.svd(J, compute_uv=False)
    if sv[-1] < g.min_jacobian_singular_value:
        raise ConfigError(
            path, "geometry.p_PA",
            f"geometry is (near) singular: J at the home pose has rank "
            f"{int(np.sum(sv > 1e-9 * sv[0]))} and smallest singular value {sv[-1]:.3g} "
            f"< geometry.min_jacobian_singular_value = {g.min_jacobian_singular_value}")
    I_P = np.diag(inertia)
    sha256 = file_sha256(path)
    bus = _bus_of_rig_file(path, cfg, sha256)
    tunnel = _tunnel_of_rig_file(path, cfg.tunnel) if cfg.tunnel != TunnelConfig() else None
    return Rig(path=str(path), name=cfg.name, sha256=sha256,
               p_PA=p_PA, p_WB=p_WB, home_pose=home, mass_kg=pos["platform.mass_kg"],
               inertia_P_kg_m2=I_P, gravity_W=gravity,
               M0=pos["drives.rotor_inertia_kg_m2"],
               C0=pos["drives.viscous_friction_N_m_s_per_rad"],
               mu=pos["drives.transmission_m_per_rad"],
               coulomb_N_m=pos["drives.coulomb_friction_N_m"],
               rated_torque_N_m=pos["drives.rated_torque_N_m"],
               peak_torque_N_m=pos["drives.peak_torque_N_m"],
               torque_tau_s=pos["drives.torque_loop_time_constant_s"],
               encoder_counts_per_rev=int(d.encoder_counts_per_rev),
               max_speed_rad_s=pos["drives.max_speed_rad_s"],
               wire_model=w.model, wire_EA_N=pos["wires.axial_stiffness_N"],
               wire_extra_length_m=pos["wires.pulley_to_drum_length_m"],
               wire_damping_N_s_m=pos["wires.damping_N_s_per_m"],
               tension_min_N=pos["wires.tension_min_N"],
               tension_max_N=pos["wires.tension_max_N"],
               wire_length_min_m=pos["wires.length_min_m"],
               wire_length_max_m=pos["wires.length_max_m"],
               body_capsules_P=capsules, aero_wrench_W=aero,
               period_s=pos["control.period_s"], plant_substeps=int(c.plant_substeps),
               pose_residual_max_m=pos["control.pose_residual_max_m"],
               preflight=cfg.preflight, sensor=cfg.sensor, bus=bus, config=cfg,
               motion_limits=_validated_motion_limits(path, cfg.motion_limits, home),
               tunnel=tunnel)


def _validated_motion_limits(path, section, home_pose):
    """The ``motion_limits`` section as :class:`MotionLimits`, or None when the file has
    none; limits must be > 0, pose_min below pose_max on every axis and the home pose
    inside the range."""
    if section == MotionLimitsConfig():
        return None   # a given section has every field (load_typed), its lists not empty
    arrays = {}
    for field in ("rate_max", "acceleration_max", "jerk_max", "pose_min", "pose_max"):
        arrays[field] = require_shape(path, f"motion_limits.{field}", getattr(section, field),
                                      (6,))
    for field in ("rate_max", "acceleration_max", "jerk_max"):
        if np.any(arrays[field] <= 0):
            raise ConfigError(path, f"motion_limits.{field}", "every limit must be > 0")
    low, high = arrays["pose_min"], arrays["pose_max"]
    if np.any(low >= high):
        axes = [a for a, bad in zip(POSE_AXES, low >= high) if bad]
        raise ConfigError(path, "motion_limits.pose_min",
                          f"must be below motion_limits.pose_max on every axis ({', '.join(axes)})")
    outside = (home_pose < low) | (home_pose > high)
    if np.any(outside):
        axes = [a for a, bad in zip(POSE_AXES, outside) if bad]
        raise ConfigError(path, "motion_limits.pose_min",
                          f"the range must hold geometry.home_pose (outside: {', '.join(axes)})")
    ramp = require_positive(path, "motion_limits.wind_off_ramp_s", section.wind_off_ramp_s)
    return MotionLimits(**arrays, wind_off_ramp_s=ramp)


def _validated_sensor(path, sensor, period_s):
    """Check the ``sensor`` section's mode and the vision filter's bandwidth."""
    if sensor.mode not in SENSOR_MODES:
        raise ConfigError(path, "sensor.mode",
                          f"must be one of {SENSOR_MODES}, got {sensor.mode!r}")
    if sensor.mode != "vision" and sensor.vision_filter_bandwidth_rad_s == 0:
        return  # no filter: only vision mode has one
    bandwidth = require_positive(path, "sensor.vision_filter_bandwidth_rad_s",
                                 sensor.vision_filter_bandwidth_rad_s)
    # both filter poles at exp(-bandwidth h): above the sampling's Nyquist rate the
    # filter is no longer a smoother of the period's samples
    if bandwidth * period_s >= np.pi:
        raise ConfigError(path, "sensor.vision_filter_bandwidth_rad_s",
                          f"{bandwidth:g} rad/s is at or above the control period's Nyquist "
                          f"rate pi / period = {np.pi / period_s:g} rad/s")


def _bus_of_rig_file(path, cfg, sha256):
    """The bus a rig file names (``bus:``), or its legacy ``can:`` section as an IMAC-style
    bus, or (neither) the default bus."""
    has_can = cfg.can != CanConfig()  # a given section has every field, a variant among them
    if cfg.bus and has_can:
        raise ConfigError(path, "bus", "give either bus (a bus file) or the older can "
                                       "section, not both")
    if has_can:
        return bus_from_can_section(path, cfg.can, sha256)
    return load_bus(_file_named_by(path, "bus", cfg.bus or defaults.DEFAULT_BUS, "bus"))


def _file_named_by(path, field, name, kind):
    """The file that ``field`` of the rig file ``path`` names: a file relative to the rig
    file, or (a bare name) a bundled file of ``kind`` (:data:`wdpr_hil.defaults.BUNDLED_FOLDERS`);
    ConfigError naming the field when it is neither."""
    beside = Path(path).parent / name
    if beside.is_file():
        return beside
    stem = name[:-5] if name.endswith(".yaml") else name
    bundled = defaults.bundled_dir() / defaults.BUNDLED_FOLDERS[kind] / f"{stem}.yaml"
    if Path(name).name == name and bundled.is_file():   # a bare name: a bundled file
        return bundled
    raise ConfigError(path, field, f"{name!r} is neither a {kind} file relative to the rig "
                                   f"file ({beside}) nor a bundled {kind} (bundled: "
                                   f"{', '.join(defaults.bundled_names(kind))})")


def _tunnel_of_rig_file(path, section):
    """The validated ``tunnel:`` section, with the aero model file it names loaded."""
    flow = require_shape(path, "tunnel.flow_direction_W", section.flow_direction_W, (3,))
    if abs(np.linalg.norm(flow) - 1.0) > 1e-9:
        raise ConfigError(path, "tunnel.flow_direction_W",
                          f"must be a unit vector, has length {np.linalg.norm(flow):.12g}")
    rho = require_positive(path, "tunnel.air_density_kg_m3", section.air_density_kg_m3)
    if not section.aero_model:
        raise ConfigError(path, "tunnel.aero_model", "names no aero model file")
    model = load_aero_model(_file_named_by(path, "tunnel.aero_model", section.aero_model,
                                           "aero"))
    intensity = require_positive(path, "tunnel.turbulence_intensity",
                                 section.turbulence_intensity, allow_zero=True)
    if intensity >= 1.0:
        raise ConfigError(path, "tunnel.turbulence_intensity",
                          f"is a fraction of the mean speed, must be < 1, got {intensity:g}")
    bandwidth = require_positive(path, "tunnel.turbulence_bandwidth_Hz",
                                 section.turbulence_bandwidth_Hz)
    if section.turbulence_seed < 0:
        raise ConfigError(path, "tunnel.turbulence_seed",
                          f"must be >= 0, got {section.turbulence_seed}")
    margin = require_positive(path, "tunnel.tension_margin_N", section.tension_margin_N,
                              allow_zero=True)
    return Tunnel(flow_direction_W=flow, air_density_kg_m3=rho, aero_model=model,
                  turbulence_intensity=intensity, turbulence_bandwidth_Hz=bandwidth,
                  turbulence_seed=int(section.turbulence_seed), tension_margin_N=margin)
