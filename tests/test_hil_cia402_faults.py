"""The faults of a CiA 402 bus (issue 14 item 6) through the HIL run path: the pitch
test against the emulated drives (``wdpr-hil emulate-rig --bus cia402_4x2``), a fault
injected on the host side (``pitch-test --inject-fault``: stop-heartbeat@T, stop-sync@T,
nmt-stop=NODE@T) or in the drives (``emulate-rig --inject-fault``: drive-fault=NODE,
over-speed=NODE@T).  Each must end with every drive disabled, a clear message and a
complete log, of the harness and of the emulator.

Over python-can's ``virtual`` bus (the emulator in a thread); over SocketCAN the
user-mode-linux guest runs the shared pitch test only (its one CPU is the suite's
bottleneck), and the link-level tests of the same faults are in tests/test_cia402.py.
"""

import numpy as np
import pytest

from hil_support import (GAINS, HIL_CONNECT_TIMEOUT_S, PITCH, ROOT, rig_file_variant,
                         virtual_rig)
from wdpr_hil.can.cia402.drive_link import DriveLinkFaults
from wdpr_hil.can.cia402.power_state import PowerState
from wdpr_hil.cli import app as cli
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.errors import RigLinkError
from wdpr_hil.log.mcap_log import read_run_mcap
from wdpr_hil.runs.hil import HilSettings, run_hil
from wdpr_hil.runs.outputs import write_run_outputs
from wdpr_hil.runs.summary import summarize

ACCEPTANCE = ROOT / "rigs" / "acceptance" / "paper_section6.yaml"
FAULT_RUN_S = 2.0
FAULT_AT_S = 1.0
# The bus of these runs: cia402_4x2 with the lock-step watchdogs at 0.5 s of wall time
# (the bundled 3 s would outlast the 2-s runs: the harness steps faster than real time)
# and the harness's lock-step wait at 0.5 s, so that the drives' SYNC watchdog (0.5 s)
# speaks before the harness's own 3-period feedback timeout (1.5 s).
FAULT_BUS = {"lockstep_command_timeout_s": 0.5, "lockstep_timeout_s": 0.5}
ON = (PowerState.OPERATION_ENABLED, PowerState.QUICK_STOP_ACTIVE)


@pytest.fixture
def fault_rig(tmp_path):
    """A rig file on the CiA 402 bus of these runs."""
    return rig_file_variant(tmp_path, bus_name="cia402_4x2", bus=FAULT_BUS)


def _groups(path):
    return read_run_mcap(path)[0]


def _run(rig_path, tmp_path, plan=None, drive_faults=(), reset_faults=True,
         duration=FAULT_RUN_S):
    """The pitch test for ``duration`` s over virtual against the emulated drives:
    (result, summary, the harness's log groups, the emulator's handle)."""
    rig = load_rig(rig_path)
    tmp_path.mkdir(parents=True, exist_ok=True)
    with virtual_rig(rig_path, tmp_path, "lockstep", drive_faults=drive_faults) as handle:
        settings = HilSettings(interface=handle.interface, channel=handle.channel,
                               mode="lockstep",
                               connect_timeout_s=HIL_CONNECT_TIMEOUT_S,
                               reset_faults=reset_faults)
        try:
            result, bus = run_hil(rig, load_gains(GAINS), load_trajectory(PITCH), duration,
                                  load_acceptance(ACCEPTANCE), settings, plan, progress=None)
        finally:
            handle.wait(10.0)  # the emulator ends by itself once the link is closed
    summary = summarize(result, rig, load_gains(GAINS), load_trajectory(PITCH),
                        load_acceptance(ACCEPTANCE), duration, "rig", target="hil")
    summary["bus"] = bus
    write_run_outputs(tmp_path / "out", result, rig, summary, {"test": "cia402 fault"})
    return result, summary, _groups(tmp_path / "out" / "run.mcap"), handle


def _assert_log_complete_until(log, result, rig):
    """Every period up to the stop is in the harness's MCAP log, in order."""
    n_expected = int(round(result.simulated_s / rig.period_s)) + 1
    for topic, group in log.items():
        if topic.startswith("/run"):
            continue
        assert abs(len(group.times_s) - n_expected) <= 1, (topic, len(group.times_s))
        assert np.all(np.diff(group.times_s) > 0), topic


