"""What a host's wake-up latency means for the watchdogs of a paced run.

From cyclictest's histogram (:mod:`wdpr_hil.runs.cyclictest`): the latency quantiles,
how many wake-ups an hour would outlast each watchdog of the bus file, a verdict, and
the smallest watchdog the host holds with a margin.

When a wake-up outlasts a watchdog
----------------------------------
A paced peer sends one frame a period.  If it wakes ``L`` late, the other end has had
nothing for ``P + L`` (P the period) when the frame comes, so a watchdog of ``W`` s
(wall time, as the paced links check it) fires when ``L > W - P``.

How an hour is extrapolated (an estimate)
-----------------------------------------
A 30-s measurement at 1 ms holds 30,000 wake-ups, an hour 3.6 million: the rare stalls
that stop a run are past what was measured.  Two rates are computed for each
threshold ``x`` and the larger is taken:

- the measured one: the wake-ups later than ``x`` per second of the measurement,
  scaled to an hour;
- an exponential tail (a peaks-over-threshold fit, the generalized Pareto law with
  shape 0): above the latency ``u`` of the rules' ``tail_quantile`` (lowered so that
  at least ``min_tail_samples`` wake-ups exceed it), the fraction of wake-ups later
  than ``x`` is ``F_u exp(-(x - u) / beta)``, with ``F_u`` the fraction above ``u``
  and ``beta`` their mean excess over ``u`` (the maximum-likelihood estimate; wake-ups
  beyond the histogram count at the measured maximum).

A heavier (Pareto-like) tail than the exponential would make more of the rare stalls;
the recommendation's margin (``recommendation_margin``) is there for that.  cyclictest
skips the wake-ups a stall made it miss (its next one is the first due after it
woke), so one stall is one late wake-up, as it is one stop of a paced run; the tail
model's fraction is of the wake-ups measured, its rate the period's wake-ups an hour.
"""

import dataclasses
import math

import numpy as np

SECONDS_PER_HOUR = 3600.0
# The quantiles reported, 1.
QUANTILES = {"p50": 0.5, "p99": 0.99, "p99.9": 0.999, "p99.99": 0.9999}
# The fewest periods a recommended watchdog lasts: frames come once a period, so a
# watchdog of one period fires on a healthy link (wdpr_hil.config.bus.Bus.check_watchdogs).
MIN_WATCHDOG_PERIODS = 2


@dataclasses.dataclass(frozen=True)
class ExponentialTail:
    """The tail fitted above ``threshold_us``: ``fraction`` of the wake-ups exceed it,
    by ``mean_excess_us`` on average."""

    threshold_us: float     # u, us
    fraction: float         # F_u, 1
    mean_excess_us: float   # beta, us
    samples: int            # wake-ups above u

    def fraction_above(self, x_us):
        """Modelled fraction of wake-ups later than ``x_us`` (us), for ``x_us >= u``."""
        if x_us < self.threshold_us:
            raise ValueError(f"the tail model holds above {self.threshold_us} us, not at {x_us}")
        if self.mean_excess_us <= 0.0:
            return 0.0
        return self.fraction * math.exp(-(x_us - self.threshold_us) / self.mean_excess_us)

    def latency_at_fraction(self, fraction):
        """The latency (us) the model says a ``fraction`` of the wake-ups exceed
        (``fraction <= F_u``)."""
        if fraction >= self.fraction or self.mean_excess_us <= 0.0:
            return self.threshold_us
        return self.threshold_us + self.mean_excess_us * math.log(self.fraction / fraction)


def _latencies_and_weights(histogram):
    """Latency values (us) and their counts; overflows at the measured maximum."""
    values = np.arange(histogram.counts.size, dtype=float)
    weights = histogram.counts.astype(float)
    if histogram.overflows:
        values = np.append(values, float(histogram.max_us))
        weights = np.append(weights, float(histogram.overflows))
    keep = weights > 0
    return values[keep], weights[keep]


def quantile_us(histogram, q):
    """The latency (us) at quantile ``q`` of the wake-ups: the smallest bin with at least
    a fraction ``q`` of them at or below it (overflows at the maximum)."""
    values, weights = _latencies_and_weights(histogram)
    cumulative = np.cumsum(weights)
    k = int(np.searchsorted(cumulative, q * cumulative[-1], side="left"))
    return float(values[min(k, values.size - 1)])


def count_above(histogram, x_us):
    """Measured wake-ups later than ``x_us`` (us)."""
    values, weights = _latencies_and_weights(histogram)
    return int(weights[values > x_us].sum())


