"""The faults of a CiA 402 bus (issue 14 item 6) through the HIL run path: the pitch
test against the emulated drives (``wdpr-hil emulate-rig --bus cia402_4x2``), a fault
injected on the host side (``pitch-test --inject-fault``: stop-heartbeat@T, stop-sync@T,
nmt-stop=NODE@T) or in the drives (``emulate-rig --inject-fault``: drive-fault=NODE,
over-speed=NODE@T).  Each must end with every drive disabled, a clear message and a
complete log, of the harness and of the emulator.

The five faults run once per transport of ``hil_transport`` (see conftest): python-can's
``virtual`` bus with the emulator in a thread, and SocketCAN vcan0..vcan3 with
``emulate-rig`` as its own process (inside user-mode-linux in CI:
``test_socketcan_in_uml.py``).  The command-line case and the refused period run over
``virtual`` only (they test the command line, not the bus).  The link-level tests of the
same faults are in tests/test_cia402.py.
"""

import re

import pytest

from hil_support import (HIL_CONNECT_TIMEOUT_S, assert_log_complete_until, log_groups,
                         rig_file_variant, run_pitch_against_emulator, virtual_rig)
from wdpr_hil.can.cia402.drive_link import DriveLinkFaults, HEARTBEAT_TIMEOUT_PERIODS
from wdpr_hil.can.cia402.power_state import PowerState
from wdpr_hil.cli import app as cli
from wdpr_hil.config.rig import load_rig
from wdpr_hil.errors import RigLinkError
from wdpr_hil.log.mcap_log import read_run_mcap

# Run time of the fault runs, and when the fault comes, s: early, because a CiA 402
# period costs the one-CPU guest some 10 ms of wall time (the drives are in Operation
# enabled and the platform moving by then); the runs stop at the fault, the run time
# after it is a margin.
FAULT_RUN_S = 2.0
FAULT_AT_S = 0.5
# The bus of these runs, per transport: cia402_4x2 with the lock-step watchdogs shorter
# than the bundled 3 s (which would outlast the 2-s runs), and the harness's lock-step
# wait shorter than the drives' SYNC watchdog, so that the drives' watchdog speaks before
# the harness's own 3-period feedback timeout (3 x the wait).
FAULT_BUS = {
    # one process on a 2-core host: 0.5 s is far above its scheduling gaps
    "virtual": {"lockstep_command_timeout_s": 0.5, "lockstep_timeout_s": 0.5},
    # the one-CPU user-mode-linux guest leaves a process unscheduled for 0.15-0.3 s
    # (hil_support.LOCKSTEP_WAIT_S), with harness, emulator and log writers on that CPU
    "socketcan": {"lockstep_command_timeout_s": 1.5, "lockstep_timeout_s": 1.0},
}
ON = (PowerState.OPERATION_ENABLED, PowerState.QUICK_STOP_ACTIVE)
# Periods the harness may run past a fault that silences the drives' answers at once
# (the over-speed EMCY, no SYNC, an NMT stop): lock-step advances a period only when a
# period's answers came or its wait (FAULT_BUS's lockstep_timeout_s) ran out, and the
# drives' SYNC watchdog speaks within two such waits; ten periods allow for an EMCY or
# heartbeat read a few periods late.
PERIODS_PAST_A_FAULT = 10


@pytest.fixture
def fault_rig(tmp_path, hil_transport):
    """A rig file on the CiA 402 bus of these runs over ``hil_transport``."""
    return rig_file_variant(tmp_path, bus_name="cia402_4x2", bus=FAULT_BUS[hil_transport])


def _run(rig_path, tmp_path, transport="virtual", plan=None, drive_faults=(),
         reset_faults=True, duration=FAULT_RUN_S):
    """The pitch test for ``duration`` s over ``transport`` against the emulated drives:
    (result, summary, the harness's log groups, the emulator's handle).  The emulator
    ends by itself once the link is closed (as a process in the guest it closes its log
    first: seconds there); its last line says the drives' final states."""
    return run_pitch_against_emulator(transport, rig_path, tmp_path, plan, duration,
                                      drive_faults=drive_faults, reset_faults=reset_faults,
                                      wait_for_emulator_s=60.0)