def _assert_every_drive_off(summary, handle):
    """Both ends agree: the harness read every drive's statusword after disabling and
    found none on, and the emulator's last logged period has none on either."""
    bus = summary["bus"]
    assert bus["drives_disabled"].startswith("all 8 disabled"), bus["drives_disabled"]
    assert all(s is not None and PowerState[s] not in ON for s in bus["drive_states"].values())
    rig_log = _groups(handle.log_path)
    last = [PowerState(int(v)) for v in rig_log["/rig/drive_state"].values[-1]]
    assert not any(s in ON for s in last), last
    assert rig_log["/rig/status"].values[-1, 0] != 1   # not ENABLED
    assert "Traceback" not in handle.output(), handle.output()
    return last


def _assert_stopped_at_fault(result, summary, log, rig, within_s):
    assert result.stop_reason.startswith("stopped: "), result.stop_reason
    assert "drives disabled (all 8 disabled" in result.stop_reason, result.stop_reason
    assert FAULT_AT_S <= result.simulated_s <= FAULT_AT_S + within_s, result.simulated_s
    assert not summary["pass"]
    _assert_log_complete_until(log, result, rig)


def test_host_heartbeat_lost_quick_stops_the_drives(fault_rig, tmp_path):
    """The host's heartbeat stops: each drive's consumer (0x1016, 0.5 s here) times
    out, the drive quick-stops (0x6007 = 3) and sends EMCY 0x8130; the harness disables
    every drive and stops the run naming the node and the code."""
    plan = DriveLinkFaults(stop_heartbeat_at_s=FAULT_AT_S)
    result, summary, log, handle = _run(fault_rig, tmp_path, plan)
    # 0.5 s of wall time: less run time than that in lock-step, which runs faster than
    # real time here (and at least 0.5 s / 10 if it ran 10 times faster)
    _assert_stopped_at_fault(result, summary, log, load_rig(fault_rig), 0.5)
    assert "EMCY from node" in result.stop_reason and "0x8130" in result.stop_reason
    assert "heartbeat error (the host's heartbeat lost)" in result.stop_reason
    out = handle.output()
    assert "no host heartbeat" in out and "QUICK_STOP_ACTIVE, torque off" in out, out
    _assert_every_drive_off(summary, handle)
    assert any(e["code"] == "0x8130" for e in summary["bus"]["emcy"])


def test_sync_stopping_times_the_drives_out(fault_rig, tmp_path):
    """No more SYNC (the RPDOs go on): the drives' SYNC watchdog (lock-step: 0.5 s
    here) trips them into Fault with EMCY 0x8700, before the harness's own feedback
    timeout; the harness disables all at the first EMCY and names it."""
    plan = DriveLinkFaults(stop_sync_at_s=FAULT_AT_S)
    result, summary, log, handle = _run(fault_rig, tmp_path, plan)
    # lock-step waits for the TPDOs that no longer come: 0.5 s of wall time is the
    # first period after the fault
    _assert_stopped_at_fault(result, summary, log, load_rig(fault_rig), 0.01)
    assert "0x8700" in result.stop_reason and "SYNC lost" in result.stop_reason
    assert "no SYNC for" in handle.output()
    # the first drives to time out are in Fault; the harness's disable may reach the
    # others first (their channels' last SYNC came a few us later): Switch on disabled
    last = _assert_every_drive_off(summary, handle)
    assert PowerState.FAULT in last and set(last) <= {PowerState.FAULT,
                                                      PowerState.SWITCH_ON_DISABLED}, last


def test_a_drive_in_fault_refuses_enable_until_a_fault_reset(fault_rig, tmp_path):
    """Node 3 is in Fault from power-up.  Without a fault reset (pitch-test
    --no-fault-reset) the run is refused before any drive is enabled, naming it; with
    one (the default) the drive comes up and the run completes."""
    with pytest.raises(RigLinkError, match=r"node 3 \(drive 3, channel can1\) is in Fault "
                                           r"\(error code 0x603F = 0x5000\): it refuses "
                                           "enable until a fault reset"):
        _run(fault_rig, tmp_path / "refused", drive_faults=["drive-fault=3"],
             reset_faults=False)
    # (_run wrote nothing: the emulator's log says what the drives did)
    rig_log = _groups(tmp_path / "refused" / "rig_emulator.mcap")
    assert "/rig/drive_state" in rig_log   # no period ran: no SYNC before the enable
    assert rig_log["/rig/drive_state"].values.shape[0] == 0
    result, summary, log, handle = _run(fault_rig, tmp_path / "reset",
                                        drive_faults=["drive-fault=3"], duration=0.5)
    assert result.stop_reason == "completed", result.stop_reason
    out = handle.output()
    assert "node 3 (drive 3, channel can1), period 0: FAULT 0x5000" in out, out
    assert "FAULT -> SWITCH_ON_DISABLED (fault reset)" in out, out
    _assert_every_drive_off(summary, handle)
    _assert_log_complete_until(log, result, load_rig(fault_rig))


