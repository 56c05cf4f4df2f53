# The rules of `wdpr-hil check-host`: how cyclictest measures the host's wake-up latency,
# how its tail is extrapolated to an hour, and when a watchdog counts as held
# (wdpr_hil/config/host_check.py; wdpr_hil/runs/host_check.py says how each is used).
name: check_host
# Measurement time when --duration is not given, s (the issue's 30-s measurement: 30,000
# wake-ups at 1 ms, enough for a p99.9 from 30 samples).
duration_s: 30.0
# Longest latency cyclictest bins (1-us bins, `-h`), us; a later wake-up is counted as an
# overflow at the measured maximum (50 ms: 50 periods at 1 ms, above any watchdog worth
# recommending; the issue measured a 5.6-ms maximum here).
histogram_range_us: 50000
# Quantile above which the tail is fitted with an exponential, 1 (0.999: the stalls of the
# scheduler and the hypervisor, not the cache and interrupt noise of the bulk below p99).
tail_quantile: 0.999
# Fewest wake-ups the tail fit uses: with fewer above tail_quantile (a short run) the
# threshold is lowered to the latency this many wake-ups exceed (10: a mean excess within
# about 30 % of the true one).
min_tail_samples: 10
# Expected watchdog firings an hour below which a watchdog counts as held, 1/h (1: at most
# one stopped run an hour from the host alone).
fires_per_hour_limit: 1.0
# Margin of a recommended watchdog: its expected firings an hour are at most
# fires_per_hour_limit over this factor, 1 (10: the estimate may be 10 times low).
recommendation_margin: 10.0
# Length of the host probe of a paced HIL run before its loop (the pre-flight's p99.99,
# on the loop's CPU at the loop's priority) and, where no CPU is left to probe on beside
# the loop, again after it, s (10: 10,000 wake-ups at 1 ms, so its p99.99 is about the
# largest of them; `pitch-test --host-probe-before S` sets another).
run_probe_before_s: 10.0
