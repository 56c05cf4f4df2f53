"""A paced (real-time) HIL pitch test over SocketCAN, at the period the CI guest holds.

The emulator paces itself to the wall clock (``emulate-rig --mode paced``) and the
harness paces its Drake Simulator to real time; nothing waits for the other.  In
user-mode-linux (one virtual CPU for both processes) one period of harness plus
emulator costs about 2-3.5 ms, so 1-3 ms periods miss their deadlines there and
5 ms is the fastest that holds (``benchmarks/hil_paced_period.py`` measures it).
The paper's gains need a period of 2 ms or less; at 5 ms the test uses
``designed_sampled_5ms`` and checks the loop against simulations of the same
period, not against the paper's 1 kHz bounds.

Paced, rig and harness run on clocks of their own.  The emulator integrates each
period as it starts, with the newest command, and publishes the state at the
period's end at once, as in lock-step; so, whatever the phase of the two clocks, a
paced loop that keeps time reads feedback about as fresh as lock-step's (measured
with no wait for the feedback at all: pitch error RMS 0.0056 deg, the simulation
without latency 0.0037).  A real drive controller publishes what it measured at its
tick, and its loop's delay is the host's turnaround plus the bus.
When the machine leaves a process unscheduled, the rig falls behind and catches up
with two periods on one held command, and the harness carries its estimate over
periods without feedback; each such glitch shows as a spike of 0.1-0.4 deg lasting
a few periods.  So the largest pitch error, and the RMS too, measure the machine's
scheduling as much as the loop: the RMS grows with the number of glitches, and how
glitchy the guest is varies from hour to hour (completed runs in one batch: 16-77
periods without fresh feedback, RMS 0.023-0.066 deg; in a later one: 67-98 periods,
RMS 0.060-0.134, once above the one-period simulation's 0.108).  The test holds the
median pitch error after the settling second, which glitches in a minority of the
periods barely move, below the median of the simulation whose feedback is always
one period old: a paced loop whose median is worse has lost a period
systematically.  The largest error is held below the simulation's with three
periods of latency, the longest feedback age the 3-period watchdog lets a completed
run reach.  Measured at 5 ms over 4 s (median / RMS / max pitch error after 1 s,
deg): simulation without latency 0.002 / 0.004 / 0.013, one period late 0.111 /
0.108 / 0.152, two 0.221 / 0.215 / 0.303, three 0.246 / 0.58 / 1.65; paced runs
over the in-process ``virtual`` bus natively: median 0.004-0.010, RMS 0.006-0.053,
max 0.048-0.39 (with two CPU hogs beside them, 87-116 periods without fresh
feedback: median 0.008-0.022, RMS 0.043-0.058); paced runs in the guest: max
0.15-0.65, and in the one completed run whose median was taken, median 0.0047,
RMS 0.023, max 0.155 (28 periods without fresh feedback).

Even at 5 ms the guest's single CPU now and then leaves one process unscheduled
for 10-20 ms, three or four periods, and a 3-period watchdog trips: a quarter of
the 4-s runs measured complete (14 of 57, in batches from 0 of 12 to 7 of 12,
depending on the hour).  So the test asserts what holds either way (paced,
never ahead of the wall clock; the bookkeeping; a clean end with the drives off)
and compares with the simulation when the run completes; it prints the figures.
How well the guest keeps time is a measurement: ``benchmarks/hil_paced_period.py``.
Measured again after the control period got cheaper (``--repeats 10``): 2 ms with
``designed_sampled_2ms`` completed 0 of 10 runs, with SCHED_FIFO for both loops too
(the harness's loop alone takes 1-1.5 ms of the guest's CPU a period), and 5 ms 2 of
10; so the test stays at 5 ms.
"""

import json
import math
import os

import numpy as np
import pytest

from hil_support import ROOT, rig_file_variant, socketcan_rig
from wdpr_hil.cli import app as cli
from wdpr_hil.config.bus_writer import write_bus_with_watchdogs
from wdpr_hil.log.mcap_log import read_run_log

pytestmark = pytest.mark.socketcan

PACED_PERIOD_S = float(os.environ.get("WDPR_PACED_PERIOD_S", "0.005"))
GAINS = ROOT / "rigs" / "gains" / "designed_sampled_5ms.yaml"
DURATION_S = 4.0
# The watchdogs of the run, control periods: the shipped buses' 3 (3 ms at the rig's 1 ms),
# here 3 periods of the test's period, in a copy of the bus given to both with --bus.
WATCHDOG_PERIODS = 3


