"""A paced run's timing block (issue 21, items 2, 4 and 7): the host's and the harness's
figures side by side, the host probe where cyclictest is missing, the pre-flight's
warning of a watchdog shorter than the host's p99.99, and the hygiene steps, on
synthetic figures (no timed assertion); the loop's allocations by tracemalloc."""

import gc
import io
import math
import os

import numpy as np
import pytest
from numpy.testing import assert_allclose

from test_check_host import _histogram   # a cyclictest histogram of given latencies
from wdpr_hil import defaults
from wdpr_hil.can.host_link import LinkStatistics
from wdpr_hil.config.host_check import load_host_check
from wdpr_hil.config.rig import load_rig
from wdpr_hil.runs import cyclictest, host_probe
from wdpr_hil.runs.cyclictest import fifo_permission_hint
from wdpr_hil.runs.hil import _paced_timing
from wdpr_hil.runs.host_check import check_host
from wdpr_hil.runs.host_probe import AROUND, BESIDE, HostProbe, preflight_warnings, probe_placement
from wdpr_hil.runs.loop_timing import harness_figures, host_figures
from wdpr_hil.runs.rt_hygiene import (AllocatedBlocks, HygieneStep, heap_frozen, locked_memory,
                                      pinned_to, scheduling_step)

RULES = load_host_check(defaults.resolve_input("host_check", defaults.DEFAULT_HOST_CHECK))
RIG = load_rig(defaults.resolve_input("rig", defaults.DEFAULT_RIG))
PERIOD_S = 0.001
# The histograms' resolution: the harness's quantiles are the centres of 1-us bins.
HALF_BIN_US = 0.5


def _stats(latencies_s, period_s=PERIOD_S):
    """LinkStatistics of periods that started ``latencies_s`` (s) late against a paced
    schedule (each period's event due at t + half a period)."""
    stats = LinkStatistics()
    last = None
    for k, late in enumerate(latencies_s):
        t = k * period_s
        now = t + 0.5 * period_s + late
        stats.start_period(now, last, 0.0, t, period_s, paced=True)
        last = now
    return stats


# ---- the figures, side by side ------------------------------------------------------

def test_host_figures_from_cyclictest():
    latencies = [20] * 9980 + [500] * 16 + [1500] * 3 + [4000]
    h = host_figures(_histogram(latencies), PERIOD_S, measured_s=10.0)
    q = h["wake_up_latency_us"]
    assert (q["p50"], q["p99"], q["p99.9"], q["max"]) == (20.0, 20.0, 500.0, 4000.0)
    assert h["late_periods"] == 4            # later than one period: 3 at 1.5 ms, 1 at 4 ms
    assert_allclose(h["longest_gap_s"], PERIOD_S + 4000e-6, rtol=1e-12)
    assert h["period_jitter_us"] is None     # cyclictest's histogram has no gaps
    assert sum(h["histogram"]["count"]) == 10000
    assert h["histogram"]["latency_us"] == [20.0, 500.0, 1500.0, 4000.0]


def test_harness_figures_from_the_period_starts():
    latencies_s = np.array([20e-6] * 980 + [300e-6] * 18 + [1500e-6, 4000e-6])
    h = harness_figures(_stats(latencies_s), PERIOD_S)
    q = h["wake_up_latency_us"]
    assert_allclose([q["p50"], q["p99"], q["max"]], [20, 300, 4000], atol=HALF_BIN_US)
    assert h["wakeups"] == 1000
    assert h["late_periods"] == 2            # the deadline misses: later than one period
    # the longest gap: the 4-ms late period after the 1.5-ms late one, a period later
    assert_allclose(h["longest_gap_s"], PERIOD_S + 4000e-6 - 1500e-6, atol=1e-9)
    assert_allclose(h["period_jitter_us"]["max"], 4000 - 1500, atol=HALF_BIN_US)
    assert sum(h["histogram"]["count"]) == 1000


