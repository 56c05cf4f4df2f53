"""Transports for the shared HIL test body: one rig emulator, two ways to reach it.

``virtual``    python-can's in-process virtual bus; the emulator runs in a thread.
``socketcan``  a real kernel vcan (the host's, or user-mode-linux's in CI); the
               emulator runs as its own process (``wdpr-hil emulate-rig``).

Both give a :class:`RigHandle` that the test body uses the same way.
"""

import contextlib
import os
import signal
import subprocess
import sys
import threading
import uuid
from pathlib import Path

import can
import yaml

from drake_systems.simulation_diagram import home_tensions
from wdpr_hil.config.gains import load_gains
from wdpr_hil.log.mcap_log import IncrementalRunLog
from wdpr_hil.config.rig import load_rig, with_period
from wdpr_hil.runs.rig_emulator import RigEmulator

ROOT = Path(__file__).resolve().parents[1]
GAINS = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
VCAN_CHANNEL = os.environ.get("WDPR_VCAN_CHANNEL", "vcan0")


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
def virtual_rig(rig_path, tmp_path, mode, period_s=None):
    """The emulator in a thread on a fresh virtual channel."""
    import io
    rig = with_period(load_rig(rig_path), period_s)
    channel = f"wdpr-{uuid.uuid4().hex[:8]}"
    bus = can.Bus(interface="virtual", channel=channel, fd=True, receive_own_messages=False)
    log_path = tmp_path / "rig_emulator.mcap"
    stream = io.StringIO()
    with IncrementalRunLog(log_path, {"role": "rig emulator"}) as log:
        emulator = RigEmulator(rig, home_tensions(rig, load_gains(GAINS)), bus, mode, log,
                               stream=stream)
        thread = threading.Thread(target=emulator.run, kwargs={"once": True, "idle_exit_s": 600},
                                  daemon=True)
        thread.start()
        handle = _ThreadRig(emulator, thread, channel, log_path, stream)
        try:
            yield handle
        finally:
            handle.kill()
            bus.shutdown()


@contextlib.contextmanager
def socketcan_rig(rig_path, tmp_path, mode, period_s=None):
    """``wdpr-hil emulate-rig`` as its own process on the vcan channel."""
    log_path = tmp_path / "rig_emulator.mcap"
    err_path = tmp_path / "rig_emulator.err"
    cmd = [sys.executable, "-m", "wdpr_hil.cli.app", "emulate-rig", "--rig", str(rig_path),
           "--gains", str(GAINS), "--can-interface", "socketcan", "--can-channel",
           VCAN_CHANNEL, "--mode", mode, "--log", str(log_path), "--once",
           "--idle-exit", "600"] + ([] if period_s is None else ["--period", repr(period_s)])
    with open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=err, stderr=subprocess.STDOUT)
    handle = _ProcessRig(proc, VCAN_CHANNEL, log_path, err_path)
    try:
        yield handle
    finally:
        if proc.poll() is None:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                handle.kill()


RIG_FACTORIES = {"virtual": virtual_rig, "socketcan": socketcan_rig}


def rig_file_variant(tmp_path, **sections):
    """A copy of the shipped rig file in ``tmp_path`` with fields changed, e.g.
    ``sensor={"latency_periods": 1}``.  ``bus={...}`` (or ``can={...}``, the name of the
    section before bus files) changes fields of its bus: a copy of the rig's bus file is
    written beside it (its DBC path absolute) and named by the rig file's ``bus:``."""
    rig = ROOT / "rigs" / "wind_tunnel_8w.yaml"
    data = yaml.safe_load(rig.read_text())
    bus_changes = {**sections.pop("bus", {}), **sections.pop("can", {})}
    if bus_changes:
        bus_file = ROOT / "rigs" / "can" / f"{data['bus']}.yaml"
        bus = yaml.safe_load(bus_file.read_text())
        bus["dbc"] = str((bus_file.parent / bus["dbc"]).resolve())
        bus.update(bus_changes)
        (tmp_path / "bus_variant.yaml").write_text(yaml.safe_dump(bus, sort_keys=False))
        data["bus"] = "bus_variant.yaml"
    for section, fields in sections.items():
        data[section].update(fields)
    path = tmp_path / "rig_variant.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
