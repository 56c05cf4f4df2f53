"""DurationHistogram: constant-memory statistics of a duration measured every period.

A list of every period's wall time grows by 3.6 million entries an hour at 1 kHz; this
keeps counts in fixed bins instead, so median and p99 cost the same after an hour as
after a second.  Written here on numpy: a fixed-bin count is one line of indexing, and
boost-histogram (the maintained library for it) brings no quantile function either.
"""

import math

import numpy as np

# Default bin width and range, s: 1 us bins up to 0.1 s (100,000 int64 counts, 0.8 MB).
RESOLUTION_S = 1e-6
RANGE_S = 0.1


class DurationHistogram:
    """Counts of non-negative durations in bins of ``resolution_s`` up to ``range_s``.

    Durations at or beyond ``range_s`` count in one overflow bin; the largest value
    is kept exactly.  Quantiles are the centre of the bin they fall in (within half a
    bin of the exact sample quantile), or the maximum when they fall in the overflow.

    Parameters
    ----------
    resolution_s : float
        Bin width, s.
    range_s : float
        Upper end of the binned range, s.
    """

    def __init__(self, resolution_s=RESOLUTION_S, range_s=RANGE_S):
        if not (resolution_s > 0 and range_s > resolution_s):
            raise ValueError("need 0 < resolution_s < range_s")
        self.resolution_s = float(resolution_s)
        self._bins = int(math.ceil(range_s / resolution_s))
        self._counts = np.zeros(self._bins + 1, dtype=np.int64)   # last: overflow
        self.count = 0
        self.max_s = float("nan")
        self.last_s = float("nan")

    def add(self, duration_s):
        """Count one duration, s (NaN and negative values are refused)."""
        if not duration_s >= 0:
            raise ValueError(f"a duration must be >= 0 s, got {duration_s!r}")
        index = min(int(duration_s / self.resolution_s), self._bins)
        self._counts[index] += 1
        self.count += 1
        self.last_s = duration_s
        if not self.max_s >= duration_s:
            self.max_s = duration_s

    def quantile(self, q):
        """The ``q`` quantile (0 <= q <= 1), s; None when nothing was counted."""
        if self.count == 0:
            return None
        rank = max(1, math.ceil(q * self.count))     # the rank-th smallest value
        index = int(np.searchsorted(np.cumsum(self._counts), rank))
        if index >= self._bins:
            return self.max_s
        return min((index + 0.5) * self.resolution_s, self.max_s)

    def figures(self, name):
        """``{name}_median_s``, ``{name}_p99_s``, ``{name}_max_s`` (None if empty)."""
        return {f"{name}_median_s": self.quantile(0.5), f"{name}_p99_s": self.quantile(0.99),
                f"{name}_max_s": self.max_s if self.count else None}

    def nonzero_bins(self):
        """(lower edges, counts) of the bins that counted something, the overflow bin
        at the maximum: (k,) s and (k,) int."""
        index = np.flatnonzero(self._counts)
        edges = index * self.resolution_s
        if index.size and index[-1] == self._bins:
            edges[-1] = self.max_s
        return edges, self._counts[index].copy()
