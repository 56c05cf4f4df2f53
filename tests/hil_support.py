"""Transports for the shared HIL test body: one rig emulator, two ways to reach it.

``virtual``    python-can's in-process virtual bus; the emulator runs in a thread.
``socketcan``  a real kernel vcan (the host's, or user-mode-linux's in CI); the
               emulator runs as its own process (``wdpr-hil emulate-rig``).

Both give a :class:`RigHandle` that the test body uses the same way, for either profile
of the rig file's bus: the IMAC-style rig on one channel, or the CiA 402 drives on one
channel per channel of the bus file (``vcan0``, ``vcan1``, ... over SocketCAN).
"""

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import yaml

from drake_systems.simulation_diagram import home_tensions
from wdpr_hil.config.bus import load_bus
from wdpr_hil.config.gains import load_gains
from wdpr_hil.log.mcap_log import IncrementalRunLog
from wdpr_hil.config.rig import load_rig, with_period
from wdpr_hil.runs.rig_emulator import RigEmulator

ROOT = Path(__file__).resolve().parents[1]
GAINS = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
VCAN_CHANNEL = os.environ.get("WDPR_VCAN_CHANNEL", "vcan0")


def vcan_channels(count):
    """The SocketCAN channels of a bus of ``count`` channels: ``VCAN_CHANNEL`` for one,
    else vcan0, vcan1, ... (the user-mode-linux guest brings up as many)."""
    return [VCAN_CHANNEL] if count == 1 else [f"vcan{k}" for k in range(count)]


def socketcan_channels():
    """Every vcan the socketcan tests use: VCAN_CHANNEL and one per channel of the
    shared HIL body's buses (cia402_4x2: vcan0..vcan3)."""
    from wdpr_hil.config.bus import load_bus
    most = max(len(load_bus(ROOT / "rigs" / "can" / f"{name}.yaml").channels)
               for name in PITCH_BUSES)
    return sorted({VCAN_CHANNEL, *vcan_channels(most)})


class RigHandle:
    """The running emulator: where to reach it, its log, and how to kill it."""

    interface: str
    channel: str
    log_path: Path

    def kill(self):
        """End the emulator abruptly (no goodbye frames)."""
        raise NotImplementedError

    def output(self):
        """What the emulator printed (its event lines)."""
        raise NotImplementedError

    def wait(self, timeout_s):
        """Wait for the emulator to end by itself; True if it did."""
        raise NotImplementedError


class _ThreadRig(RigHandle):
    def __init__(self, emulator, thread, channel, log_path, stream):
        self.interface, self.channel, self.log_path = "virtual", channel, log_path
        self._emulator, self._thread, self._stream = emulator, thread, stream

    def kill(self):
        self._emulator.stop()
        self._thread.join(timeout=10)

    def output(self):
        return self._stream.getvalue()

    def wait(self, timeout_s):
        self._thread.join(timeout=timeout_s)
        return not self._thread.is_alive()


class _ProcessRig(RigHandle):
    def __init__(self, proc, channel, log_path, err_path):
        self.interface, self.channel, self.log_path = "socketcan", channel, log_path
        self._proc, self._err_path = proc, err_path

    def kill(self):
        if self._proc.poll() is None:
            os.kill(self._proc.pid, signal.SIGKILL)
            self._proc.wait(timeout=10)

    def output(self):
        return self._err_path.read_text()

    def wait(self, timeout_s):
        try:
            self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return False
        return True

    @property
    def returncode(self):
        return self._proc.poll()


@contextlib.contextmanager
def _emulator_thread(emulator, channel, log_path, stream):
    """``emulator.run`` (until its session ends) in a thread, as a RigHandle; stopped on
    leaving."""
    thread = threading.Thread(target=emulator.run, kwargs={"once": True, "idle_exit_s": 600},
                              daemon=True)
    thread.start()
    handle = _ThreadRig(emulator, thread, channel, log_path, stream)
    try:
        yield handle
    finally:
        handle.kill()


def host_has_socketcan_channels():
    """True where this kernel has every vcan the socketcan tests use."""
    from wdpr_hil.testing.uml_vcan import host_has_vcan
    return all(host_has_vcan(channel) for channel in socketcan_channels())


