"""``wdpr-hil check-host``: cyclictest's histogram read, the hour counts and the verdict
on synthetic histograms, the bus file it writes, and a short live run where rt-tests is
installed (CI installs it: scripts/install.sh)."""

import gzip
import json
import math
import re
import shutil

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hil_support import ROOT
from wdpr_hil import defaults
from wdpr_hil.cli import app as cli
from wdpr_hil.config.bus import load_bus
from wdpr_hil.config.bus_writer import write_bus_with_watchdogs
from wdpr_hil.config.host_check import load_host_check
from wdpr_hil.runs import cyclictest
from wdpr_hil.runs.cyclictest import CyclictestError, LatencyHistogram, parse_histogram
from wdpr_hil.runs.host_check import (check_host, count_above, expected_per_hour, fit_tail,
                                      quantile_us, recommended_watchdog_s)

# cyclictest -q -t 1 -i 1000 -D 5 -h 10000 --histfile=F --default-system -a 0 -p 10
# --policy=fifo -m, captured on the project's 2-core development VM (rt-tests 2.4).
SAMPLE = ROOT / "tests" / "data" / "cyclictest_histogram_1ms_5s.txt.gz"
RULES = load_host_check(defaults.resolve_input("host_check", defaults.DEFAULT_HOST_CHECK))
HAS_CYCLICTEST = shutil.which("cyclictest") is not None


def _histogram(latencies_us, range_us=10000):
    """A histogram of the given wake-up latencies (us), binned as cyclictest bins them."""
    latencies_us = np.asarray(latencies_us, dtype=int)
    inside = latencies_us[latencies_us < range_us]
    return LatencyHistogram(counts=np.bincount(inside, minlength=range_us),
                            overflows=int(np.sum(latencies_us >= range_us)),
                            min_us=int(latencies_us.min()),
                            avg_us=float(latencies_us.mean()), max_us=int(latencies_us.max()))


# ---- parsing ---------------------------------------------------------------------------

def test_the_stored_sample_is_read_as_cyclictest_summarises_it():
    text = gzip.decompress(SAMPLE.read_bytes()).decode()
    h = parse_histogram(text, source=SAMPLE)
    summary = dict(re.findall(r"# (Total|Max Latencies|Min Latencies): (\d+)", text))
    assert h.counts.size == 10000
    assert int(h.counts.sum()) == int(summary["Total"]) == 4992
    assert h.overflows == 0 and h.total == 4992
    assert h.max_us == int(summary["Max Latencies"]) == 6668
    assert h.min_us == int(summary["Min Latencies"]) == 6
    # its largest binned latency is the maximum (no overflows)
    assert np.flatnonzero(h.counts)[-1] == h.max_us
    assert quantile_us(h, 0.5) < 50 < 1000 < quantile_us(h, 1.0) == 6668


@pytest.mark.parametrize("text, message", [
    ("", "not a cyclictest histogram"),
    ("000000 000001\n# Total: 000000001\n", "not a cyclictest histogram"),
    ("000000 000001 000003\n", "expected 'BIN COUNT' of one thread"),
    ("000000 000002\n# Total: 000000001\n# Min Latencies: 00000\n# Avg Latencies: 00000\n"
     "# Max Latencies: 00000\n# Histogram Overflows: 00000\n", "is not the sum of the bins"),
])
def test_a_bad_histogram_is_refused_naming_the_file(text, message):
    with pytest.raises(CyclictestError, match=message) as err:
        parse_histogram(text, source="histogram.txt")
    assert "histogram.txt" in str(err.value)