def fit_tail(histogram, tail_quantile, min_samples):
    """The exponential tail above ``tail_quantile`` (at least ``min_samples`` wake-ups
    above its threshold; None when the histogram has fewer wake-ups in all, or fewer
    above its smallest latency).

    The threshold is a bin boundary: wake-ups above latency ``u`` (strictly), their
    excess measured from ``u``.
    """
    values, weights = _latencies_and_weights(histogram)
    total = weights.sum()
    if total <= min_samples:
        return None
    u = quantile_us(histogram, tail_quantile)
    if count_above(histogram, u) < min_samples:
        # the largest latency that at least min_samples wake-ups exceed
        above = np.cumsum(weights[::-1])[::-1] - weights   # wake-ups above each value
        if not np.any(above >= min_samples):   # all but a few at the smallest latency
            return None
        u = float(values[above >= min_samples][-1])
    tail = values > u
    samples = weights[tail].sum()
    excess = float(np.sum((values[tail] - u) * weights[tail]) / samples)
    return ExponentialTail(threshold_us=u, fraction=float(samples / total),
                           mean_excess_us=excess, samples=int(samples))


def wakeups_per_hour(period_s):
    """Wake-ups of a loop of period ``period_s`` (s) in an hour."""
    return SECONDS_PER_HOUR / period_s


def expected_per_hour(histogram, tail, period_s, x_us, measured_s=None):
    """Estimated wake-ups an hour later than ``x_us`` (us) at ``period_s`` (s): the larger
    of the measured rate and the tail model's (module docstring).  ``measured_s``: the
    measurement's wall time, s (default: its wake-ups times the period; longer when
    stalls made cyclictest skip wake-ups).

    Returns
    -------
    (float, float, float)
        The estimate, the measured rate and the model's (NaN below its threshold or
        without a fit), per hour.
    """
    per_hour = wakeups_per_hour(period_s)
    measured_s = histogram.total * period_s if measured_s is None else measured_s
    measured = count_above(histogram, x_us) / measured_s * SECONDS_PER_HOUR
    model = (tail.fraction_above(x_us) * per_hour
             if tail is not None and x_us >= tail.threshold_us else float("nan"))
    return max(measured, 0.0 if math.isnan(model) else model), measured, model


@dataclasses.dataclass(frozen=True)
class WatchdogCheck:
    """One watchdog against the host: its length and the wake-ups an hour outlasting it."""

    name: str                  # what it watches, for people
    field: str                 # its field of the bus file ("" where derived)
    seconds: float             # its length, s
    threshold_us: float        # wake-up latency that outlasts it, W - P, us
    per_hour: float            # estimated wake-ups an hour later than the threshold
    measured_per_hour: float   # the measured rate, per hour
    model_per_hour: float      # the tail model's, per hour (NaN: none)
    held: bool                 # per_hour < the rules' fires_per_hour_limit

    def as_dict(self):
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in dataclasses.asdict(self).items()}


def check_watchdog(histogram, tail, period_s, name, field, seconds, limit_per_hour,
                   measured_s=None):
    """A :class:`WatchdogCheck` of a watchdog of ``seconds`` (s) at ``period_s`` (s)
    (``measured_s``: as :func:`expected_per_hour`)."""
    # (rounded: 0.003 - 0.001 s is 1999.9999999999998 us in floating point)
    threshold_us = round((seconds - period_s) * 1e6, 6)
    per_hour, measured, model = expected_per_hour(histogram, tail, period_s, threshold_us,
                                                  measured_s)
    return WatchdogCheck(name=name, field=field, seconds=float(seconds),
                         threshold_us=threshold_us, per_hour=per_hour,
                         measured_per_hour=measured, model_per_hour=model,
                         held=per_hour < limit_per_hour)