@contextlib.contextmanager
def virtual_rig(rig_path, tmp_path, mode, period_s=None, drive_faults=(), trajectory=None):
    """The emulator in a thread on a fresh virtual channel (per channel of a CiA 402
    bus; ``drive_faults``: ``emulate-rig --inject-fault`` kinds of the drives there;
    ``trajectory``: ``emulate-rig --trajectory``, the program whose aerodynamic load the
    emulated mechanism carries)."""
    import io
    from wdpr_hil.config.aero import aero_loading_for
    from wdpr_hil.config.desired_motion import load_desired_motion
    rig = with_period(load_rig(rig_path), period_s)
    aero = (None if trajectory is None
            else aero_loading_for(rig, load_desired_motion(trajectory, rig)))
    if rig.bus.profile == "cia402":
        with _virtual_cia402_drives(rig, tmp_path, mode, drive_faults, aero) as handle:
            yield handle
        return
    channel = f"wdpr-{uuid.uuid4().hex[:8]}"
    bus = can.Bus(interface="virtual", channel=channel, fd=True, receive_own_messages=False)
    log_path = tmp_path / "rig_emulator.mcap"
    stream = io.StringIO()
    with IncrementalRunLog(log_path, {"role": "rig emulator"}) as log:
        emulator = RigEmulator(rig, home_tensions(rig, load_gains(GAINS)), bus, mode, log,
                               stream=stream, aero=aero)
        try:
            with _emulator_thread(emulator, channel, log_path, stream) as handle:
                yield handle
        finally:
            bus.shutdown()


@contextlib.contextmanager
def _virtual_cia402_drives(rig, tmp_path, mode, drive_faults, aero=None):
    """The emulated CiA 402 drives and mechanism in a thread, one fresh virtual channel
    per channel of the rig's bus."""
    import io
    from wdpr_hil.can.cia402.buses import open_buses
    from wdpr_hil.runs.cia402_emulator import Cia402RigEmulator, DriveFaults
    tag = uuid.uuid4().hex[:8]
    channels = [f"wdpr-{tag}-{c.name}" for c in rig.bus.channels]
    buses = open_buses("virtual", channels)
    log_path = tmp_path / "rig_emulator.mcap"
    stream = io.StringIO()
    try:
        with IncrementalRunLog(log_path, {"role": "rig emulator"}) as log:
            emulator = Cia402RigEmulator(rig, home_tensions(rig, load_gains(GAINS)), buses,
                                         mode, log, faults=DriveFaults.parse(drive_faults,
                                                                             rig.bus),
                                         stream=stream, aero=aero)
            with _emulator_thread(emulator, ",".join(channels), log_path, stream) as handle:
                yield handle
    finally:
        for bus in buses:
            bus.shutdown()


@contextlib.contextmanager
def socketcan_rig(rig_path, tmp_path, mode, period_s=None, drive_faults=(), trajectory=None,
                  bus=None):
    """``wdpr-hil emulate-rig`` as its own process on the vcan channel (on vcan0, vcan1,
    ... for a CiA 402 bus of several channels; ``trajectory``: its ``--trajectory``;
    ``bus``: its ``--bus``, a bus file)."""
    log_path = tmp_path / "rig_emulator.mcap"
    err_path = tmp_path / "rig_emulator.err"
    channel = ",".join(vcan_channels(len((load_bus(bus) if bus is not None
                                          else load_rig(rig_path).bus).channels)))
    cmd = [sys.executable, "-m", "wdpr_hil.cli.app", "emulate-rig", "--rig", str(rig_path),
           "--gains", str(GAINS), "--can-interface", "socketcan", "--can-channel",
           channel, "--mode", mode, "--log", str(log_path), "--once",
           "--idle-exit", "600"] + ([] if period_s is None else ["--period", repr(period_s)])
    for kind in drive_faults:
        cmd += ["--inject-fault", kind]
    if trajectory is not None:
        cmd += ["--trajectory", str(trajectory)]
    if bus is not None:
        cmd += ["--bus", str(bus)]
    with open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=err, stderr=subprocess.STDOUT)
    handle = _ProcessRig(proc, channel, log_path, err_path)
    try:
        yield handle
    finally:
        if proc.poll() is None:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                handle.kill()


RIG_FACTORIES = {"virtual": virtual_rig, "socketcan": socketcan_rig}


