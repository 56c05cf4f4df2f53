"""Jitter of the control loop's sample instants, as the plant experiences it.

A real motion controller samples and actuates at t_k + j_k instead of exactly
t_k = k h: its interrupt latency and clock wander.  The jitter does not
accumulate (the controller's clock keeps time); the mechanism therefore runs
for h + j_{k+1} - j_k between consecutive commands while the controller
believes every period is h.  Each j_k is drawn from a generator seeded with
(seed, k), so a run is reproducible and independent of evaluation order.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class PeriodJitter:
    """Sample-instant jitter of a control loop.

    Attributes
    ----------
    std_s : float
        Standard deviation of the offset j_k of each sample instant, s
        (0: no jitter).
    seed : int
        Seed of the offsets.
    """

    std_s: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not (np.isfinite(self.std_s) and self.std_s >= 0):
            raise ValueError(f"period jitter must be a finite std >= 0 s, got {self.std_s}")

    @property
    def active(self):
        """Whether any offset can be non-zero."""
        return self.std_s > 0

    def offset(self, k, period_s):
        """Offset j_k (s) of sample instant k; normal, clipped to +-period_s / 2 so
        that the instants stay in order.  j_k = 0 for k <= 0 (the run starts on time)."""
        if not self.active or k <= 0:
            return 0.0
        j = float(self.std_s * np.random.default_rng([self.seed, k]).standard_normal())
        # np.clip's value for a finite float, at a tenth of its cost on a scalar
        return min(max(j, -0.5 * period_s), 0.5 * period_s)
