"""HIL over CAN: the harness against the rig emulator, one test body per transport and
bus profile.

Every test here runs once per transport of ``hil_transport`` (see conftest):
python-can's ``virtual`` bus with the emulator in a thread always, and a
real SocketCAN ``vcan0`` with the emulator as its own process wherever a
kernel vcan exists (natively, or inside user-mode-linux: see
``test_socketcan_in_uml.py``, which runs this module there in CI).  The pitch-test
tests run once per bus of ``hil_bus`` too: the IMAC-style rig (``imac_fd``, one
channel) and eight CiA 402 drives on 4 channels of 2 (``cia402_4x2``: over SocketCAN
on vcan0..vcan3).  The IMAC-style faults are tested here; the CiA 402 faults in
``test_hil_cia402_faults.py``.
"""

import json
import math
import os
import re
import time
from pathlib import Path

import can
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from hil_support import (HIL_CONNECT_TIMEOUT_S, HIL_PROGRAM, RIG_FACTORIES, ROOT,
                         assert_log_complete_until, hil_program_run, log_groups,
                         run_pitch_against_emulator, shared_pitch_run)
from wdpr_hil.cli import app as cli
from wdpr_hil.can.host_link import LINK_STATUS_FIELDS
from drake_systems.simulation_diagram import home_tensions
from wdpr_hil.can.protocol import FaultReason, ImacProtocol, RigState
from wdpr_hil.config.gains import load_gains
from wdpr_hil.can.host_link import FaultPlan, HostLink
from wdpr_hil.config.rig import load_rig

RIG = ROOT / "rigs" / "wind_tunnel_8w.yaml"
GAINS = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
CONNECT_TIMEOUT_S = HIL_CONNECT_TIMEOUT_S  # the emulator process imports Drake first


def _wait_for_closed_mcap(path, timeout_s=60.0):
    """Wait until the MCAP file at ``path`` ends with its closing magic bytes."""
    magic = b"\x89MCAP0\r\n"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with open(path, "rb") as file:
            file.seek(0, 2)
            if file.tell() >= 2 * len(magic):
                file.seek(-len(magic), 2)
                if file.read() == magic:
                    return
        time.sleep(0.1)
    pytest.fail(f"{path}: not closed within {timeout_s} s")


def _criteria(summary):
    return {c["name"]: c for c in summary["criteria"]}


