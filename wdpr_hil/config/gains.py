"""Gain sets of the observer and controller: schema of ``rigs/gains/*.yaml``."""

import dataclasses
import typing
from pathlib import Path

import numpy as np

from wdpr_hil.config.loading import ConfigError, load_typed, require_shape

SWITCHING_KINDS = ("sgn", "boundary_layer")
TORQUE_MAPS = ("pseudo_inverse", "tension_distribution")
DISCRETISATIONS = ("forward_euler", "backward_euler")
CONTROLLERS = ("backstepping_smc", "computed_torque")
# The drive-side additions of the backstepping law that the computed-torque baseline
# does not have (it is the textbook law): a computed_torque gain set must leave them 0.
DRIVE_SIDE_ADDITIONS = ("friction_compensation_N_m", "friction_adaptation_rate_per_s",
                        "identify_viscous_friction", "drive_damping_N_m_s_per_rad",
                        "joint_speed_gain_N_m_s_per_rad",
                        "breakaway_offset_time_constant_s")


@dataclasses.dataclass
class GainsConfig:
    # Name of the gain set.
    name: str = ""
    # Control law: "backstepping_smc" (eq. 40-48) or "computed_torque" (the CTC baseline).
    controller: str = "backstepping_smc"
    # Diagonal of the computed-torque law's position gain K_p, 1/s^2 (computed_torque).
    ctc_K_p: list[float] = dataclasses.field(default_factory=list)
    # Diagonal of the computed-torque law's velocity gain K_d, 1/s (computed_torque).
    ctc_K_d: list[float] = dataclasses.field(default_factory=list)
    # Gamma: diagonal of the sliding surface s = e_dot + Gamma e (eq. 40), 1/s.
    Gamma: list[float] = dataclasses.field(default_factory=list)
    # kappa: diagonal of s1 = kappa z1 + z2 (eq. 43), 1/s.
    kappa: list[float] = dataclasses.field(default_factory=list)
    # chi: diagonal switching gain of eq. (48), N m.
    chi: list[float] = dataclasses.field(default_factory=list)
    # eta: bound on ||A_dot|| used in the observer LMI (eq. 38), N m s.
    eta: float = 0.0
    # P: observer matrix (Q = P X_dot, K = P A^-1), 6 x 6, N m s per pose unit.
    P: list[list[float]] = dataclasses.field(default_factory=list)
    # Pi: diagonal of the observer convergence matrix (eq. 34).
    Pi: list[float] = dataclasses.field(default_factory=list)
    # K_P: diagonal of the Lyapunov gain of eq. (49)-(50), N m s per pose unit.
    K_P: list[float] = dataclasses.field(default_factory=list)
    # Add -K_P s1 to the control law (eq. 49 needs it; the printed eq. 48 omits it).
    sliding_feedback_in_law: bool = False
    # Switching term: "sgn" (paper) or "boundary_layer" (sat(s1 / width)).
    switching: str = "sgn"
    # Boundary-layer width per axis, pose units per s (used by "boundary_layer").
    boundary_layer_width: list[float] = dataclasses.field(default_factory=list)
    # 6-D command to 8 torques: "pseudo_inverse" (paper) or "tension_distribution".
    torque_map: str = "pseudo_inverse"
    # Reference tension of the tension distribution, N.
    tension_reference_N: float = 0.0
    # The controller's initial estimate of each drive's Coulomb friction, N m (0: none).
    friction_compensation_N_m: float = 0.0
    # Rate of the friction identification from the observer's estimate, 1/s (0: fixed estimates).
    friction_adaptation_rate_per_s: float = 0.0
    # Identify a correction of the drives' viscous friction too (False: the Coulomb level alone).
    identify_viscous_friction: bool = False
    # Bound of the identified viscous correction, N m s/rad (either sign).
    viscous_correction_max_N_m_s_per_rad: float = 0.0
    # Corner of the high-pass on the identification's regression, rad/s (0: none).
    friction_highpass_rad_s: float = 0.0
    # The identification runs this long after each reversal's hold, s (0: all the time).
    friction_identification_window_s: float = 0.0
    # Identification pauses this long after any drive's reference speed changes sign, s.
    friction_adaptation_hold_s: float = 0.0
    # Upper bound of the adapted friction estimates, N m.
    friction_compensation_max_N_m: float = 0.0
    # Speed below which the friction compensation fades out (tanh), rad/s.
    friction_slip_speed_rad_s: float = 1.0
    # The compensation's direction is the reference speed's this long ahead, s (0: now).
    friction_lead_s: float = 0.0
    # The identification runs while every drive's planned speed exceeds this, rad/s (0: the slip speed).
    friction_identification_speed_rad_s: float = 0.0
    # Drive-mode damping: torque per (rigid-model motor speed - measured speed), N m s/rad.
    drive_damping_N_m_s_per_rad: float = 0.0
    # Joint-speed feedback: torque per (reference motor speed - measured speed), N m s/rad.
    joint_speed_gain_N_m_s_per_rad: float = 0.0
    # Decay time of the breakaway offset at each start from rest, s (0: no offset;
    # wdpr_hil/model/breakaway.py).
    breakaway_offset_time_constant_s: float = 0.0
    # Low-pass time of a drive's measured speed at rest that tells a creep, s.
    breakaway_creep_time_constant_s: float = 0.0
    # A low-passed speed at rest beyond this is a creep (its sign: the friction's edge), rad/s.
    breakaway_creep_speed_rad_s: float = 0.0
    # Use the disturbance observer's estimate in the law.
    observer_enabled: bool = True
    # Discretisation of the observer: "forward_euler" or "backward_euler".
    observer_discretisation: str = "backward_euler"

    # Gain files written before these fields load without them (their defaults switch
    # each term off: the law as it was).
    OPTIONAL_FIELDS: typing.ClassVar = ("identify_viscous_friction",
                                        "viscous_correction_max_N_m_s_per_rad",
                                        "friction_highpass_rad_s",
                                        "friction_identification_window_s",
                                        "friction_identification_speed_rad_s",
                                        "joint_speed_gain_N_m_s_per_rad",
                                        "friction_lead_s",
                                        "breakaway_offset_time_constant_s",
                                        "breakaway_creep_time_constant_s",
                                        "breakaway_creep_speed_rad_s",
                                        "controller", "ctc_K_p", "ctc_K_d")