def test_a_period_a_few_us_early_counts_as_on_time():
    # the Simulator's real-time origin is set just before the link's clock starts
    h = harness_figures(_stats([-3e-6, 10e-6]), PERIOD_S)
    assert h["wake_up_latency_us"]["p50"] == pytest.approx(0.5)   # bin 0's centre
    assert h["late_periods"] == 0


# ---- where the probe runs -------------------------------------------------------------

def test_the_probe_runs_beside_the_loop_where_a_cpu_is_left_else_around_it():
    assert probe_placement({0, 1}, 0) == (BESIDE, 1)
    assert probe_placement({0, 1, 2, 3}, 0) == (BESIDE, 3)
    assert probe_placement({0}, 0) == (AROUND, 0)
    assert probe_placement({0, 1, 2}, 0, asked_cpu=2) == (BESIDE, 2)
    assert probe_placement({0, 1}, 0, around=True) == (AROUND, 0)
    with pytest.raises(ValueError, match="the loop's own CPU"):
        probe_placement({0, 1}, 0, asked_cpu=0)


# ---- no cyclictest --------------------------------------------------------------------

def test_without_cyclictest_the_run_goes_on_and_says_the_host_was_not_measured(monkeypatch):
    monkeypatch.setattr(cyclictest.shutil, "which", lambda name: None)
    stream = io.StringIO()
    probe = HostProbe(RIG, RULES, priority=10, before_s=1.0, cpus={0, 1}, stream=stream)
    probe.run_before()
    probe.start_beside(1.0)
    timing = _paced_timing(probe, _stats([20e-6] * 10), PERIOD_S, [])
    host = timing["host"]
    assert host["measured"] is False
    assert "rt-tests" in host["reason"] and "host not measured" in host["reason"]
    assert timing["preflight"]["measured"] is False and "rt-tests" in timing["preflight"]["reason"]
    assert timing["harness"]["measured"] is True
    assert timing["harness_minus_host_us"] is None
    # said once on stderr, naming the package
    assert stream.getvalue().count("host not measured") == 1
    assert "rt-tests" in stream.getvalue()


def test_the_probe_before_and_after_the_loop_merges_both(monkeypatch):
    runs = iter([_histogram([20] * 100 + [700]), _histogram([30] * 100 + [900])])

    class FakeRun:
        def __init__(self, plan, histfile=None):
            self.plan, self.measured_s = plan, 0.1

        def wait(self):
            return next(runs)

    monkeypatch.setattr(host_probe, "start_cyclictest", FakeRun)
    probe = HostProbe(RIG, RULES, priority=0, before_s=0.1, cpus={0}, stream=io.StringIO())
    probe.run_before()
    probe.start_beside(1.0)      # nothing beside: one CPU
    host = probe.finish()
    assert host["placement"] == AROUND and host["cpu"] == 0
    assert host["wakeups"] == 202 and host["wake_up_latency_us"]["max"] == 900
    assert host["scheduling"] == "SCHED_OTHER"
    assert_allclose(host["measured_s"], 0.2)


# ---- the pre-flight's warning ---------------------------------------------------------

def _check(latencies_us, watchdog_s):
    watchdogs = [("host feedback timeout", "feedback_timeout_s", watchdog_s),
                 ("rig command timeout", "command_timeout_s", watchdog_s)]
    return check_host(_histogram(latencies_us), PERIOD_S, watchdogs, RULES, measured_s=10.0)


def test_the_preflight_warns_of_a_watchdog_shorter_than_the_hosts_p9999():
    # 10,000 wake-ups, 2 of them 2.5 ms late: the p99.99 is 2.5 ms
    latencies = [20] * 9998 + [2500] * 2
    warnings = preflight_warnings(_check(latencies, 0.003))
    assert len(warnings) == 2
    assert "feedback_timeout_s" in warnings[0] and "3 ms" in warnings[0]
    assert "2500 us" in warnings[0] and "--write-bus" in warnings[0]
    # a watchdog that a 2.5-ms late wake-up does not outlast (W - P >= 2.5 ms): none
    assert preflight_warnings(_check(latencies, 0.0035)) == []
    # one late wake-up in 10,000 is above the p99.99: none either
    assert preflight_warnings(_check([20] * 9999 + [2500], 0.003)) == []