def test_an_over_speed_emcy_from_one_drive_disables_all_and_stops(fault_rig, tmp_path):
    """Drive 2's over-speed trips at 1 s (emulate-rig --inject-fault over-speed=2@1: its
    threshold drops to 0, and motor 2 turns at some 4 rad/s then; motors 3 and 4, on the
    pitch axis, hardly turn): Fault, EMCY 0x8400;
    the harness disables all at once and stops."""
    result, summary, log, handle = _run(fault_rig, tmp_path,
                                        drive_faults=[f"over-speed=2@{FAULT_AT_S}"])
    _assert_stopped_at_fault(result, summary, log, load_rig(fault_rig), 0.005)
    assert result.stop_reason.startswith(
        "stopped: EMCY from node 2 (drive 2, channel can0): code 0x8400 (velocity speed "
        "controller (over-speed))"), result.stop_reason
    last = _assert_every_drive_off(summary, handle)
    assert last[1] == PowerState.FAULT and last.count(PowerState.SWITCH_ON_DISABLED) == 7


def test_nmt_stop_of_one_node_mid_run(fault_rig, tmp_path):
    """Node 5 is sent NMT stop at 1 s (pitch-test --inject-fault nmt-stop=5@1): it stops
    its PDOs, turns torque off (0x6007) and says STOPPED in its heartbeat; the harness
    disables every drive and names it."""
    plan = DriveLinkFaults.parse([f"nmt-stop=5@{FAULT_AT_S}"])
    result, summary, log, handle = _run(fault_rig, tmp_path, plan)
    _assert_stopped_at_fault(result, summary, log, load_rig(fault_rig), 0.1)
    assert result.stop_reason.startswith(
        "stopped: node 5 (drive 5, channel can2) left NMT Operational (heartbeat: "
        "STOPPED)"), result.stop_reason
    assert "NMT STOPPED" in handle.output()
    _assert_every_drive_off(summary, handle)


def test_a_fault_through_the_command_line(fault_rig, tmp_path, capsys):
    """``pitch-test --target hil --inject-fault stop-sync@T`` on a CiA 402 bus: the run
    stops as through run_hil, and its summary and log say why (and how to run it again)."""
    import json
    out = tmp_path / "out"
    with virtual_rig(fault_rig, tmp_path, "lockstep") as handle:
        code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep", "--rig",
                         str(fault_rig), "--can-interface", "virtual", "--can-channel",
                         handle.channel, "--duration", "1.5", "--inject-fault",
                         "stop-sync@0.5", "--out", str(out), "--quiet", "--no-report"])
        handle.wait(10.0)
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "0x8700" in summary["stop_reason"] and not summary["pass"]
    assert summary["bus"]["fault_plan"] == "stop_sync_at_s=0.5"
    assert "--inject-fault stop-sync@0.5" in read_run_mcap(out / "run.mcap")[1]["reproduce"]
    assert "FAIL" in capsys.readouterr().out


def test_drives_at_another_control_period_are_refused(tmp_path, capsys):
    """Emulated drives started with --period 0.002 refuse the harness's 0x1006 of 1 ms:
    refused before anything is enabled, naming the node (exit 4)."""
    rig_path = rig_file_variant(tmp_path, bus_name="cia402_4x2")
    with virtual_rig(rig_path, tmp_path, "lockstep", period_s=0.002) as handle:
        code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep", "--rig",
                         str(rig_path), "--can-interface", "virtual", "--can-channel",
                         handle.channel, "--connect-timeout", str(HIL_CONNECT_TIMEOUT_S),
                         "--out", str(tmp_path / "out"), "--quiet"])
        err = capsys.readouterr().err
        assert code == 4
        assert "node 1 (drive 1, channel can0): SDO 0x1006 cycle period refused" in err, err
        assert "0x1006 cycle period 1000 us refused: the drives run at 2000 us" in \
            handle.output()
        assert "OPERATION_ENABLED" not in handle.output()