@dataclasses.dataclass(frozen=True)
class Gains:
    """A validated gain set with numpy arrays (see :class:`GainsConfig`)."""

    path: str
    name: str
    controller: str
    ctc_K_p: np.ndarray
    ctc_K_d: np.ndarray
    Gamma: np.ndarray
    kappa: np.ndarray
    chi: np.ndarray
    eta: float
    P: np.ndarray
    Pi: np.ndarray
    K_P: np.ndarray
    sliding_feedback_in_law: bool
    switching: str
    boundary_layer_width: np.ndarray
    torque_map: str
    tension_reference_N: float
    friction_compensation_N_m: float
    friction_adaptation_rate_per_s: float
    friction_adaptation_hold_s: float
    friction_compensation_max_N_m: float
    identify_viscous_friction: bool
    viscous_correction_max_N_m_s_per_rad: float
    friction_highpass_rad_s: float
    friction_identification_window_s: float
    friction_slip_speed_rad_s: float
    friction_lead_s: float
    friction_identification_speed_rad_s: float
    drive_damping_N_m_s_per_rad: float
    joint_speed_gain_N_m_s_per_rad: float
    breakaway_offset_time_constant_s: float
    breakaway_creep_time_constant_s: float
    breakaway_creep_speed_rad_s: float
    observer_enabled: bool
    observer_discretisation: str
    config: GainsConfig

    @property
    def vartheta(self):
        """kappa + Gamma (diagonal), 1/s."""
        return self.kappa + self.Gamma