# ---------------------------------------------------------------------------------
# The pitch test over the bus, against the simulation of the same rig and gains
# ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim_pitch_run(tmp_path_factory):
    """The simulated pitch test of the same rig and gains (WDPR_SIM_PITCH_RUN: the
    folder of one already made, as test_socketcan_in_uml.py passes into the guest)."""
    given = os.environ.get("WDPR_SIM_PITCH_RUN")
    if given:
        out = Path(given)
    else:
        out = tmp_path_factory.mktemp("sim_pitch")
        assert cli.main(["pitch-test", "--target", "sim", "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "summary.json").read_text()), log_groups(out / "run.mcap")


@pytest.fixture(scope="module")
def hil_pitch_run_dir(hil_transport, hil_bus, tmp_path_factory):
    """The pitch test, lock-step, through the CLI as a lab engineer runs it (its first
    hil_support.SHARED_PITCH_RUN_S[transport] s), over the bus ``hil_bus`` (hil_support.shared_pitch_run; its lock-step wait
    hil_support.LOCKSTEP_WAIT_S, so that lock-step loses no frame on a loaded machine):
    (its output folder, the emulator's log path, the emulator's output)."""
    return shared_pitch_run(hil_transport, hil_bus, tmp_path_factory)[:3]


def _read_pitch_run(run_dir):
    out, rig_log_path, emulator_output = run_dir[:3]
    return (json.loads((out / "summary.json").read_text()), log_groups(out / "run.mcap"),
            log_groups(rig_log_path), emulator_output)


@pytest.fixture(scope="module")
def hil_pitch_run(hil_pitch_run_dir):
    """That run read back: (summary, its log's groups, the emulator log's groups, the
    emulator's output)."""
    return _read_pitch_run(hil_pitch_run_dir)


@pytest.fixture(scope="module")
def imac_pitch_run(hil_transport, tmp_path_factory):
    """The pitch run over the IMAC-style bus (imac_fd) of this transport, read back."""
    return _read_pitch_run(shared_pitch_run(hil_transport, "imac_fd", tmp_path_factory))


@pytest.fixture(scope="module")
def cia402_pitch_run(hil_transport, tmp_path_factory):
    """The pitch run over the CiA 402 bus (cia402_4x2) of this transport, read back."""
    return _read_pitch_run(shared_pitch_run(hil_transport, "cia402_4x2", tmp_path_factory))


def test_hil_pitch_test_meets_the_simulation_criteria(hil_pitch_run, sim_pitch_run):
    summary, _, _, _ = hil_pitch_run
    sim_summary, _ = sim_pitch_run
    assert summary["target"] == "hil"
    assert summary["stop_reason"] == "completed"
    hil, sim = _criteria(summary), _criteria(sim_summary)
    # the rig has no tension sensors: the HIL summary judges the commanded tensions
    hil_names = {"tension min (N) above floor (no slack wire)":
                 "commanded tension min (N) above floor (rig: no tension sensors)"}
    assert len(hil) == len(sim)
    for name, c in sim.items():
        hil_name = hil_names.get(name, name)
        assert c["pass"], f"simulation itself fails {name}"
        assert hil[hil_name]["pass"], f"HIL fails {hil_name}: {hil[hil_name]['value']}"


# ---------------------------------------------------------------------------------
# A wind-on test program over the bus, the load on the emulated rig alone
# ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hil_program(hil_transport, tmp_path_factory):
    """HIL_PROGRAM lock-step over this transport (hil_support.hil_program_run), read back:
    (summary, the harness's log groups, the emulator log's groups, the emulator's output)."""
    return _read_pitch_run(hil_program_run(hil_transport, tmp_path_factory))


def test_a_wind_on_program_passes_every_criterion_with_the_load_on_the_rig_alone(hil_program):
    """The program's holds and the paper's bounds over the whole run, with the air's load
    applied by the emulated rig's mechanism only: the harness's controller and observer
    see it through the bus's encoders, as on the rig."""
    from wdpr_hil.log.channels import AERO_FIELDS, AERO_TOPIC
    summary, log, rig_log, output = hil_program
    assert summary["target"] == "hil" and summary["stop_reason"] == "completed", output
    assert summary["trajectory"].endswith(HIL_PROGRAM.name)
    failed = {c["name"]: c["value"] for c in summary["criteria"] if not c["pass"]}
    assert not failed, failed
    assert summary["holds"] and all(h["reached"] for h in summary["holds"])
    # the load: the emulator's mechanism applied and logged it (q ramps to the program's
    # 150 Pa: turbulence is +-a few %), and the harness never had it
    q = rig_log[AERO_TOPIC].values[:, AERO_FIELDS.index("q_Pa")]
    assert q.max() > 0.9 * 150.0 and q[0] == 0.0
    assert AERO_TOPIC not in log


# Motor #1's speed error, HIL against simulation (see the test below).
MOTOR1_MEAN_PERIODS = 20      # means over 20 control periods (20 ms)
REVERSAL_EXCLUSION_S = 0.2    # left out on both sides of each reversal of motor #1
REVERSAL_SPIKE_S = 0.05       # the largest error lies this close to a reversal
# The simulation must predict HIL's trace: what it leaves unexplained (RMS of the
# difference) at most half the simulated error's RMS, and nowhere more than a fifth of
# the criterion's limit.
UNEXPLAINED_RMS_FRACTION = 0.5
DIFFERENCE_LIMIT_FRACTION = 0.2


def _means_over(values, n):
    """Means of ``values`` over the n samples ending at each sample from n - 1 on."""
    total = np.concatenate([[0.0], np.cumsum(values)])
    return (total[n:] - total[:-n]) / n


def test_hil_motor1_velocity_error_follows_the_simulation(imac_pitch_run, sim_pitch_run):
    """Motor #1's speed error (the drive's speed minus the rigid-model speed of the
    desired motion, the criterion's signal), HIL lock-step over the IMAC-style bus
    against the simulation (the CiA 402 bus's torques in per mille add a disturbance
    of their own: ``test_cia402_criteria_within_bounds_of_the_imac_profile``).

    The reversal spikes are left out of the comparison (REVERSAL_EXCLUSION_S either
    side).  At each reversal motor #1 stops and the drive's Coulomb friction (0.01 N m)
    holds it until the command overcomes it; when it breaks away hangs on torque
    differences of a few 1e-3 N m, so the spike's height differs between any two loops
    that differ at all (measured 0.110 against 0.136 rad/s at t = 4.71 s, 0.070 against
    0.070 at 1.57 s).  What both loops must share is where the criterion is decided:
    their largest error lies within REVERSAL_SPIKE_S of a reversal (measured: both at
    4.73 s, 17 ms after it).

    Elsewhere the traces must agree.  Per sample they differ mostly by quantisation,
    independent in the two loops: a speed from encoder counts is within one count per
    period of the mean true speed, q = 2 pi / (counts h) = 6.0e-3 rad/s, and the rig
    reports it on the bus rounded to the velocity signal's resolution (0.01 rad/s).  So
    the test compares means over MOTOR1_MEAN_PERIODS periods: the count differences
    telescope (the mean is within q / N of the true mean speed, 3e-4 rad/s) and the bus
    rounding averages (RMS 0.01 / sqrt(12 N) = 6.5e-4 rad/s, at worst 5e-3 rad/s).
    Measured over 20 ms after the settling second: RMS difference 0.0018 against a
    simulated RMS of 0.0088 (ratio 0.2, asserted 0.5), largest difference 0.0091 rad/s
    (asserted a fifth of the 0.1-rad/s limit, which covers the worst-case rounding
    above), correlation 0.98.
    """
    summary, hil_log, _, _ = imac_pitch_run
    sim_summary, sim_log = sim_pitch_run
    error, theory = "/motor/velocity_error", "/motor/velocity_theoretical"
    # the HIL run may be the first part of the simulated one (SHARED_PITCH_RUN_S)
    t = hil_log[error].times_s
    samples = len(t)
    assert_array_equal(sim_log[error].times_s[:samples], t)
    # the same desired motion in both: the same rigid-model speeds
    assert_allclose(hil_log[theory].values[:, 0], sim_log[theory].values[:samples, 0],
                    rtol=0, atol=1e-12)
    e_hil, e_sim = hil_log[error].values[:, 0], sim_log[error].values[:samples, 0]
    speed = sim_log[theory].values[:samples, 0]
    settle = summary["settle_s"]
    assert sim_summary["settle_s"] == settle
    reversals = t[1:][np.sign(speed[1:]) != np.sign(speed[:-1])]
    reversals = reversals[reversals > settle]
    assert reversals.size >= 2, reversals   # sin t: at pi/2, 3 pi/2 (and 5 pi/2 in 10 s)
    judged = t >= settle - 1e-9
    for name, e in (("HIL", e_hil), ("simulation", e_sim)):
        t_max = t[judged][np.argmax(np.abs(e[judged]))]
        assert np.min(np.abs(t_max - reversals)) <= REVERSAL_SPIKE_S, (name, t_max, reversals)

    n = MOTOR1_MEAN_PERIODS
    end = t[n - 1:]                       # each mean covers [end - (n - 1) h, end]
    span = (n - 1) * summary["control_period_s"]
    away = end - span >= settle - 1e-9
    for t_rev in reversals:
        away &= (end < t_rev - REVERSAL_EXCLUSION_S) | (end - span > t_rev + REVERSAL_EXCLUSION_S)
    mean_hil, mean_sim = _means_over(e_hil, n)[away], _means_over(e_sim, n)[away]
    # most of the judged means are compared: each reversal leaves out 2 x 0.2 s + one
    # span (0.42 s), of 4 judged s in 5 s (79 % kept) and of 9 in 10 s (86 %)
    judged_means = np.count_nonzero(end - span >= settle - 1e-9)
    assert away.sum() > 0.75 * judged_means, (away.sum(), judged_means)
    difference = mean_hil - mean_sim

    def rms(x):
        return float(np.sqrt(np.mean(x ** 2)))
    assert rms(difference) <= UNEXPLAINED_RMS_FRACTION * rms(mean_sim), \
        (rms(difference), rms(mean_sim))
    limit = _criteria(summary)["motor #1 velocity error max (rad/s)"]["limit"]
    assert np.max(np.abs(difference)) <= DIFFERENCE_LIMIT_FRACTION * limit, \
        np.max(np.abs(difference))
    # that bound holds the worst case of the quantisation alone, with room for the motion
    rig = load_rig(RIG)
    q = 2 * np.pi / (rig.encoder_counts_per_rev * rig.period_s)
    bus = ImacProtocol(rig.dbc_path, rig.can.variant).resolution("velocity_rad_s")
    assert 2 * q / n + bus / 2 < 0.5 * DIFFERENCE_LIMIT_FRACTION * limit, (q, bus)


# |CiA 402 - IMAC| of the pose and torque criteria, fraction of each criterion's limit.
CIA402_CRITERIA_FRACTION = 0.1


def test_cia402_criteria_within_bounds_of_the_imac_profile(imac_pitch_run, cia402_pitch_run):
    """The pitch test over the CiA 402 bus against the same test over the IMAC-style bus
    (same transport, rig, gains, controller and lock-step timing).

    On the bus the two differ only in resolution.  The IMAC-style DBC carries torques at
    0.2 mN m and speeds at 0.01 rad/s; CiA 402 carries speeds in counts/s (6.0e-6 rad/s:
    the drive's count-difference speed crosses exactly) and torques in per mille of the
    rated torque, D = 1.27 mN m.  So the CiA 402 run has one disturbance of its own:
    each motor's torque is rounded, by up to D / 2.

    Motor #1's speed: a rounding step of D / 2 on a motor that its wire ties to the
    platform, a torsion spring k = EA mu^2 / (L + l_drum), starts a speed swing of at most
    (D / 2) / (J w), w = sqrt(k / J) its natural frequency (J the rotor inertia; the
    platform hardly moves at w).  For motor #1 at home that is 0.047 rad/s (w = 195
    rad/s); the CiA 402 run's largest motor #1 speed error may exceed the IMAC run's by
    that much (measured: 0.046 against 0.032 rad/s, the excess 0.013 away from any
    reversal, where the rounding's steps excite the motor's wire resonance).

    The pose and torque criteria: the rounding is a force of at most D / (2 mu) = 0.08 N
    on a wire (a third of a percent of the 5-60 N the controller commands), which the
    platform averages over its eight wires, so the pose errors may differ by a tenth of
    their limits at most (measured: pitch 0.0050 against 0.0048 deg, position 1.27e-5
    against 1.30e-5 m, roll/yaw 7.0e-4 against 4.1e-4 deg, |torque| max 0.338 against
    0.318 N m: at most 4 % of a limit).
    """
    from wdpr_hil.model.kinematics import wire_geometry
    imac, cia402 = _criteria(imac_pitch_run[0]), _criteria(cia402_pitch_run[0])
    assert imac.keys() == cia402.keys()
    assert all(c["pass"] for c in cia402.values()), cia402
    rig = load_rig(RIG)
    lengths, _, _ = wire_geometry(rig.p_PA, rig.p_WB, rig.home_pose)
    spring = rig.wire_EA_N / (lengths[0] + rig.wire_extra_length_m) * rig.mu ** 2  # N m/rad
    omega = math.sqrt(spring / rig.M0)                                               # rad/s
    swing = 0.5 * rig.rated_torque_N_m / 1000 / (rig.M0 * omega)                     # rad/s
    assert 0.04 < swing < 0.05, swing   # (the figure the docstring derives)
    motor1 = "motor #1 velocity error max (rad/s)"
    assert cia402[motor1]["value"] <= imac[motor1]["value"] + swing, \
        (cia402[motor1]["value"], imac[motor1]["value"], swing)
    for name in ("pitch error max (deg)", "roll and yaw error max (deg)",
                 "position error max (m)", "|torque| max (N m), rated"):
        difference = abs(cia402[name]["value"] - imac[name]["value"])
        assert difference <= CIA402_CRITERIA_FRACTION * cia402[name]["limit"], \
            (name, cia402[name]["value"], imac[name]["value"])


def rig_pose_on_harness_clock(rig_log, times):
    """The emulator's true pose (n, 6) at harness run times ``times`` (s).

    The harness's t = 0 is the emulator's first ENABLED period (the enable
    command holds the platform at home for that period; the braked periods
    before it do not move the mechanism).  On a CiA 402 bus ``/rig/status``'s
    state is ENABLED in the periods with every drive in Operation enabled: the
    first of them is the SYNC that ends the link's enable, with the holding torque.
    """
    status = rig_log["/rig/status"]
    pose = rig_log["/rig/pose"]
    first_enabled = np.flatnonzero(status.values[:, 0] == int(RigState.ENABLED))[0]
    t_rig = pose.times_s - pose.times_s[first_enabled]
    return np.column_stack([np.interp(times, t_rig, pose.values[:, k]) for k in range(6)])


def test_hil_pose_trace_matches_the_simulation(hil_pitch_run, sim_pitch_run):
    """The rig's true pose (emulator log) against the simulated pose, after 1 s.

    Bound: 0.01 deg in pitch, 0.005 deg in roll and yaw, 0.05 mm in x, y, z.
    The two loops share rig, gains, plant and timing (lock-step: the command
    of sample k acts over the same period as in simulation); they differ only
    in what the controller is told.  On the rig the pose comes from the
    encoders through a stretch model driven by the *commanded* tensions, and
    the pose rate from count-difference speeds.  The commanded tensions miss
    the actual ones by up to about 0.7 N in this test (measured), a stretch
    error of 0.7 N x 0.9 m / 4e4 N = 16 um per wire, which the pose solution
    (||(JG)^+|| about 10) turns into up to about 0.005 deg of pitch; the
    controller then tracks a pose that far from the true one, on top of its
    own tracking error of about 0.008 deg.  Measured: 0.005 deg pitch,
    1.1e-5 m.
    """
    summary, _, rig_log, _ = hil_pitch_run
    _, sim_log = sim_pitch_run
    sim = sim_log["/pose/actual"]
    # after 1 s, over the HIL run (it may be the first part of the simulated one)
    judged = (sim.times_s >= 1.0) & (sim.times_s <= summary["simulated_s"] + 1e-9)
    diff = rig_pose_on_harness_clock(rig_log, sim.times_s[judged]) - sim.values[judged]
    assert np.max(np.abs(np.degrees(diff[:, 4]))) < 0.01
    assert np.max(np.abs(diff[:, :3])) < 5e-5
    assert np.max(np.abs(np.degrees(diff[:, [3, 5]]))) < 0.005


def test_hil_pose_estimate_matches_the_true_pose(hil_pitch_run):
    """The harness's encoder-based pose against the emulator's true pose: within
    the stretch-model error budget above (0.01 deg, 0.05 mm)."""
    _, hil_log, rig_log, _ = hil_pitch_run
    est = hil_log["/pose/actual"]
    judged = est.times_s >= 1.0
    diff = est.values[judged] - rig_pose_on_harness_clock(rig_log, est.times_s[judged])
    assert np.max(np.abs(np.degrees(diff[:, 3:]))) < 0.01
    assert np.max(np.abs(diff[:, :3])) < 5e-5
    # m: after the start transient the 8 wire lengths agree with one pose to 10 um
    # (the stretch model's error; quantisation alone would leave ~1e-7 m)
    residual = hil_log["/bus/link_status"].values[judged,
                                                  LINK_STATUS_FIELDS.index("pose_residual_m")]
    assert np.max(residual) < 1e-5


def test_hil_summary_has_bus_statistics(hil_pitch_run, hil_bus):
    summary, _, _, _ = hil_pitch_run
    bus = summary["bus"]
    periods = round(summary["duration_s"] / summary["control_period_s"])
    for key in ("frames_sent", "frames_received", "feedback_lost", "feedback_late",
                "bad_checksum", "deadline_misses", "period_jitter_median_s",
                "period_jitter_p99_s", "period_jitter_max_s", "round_trip_median_s"):
        assert key in bus, key
    assert bus["feedback_lost"] == 0 and bus["bad_checksum"] == 0
    assert bus["mode"] == "lockstep" and bus["bus_name"] == hil_bus
    if bus["profile"] == "imac":
        assert bus["frames_sent"] >= periods  # one FD command frame a period, + heartbeats
        assert bus["frames_received"] >= 2 * periods  # two FD feedback frames a period
        assert bus["rig_commands_lost"] == 0 and bus["rig_checksum_errors"] == 0
        return
    # CiA 402, 4 channels of 2: each period 8 RPDOs and 4 SYNCs out, 8 TPDOs back (the
    # heartbeats are canopen's, not counted); the harness's own check at the end found
    # every drive disabled, and no drive sent an EMCY
    assert bus["frames_sent"] >= 12 * periods
    assert bus["feedback_received"] >= periods and bus["frames_received"] >= 8 * periods
    assert bus["feedback_late"] == 0
    assert bus["drives_disabled"] == "all 8 disabled: SWITCH_ON_DISABLED"
    assert bus["emcy"] == []
    assert len(bus["bus_load_per_channel"]) == 4 and bus["bus_load"] < 0.8


def test_hil_report_shows_the_bus(hil_pitch_run_dir, hil_pitch_run):
    """The run's index.html (made over this transport) has Figures 13-17, the bus table
    with the run's own counts, and the jitter histogram."""
    from html_support import read_page
    out, _, _ = hil_pitch_run_dir
    bus = hil_pitch_run[0]["bus"]
    page = read_page(out / "index.html")
    assert page.figures[:5] == ["fig13_pose_tracking", "fig14_pose_error",
                                "fig15_motor1_velocity", "fig16_motor1_velocity_error",
                                "fig17_motor1_torque"]
    assert page.figures[-2:] == ["bus_period_jitter", "bus_link_over_time"]
    stats = page.table_dict("bus-statistics")
    assert stats["python-can interface"] == bus["interface"]
    assert stats["frames sent"] == str(bus["frames_sent"])
    assert stats["periods without fresh feedback"] == str(bus["periods_without_feedback"])


def test_hil_mcap_log_is_complete(hil_pitch_run):
    summary, log, rig_log, _ = hil_pitch_run
    periods = round(summary["duration_s"] / summary["control_period_s"])
    assert "/bus/link_status" in log and "/pose/actual" in log
    assert "/wire/tension" not in log  # the rig measures no tensions
    for topic, group in log.items():
        if topic.startswith("/run"):
            continue
        assert len(group.times_s) == periods + 1, topic
    fresh = log["/bus/link_status"].values[:, LINK_STATUS_FIELDS.index("fresh")]
    assert np.all(fresh[1:] == 1.0)
    # the emulator's own log: one status sample a period it served
    assert len(rig_log["/rig/status"].times_s) >= periods


# ---------------------------------------------------------------------------------
# Faults: each ends with a clear message, the drives disabled and the log readable
# ---------------------------------------------------------------------------------
FAULT_RUN_S = 2.0
FAULT_AT_S = 1.0


def _run_with_fault(hil_transport, tmp_path, plan=None, kill_at_s=None, duration=FAULT_RUN_S):
    return run_pitch_against_emulator(hil_transport, RIG, tmp_path, plan, duration,
                                      kill_at_s=kill_at_s)


def _assert_no_traceback(rig_handle):
    out = rig_handle.output()
    assert "Traceback" not in out, out


def _emulator_final_status(rig_handle):
    status = log_groups(rig_handle.log_path)["/rig/status"].values
    return RigState(int(status[-1, 0])), FaultReason(int(status[-1, 1])), status[-1]


def test_fault_emulator_killed_mid_run(hil_transport, tmp_path):
    result, summary, log, rig_handle = _run_with_fault(hil_transport, tmp_path,
                                                       kill_at_s=FAULT_AT_S)
    _assert_no_traceback(rig_handle)
    rig = load_rig(RIG)
    assert result.stop_reason.startswith("stopped: no fresh feedback for 3 control periods")
    assert "drives disabled" in result.stop_reason
    assert FAULT_AT_S <= result.simulated_s <= FAULT_AT_S + 0.1
    assert not summary["pass"]
    assert_log_complete_until(log, result, rig)
    # the killed emulator's log is readable up to the kill, once its writer process
    # (which outlives the emulator) has written what it was handed and closed the file;
    # on a one-CPU host (user-mode-linux) it runs behind the loops, so wait for it
    _wait_for_closed_mcap(rig_handle.log_path)
    assert log_groups(rig_handle.log_path)["/rig/pose"].times_s[-1] >= FAULT_AT_S - 0.3


def test_fault_command_frames_stopped(fault_logic_transport, tmp_path):
    plan = FaultPlan(stop_commands_at_s=FAULT_AT_S)
    result, summary, log, rig_handle = _run_with_fault(fault_logic_transport, tmp_path, plan)
    _assert_no_traceback(rig_handle)
    assert result.stop_reason.startswith("stopped: ")
    assert "drives disabled" in result.stop_reason
    assert FAULT_AT_S <= result.simulated_s <= FAULT_AT_S + 0.01
    assert_log_complete_until(log, result, load_rig(RIG))
    state, fault, _ = _emulator_final_status(rig_handle)
    assert state != RigState.ENABLED


def test_fault_five_percent_of_frames_dropped(fault_logic_transport, tmp_path):
    """5 % of the frames lost each way, at random (seeded; lock-step, so reproducible).

    A period needs its command and both FD feedback frames, so about 14 % of the
    periods go without feedback, and three in a row come within a second or so:
    the harness then stops by the 3-period rule, drives disabled.  Until then every
    lost frame is seen and counted by the end that missed it.
    """
    plan = FaultPlan(drop_fraction=0.05, seed=7)
    result, summary, log, rig_handle = _run_with_fault(fault_logic_transport, tmp_path, plan)
    _assert_no_traceback(rig_handle)
    bus = summary["bus"]
    periods = bus["periods"]
    assert periods > 100
    assert result.stop_reason.startswith("stopped: no fresh feedback for 3 control periods")
    assert "drives disabled" in result.stop_reason
    # about 5 % of the command frames (1 a period) and of the feedback frames (2 a period)
    dropped = bus["frames_dropped_injected"]
    expected = 0.05 * 3 * periods
    assert abs(dropped - expected) < 4 * math.sqrt(expected), (dropped, expected)
    # the rig saw every dropped command as a counter gap (the last few, right before the
    # stop, had no later command to reveal them)
    commands_dropped = bus["commands_dropped_injected"]
    assert commands_dropped - 3 <= bus["rig_commands_lost"] <= commands_dropped
    assert bus["feedback_lost"] > 0 and bus["periods_without_feedback"] > 0
    # while it ran, the pose still followed the trajectory (judged after 1 s, as always)
    pose_error = log["/pose_error"]
    if result.simulated_s > 1.0:
        assert np.max(np.abs(pose_error.values[pose_error.times_s >= 1.0, 4])) < 0.05
    assert_log_complete_until(log, result, load_rig(RIG))


def test_fault_corrupted_checksums(fault_logic_transport, tmp_path):
    plan = FaultPlan(corrupt_checksum_from_s=FAULT_AT_S)
    result, summary, log, rig_handle = _run_with_fault(fault_logic_transport, tmp_path, plan)
    _assert_no_traceback(rig_handle)
    assert "FRAME_ERRORS" in result.stop_reason, result.stop_reason
    assert "drives disabled" in result.stop_reason
    state, fault, status = _emulator_final_status(rig_handle)
    assert fault == FaultReason.FRAME_ERRORS
    assert summary["bus"]["rig_checksum_errors"] >= load_rig(RIG).can.max_consecutive_frame_errors
    assert_log_complete_until(log, result, load_rig(RIG))


def test_fault_unknown_id_and_wrong_length_frames(hil_transport, tmp_path):
    plan = FaultPlan(unknown_frame_at_s=FAULT_AT_S, wrong_length_at_s=FAULT_AT_S + 0.5)
    result, summary, log, rig_handle = _run_with_fault(hil_transport, tmp_path, plan)
    _assert_no_traceback(rig_handle)
    # one bad frame of each kind is counted and reported, and the run goes on
    assert result.stop_reason == "completed"
    assert summary["bus"]["rig_bad_frames"] == 2
    assert summary["bus"]["rig_commands_lost"] == 0 and summary["bus"]["feedback_lost"] == 0
    out = rig_handle.output()
    assert re.search(r"ignored a frame with unknown id 0x[0-9A-F]+", out), out
    assert "rejected a frame of wrong length" in out
    state, _, _ = _emulator_final_status(rig_handle)
    assert state == RigState.DISABLED  # the harness disabled the drives at the end
    assert_log_complete_until(log, result, load_rig(RIG))


def test_fault_emergency_stop(fault_logic_transport, tmp_path):
    plan = FaultPlan(emergency_stop_at_s=FAULT_AT_S)
    result, summary, log, rig_handle = _run_with_fault(fault_logic_transport, tmp_path, plan)
    _assert_no_traceback(rig_handle)
    assert "EMERGENCY_STOP" in result.stop_reason, result.stop_reason
    assert FAULT_AT_S <= result.simulated_s <= FAULT_AT_S + 0.01
    state, fault, _ = _emulator_final_status(rig_handle)
    assert (state, fault) == (RigState.FAULT, FaultReason.EMERGENCY_STOP)
    assert_log_complete_until(log, result, load_rig(RIG))


def test_rig_turns_torque_off_when_the_host_goes_silent(hil_transport, tmp_path):
    """The host stops mid-run without disabling (a crashed harness): the rig's own
    watchdog turns torque off (COMMAND_TIMEOUT) and says so."""
    rig = load_rig(RIG)
    protocol = ImacProtocol(rig.dbc_path, rig.can.variant)
    with RIG_FACTORIES[hil_transport](RIG, tmp_path, "lockstep") as rig_handle:
        bus = can.Bus(interface=rig_handle.interface, channel=rig_handle.channel, fd=True,
                      receive_own_messages=False)
        try:
            link = HostLink(bus, protocol, rig.can, rig.period_s, "lockstep")
            link.connect(timeout_s=CONNECT_TIMEOUT_S)
            T0 = home_tensions(rig, load_gains(GAINS))
            link.enable(rig.mu * T0, timeout_s=CONNECT_TIMEOUT_S)
            for k in range(20):
                assert link.step(k * rig.period_s, rig.mu * T0) is not None
            # silence: no commands, no heartbeats, no DISABLE
            assert rig_handle.wait(rig.can.lockstep_command_timeout_s + 10.0)
        finally:
            bus.shutdown()
    state, fault, _ = _emulator_final_status(rig_handle)
    assert (state, fault) == (RigState.FAULT, FaultReason.COMMAND_TIMEOUT)
    assert "FAULT COMMAND_TIMEOUT" in rig_handle.output()
    _assert_no_traceback(rig_handle)


def test_rig_at_another_control_period_is_refused(fault_logic_transport, tmp_path, capsys):
    """An emulator started with another --period: refused before anything is enabled."""
    with RIG_FACTORIES[fault_logic_transport](RIG, tmp_path, "lockstep",
                                              period_s=0.002) as rig_handle:
        code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep",
                         "--connect-timeout", str(CONNECT_TIMEOUT_S),
                         "--can-interface", rig_handle.interface,
                         "--can-channel", rig_handle.channel,
                         "--out", str(tmp_path / "out"), "--quiet"])
        err = capsys.readouterr().err
        assert code == 4
        assert "the rig runs a control period of 2 ms, the harness 1 ms" in err
        assert "drives enabled" not in rig_handle.output()
        rig_handle.kill()
    _assert_no_traceback(rig_handle)


def test_fault_encoder_slip_stops_the_run(fault_logic_transport, tmp_path):
    """Drive 1's encoder jumps by 20 mm of wire (a slipping drum): the 8 lengths no longer
    fit one pose, and the harness stops before the controller acts on it."""
    plan = FaultPlan(encoder_slip_at_s=FAULT_AT_S)
    result, summary, log, rig_handle = _run_with_fault(fault_logic_transport, tmp_path, plan)
    _assert_no_traceback(rig_handle)
    rig = load_rig(RIG)
    assert result.stop_reason.startswith("stopped: the encoder wire lengths fit no pose"), \
        result.stop_reason
    assert "drives disabled" in result.stop_reason
    assert FAULT_AT_S <= result.simulated_s <= FAULT_AT_S + 2 * rig.period_s
    state, _, _ = _emulator_final_status(rig_handle)
    assert state == RigState.DISABLED
    residual = log["/bus/link_status"].values[:, LINK_STATUS_FIELDS.index("pose_residual_m")]
    assert np.max(residual[log["/bus/link_status"].times_s >= 1.0 - 1e-9]) < \
        rig.pose_residual_max_m  # the bad solution never reached the controller
    assert_log_complete_until(log, result, rig)