def _run(tmp_path, target, extra, name=None):
    out = tmp_path / (name or target)
    args = ["pitch-test", "--target", target, "--gains", str(GAINS), "--period",
            repr(PACED_PERIOD_S), "--duration", repr(DURATION_S), "--out", str(out), "--quiet",
            # the guest is slow: reports are tested natively; and with one CPU the host
            # probe would run before and after the loop (docs/hil.md): off
            "--no-report", "--host-probe", "off"]
    assert cli.main(args + extra) == 0
    return json.loads((out / "summary.json").read_text())


def _pitch_error_median(out, settle_s):
    """Median |pitch error| (deg) after ``settle_s`` (s), from the run's log in ``out``."""
    errors = read_run_log(out / "run.mcap").groups["/pose_error"]
    pitch = np.abs(errors.values[:, errors.field_names.index("pitch_deg")])
    return float(np.median(pitch[errors.times_s >= settle_s]))


def test_paced_hil_pitch_test_keeps_real_time(tmp_path):
    watchdog_s = WATCHDOG_PERIODS * PACED_PERIOD_S
    bus = tmp_path / "imac_fd_paced.yaml"
    write_bus_with_watchdogs(ROOT / "rigs" / "can" / "imac_fd.yaml", bus, watchdog_s,
                             watchdog_s)
    with socketcan_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml", tmp_path, "paced",
                       PACED_PERIOD_S, bus=bus) as rig_handle:
        hil = _run(tmp_path, "hil", ["--bus", str(bus), "--mode", "paced",
                                     "--connect-timeout", "60",
                                     "--can-interface", "socketcan",
                                     "--can-channel", rig_handle.channel])
    assert rig_handle.wait(30)
    bus = hil["bus"]
    print(f"\npaced HIL at {PACED_PERIOD_S * 1e3:g} ms: {hil['stop_reason']}\n"
          f"{json.dumps(bus, indent=1)}")
    assert "Traceback" not in rig_handle.output()
    periods = bus["periods"]
    # (one, when the guest stalls the harness between enabling the drives and its first
    # period for longer than the rig's 3-period command watchdog)
    assert periods >= 1
    # it ends cleanly: completed, or one of the watchdogs, with the drives off
    completed = hil["stop_reason"] == "completed"
    assert completed or hil["stop_reason"].startswith("stopped: "), hil["stop_reason"]
    if not completed:
        assert "drives disabled" in hil["stop_reason"]
    assert "drives disabled by the host" in rig_handle.output() or \
        "FAULT" in rig_handle.output()
    # paced: never ahead of the wall clock, and every period's timing is in the summary
    # (how well the guest keeps time is measured by benchmarks/hil_paced_period.py,
    # not asserted here); one period has no period-to-period time
    assert hil["realtime_factor"] <= 1.05
    for key in ("period_jitter_median_s", "period_jitter_p99_s", "period_jitter_max_s"):
        if periods >= 2:
            assert bus[key] is not None and math.isfinite(bus[key])
        else:
            assert bus[key] is None
    assert 0 <= bus["deadline_misses"] <= periods
    assert bus["rig_checksum_errors"] == 0 and bus["bad_checksum"] == 0
    if completed:
        assert periods == pytest.approx(DURATION_S / PACED_PERIOD_S, abs=2)
        # the pose measured one period late, and three periods late
        runs = {"paced HIL": (hil, tmp_path / "hil")}
        for periods_late in (1, 3):
            name = f"sim_{periods_late}_periods_late"
            rig = rig_file_variant(tmp_path, sensor={"latency_periods": periods_late})
            runs[name] = (_run(tmp_path, "sim", ["--rig", str(rig)], name=name),
                          tmp_path / name)
            assert runs[name][0]["stop_reason"] == "completed"
        median = {name: _pitch_error_median(out, summary["settle_s"])
                  for name, (summary, out) in runs.items()}
        print("pitch error median / RMS / max (deg): " + ", ".join(
            f"{name} {median[name]:.4f} / {summary['pose_error_rms']['pitch_deg']:.4f} / "
            f"{summary['pose_error_max']['pitch_deg']:.4f}"
            for name, (summary, _) in runs.items()))
        assert median["paced HIL"] < median["sim_1_periods_late"]
        assert (hil["pose_error_max"]["pitch_deg"]
                < runs["sim_3_periods_late"][0]["pose_error_max"]["pitch_deg"])
