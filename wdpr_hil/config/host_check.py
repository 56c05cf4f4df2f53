"""The rules of ``wdpr-hil check-host``: schema of ``rigs/host/*.yaml``."""

import dataclasses
from pathlib import Path

from wdpr_hil.config.loading import ConfigError, load_typed, require_positive


@dataclasses.dataclass
class HostCheckConfig:
    # Name of the set of rules.
    name: str = ""
    # Measurement time when --duration is not given, s.
    duration_s: float = 0.0
    # Longest latency cyclictest bins in 1-us bins (its -h), us; later ones are overflows.
    histogram_range_us: int = 0
    # Quantile of the latencies above which the tail is fitted with an exponential, 1 (0-1).
    tail_quantile: float = 0.0
    # Fewest wake-ups the tail fit uses (the threshold is lowered to have them).
    min_tail_samples: int = 0
    # Expected watchdog firings an hour below which a watchdog counts as held, 1/h.
    fires_per_hour_limit: float = 0.0
    # A recommended watchdog's expected firings an hour are at most the limit over this, 1.
    recommendation_margin: float = 0.0
    # A paced HIL run's host probe before its loop (and after, with no CPU beside it), s.
    run_probe_before_s: float = 0.0


def load_host_check(path) -> HostCheckConfig:
    """Load and validate a host-check rules file.

    Raises
    ------
    ConfigError
        Naming the file and the field: a missing or unknown field, a value not > 0, a
        quantile outside (0, 1), fewer than 2 tail samples or a margin below 1.
    """
    path = Path(path)
    c = load_typed(path, HostCheckConfig)
    for field in ("duration_s", "histogram_range_us", "fires_per_hour_limit",
                  "run_probe_before_s"):
        require_positive(path, field, getattr(c, field))
    if not 0.0 < c.tail_quantile < 1.0:
        raise ConfigError(path, "tail_quantile", f"must be in (0, 1), got {c.tail_quantile}")
    if c.min_tail_samples < 2:
        raise ConfigError(path, "min_tail_samples",
                          f"a mean excess needs at least 2 samples, got {c.min_tail_samples}")
    if not c.recommendation_margin >= 1.0:
        raise ConfigError(path, "recommendation_margin",
                          f"must be >= 1, got {c.recommendation_margin}")
    return c