def log_groups(path):
    """Signal groups of an MCAP run log (topic -> SignalGroup)."""
    from wdpr_hil.log.mcap_log import read_run_mcap
    return read_run_mcap(path)[0]


def assert_log_complete_until(log, result, rig):
    """Every period up to a run's stop is in its MCAP log groups ``log``, in order."""
    import numpy as np
    n_expected = int(round(result.simulated_s / rig.period_s)) + 1
    for topic, group in log.items():
        if topic.startswith("/run"):
            continue
        assert abs(len(group.times_s) - n_expected) <= 1, (topic, len(group.times_s))
        assert np.all(np.diff(group.times_s) > 0), topic


def run_pitch_against_emulator(transport, rig_path, tmp_path, plan=None, duration_s=2.0,
                               drive_faults=(), reset_faults=True, kill_at_s=None,
                               wait_for_emulator_s=None):
    """The lock-step pitch test through ``run_hil`` for ``duration_s`` s over
    ``transport`` against the emulator of ``rig_path``'s bus, its outputs written to
    ``tmp_path / "out"``: (result, summary, the harness's log groups, the emulator's
    handle).

    ``plan``: the harness's fault plan; ``drive_faults``: ``emulate-rig --inject-fault``
    kinds of CiA 402 drives; ``reset_faults``: HilSettings' (CiA 402); ``kill_at_s``:
    the emulator is killed at that run time; ``wait_for_emulator_s``: wait that long for
    the emulator to end by itself once the link is closed, and fail if it does not
    (None: leave it to the factory).
    """
    from wdpr_hil.config.acceptance import load_acceptance
    from wdpr_hil.config.trajectory import load_trajectory
    from wdpr_hil.runs.hil import HilSettings, run_hil
    from wdpr_hil.runs.outputs import write_run_outputs
    from wdpr_hil.runs.summary import summarize
    rig, gains = load_rig(rig_path), load_gains(GAINS)
    trajectory, acceptance = load_trajectory(PITCH), load_acceptance(ACCEPTANCE)
    tmp_path.mkdir(parents=True, exist_ok=True)
    with RIG_FACTORIES[transport](rig_path, tmp_path, "lockstep",
                                  drive_faults=drive_faults) as handle:
        settings = HilSettings(interface=handle.interface, channel=handle.channel,
                               mode="lockstep", connect_timeout_s=HIL_CONNECT_TIMEOUT_S,
                               reset_faults=reset_faults)
        on_check = None
        if kill_at_s is not None:
            def on_check(t):
                if t >= kill_at_s:
                    handle.kill()
        try:
            result, bus = run_hil(rig, gains, trajectory, duration_s, acceptance, settings,
                                  plan, progress=None, on_check=on_check)
        finally:
            ended = wait_for_emulator_s is None or handle.wait(wait_for_emulator_s)
        assert ended, handle.output()
    summary = summarize(result, rig, gains, trajectory, acceptance, duration_s, "rig",
                        target="hil")
    summary["bus"] = bus
    write_run_outputs(tmp_path / "out", result, rig, summary, {"test": "fault"})
    return result, summary, log_groups(tmp_path / "out" / "run.mcap"), handle


def rig_file_variant(tmp_path, bus_name=None, **sections):
    """A copy of the shipped rig file in ``tmp_path`` with fields changed, e.g.
    ``sensor={"latency_periods": 1}``; ``bus_name`` (a bundled bus, e.g. ``cia402_4x2``)
    names another bus than the rig file's.  ``bus={...}`` (or ``can={...}``, the name of
    the section before bus files) changes fields of its bus: a copy of the bus file is
    written beside it (its DBC or EDS path absolute) and named by the rig file's ``bus:``."""
    rig = ROOT / "rigs" / "wind_tunnel_8w.yaml"
    data = yaml.safe_load(rig.read_text())
    if bus_name is not None:
        data["bus"] = bus_name
    bus_changes = {**sections.pop("bus", {}), **sections.pop("can", {})}
    if bus_changes:
        bus_file = ROOT / "rigs" / "can" / f"{data['bus']}.yaml"
        bus = yaml.safe_load(bus_file.read_text())
        for key in ("dbc", "eds"):
            if key in bus:
                bus[key] = str((bus_file.parent / bus[key]).resolve())
        bus.update(bus_changes)
        (tmp_path / "bus_variant.yaml").write_text(yaml.safe_dump(bus, sort_keys=False))
        data["bus"] = "bus_variant.yaml"
    for section, fields in sections.items():
        data[section].update(fields)
    path = tmp_path / "rig_variant.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# ---------------------------------------------------------------------------------
