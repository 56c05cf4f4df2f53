"""Acceptance criteria of a run: schema of ``rigs/acceptance/*.yaml``."""

import dataclasses
import typing
from pathlib import Path

from wdpr_hil.config.loading import ConfigError, load_typed


@dataclasses.dataclass
class AcceptanceConfig:
    # Errors are judged after this time, s.
    settle_s: float = 1.0
    # Limit on the pitch error, deg (paper Section 6: +-0.05 deg).
    pitch_error_max_deg: float = 0.05
    # Limit on the roll and yaw errors, deg.
    attitude_error_max_deg: float = 0.05
    # Limit on the x, y, z errors, m.
    position_error_max_m: float = 0.0005
    # Limit on motor #1's velocity error, rad/s (paper Section 6: +-0.1 rad/s).
    motor1_velocity_error_max_rad_s: float = 0.1
    # Lowest acceptable wire tension, N (above it: no wire goes slack).
    tension_floor_N: float = 0.0
    # The paper's own pitch error bound, deg (Section 6), shown beside the limit used (.nan: none).
    paper_pitch_error_max_deg: float = float("nan")
    # The paper's own motor #1 velocity error bound, rad/s (Section 6; .nan: none).
    paper_motor1_velocity_error_max_rad_s: float = float("nan")
    # The paper's own position-rate error bound, m/s (Section 5, Fig. 6; .nan: none).
    paper_position_rate_error_max_m_s: float = float("nan")
    # The paper's own attitude-rate error bound, deg/s (Section 5, Fig. 6; .nan: none).
    paper_attitude_rate_error_max_deg_s: float = float("nan")
    # The paper's own disturbance observation error bound, in the units of D (Section 5,
    # Fig. 8, which gives none; .nan: none).
    paper_disturbance_error_max: float = float("nan")
    # Position error beyond which a run is stopped as diverged, m.
    divergence_position_error_m: float = 0.05
    # Attitude error beyond which a run is stopped as diverged, rad.
    divergence_attitude_error_rad: float = 0.35
    # Test programs: limit on the attitude error at a hold, over its averaging window, and
    # the band its settling time is measured to, deg (the paper's 0.05 deg).
    hold_attitude_error_max_deg: float = 0.05
    # Test programs: limit on the position error over a hold's averaging window, m.
    hold_position_error_max_m: float = 0.0005
    # Test programs: longest time from the start of a hold until the attitude error stays
    # within hold_attitude_error_max_deg, s.
    hold_settling_time_max_s: float = 1.0

    # Acceptance files written before test programs existed load with the defaults above.
    OPTIONAL_FIELDS: typing.ClassVar = ("hold_attitude_error_max_deg",
                                        "hold_position_error_max_m",
                                        "hold_settling_time_max_s")


def load_acceptance(path) -> AcceptanceConfig:
    """Load and check an acceptance file (errors name file and field)."""
    path = Path(path)
    c = load_typed(path, AcceptanceConfig)
    for f in dataclasses.fields(c):
        value = getattr(c, f.name)
        if f.name.startswith("paper_") and value != value:
            continue  # not given: the report shows no paper bound
        if not value >= 0:
            raise ConfigError(path, f.name, f"must be >= 0, got {value}")
    return c
