"""Paced HIL natively across two processes, over python-can-remote on 127.0.0.1.

``scripts/paced_hil_native.sh`` starts ``wdpr-hil emulate-rig --mode paced`` with a
python-can-remote server in its process (on its ``virtual`` channel, bound to
127.0.0.1 on a free port), waits for the server to listen, runs ``wdpr-hil pitch-test
--target hil --mode paced --can-interface remote`` as a second process, and ends
both.  Here it runs for 3 s at 5 ms with ``designed_sampled_5ms``: a period that
holds on a loaded 2-core machine (at 1-2 ms a single 3-8 ms stall, which SCHED_FIFO does
not prevent on this kernel and VM, trips the 3-period watchdog; the figures are in
docs/hil.md). The emulator's log, written by its writer process, must be closed and
cover the session.

The tracking bounds are those of ``tests/test_hil_paced.py``, for the same reason:
paced, the feedback is about as fresh as lock-step's most of the time, with short
spikes where a process was left unscheduled.  The median pitch error after the
settling second must stay below that of the simulation whose pose is one period
late (a loop whose median is worse has lost a period systematically), and the
largest below that of the simulation three periods late (the longest feedback age
the 3-period watchdog lets a completed run reach).  Measured here over 3 s at 5 ms:
paced median / max 0.0038 / 0.092 deg; one period late 0.075 / 0.150; three periods
late max 0.95.
"""

import json
import math
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from hil_support import ROOT, rig_file_variant
from wdpr_hil.can.host_link import open_bus
from wdpr_hil.can.protocol import ImacProtocol
from wdpr_hil.can.remote_server import loopback_address
from wdpr_hil.cli import app as cli
from wdpr_hil.cli.emulate_rig import remote_address
from wdpr_hil.config.bus_writer import write_bus_with_watchdogs
from wdpr_hil.config.rig import load_rig
from wdpr_hil.errors import RigLinkError
from wdpr_hil.log.mcap_log import read_run_log

SCRIPT = ROOT / "scripts" / "paced_hil_native.sh"
PERIOD_S = 0.005
# The watchdogs of the run, control periods: the shipped buses' 3 (3 ms at the rig's 1 ms),
# here 3 periods of 5 ms, in a copy of the bus passed with the script's --bus.
WATCHDOG_PERIODS = 3
GAINS = ROOT / "rigs" / "gains" / "designed_sampled_5ms.yaml"
DURATION_S = 3.0
# The host probe before the loop (the pre-flight's), s: short, the test's run is.
PROBE_BEFORE_S = 1.0
HAS_CYCLICTEST = shutil.which("cyclictest") is not None


def _pitch_error_median(out, settle_s):
    """Median |pitch error| (deg) after ``settle_s`` (s), from the run's log in ``out``."""
    errors = read_run_log(out / "run.mcap").groups["/pose_error"]
    pitch = np.abs(errors.values[:, errors.field_names.index("pitch_deg")])
    return float(np.median(pitch[errors.times_s >= settle_s]))


def _simulate(tmp_path, periods_late):
    out = tmp_path / f"sim_{periods_late}_periods_late"
    rig = rig_file_variant(tmp_path, sensor={"latency_periods": periods_late})
    assert cli.main(["pitch-test", "--target", "sim", "--rig", str(rig), "--gains", str(GAINS),
                     "--period", repr(PERIOD_S), "--duration", repr(DURATION_S), "--out",
                     str(out), "--quiet", "--no-report"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "completed"
    return summary, out


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_script_runs_paced_hil_over_python_can_remote(tmp_path):
    out = tmp_path / "native"
    bus_file = tmp_path / "imac_fd_5ms.yaml"
    write_bus_with_watchdogs(ROOT / "rigs" / "can" / "imac_fd.yaml", bus_file,
                             WATCHDOG_PERIODS * PERIOD_S, WATCHDOG_PERIODS * PERIOD_S)
    env = dict(os.environ, PYTHON=sys.executable)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in
                                                      [os.environ.get("PYTHONPATH")] if p])
    proc = subprocess.run(["bash", str(SCRIPT), repr(DURATION_S), str(out), "--period",
                           repr(PERIOD_S), "--gains", str(GAINS), "--bus", str(bus_file),
                           "--host-probe-before", repr(PROBE_BEFORE_S)],
                          capture_output=True, text=True, timeout=300, env=env)
    print(proc.stdout, proc.stderr[-3000:])
    # every process the script started is gone once it returned
    pids = [int(p) for p in re.findall(r"(?:emulator|harness) pid (\d+)", proc.stdout)]
    assert len(pids) == 2, proc.stdout
    assert not [pid for pid in pids if _alive(pid)]
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    bus = summary["bus"]
    assert summary["stop_reason"] == "completed"
    assert bus["interface"] == "remote" and bus["mode"] == "paced"
    assert re.fullmatch(r"ws://127\.0\.0\.1:\d+/", bus["channel"]), bus["channel"]
    assert bus["periods"] == pytest.approx(DURATION_S / PERIOD_S, abs=2)
    assert 0 <= bus["deadline_misses"] <= bus["periods"]
    assert bus["bad_checksum"] == 0 and bus["rig_checksum_errors"] == 0
    assert bus["rig_fault"] == "NONE" and bus["feedback_received"] > 0
    for key in ("period_jitter_median_s", "period_jitter_p99_s", "period_jitter_max_s"):
        assert bus[key] is not None and math.isfinite(bus[key])
    assert summary["realtime_factor"] <= 1.05   # paced: never ahead of the wall clock
    assert "drives disabled by the host" in (out / "emulator.log").read_text()
    # the emulator's log, written by its writer process, closed (summary and footer) and
    # holding one /rig/timing row a period, enabled or not, up to the end of the session
    rig_log_bytes = (out / "rig_emulator.mcap").read_bytes()
    assert rig_log_bytes.endswith(b"\x89MCAP0\r\n")
    rig_log = read_run_log(out / "rig_emulator.mcap").groups
    status = rig_log["/rig/status"]
    enabled = status.times_s[status.values[:, status.field_names.index("state")] == 1]
    assert enabled[-1] - enabled[0] == pytest.approx(DURATION_S, abs=3 * PERIOD_S)
    assert rig_log["/rig/timing"].times_s.size >= enabled.size
    # the figures the script prints at the end
    assert "deadline misses" in proc.stdout and "period jitter" in proc.stdout
    _check_timing(summary["timing"], bus)
    # tracking, against the simulations with the pose one and three periods late
    late1, late1_out = _simulate(tmp_path, 1)
    late3, _ = _simulate(tmp_path, 3)
    median = _pitch_error_median(out, summary["settle_s"])
    median_late1 = _pitch_error_median(late1_out, late1["settle_s"])
    print(f"pitch error median / max (deg): native paced {median:.4f} / "
          f"{summary['pose_error_max']['pitch_deg']:.4f}, one period late "
          f"{median_late1:.4f} / {late1['pose_error_max']['pitch_deg']:.4f}, three late "
          f"max {late3['pose_error_max']['pitch_deg']:.4f}")
    assert median < median_late1
    assert summary["pose_error_max"]["pitch_deg"] < late3["pose_error_max"]["pitch_deg"]