# The lock-step pitch test of each transport and profile, run once a session
# ---------------------------------------------------------------------------------
# Simulated seconds of the shared pitch run of each transport: the pitch test's first
# 5 s, which still hold the sine's both extremes and two reversals of motor #1 (sin t:
# t = pi/2, 3 pi/2) after the settling second, what the comparison with the simulation
# needs.  The one-CPU user-mode-linux guest makes every system call a ptrace round trip
# (about 27 us, a lock-step period 12 ms over imac_fd and more over cia402_4x2, measured),
# so the full 10 s of both profiles took 400 of the guest's 870 s; on the virtual bus the
# second 5 s added some 60 s of the suite's host side and nothing the tests read.
SHARED_PITCH_RUN_S = {"virtual": 5.0, "socketcan": 5.0}
PITCH = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"
# The wind-on test program of the HIL runs: short enough for the user-mode-linux guest.
HIL_PROGRAM = ROOT / "tests" / "programs" / "hil_wind_steps.yaml"
ACCEPTANCE = ROOT / "rigs" / "acceptance" / "paper_section6.yaml"
# The buses the shared HIL body runs the pitch test over: both profiles.
PITCH_BUSES = ("imac_fd", "cia402_4x2")
HIL_CONNECT_TIMEOUT_S = 60.0  # the emulator process imports Drake first (slow in UML)
# Lock-step wait for a peer's frames in the runs that must lose none, s.  The one-CPU
# user-mode-linux guest sometimes leaves a process unscheduled for 0.15-0.3 s (measured),
# and so does a loaded 2-core host a thread of the in-process virtual bus; longer than the
# bus files' 0.2-s lock-step wait.
LOCKSTEP_WAIT_S = 2.0
CANDUMP_PROBE_ID = 0x7FF   # no profile uses it: marks that candump is listening
# candump's socket receive buffer, bytes (candump -r; as root it may exceed rmem_max):
# the one-CPU guest can leave candump unscheduled for tenths of a second while some 20
# frames a period come in, more than the default buffer holds (measured: 48 of 120,036
# frames dropped with it)
CANDUMP_RECEIVE_BUFFER_BYTES = 32 << 20
_PITCH_RUNS = {}
_JACOBIAN_TABLES = {}      # rig file SHA-256 -> the table built for it this session


def candump_captures_cia402(transport, bus_name):
    """Whether the shared pitch run of ``transport`` over ``bus_name`` is captured with
    ``candump -L any`` (the one CiA 402 run over SocketCAN, see test_hil_capture.py)."""
    return transport == "socketcan" and bus_name.startswith("cia402")


@contextlib.contextmanager
def candump_any(path, channels):
    """``candump -L any`` writing to ``path`` while the block runs; it starts once a
    probe frame sent on each of ``channels`` shows in the capture."""
    out = open(path, "w")
    dump = subprocess.Popen(["candump", "-L", "-r", str(CANDUMP_RECEIVE_BUFFER_BYTES),
                             "any"], stdout=out)
    probes = [can.Bus(interface="socketcan", channel=c) for c in channels]
    try:
        deadline = time.monotonic() + 10
        while not all(f"{c} {CANDUMP_PROBE_ID:03X}#" in path.read_text() for c in channels):
            assert time.monotonic() < deadline, "candump did not start capturing"
            for bus in probes:
                bus.send(can.Message(arbitration_id=CANDUMP_PROBE_ID, data=b"\x00",
                                     is_extended_id=False))
            time.sleep(0.05)
        for bus in probes:
            bus.shutdown()
        probes = []
        yield path
        time.sleep(0.2)   # the last frames of the run
    finally:
        for bus in probes:
            bus.shutdown()
        dump.send_signal(signal.SIGINT)
        dump.wait(timeout=10)
        out.close()


