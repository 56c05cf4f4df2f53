"""A candump capture of a HIL run decodes completely with the DBC (SocketCAN only).

Collected where the kernel has a vcan (natively, or inside user-mode-linux through
``test_socketcan_in_uml.py``), since candump listens on a real interface.
"""

import signal
import subprocess
import time
from collections import Counter

import can
import pytest

from hil_support import ROOT, VCAN_CHANNEL, socketcan_rig
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.can.protocol import (CommandAssembler, FeedbackAssembler, Heartbeat,
                                   ImacProtocol, RigFeedback, TorqueCommand)
from wdpr_hil.config.gains import load_gains
from wdpr_hil.runs.hil import HilSettings, run_hil
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.trajectory import load_trajectory

pytestmark = pytest.mark.socketcan

RIG = ROOT / "rigs" / "wind_tunnel_8w.yaml"
PROBE_ID = 0x7FF  # not in the DBC: marks that candump is listening, then left out


def _start_candump(path):
    """candump -L on the vcan, writing to ``path``; returns once it is capturing."""
    out = open(path, "w")
    dump = subprocess.Popen(["candump", "-L", VCAN_CHANNEL], stdout=out)
    probe_bus = can.Bus(interface="socketcan", channel=VCAN_CHANNEL, fd=True)
    try:
        deadline = time.monotonic() + 10
        while f"{PROBE_ID:03X}#" not in path.read_text():
            assert time.monotonic() < deadline, "candump did not start capturing"
            probe_bus.send(can.Message(arbitration_id=PROBE_ID, data=b"\x00",
                                       is_extended_id=False))
            time.sleep(0.05)
    except BaseException:
        dump.kill()
        dump.wait()
        out.close()
        raise
    finally:
        probe_bus.shutdown()
    return dump, out


def test_candump_capture_of_a_hil_run_decodes_with_the_dbc(tmp_path):
    rig = load_rig(RIG)
    capture = tmp_path / "hil_run.candump.log"
    dump, out = _start_candump(capture)
    try:
        with socketcan_rig(RIG, tmp_path, "lockstep") as rig_handle:
            settings = HilSettings(interface="socketcan", channel=rig_handle.channel,
                                   mode="lockstep", connect_timeout_s=60)
            result, bus = run_hil(rig, load_gains(ROOT / "rigs/gains/designed_sampled.yaml"),
                                  load_trajectory(ROOT / "rigs/trajectories/pitch_sine.yaml"),
                                  1.0, load_acceptance(ROOT / "rigs/acceptance/paper_section6.yaml"),
                                  settings, progress=None)
        time.sleep(0.2)
    finally:
        dump.send_signal(signal.SIGINT)
        dump.wait(timeout=10)
        out.close()
    assert result.stop_reason == "completed"

    protocol = ImacProtocol(rig.dbc_path, rig.can.variant)
    kinds = protocol.frame_kinds()
    host, rig_side = CommandAssembler(protocol), FeedbackAssembler(protocol)
    records = Counter()
    frames = Counter()
    for msg in can.CanutilsLogReader(capture):
        if msg.arbitration_id == PROBE_ID:
            continue
        kind = kinds[msg.arbitration_id]  # KeyError: a frame the DBC does not know
        from_rig = kind in ("feedback", "heartbeat_rig")
        frames["rig" if from_rig else "host"] += 1
        record = (rig_side if from_rig else host).feed(msg)  # FrameError if the DBC rejects it
        if record is not None:
            records[type(record).__name__] += 1
    # every frame the harness sent is in the capture, and so is every one it received
    # (the rig's heartbeats from before the harness opened the bus come on top)
    assert frames["host"] == bus["frames_sent"]
    assert frames["rig"] >= bus["frames_received"] > 0
    periods = bus["periods"]
    assert records[TorqueCommand.__name__] >= periods
    assert records[RigFeedback.__name__] >= periods
    assert records[Heartbeat.__name__] >= 2  # both ends keep their heartbeat going