def _choice(path, field, value, allowed):
    if value not in allowed:
        raise ConfigError(path, field, f"must be one of {allowed}, got {value!r}")
    return value


def _positive_vector(path, field, value):
    arr = require_shape(path, field, value, (6,))
    if np.any(arr <= 0):
        raise ConfigError(path, field, "every entry must be > 0")
    return arr


def _computed_torque_gains(path, c, controller):
    """(K_p, K_d) of the computed-torque law: positive diagonals, required with
    ``controller: computed_torque`` (empty arrays for a backstepping set that has none).
    The computed-torque baseline keeps the backstepping set's tension distribution and
    none of its drive-side additions."""
    if controller == "computed_torque":
        if c.torque_map != "tension_distribution":
            raise ConfigError(path, "torque_map", "controller computed_torque resolves its "
                              f"wrench with tension_distribution, got {c.torque_map!r}")
        for field in DRIVE_SIDE_ADDITIONS:
            if getattr(c, field) != 0:
                raise ConfigError(path, field, "must be 0 (false) with controller "
                                  "computed_torque (the textbook baseline has no drive-side "
                                  f"additions), got {getattr(c, field)}")
    elif not (c.ctc_K_p or c.ctc_K_d):
        return np.zeros(0), np.zeros(0)
    return (_positive_vector(path, "ctc_K_p", c.ctc_K_p),
            _positive_vector(path, "ctc_K_d", c.ctc_K_d))


