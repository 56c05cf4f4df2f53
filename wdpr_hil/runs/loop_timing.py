"""The timing figures of a paced run, the host's and the harness's side by side
(``summary.json``'s ``timing.host`` and ``timing.harness``).

Both say how late a thread woke against its schedule, in the same terms:

- ``wake_up_latency_us``: p50, p99, p99.9, p99.99 and max of the lateness of each
  wake-up, us.  The host's is cyclictest's (:mod:`wdpr_hil.runs.cyclictest`): a thread
  sleeping to absolute times a period apart.  The harness's is the lateness of each
  control period's start (the CAN bridge's event) against the wall clock's schedule
  (``LinkStatistics.wake_up_latency``).
- ``late_periods``: wake-ups later than one period (the harness's deadline misses).
  cyclictest skips the wake-ups a stall made it miss, Drake's real-time pacing runs them
  at once: after one stall of k periods the host counts one late wake-up and the harness
  up to k.
- ``longest_gap_s``: the longest wall time between two wake-ups.  cyclictest's histogram
  has latencies, not gaps: the host's figure is the period plus its largest latency (a
  late wake-up after an on-time one), an upper bound.
- ``period_jitter_us``: |wall time between two period starts - period| (harness only:
  cyclictest's histogram does not give it; None for the host).
- ``histogram``: the non-zero 1-us bins (``latency_us`` lower edges, ``count``), for the
  report's figure of both.

The harness's share of the latency is the difference; that is the figure that says
whether the Python side is ready for a PREEMPT_RT host.
"""

import numpy as np

from wdpr_hil.runs.host_check import QUANTILES, count_above, quantile_us

# The quantiles reported, with "max" added (1).
REPORTED = dict(QUANTILES)


def _us(value_s):
    """s -> us, to 0.1 us (the histograms' bins are 1 us)."""
    return None if value_s is None else round(float(value_s) * 1e6, 1)


def host_figures(histogram, period_s, measured_s):
    """``timing.host`` from cyclictest's histogram.

    Parameters
    ----------
    histogram : wdpr_hil.runs.cyclictest.LatencyHistogram
    period_s : float
        The period it slept, s.
    measured_s : float
        Wall time it measured, s.

    Returns
    -------
    dict
    """
    latency = {name: quantile_us(histogram, q) for name, q in REPORTED.items()}
    latency["max"] = float(histogram.max_us)
    bins = np.flatnonzero(histogram.counts)
    edges = bins.astype(float).tolist()
    counts = histogram.counts[bins].astype(int).tolist()
    if histogram.overflows:
        edges.append(float(histogram.max_us))
        counts.append(int(histogram.overflows))
    late = count_above(histogram, period_s * 1e6)
    return {"measured": True, "wakeups": histogram.total, "measured_s": float(measured_s),
            "wake_up_latency_us": latency,
            "late_periods": late, "late_fraction": late / max(1, histogram.total),
            "longest_gap_s": period_s + histogram.max_us * 1e-6,
            "longest_gap_note": "period + largest latency (cyclictest gives no gaps): "
                                "an upper bound",
            "period_jitter_us": None,
            "histogram": {"latency_us": edges, "count": counts}}


def harness_figures(stats, period_s):
    """``timing.harness`` from the link's statistics of a paced run.

    Parameters
    ----------
    stats : wdpr_hil.can.host_link.LinkStatistics
    period_s : float
        Control period, s.

    Returns
    -------
    dict
    """
    wake = stats.wake_up_latency
    latency = {name: _us(wake.quantile(q)) for name, q in REPORTED.items()}
    latency["max"] = _us(wake.max_s) if wake.count else None
    jitter = stats.period_jitter
    period_jitter = {name: _us(jitter.quantile(q)) for name, q in REPORTED.items()}
    period_jitter["max"] = _us(jitter.max_s) if jitter.count else None
    edges, counts = wake.nonzero_bins()
    longest = stats.longest_period_wall_s
    return {"measured": wake.count > 0, "wakeups": wake.count,
            "wake_up_latency_us": latency,
            "late_periods": stats.deadline_misses,
            "late_fraction": stats.deadline_misses / max(1, wake.count),
            "longest_gap_s": None if not longest >= 0 else float(longest),
            "period_jitter_us": period_jitter,
            "histogram": {"latency_us": (edges * 1e6).tolist(),
                          "count": counts.astype(int).tolist()}}


def not_measured(reason):
    """``timing.host`` of a run whose host was not measured, with the reason."""
    return {"measured": False, "reason": reason}


def harness_share_us(timing):
    """The harness's wake-up latency minus the host's, per quantile, us (None where either
    side lacks it)."""
    host, harness = timing.get("host") or {}, timing.get("harness") or {}
    if not (host.get("measured") and harness.get("measured")):
        return None
    a, b = host["wake_up_latency_us"], harness["wake_up_latency_us"]
    return {k: (None if a.get(k) is None or b.get(k) is None else b[k] - a[k]) for k in b}