# ---- hygiene --------------------------------------------------------------------------

def _fields(step):
    assert isinstance(step, HygieneStep)
    d = step.as_dict()
    assert set(d) == {"step", "took_effect", "detail", "why_not"}
    assert isinstance(d["took_effect"], bool)
    # a step that did not take effect says why, one that did says what it did
    assert (d["detail"] if d["took_effect"] else d["why_not"])
    return d


def test_mlockall_is_reported_and_undone():
    with locked_memory() as step:
        d = _fields(step)
        assert d["step"] == "mlockall"
        if os.geteuid() == 0:   # CI runs as root: permitted
            assert d["took_effect"] and "KiB locked" in d["detail"]
        else:
            assert "ulimit -l" in d["why_not"] or d["took_effect"]
    with open("/proc/self/status") as status:
        locked = [line for line in status if line.startswith("VmLck:")]
    assert locked == [] or int(locked[0].split()[1]) == 0


def test_the_frozen_heap_is_checked():
    gc.unfreeze()
    assert not heap_frozen().took_effect
    try:
        gc.freeze()
        d = _fields(heap_frozen())
        assert d["took_effect"] and "gc.freeze()" in d["detail"]
    finally:
        gc.unfreeze()


def test_the_loop_thread_is_pinned_for_the_block_only():
    former = os.sched_getaffinity(0)
    cpu = min(former)
    with pinned_to(cpu) as step:
        d = _fields(step)
        assert d["took_effect"] and os.sched_getaffinity(0) == {cpu}
    assert os.sched_getaffinity(0) == former
    with pinned_to(None) as step:
        assert not _fields(step)["took_effect"]


def test_sched_fifo_not_permitted_says_how_to_permit_it():
    assert not _fields(scheduling_step(0, False, ""))["took_effect"]
    assert _fields(scheduling_step(10, True, ""))["took_effect"]
    hint = fifo_permission_hint(10, PermissionError(1, "Operation not permitted"))
    d = _fields(scheduling_step(10, False, hint))
    assert not d["took_effect"]
    assert "CAP_SYS_NICE" in d["why_not"] and "ulimit -r 10" in d["why_not"]


def test_the_blocks_a_loop_keeps_are_counted():
    kept = []
    with AllocatedBlocks() as blocks:
        for _ in range(1000):
            kept.append([0.0])   # a list and a float each: 2 blocks a period
    d = _fields(blocks.step(1000))
    assert not d["took_effect"] and "blocks a period" in d["why_not"]
    with AllocatedBlocks() as blocks:
        pass
    assert _fields(blocks.step(1000))["took_effect"]


def test_the_loop_keeps_almost_nothing_a_period():
    from wdpr_hil.cli.tables import load_or_build_table
    from wdpr_hil.config.desired_motion import load_desired_motion
    from wdpr_hil.config.gains import load_gains
    from wdpr_hil.runs.loop_allocation import measure_loop_allocation
    gains = load_gains(defaults.resolve_input("gains", defaults.DEFAULT_GAINS))
    trajectory = load_desired_motion(
        defaults.resolve_input("trajectory", defaults.PITCH_TRAJECTORY), RIG)
    table, _ = load_or_build_table(RIG, trajectory, stream=io.StringIO())
    out = measure_loop_allocation(RIG, gains, trajectory, 500, table)
    print(out)
    assert out["periods"] == 500
    assert math.isfinite(out["bytes_per_period"]) and out["peak_above_start_bytes"] >= 0
    # measured 3 bytes a period over 1000 (benchmarks/hil_loop_allocation.py), most of it
    # the logger's buffers; a loop that appended one Python float to a list each period
    # would keep 32 (a 24-byte float and an 8-byte pointer)
    assert abs(out["bytes_per_period"]) < 32