def _assert_every_drive_off(summary, handle):
    """Both ends agree: the harness read every drive's statusword after disabling and
    found none on, the emulator's last logged period has none enabled, and the states it
    printed at its end none on (a quick stop still running in the last logged period,
    of a drive that gets no more SYNC, has ended by then).  Returns the last logged
    period's states."""
    bus = summary["bus"]
    assert bus["drives_disabled"].startswith("all 8 disabled"), bus["drives_disabled"]
    assert all(s is not None and PowerState[s] not in ON for s in bus["drive_states"].values())
    rig_log = log_groups(handle.log_path)
    last = [PowerState(int(v)) for v in rig_log["/rig/drive_state"].values[-1]]
    assert PowerState.OPERATION_ENABLED not in last, last
    assert rig_log["/rig/status"].values[-1, 0] != 1   # not ENABLED
    out = handle.output()
    assert "Traceback" not in out, out
    at_end = re.search(r"stopped after \d+ periods: (.*)$", out, re.M)
    assert at_end, out
    final = dict(re.findall(r"node (\d+) (\w+)", at_end.group(1)))
    assert len(final) == 8 and not any(PowerState[s] in ON for s in final.values()), final
    return last


def _assert_stopped_at_fault(result, summary, log, rig, within_s):
    """The run stopped ``within_s`` s of run time after the fault, every drive disabled,
    failing, with every period until the stop in the log."""
    assert result.stop_reason.startswith("stopped: "), result.stop_reason
    assert "drives disabled (all 8 disabled" in result.stop_reason, result.stop_reason
    assert FAULT_AT_S <= result.simulated_s <= FAULT_AT_S + within_s, result.simulated_s
    assert not summary["pass"]
    assert_log_complete_until(log, result, rig)


def _right_after(rig):
    """Run time within which a fault that silences the drives at once stops the run, s."""
    return PERIODS_PAST_A_FAULT * rig.period_s


def test_host_heartbeat_lost_quick_stops_the_drives(fault_rig, tmp_path, hil_transport):
    """The host's heartbeat stops: each drive's consumer (0x1016: the lock-step watchdog
    of FAULT_BUS here) times out, the drive quick-stops (0x6007 = 3) and sends EMCY
    0x8130; the harness disables every drive and stops the run naming the node and the
    code."""
    plan = DriveLinkFaults(stop_heartbeat_at_s=FAULT_AT_S)
    result, summary, log, handle = _run(fault_rig, tmp_path, hil_transport, plan)
    rig = load_rig(fault_rig)
    # The drives answer until their consumer times out, after that many seconds of wall
    # time; lock-step runs on meanwhile at its own speed (run time per wall time: several
    # times real time on a fast host, a fifth of it in the guest).  Twice the run time
    # that passes in that wall time at the run's mean speed, and the periods the EMCY
    # takes to come back, bound where it stops.
    consumer_s = max(HEARTBEAT_TIMEOUT_PERIODS * rig.bus.heartbeat_period_s,
                     rig.bus.lockstep_command_timeout_s)
    speed = result.simulated_s / result.wall_time_s
    _assert_stopped_at_fault(result, summary, log, rig,
                             2.0 * consumer_s * speed + _right_after(rig))
    assert "EMCY from node" in result.stop_reason and "0x8130" in result.stop_reason
    assert "heartbeat error (the host's heartbeat lost)" in result.stop_reason
    out = handle.output()
    assert "no host heartbeat" in out and "QUICK_STOP_ACTIVE, torque off" in out, out
    _assert_every_drive_off(summary, handle)
    assert any(e["code"] == "0x8130" for e in summary["bus"]["emcy"])


def test_sync_stopping_times_the_drives_out(fault_rig, tmp_path, hil_transport):
    """No more SYNC (the RPDOs go on): the drives' SYNC watchdog (lock-step: FAULT_BUS's
    lockstep_command_timeout_s) trips them into Fault with EMCY 0x8700, before the
    harness's own feedback timeout; the harness disables all at the first EMCY and names
    it."""
    plan = DriveLinkFaults(stop_sync_at_s=FAULT_AT_S)
    result, summary, log, handle = _run(fault_rig, tmp_path, hil_transport, plan)
    # lock-step waits for the TPDOs that no longer come: no run time passes meanwhile
    rig = load_rig(fault_rig)
    _assert_stopped_at_fault(result, summary, log, rig, _right_after(rig))
    assert "0x8700" in result.stop_reason and "SYNC lost" in result.stop_reason
    assert "no SYNC for" in handle.output()
    # the first drives to time out are in Fault; the harness's disable may reach the
    # others first (their channels' last SYNC came a few us later): Switch on disabled
    last = _assert_every_drive_off(summary, handle)
    assert PowerState.FAULT in last and set(last) <= {PowerState.FAULT,
                                                      PowerState.SWITCH_ON_DISABLED}, last