def test_a_missing_cyclictest_names_rt_tests_and_how_to_install_it(monkeypatch, capsys):
    monkeypatch.setattr(cyclictest.shutil, "which", lambda name: None)
    assert cli.main(["check-host", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "rt-tests" in err and "apt-get install rt-tests" in err
    assert "Errno" not in err


# ---- the hour counts and the verdict -----------------------------------------------------

def test_hour_counts_scale_the_measured_rate_and_follow_an_exponential_tail():
    """30,000 wake-ups at 1 ms (30 s): a bulk at 20 us and an exponential tail of mean
    excess 500 us above 100 us holding 1 % of them, drawn at its quantiles (no noise)."""
    n, tail_n, beta = 30000, 300, 500.0
    tail = 100 + beta * -np.log1p(-(np.arange(tail_n) + 0.5) / tail_n)
    h = _histogram(np.concatenate([np.full(n - tail_n, 20), tail]))
    fit = fit_tail(h, 0.99, 10)
    # the threshold is the 99 % quantile, the bulk's 20 us ... the tail starts at 100 us
    assert fit.threshold_us == 20.0 and fit.samples == tail_n
    # mean excess over 20 us: 80 + 500, within 2 % (the quantiles' mean, 1-us bins)
    assert_allclose(fit.mean_excess_us, 80 + beta, rtol=0.02)
    per_hour = 3600 / 1e-3
    # inside the measurement: the measured rate, scaled to the hour
    x = 600.0
    estimate, measured, model = expected_per_hour(h, fit, 1e-3, x)
    assert measured == count_above(h, x) / (n * 1e-3) * 3600
    assert estimate == max(measured, model)
    # past the maximum: nothing measured, the model's exp(-(x - u) / beta)
    x = 20000.0
    estimate, measured, model = expected_per_hour(h, fit, 1e-3, x)
    assert measured == 0.0
    assert_allclose(estimate, tail_n / n * math.exp(-(x - 20) / fit.mean_excess_us) * per_hour,
                    rtol=1e-12)


def test_the_verdict_and_the_recommended_watchdog():
    """A host whose wake-ups come at most 2.5 ms late, 50 times in 30,000: 3-ms watchdogs
    (outlasted past 2 ms) fire, and the watchdog recommended is the smallest whole number
    of periods that the estimate says outlasts under 0.1 wake-ups an hour."""
    n = 30000
    stalls = np.linspace(1500, 2500, 50)
    h = _histogram(np.concatenate([np.full(n - stalls.size, 15), stalls]))
    watchdogs = [("host feedback timeout", "feedback_timeout_s", 0.003),
                 ("rig command timeout", "command_timeout_s", 0.003)]
    check = check_host(h, 1e-3, watchdogs, RULES)
    assert not check.holds
    assert all(not w.held and w.measured_per_hour > 0 for w in check.watchdogs)
    target = RULES.fires_per_hour_limit / RULES.recommendation_margin
    periods = check.recommended_periods
    assert check.recommended_s == pytest.approx(periods * 1e-3, rel=1e-12)
    # past the measured maximum, and the smallest such multiple of the period
    assert (periods - 1) * 1e-3 * 1e6 >= h.max_us
    assert expected_per_hour(h, check.tail, 1e-3, (periods - 1) * 1e3)[0] < target
    assert expected_per_hour(h, check.tail, 1e-3, (periods - 2) * 1e3)[0] >= target
    # with the recommended watchdog, the host holds
    held = check_host(h, 1e-3, [("w", "f", check.recommended_s)], RULES)
    assert held.holds and held.watchdogs[0].per_hour < target


def test_a_quiet_host_holds_and_gets_the_shortest_watchdog():
    """Every wake-up within 30 us at 5 ms: the two-period minimum."""
    h = _histogram(np.full(30000, 12).tolist() + [30] * 30)
    assert recommended_watchdog_s(h, fit_tail(h, 0.999, 10), 5e-3, 0.1) == \
        pytest.approx(2 * 5e-3)
    assert check_host(h, 5e-3, [("w", "f", 0.015)], RULES).holds


def test_overflows_count_at_the_maximum():
    h = _histogram([10] * 990 + [20000] * 10, range_us=10000)
    assert h.overflows == 10 and h.total == 1000
    assert count_above(h, 9999) == 10 and quantile_us(h, 0.999) == 20000


# ---- the bus file it writes --------------------------------------------------------------

def test_write_bus_round_trip_keeps_comments_and_loads(tmp_path):
    out = tmp_path / "elsewhere" / "imac_fd_host.yaml"
    out.parent.mkdir()
    source = ROOT / "rigs" / "can" / "imac_fd.yaml"
    bus = write_bus_with_watchdogs(source, out, 0.012, 0.015, note="# why")
    assert bus.command_timeout.seconds == 0.012 and bus.feedback_timeout.seconds == 0.015
    original, copy = load_bus(source), load_bus(out)
    assert copy.dbc_path == original.dbc_path   # the DBC found from another folder
    for field in ("bitrate", "data_bitrate", "heartbeat_period_s", "lockstep_timeout_s",
                  "channels", "max_consecutive_frame_errors"):
        assert getattr(copy, field) == getattr(original, field)
    text = out.read_text()
    # every comment line of the source is kept, in order, and the note added
    comments = [line for line in source.read_text().splitlines() if line.startswith("#")]
    written = [line for line in text.splitlines() if line.startswith("#")]
    assert [c for c in written if c in comments] == comments
    assert text.count("# why") == 2


def test_write_bus_of_a_file_in_periods_writes_seconds(tmp_path):
    old = tmp_path / "old.yaml"
    text = (ROOT / "rigs" / "can" / "cia402_4x2.yaml").read_text()
    old.write_text(_in_periods(text).replace("eds: cia402_servo.eds",
                                             f"eds: {ROOT / 'rigs' / 'can' / 'cia402_servo.eds'}"))
    assert load_bus(old).command_timeout.periods == 3
    out = tmp_path / "new.yaml"
    bus = write_bus_with_watchdogs(old, out, 0.02, 0.02)
    assert bus.command_timeout.seconds == 0.02 and bus.feedback_timeout.periods is None
    assert "timeout_periods" not in out.read_text()


def _in_periods(text):
    """A bus file's text with its watchdogs in control periods (3), as files were written."""
    text = re.sub(r"^command_timeout_s: .*", "command_timeout_periods: 3", text, flags=re.M)
    return re.sub(r"^feedback_timeout_s: .*", "feedback_timeout_periods: 3", text, flags=re.M)


def test_the_paced_script_default_priority_is_the_one_measured():
    script = (ROOT / "scripts" / "paced_hil_native.sh").read_text()
    (priority,) = re.findall(r"^RT_PRIORITY=(\d+)$", script, re.M)
    assert int(priority) == defaults.PACED_REALTIME_PRIORITY


# ---- live -------------------------------------------------------------------------------

@pytest.mark.skipif(not HAS_CYCLICTEST, reason="cyclictest (rt-tests) is not installed; "
                                              "scripts/install.sh installs it")
def test_live_check_host_measures_writes_and_recommends(tmp_path, capsys):
    out = tmp_path / "host"
    bus_out = tmp_path / "bus.yaml"
    code = cli.main(["check-host", "--period", "0.001", "--duration", "1", "--json",
                     "--out", str(out), "--write-bus", "imac_fd", str(bus_out)])
    captured = capsys.readouterr()
    figures = json.loads(captured.out)
    assert code == (0 if figures["holds"] else 1)
    assert figures["period_s"] == 0.001 and figures["duration_s"] == 1
    # one second at 1 ms (cyclictest starts its clock after its first wake-up)
    assert 900 <= figures["wakeups"] <= 1001
    latency = figures["latency_us"]
    assert 0 <= latency["p50"] <= latency["p99"] <= latency["p99.9"] <= latency["p99.99"] \
        <= latency["max"]
    assert [w["field"] for w in figures["watchdogs"]] == ["feedback_timeout_s",
                                                         "command_timeout_s"]
    assert figures["recommended_watchdog_s"] >= 0.002
    assert json.loads((out / "host.json").read_text())["wakeups"] == figures["wakeups"]
    assert (out / "host_latency.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    parse_histogram((out / "cyclictest_histogram.txt").read_text())
    bus = load_bus(bus_out)
    assert bus.command_timeout.seconds == figures["recommended_watchdog_s"]
    assert bus.feedback_timeout.seconds == figures["recommended_watchdog_s"]
    # the scheduling asked for, or a line saying why not and how to permit it
    if figures["scheduling"] == "SCHED_OTHER":
        assert "CAP_SYS_NICE" in captured.err and "ulimit -r" in captured.err
    else:
        assert figures["scheduling"] == f"SCHED_FIFO {defaults.PACED_REALTIME_PRIORITY}"


def test_a_stall_that_made_cyclictest_skip_wake_ups_counts_per_wall_second():
    """cyclictest skips the wake-ups a stall made it miss: 1,000 wake-ups over 30 s of
    wall time (one 29-s stall) give the measured rate per 30 s, not per 1 s."""
    h = _histogram([10] * 999 + [29_000_000], range_us=10000)
    per_wakeups = expected_per_hour(h, None, 1e-3, 5000.0)[1]
    per_wall = expected_per_hour(h, None, 1e-3, 5000.0, measured_s=30.0)[1]
    assert per_wakeups == pytest.approx(3600.0 / 1.0)
    assert per_wall == pytest.approx(3600.0 / 30.0)
