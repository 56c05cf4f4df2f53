"""A paced (real-time) HIL pitch test over SocketCAN, at the period the CI guest holds.

The emulator paces itself to the wall clock (``emulate-rig --mode paced``) and the
harness paces its Drake Simulator to real time; nothing waits for the other.  In
user-mode-linux (one virtual CPU for both processes) one period of harness plus
emulator costs about 2-3.5 ms, so 1-3 ms periods miss their deadlines there and
5 ms is the fastest that holds (``benchmarks/hil_paced_period.py`` measures it).
The paper's gains need a period of 2 ms or less; at 5 ms the test uses
``designed_sampled_5ms`` and checks the loop against simulations of the same
period, not against the paper's 1 kHz bounds.

Paced, rig and harness run on clocks of their own.  While both keep time, the
feedback the controller reads is the rig's answer to the command just sent, or,
when the rig's tick falls outside the quarter period the harness waits, the one
before: zero or one period of sensor latency, depending on the clocks' phase.
When the machine leaves a process unscheduled, the rig falls behind and catches up
with two periods on one held command, and the harness carries its estimate over
periods without feedback; each such glitch shows as a spike of 0.1-0.4 deg lasting
a few periods.  So the largest pitch error measures the machine's scheduling, not
the loop, and the test compares the RMS pitch error after the settling second,
which a few glitches barely move, with the simulation whose feedback is always two
periods old: one period later than a paced loop gets at its worst phase.  A paced
loop that tracks worse than that has a systematic extra period of delay, i.e. its
pacing is broken.  Measured at 5 ms over 4 s (simulation RMS / max pitch error,
deg): no latency 0.004 / 0.013, one period 0.108 / 0.152, two periods 0.215 /
0.303, three periods 0.58 / 1.65; the six of ten paced runs in the guest that
completed: RMS 0.023-0.066, max 0.15-0.40, with 16-77 periods without fresh
feedback (over the in-process ``virtual`` bus natively: RMS 0.006-0.053, max
0.048-0.39).

Even at 5 ms the guest's single CPU now and then leaves one process unscheduled
for 10-20 ms, three or four periods, and a 3-period watchdog trips: about half of
the 4-s runs measured complete.  So the test asserts what holds either way (paced,
never ahead of the wall clock; the bookkeeping; a clean end with the drives off)
and compares with the simulation when the run completes; it prints the figures.
How well the guest keeps time is a measurement: ``benchmarks/hil_paced_period.py``.
"""

import json
import math
import os

import pytest

from hil_support import ROOT, rig_file_variant, socketcan_rig
from wdpr_hil import cli

pytestmark = pytest.mark.socketcan

PACED_PERIOD_S = float(os.environ.get("WDPR_PACED_PERIOD_S", "0.005"))
GAINS = ROOT / "rigs" / "gains" / "designed_sampled_5ms.yaml"
DURATION_S = 4.0


def _run(tmp_path, target, extra):
    out = tmp_path / target
    args = ["pitch-test", "--target", target, "--gains", str(GAINS), "--period",
            repr(PACED_PERIOD_S), "--duration", repr(DURATION_S), "--out", str(out), "--quiet",
            "--no-report"]  # the guest is slow; reports are tested natively
    assert cli.main(args + extra) == 0
    return json.loads((out / "summary.json").read_text())


def test_paced_hil_pitch_test_keeps_real_time(tmp_path):
    with socketcan_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml", tmp_path, "paced",
                       PACED_PERIOD_S) as rig_handle:
        hil = _run(tmp_path, "hil", ["--mode", "paced", "--connect-timeout", "60",
                                     "--can-interface", "socketcan",
                                     "--can-channel", rig_handle.channel])
    assert rig_handle.wait(30)
    bus = hil["bus"]
    print(f"\npaced HIL at {PACED_PERIOD_S * 1e3:g} ms: {hil['stop_reason']}\n"
          f"{json.dumps(bus, indent=1)}")
    assert "Traceback" not in rig_handle.output()
    periods = bus["periods"]
    assert periods >= 2  # (a watchdog needs a few periods to trip)
    # it ends cleanly: completed, or one of the watchdogs, with the drives off
    completed = hil["stop_reason"] == "completed"
    assert completed or hil["stop_reason"].startswith("stopped: "), hil["stop_reason"]
    if not completed:
        assert "drives disabled" in hil["stop_reason"]
    assert "drives disabled by the host" in rig_handle.output() or \
        "FAULT" in rig_handle.output()
    # paced: never ahead of the wall clock, and every period's timing is in the summary
    # (how well the guest keeps time is measured by benchmarks/hil_paced_period.py,
    # not asserted here)
    assert hil["realtime_factor"] <= 1.05
    for key in ("period_jitter_median_s", "period_jitter_p99_s", "period_jitter_max_s"):
        assert bus[key] is not None and math.isfinite(bus[key])
    assert 0 <= bus["deadline_misses"] <= periods
    assert bus["rig_checksum_errors"] == 0 and bus["bad_checksum"] == 0
    if completed:
        assert periods == pytest.approx(DURATION_S / PACED_PERIOD_S, abs=2)
        # the pose measured two periods late: one period more than a paced loop's worst
        rig = rig_file_variant(tmp_path, sensor={"latency_periods": 2})
        sim = _run(tmp_path, "sim", ["--rig", str(rig)])
        assert sim["stop_reason"] == "completed"
        print(f"pitch error RMS / max (deg): paced HIL {hil['pose_error_rms']['pitch_deg']:.4f}"
              f" / {hil['pose_error_max']['pitch_deg']:.4f}, simulation with two periods of "
              f"latency {sim['pose_error_rms']['pitch_deg']:.4f} / "
              f"{sim['pose_error_max']['pitch_deg']:.4f}")
        assert hil["pose_error_rms"]["pitch_deg"] < sim["pose_error_rms"]["pitch_deg"]
