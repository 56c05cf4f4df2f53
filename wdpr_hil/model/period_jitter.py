"""Jitter of the host's control loop, where it acts: when a new torque command arrives.

The drives and the mechanism keep the drives' own clock: their periods are exactly h,
and a drive's speed is its count difference over its own period h.  The host samples
the drives' feedback and computes the next command on its clock; its interrupt latency
and scheduling make each command arrive late by a varying j_k.  The previous command
therefore holds for the first j_k of drive period k, and the new one for the rest.  A
command cannot arrive early (it is computed from the sample at the period's start), and
one later than half a period would be a missed deadline, not jitter: j_k is drawn
half-normal, ``|std_s n_k|``, clipped to [0, h / 2].  Each j_k is drawn from a generator
seeded with (seed, k), so a run is reproducible and independent of evaluation order.

(An earlier model stretched the mechanism's periods to h + j_{k+1} - j_k while the
drives still divided their count differences by h: the drives' reported speeds then
erred by (j_{k+1} - j_k) / h of the speed, up to 1 rad/s at 17 us, an error no rig's
drive makes.)
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class PeriodJitter:
    """Arrival-time jitter of the host's torque commands at the drives.

    Attributes
    ----------
    std_s : float
        Scale of the delay j_k of each command, s: j_k = |std_s n_k| (n_k standard
        normal), so ``std_s`` is the delay's RMS before clipping (0: no jitter).
    seed : int
        Seed of the delays.
    """

    std_s: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not (np.isfinite(self.std_s) and self.std_s >= 0):
            raise ValueError(f"period jitter must be a finite std >= 0 s, got {self.std_s}")

    @property
    def active(self):
        """Whether any delay can be non-zero."""
        return self.std_s > 0

    def command_delay(self, k, period_s):
        """Delay j_k (s) after the start of drive period k (at t = k period_s) at which
        the command of that period takes effect; half-normal, clipped to
        [0, period_s / 2].  j_k = 0 for k <= 0 (the run starts on time)."""
        if not self.active or k <= 0:
            return 0.0
        j = abs(float(self.std_s * np.random.default_rng([self.seed, k]).standard_normal()))
        # np.clip's value for a finite float, at a tenth of its cost on a scalar
        return min(j, 0.5 * period_s)