def _pitch_table(rig_path, out):
    """The pitch test's Jacobian table of ``rig_path``, built into ``out`` once a session.

    The rig files of both buses are the same text (bus: bus_variant.yaml, the bus file
    beside it), so one table serves both (a table names its rig file's hash); it grids the
    pitch test's range, which holds the HIL program's pitch steps
    (HIL_PROGRAM) at the same held coordinates."""
    from wdpr_hil.cli import app as cli
    from wdpr_hil.config.rig import file_sha256
    table = _JACOBIAN_TABLES.get(file_sha256(rig_path))
    if table is None:
        table = out / "jacobian_table.npz"
        assert cli.main(["tables", "build", "--rig", str(rig_path), "--trajectory",
                         str(PITCH), "--out", str(table)]) == 0
        _JACOBIAN_TABLES[file_sha256(rig_path)] = table
    return table


def hil_program_run(transport, tmp_path_factory):
    """The wind-on program HIL_PROGRAM, lock-step over the IMAC-style bus (imac_fd, its
    lock-step wait LOCKSTEP_WAIT_S), through the CLI as a lab engineer runs it.  The
    emulated rig is given the program (``emulate-rig --trajectory``) and applies its
    aerodynamic load to its mechanism; the harness is not told the load.

    Returns
    -------
    (out, rig_log_path, emulator_output)
    """
    from wdpr_hil.cli import app as cli
    out = tmp_path_factory.mktemp(f"hil_program_{transport}")
    rig_path = rig_file_variant(out, bus_name="imac_fd",
                                bus={"lockstep_timeout_s": LOCKSTEP_WAIT_S})
    table = _pitch_table(rig_path, out)
    with RIG_FACTORIES[transport](rig_path, out, "lockstep",
                                  trajectory=HIL_PROGRAM) as rig_handle:
        code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep", "--rig",
                         str(rig_path), "--trajectory", str(HIL_PROGRAM), "--jacobian-table",
                         str(table), "--can-interface", rig_handle.interface,
                         "--can-channel", rig_handle.channel,
                         "--connect-timeout", str(HIL_CONNECT_TIMEOUT_S), "--out", str(out),
                         "--no-report", "--quiet"])
        # (the emulator ends by itself once the harness has closed its link)
        rig_handle.wait(30.0)
    emulator_output = rig_handle.output()
    assert code == 0, emulator_output
    return out, rig_handle.log_path, emulator_output


def shared_pitch_run(transport, bus_name, tmp_path_factory):
    """The pitch test (SHARED_PITCH_RUN_S of it), lock-step, through the CLI as a lab
    engineer runs it, over ``transport`` and the bundled bus ``bus_name`` (its lock-step wait LOCKSTEP_WAIT_S);
    run once a session, shared by every test that reads it.

    Returns
    -------
    (out, rig_log_path, emulator_output, capture)
        The run's output folder, the emulator's log, what the emulator printed, and the
        ``candump -L any`` capture of the run (None unless
        :func:`candump_captures_cia402`).
    """
    key = (transport, bus_name)
    if key in _PITCH_RUNS:
        return _PITCH_RUNS[key]
    from wdpr_hil.cli import app as cli
    out = tmp_path_factory.mktemp(f"hil_pitch_{transport}_{bus_name}")
    rig_path = rig_file_variant(out, bus_name=bus_name,
                                bus={"lockstep_timeout_s": LOCKSTEP_WAIT_S})
    table = _pitch_table(rig_path, out)
    capture = None
    with contextlib.ExitStack() as stack:
        if candump_captures_cia402(transport, bus_name):
            channels = vcan_channels(len(load_rig(rig_path).bus.channels))
            capture = stack.enter_context(candump_any(out / "pitch_run.candump.log", channels))
        with RIG_FACTORIES[transport](rig_path, out, "lockstep") as rig_handle:
            code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep", "--rig",
                             str(rig_path), "--jacobian-table", str(table),
                             "--can-interface", rig_handle.interface,
                             "--can-channel", rig_handle.channel,
                             "--connect-timeout", str(HIL_CONNECT_TIMEOUT_S),
                             "--duration", str(SHARED_PITCH_RUN_S[transport]), "--out",
                             str(out), "--quiet"])
            # (the emulator ends by itself once the harness has closed its link)
            rig_handle.wait(30.0)
    emulator_output = rig_handle.output()
    assert code == 0, emulator_output
    _PITCH_RUNS[key] = (out, rig_handle.log_path, emulator_output, capture)
    return _PITCH_RUNS[key]
