"""Design targets of ``wdpr-hil design-gains``: schema of ``rigs/design/*.yaml``."""

import dataclasses
import typing
from pathlib import Path

import numpy as np

from wdpr_hil.config.loading import ConfigError, load_typed, require_shape


@dataclasses.dataclass
class DesignTargetsConfig:
    # Name of the set of targets.
    name: str = ""
    # Phase margin of each drive's joint-speed loop, deg.
    joint_speed_phase_margin_deg: float = 0.0
    # vartheta = kappa + Gamma as a fraction of the lowest rotor-against-wire mode, 1.
    error_bandwidth_fraction_of_drive_mode: float = 0.0
    # kappa's share of vartheta, 1 (0 < share < 1).
    kappa_share: float = 0.0
    # Bandwidth of the -K_P s1 loop over vartheta, 1.
    sliding_bandwidth_over_error_bandwidth: float = 0.0
    # Largest observer bandwidth rho(P A^-1) over vartheta, 1.
    observer_bandwidth_over_error_bandwidth: float = 0.0
    # eta of eq. (38) over the value measured along the trajectory, 1 (>= 1).
    eta_factor: float = 0.0
    # Pi of eq. (34), diagonal (6,).
    Pi: list[float] = dataclasses.field(default_factory=list)
    # Reference tension of the tension distribution over the rig's tension_min_N, 1.
    tension_reference_over_minimum: float = 0.0
    # Rate of the friction identification over the observer bandwidth, 1.
    friction_identification_rate_over_observer_bandwidth: float = 0.0
    # Identification pause after a reversal, observer time constants, 1.
    friction_hold_observer_time_constants: float = 0.0
    # Corner of the identification's high-pass over the observer bandwidth, 1.
    friction_highpass_over_observer_bandwidth: float = 0.0
    # Identification window after each reversal's pause, observer time constants, 1.
    friction_window_observer_time_constants: float = 0.0
    # Bound of the identified Coulomb level over the rig file's value, 1 (>= 1).
    friction_max_over_rig: float = 0.0
    # Bound of the identified viscous correction over the rig file's C0, 1.
    viscous_correction_max_over_rig: float = 0.0
    # Speed where the friction compensation fades, encoder counts per period, 1.
    slip_speed_counts_per_period: float = 0.0
    # Planned speed every drive must exceed for the friction identification to run, slip speeds, 1.
    friction_identification_speed_over_slip: float = 0.0
    # Identify friction in a program that runs the wind too (false: the identification is off there).
    friction_identification_with_wind: bool = False
    # Decay time of the breakaway offset at each start from rest, s (wdpr_hil/model/breakaway.py).
    breakaway_offset_time_constant_s: float = 0.0
    # Low-pass time of a drive's speed at rest that tells a creep, s.
    breakaway_creep_time_constant_s: float = 0.0
    # A creep is more than this many encoder counts per low-pass time, 1.
    breakaway_creep_counts: float = 0.0
    # Age of the drives' feedback the set must be stable with, whole control periods (every
    # age from 0 to this; 0: fresh feedback only, the rule before the sampled-loop check).
    feedback_age_periods: int = 0
    # Smallest damping ratio of the linearised sampled loop's least damped mode, at every
    # feedback age up to feedback_age_periods, 1 (wdpr_hil/design/sampled_loop.py; 0: no check).
    sampled_loop_damping_ratio_min: float = 0.0
    # Observer bandwidth over the least one eq. (38) admits, where the sampled loop lowered
    # vartheta below it, 1 (>= 1; unused otherwise).
    observer_bandwidth_floor_margin: float = 1.0

    # Targets files written before the sampled-loop check load without it.
    OPTIONAL_FIELDS: typing.ClassVar = ("feedback_age_periods",
                                        "sampled_loop_damping_ratio_min",
                                        "observer_bandwidth_floor_margin")


def _positive(path, field, value):
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(path, field, f"must be finite and > 0, got {value}")
    return float(value)


def load_design_targets(path) -> DesignTargetsConfig:
    """Load and validate a design-targets file; errors name the file and the field."""
    path = Path(path)
    c = load_typed(path, DesignTargetsConfig)
    for field in ("error_bandwidth_fraction_of_drive_mode",
                  "sliding_bandwidth_over_error_bandwidth",
                  "observer_bandwidth_over_error_bandwidth", "eta_factor",
                  "tension_reference_over_minimum",
                  "friction_identification_rate_over_observer_bandwidth",
                  "friction_hold_observer_time_constants", "friction_max_over_rig",
                  "friction_highpass_over_observer_bandwidth",
                  "friction_window_observer_time_constants",
                  "viscous_correction_max_over_rig", "slip_speed_counts_per_period",
                  "friction_identification_speed_over_slip", "breakaway_offset_time_constant_s",
                  "breakaway_creep_time_constant_s", "breakaway_creep_counts"):
        _positive(path, field, getattr(c, field))
    if not 0 < c.joint_speed_phase_margin_deg < 90:
        raise ConfigError(path, "joint_speed_phase_margin_deg",
                          f"must be in (0, 90) deg, got {c.joint_speed_phase_margin_deg}")
    if not 0 < c.kappa_share < 1:
        raise ConfigError(path, "kappa_share", f"must be in (0, 1), got {c.kappa_share}")
    for field in ("eta_factor", "friction_max_over_rig", "tension_reference_over_minimum",
                  "observer_bandwidth_floor_margin"):
        if getattr(c, field) < 1:
            raise ConfigError(path, field, f"must be >= 1, got {getattr(c, field)}")
    if int(c.feedback_age_periods) != c.feedback_age_periods or c.feedback_age_periods < 0:
        raise ConfigError(path, "feedback_age_periods",
                          f"must be a whole number >= 0, got {c.feedback_age_periods}")
    if not 0 <= c.sampled_loop_damping_ratio_min < 1:
        raise ConfigError(path, "sampled_loop_damping_ratio_min",
                          f"must be in [0, 1), got {c.sampled_loop_damping_ratio_min}")
    Pi = require_shape(path, "Pi", c.Pi, (6,))
    if np.any(Pi <= 0):
        raise ConfigError(path, "Pi", "every entry must be > 0")
    return c