def recommended_watchdog_s(histogram, tail, period_s, target_per_hour, measured_s=None):
    """The smallest watchdog, a whole number of periods (at least
    :data:`MIN_WATCHDOG_PERIODS`), that the estimate says fewer than ``target_per_hour``
    wake-ups an hour outlast, s.

    Above the measured maximum the measured rate is 0, and the tail model falls with
    the latency, so the smallest latency that holds is the larger of the maximum and the
    model's latency at that rate (``measured_s``: as :func:`expected_per_hour`).
    """
    per_hour = wakeups_per_hour(period_s)
    x_us = float(histogram.max_us)
    if tail is not None:
        x_us = max(x_us, tail.latency_at_fraction(target_per_hour / per_hour))
    def held(periods):  # a watchdog of `periods` periods outlasted less than the target
        threshold_us = round((periods - 1) * period_s * 1e6, 6)
        return expected_per_hour(histogram, tail, period_s, threshold_us,
                                 measured_s)[0] < target_per_hour

    # the first multiple of the period above x, then down while a shorter one holds too
    # (and up, where x fell on a bin's edge)
    periods = max(MIN_WATCHDOG_PERIODS, math.floor(x_us * 1e-6 / period_s) + 2)
    while not held(periods):
        periods += 1
    while periods > MIN_WATCHDOG_PERIODS and held(periods - 1):
        periods -= 1
    return periods * period_s


def bus_watchdogs(bus, period_s):
    """The watchdogs of ``bus`` a late wake-up can outlast, at ``period_s`` (s).

    Returns
    -------
    list of (str, str, float)
        (what it watches, its field in the bus file, its length in s): the harness's
        feedback watchdog and the drives' command watchdog (cia402: the SYNC and RPDO
        window), and for cia402 the drives' consumer heartbeat time (0x1016), which the
        harness sets from the heartbeat period.
    """
    from wdpr_hil.can.cia402.drive_link import HEARTBEAT_TIMEOUT_PERIODS
    command = ("drives' SYNC and RPDO window" if bus.profile == "cia402"
               else "rig command timeout")
    out = [("host feedback timeout", bus.feedback_timeout.field,
            bus.feedback_timeout.seconds_at(period_s)),
           (command, bus.command_timeout.field, bus.command_timeout.seconds_at(period_s))]
    if bus.profile == "cia402":
        out.append(("drives' consumer heartbeat time (0x1016)", "heartbeat_period_s",
                    HEARTBEAT_TIMEOUT_PERIODS * bus.heartbeat_period_s))
    return out


@dataclasses.dataclass(frozen=True)
class HostCheck:
    """The figures and the verdict of ``wdpr-hil check-host``."""

    period_s: float
    wakeups: int
    measured_s: float           # the measurement's wall time, s
    quantiles_us: dict          # "p50".. "p99.99" -> us
    max_us: float
    tail: object                # ExponentialTail or None
    watchdogs: tuple            # of WatchdogCheck
    holds: bool                 # every watchdog held
    recommended_s: float        # the smallest watchdog held with the margin, s
    recommended_periods: int

    def as_dict(self):
        return {"period_s": self.period_s, "wakeups": self.wakeups,
                "measured_s": self.measured_s,
                "latency_us": {**self.quantiles_us, "max": self.max_us},
                "tail": None if self.tail is None else dataclasses.asdict(self.tail),
                "watchdogs": [w.as_dict() for w in self.watchdogs],
                "holds": self.holds, "recommended_watchdog_s": self.recommended_s,
                "recommended_watchdog_periods": self.recommended_periods}


def check_host(histogram, period_s, watchdogs, rules, measured_s=None):
    """The verdict on a host from its cyclictest histogram.

    Parameters
    ----------
    histogram : wdpr_hil.runs.cyclictest.LatencyHistogram
    period_s : float
        Control period the histogram was measured at, s.
    watchdogs : iterable of (str, str, float)
        (what it watches, its bus-file field, its length in s) of each watchdog.
    rules : wdpr_hil.config.host_check.HostCheckConfig
    measured_s : float, optional
        The measurement's wall time, s (default: its wake-ups times the period).

    Returns
    -------
    HostCheck
    """
    tail = fit_tail(histogram, rules.tail_quantile, rules.min_tail_samples)
    checks = tuple(check_watchdog(histogram, tail, period_s, name, field, seconds,
                                  rules.fires_per_hour_limit, measured_s)
                   for name, field, seconds in watchdogs)
    recommended = recommended_watchdog_s(
        histogram, tail, period_s, rules.fires_per_hour_limit / rules.recommendation_margin,
        measured_s)
    return HostCheck(period_s=float(period_s), wakeups=histogram.total,
                     measured_s=float(histogram.total * period_s if measured_s is None
                                      else measured_s),
                     quantiles_us={k: quantile_us(histogram, q) for k, q in QUANTILES.items()},
                     max_us=float(histogram.max_us), tail=tail, watchdogs=checks,
                     holds=all(c.held for c in checks), recommended_s=recommended,
                     recommended_periods=int(round(recommended / period_s)))