def _check_timing(timing, bus):
    """summary.json's timing: the host and the harness side by side, the hygiene steps."""
    harness = timing["harness"]
    assert harness["measured"] and harness["wakeups"] == bus["periods"]
    assert harness["late_periods"] == bus["deadline_misses"]
    assert sum(harness["histogram"]["count"]) == harness["wakeups"]
    host = timing["host"]
    if not HAS_CYCLICTEST:   # the run works and says why the host was not measured
        assert not host["measured"] and "rt-tests" in host["reason"]
        return
    assert host["measured"], host
    if len(os.sched_getaffinity(0)) >= 3:   # beside the loop, on a CPU of its own
        assert host["placement"] == "beside the loop"
        assert host["cpu"] != host["loop_cpu"]
        # about as long as the loop ran (the start, and the stop after the disable)
        assert DURATION_S - 1 <= host["measured_s"] <= DURATION_S + 5
    else:   # 2 CPUs, the harness's and the emulator's: before and after, on the loop's
        assert host["placement"] == "before and after the loop"
        assert host["cpu"] == host["loop_cpu"]
        assert host["wakeups"] == pytest.approx(2 * PROBE_BEFORE_S / PERIOD_S, abs=4)
    for side in (host, harness):
        q = side["wake_up_latency_us"]
        assert 0 <= q["p50"] <= q["p99"] <= q["p99.9"] <= q["p99.99"] <= q["max"]
        assert side["longest_gap_s"] >= PERIOD_S * 0.5
    assert set(timing["harness_minus_host_us"]) == set(harness["wake_up_latency_us"])
    assert timing["preflight"]["measured"]
    assert timing["preflight"]["wakeups"] == pytest.approx(PROBE_BEFORE_S / PERIOD_S, abs=2)
    steps = {s["step"]: s for s in timing["hygiene"]}
    assert list(steps) == ["mlockall", "heap frozen", "CPU affinity", "SCHED_FIFO",
                           "no allocation in the loop"]
    for step in steps.values():
        assert step["detail"] if step["took_effect"] else step["why_not"]
    assert steps["heap frozen"]["took_effect"] and steps["CPU affinity"]["took_effect"]


def test_remote_server_only_on_loopback():
    assert loopback_address("127.0.0.1:0") == ("127.0.0.1", 0)
    assert loopback_address("[::1]:5") == ("::1", 5)
    assert remote_address("127.0.0.1") == ("127.0.0.1", 54701)
    for bad in ("0.0.0.0:54701", "192.168.1.2:54701", "example.org:1", "127.0.0.1:70000",
                "127.0.0.1", ":80"):
        with pytest.raises(ValueError):
            loopback_address(bad)
    with pytest.raises(SystemExit) as stop:   # refused by argparse, before anything runs
        cli.main(["emulate-rig", "--can-interface", "virtual", "--can-channel", "x",
                  "--serve-remote", "0.0.0.0:54701"])
    assert stop.value.code == 2


def test_no_server_is_a_rig_link_error():
    import socket
    with socket.socket() as s:   # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rig = load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml")
    with pytest.raises(RigLinkError, match="cannot open the CAN bus remote"):
        open_bus("remote", f"ws://127.0.0.1:{port}/", ImacProtocol(rig.dbc_path,
                                                                   rig.can.variant))