def load_gains(path) -> Gains:
    """Load and validate a gain file; errors name the file and the field."""
    path = Path(path)
    c = load_typed(path, GainsConfig)
    P = require_shape(path, "P", c.P, (6, 6))
    if np.min(np.linalg.eigvalsh(0.5 * (P + P.T))) < 0:
        raise ConfigError(path, "P", "symmetric part must be positive semi-definite")
    chi = require_shape(path, "chi", c.chi, (6,))
    if np.any(chi < 0):
        raise ConfigError(path, "chi", "entries must be >= 0")
    for field, value in [("friction_compensation_N_m", c.friction_compensation_N_m),
                         ("drive_damping_N_m_s_per_rad", c.drive_damping_N_m_s_per_rad),
                         ("tension_reference_N", c.tension_reference_N),
                         ("friction_adaptation_rate_per_s",
                          c.friction_adaptation_rate_per_s),
                         ("friction_compensation_max_N_m", c.friction_compensation_max_N_m),
                         ("friction_adaptation_hold_s", c.friction_adaptation_hold_s),
                         ("viscous_correction_max_N_m_s_per_rad",
                          c.viscous_correction_max_N_m_s_per_rad),
                         ("joint_speed_gain_N_m_s_per_rad", c.joint_speed_gain_N_m_s_per_rad),
                         ("friction_highpass_rad_s", c.friction_highpass_rad_s),
                         ("friction_identification_window_s",
                          c.friction_identification_window_s),
                         ("friction_identification_speed_rad_s",
                          c.friction_identification_speed_rad_s),
                         ("friction_lead_s", c.friction_lead_s),
                         ("breakaway_offset_time_constant_s",
                          c.breakaway_offset_time_constant_s),
                         ("breakaway_creep_time_constant_s", c.breakaway_creep_time_constant_s),
                         ("breakaway_creep_speed_rad_s", c.breakaway_creep_speed_rad_s),
                         ("eta", c.eta)]:
        if not np.isfinite(value) or value < 0:
            raise ConfigError(path, field, f"must be finite and >= 0, got {value}")
    if c.friction_compensation_max_N_m < c.friction_compensation_N_m:
        raise ConfigError(path, "friction_compensation_max_N_m",
                          "must be >= friction_compensation_N_m")
    if c.breakaway_offset_time_constant_s > 0:
        for field in ("breakaway_creep_time_constant_s", "breakaway_creep_speed_rad_s"):
            if not getattr(c, field) > 0:
                raise ConfigError(path, field, "must be > 0 with a breakaway offset "
                                  "(breakaway_offset_time_constant_s > 0)")
    if not c.friction_slip_speed_rad_s > 0:
        raise ConfigError(path, "friction_slip_speed_rad_s", "must be > 0")
    controller = _choice(path, "controller", c.controller, CONTROLLERS)
    ctc_K_p, ctc_K_d = _computed_torque_gains(path, c, controller)
    return Gains(
        path=str(path), name=c.name, controller=controller, ctc_K_p=ctc_K_p, ctc_K_d=ctc_K_d,
        Gamma=_positive_vector(path, "Gamma", c.Gamma),
        kappa=_positive_vector(path, "kappa", c.kappa),
        chi=chi, eta=float(c.eta), P=P,
        Pi=_positive_vector(path, "Pi", c.Pi),
        K_P=_positive_vector(path, "K_P", c.K_P),
        sliding_feedback_in_law=bool(c.sliding_feedback_in_law),
        switching=_choice(path, "switching", c.switching, SWITCHING_KINDS),
        boundary_layer_width=_positive_vector(path, "boundary_layer_width",
                                              c.boundary_layer_width),
        torque_map=_choice(path, "torque_map", c.torque_map, TORQUE_MAPS),
        tension_reference_N=float(c.tension_reference_N),
        friction_compensation_N_m=float(c.friction_compensation_N_m),
        friction_adaptation_rate_per_s=float(c.friction_adaptation_rate_per_s),
        friction_adaptation_hold_s=float(c.friction_adaptation_hold_s),
        friction_compensation_max_N_m=float(c.friction_compensation_max_N_m),
        identify_viscous_friction=bool(c.identify_viscous_friction),
        viscous_correction_max_N_m_s_per_rad=float(c.viscous_correction_max_N_m_s_per_rad),
        friction_highpass_rad_s=float(c.friction_highpass_rad_s),
        friction_identification_window_s=float(c.friction_identification_window_s),
        friction_slip_speed_rad_s=float(c.friction_slip_speed_rad_s),
        friction_lead_s=float(c.friction_lead_s),
        friction_identification_speed_rad_s=float(c.friction_identification_speed_rad_s
                                                  or c.friction_slip_speed_rad_s),
        drive_damping_N_m_s_per_rad=float(c.drive_damping_N_m_s_per_rad),
        joint_speed_gain_N_m_s_per_rad=float(c.joint_speed_gain_N_m_s_per_rad),
        breakaway_offset_time_constant_s=float(c.breakaway_offset_time_constant_s),
        breakaway_creep_time_constant_s=float(c.breakaway_creep_time_constant_s),
        breakaway_creep_speed_rad_s=float(c.breakaway_creep_speed_rad_s),
        observer_enabled=bool(c.observer_enabled),
        observer_discretisation=_choice(path, "observer_discretisation",
                                        c.observer_discretisation, DISCRETISATIONS),
        config=c)


def observer_ablation_pairs(gain_sets):
    """The pairs of gain sets that differ only in the observer: (with, without).

    Parameters
    ----------
    gain_sets : dict
        {name: Gains}, in the order the pairs are listed.

    Returns
    -------
    list of (str, str)
        (name of a set with ``observer_enabled: true``, name of a set equal to it in
        every field but ``name`` and ``observer_enabled``, which has it false): what a
        campaign compares to say whether the observer helps.
    """
    def law(gains):
        return dataclasses.replace(gains.config, name="", observer_enabled=True)
    on = [(n, g) for n, g in gain_sets.items() if g.observer_enabled]
    off = [(n, g) for n, g in gain_sets.items() if not g.observer_enabled]
    return [(a, b) for a, ga in on for b, gb in off if law(ga) == law(gb)]