def test_a_drive_in_fault_refuses_enable_until_a_fault_reset(fault_rig, tmp_path,
                                                             hil_transport):
    """Node 3 is in Fault from power-up.  Without a fault reset (pitch-test
    --no-fault-reset) the run is refused before any drive is enabled, naming it; with
    one (the default) the drive comes up and the run completes."""
    with pytest.raises(RigLinkError, match=r"node 3 \(drive 3, channel can1\) is in Fault "
                                           r"\(error code 0x603F = 0x5000\): it refuses "
                                           "enable until a fault reset"):
        _run(fault_rig, tmp_path / "refused", hil_transport, drive_faults=["drive-fault=3"],
             reset_faults=False)
    # (_run wrote nothing: the emulator's log says what the drives did)
    rig_log = log_groups(tmp_path / "refused" / "rig_emulator.mcap")
    assert "/rig/drive_state" in rig_log   # no period ran: no SYNC before the enable
    assert rig_log["/rig/drive_state"].values.shape[0] == 0
    result, summary, log, handle = _run(fault_rig, tmp_path / "reset", hil_transport,
                                        drive_faults=["drive-fault=3"], duration=0.5)
    assert result.stop_reason == "completed", result.stop_reason
    out = handle.output()
    assert "node 3 (drive 3, channel can1), period 0: FAULT 0x5000" in out, out
    assert "FAULT -> SWITCH_ON_DISABLED (fault reset)" in out, out
    _assert_every_drive_off(summary, handle)
    assert_log_complete_until(log, result, load_rig(fault_rig))


def test_an_over_speed_emcy_from_one_drive_disables_all_and_stops(fault_rig, tmp_path,
                                                                  hil_transport):
    """Drive 2's over-speed trips at FAULT_AT_S (emulate-rig --inject-fault
    over-speed=2@T: its threshold drops to 0, and motor 2 turns then; motors 3 and 4, on
    the pitch axis, hardly turn): Fault, EMCY 0x8400; the harness disables all at once
    and stops."""
    result, summary, log, handle = _run(fault_rig, tmp_path, hil_transport,
                                        drive_faults=[f"over-speed=2@{FAULT_AT_S}"])
    rig = load_rig(fault_rig)
    _assert_stopped_at_fault(result, summary, log, rig, _right_after(rig))
    assert result.stop_reason.startswith(
        "stopped: EMCY from node 2 (drive 2, channel can0): code 0x8400 (velocity speed "
        "controller (over-speed))"), result.stop_reason
    last = _assert_every_drive_off(summary, handle)
    assert last[1] == PowerState.FAULT and last.count(PowerState.SWITCH_ON_DISABLED) == 7
    # the emulator counts run time as the harness does: the fault is in the run period
    # that starts at FAULT_AT_S, not one before (which the harness could read, by the
    # order the EMCY and the TPDOs happen to take, half a period before FAULT_AT_S)
    fault_period = round(FAULT_AT_S / rig.period_s)
    assert (f"injected at run period {fault_period} (t = {FAULT_AT_S:.3f} s)"
            in handle.output()), handle.output()


def test_nmt_stop_of_one_node_mid_run(fault_rig, tmp_path, hil_transport):
    """Node 5 is sent NMT stop at FAULT_AT_S (pitch-test --inject-fault nmt-stop=5@T): it stops
    its PDOs, turns torque off (0x6007) and says STOPPED in its heartbeat; the harness
    disables every drive and names it."""
    plan = DriveLinkFaults.parse([f"nmt-stop=5@{FAULT_AT_S}"])
    result, summary, log, handle = _run(fault_rig, tmp_path, hil_transport, plan)
    # node 5's TPDO no longer comes: lock-step waits (no run time passes) until its
    # STOPPED heartbeat is read
    rig = load_rig(fault_rig)
    _assert_stopped_at_fault(result, summary, log, rig, _right_after(rig))
    assert result.stop_reason.startswith(
        "stopped: node 5 (drive 5, channel can2) left NMT Operational (heartbeat: "
        "STOPPED)"), result.stop_reason
    assert "NMT STOPPED" in handle.output()
    _assert_every_drive_off(summary, handle)


def test_a_fault_through_the_command_line(tmp_path, capsys):
    """``pitch-test --target hil --inject-fault stop-sync@T`` on a CiA 402 bus: the run
    stops as through run_hil, and its summary and log say why (and how to run it again)."""
    import json
    fault_rig = rig_file_variant(tmp_path, bus_name="cia402_4x2", bus=FAULT_BUS["virtual"])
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
