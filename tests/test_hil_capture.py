"""candump captures of HIL runs (SocketCAN only): an IMAC-style run decodes completely
with the DBC; the CiA 402 pitch test's frames come once per period on each channel.

Collected where the kernel has a vcan (natively, or inside user-mode-linux through
``test_socketcan_in_uml.py``), since candump listens on a real interface.
"""

import json
import signal
import subprocess
import time
from collections import Counter, defaultdict

import can
import pytest

from hil_support import (CANDUMP_PROBE_ID, ROOT, SHARED_PITCH_RUN_S, VCAN_CHANNEL,
                         shared_pitch_run, socketcan_rig, vcan_channels)
from wdpr_hil.can.cia402 import objects as od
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


def test_candump_of_the_cia402_pitch_run_has_each_frame_once_per_period(tmp_path_factory):
    """``candump -L any`` of the CiA 402 pitch test over vcan0..vcan3 (the run that
    test_hil.py's socketcan cases read): on each channel, each period, one SYNC (0x080),
    and each node's RPDO (0x200 + id) and TPDO (0x180 + id) once.

    The link's periods on a channel: its RPDOs then its SYNC; the drives answer every
    SYNC with their TPDOs, and in lock-step the harness waits for all of them before
    the next period.  So between two SYNCs a channel carries its nodes' TPDOs (the
    answer to the first) and then their RPDOs (the next period's), each once, for every
    period from the enable's to the run's last; the disable sends two periods at once
    at the end (RPDOs with controlword 0, then SYNC, twice), answered too.
    """
    out, _, _, capture = shared_pitch_run("socketcan", "cia402_4x2", tmp_path_factory)
    summary = json.loads((out / "summary.json").read_text())
    bus_stats = summary["bus"]
    periods = bus_stats["periods"]
    assert summary["stop_reason"] == "completed"
    assert periods == round(SHARED_PITCH_RUN_S["socketcan"] / summary["control_period_s"])
    from wdpr_hil.config.rig import load_rig
    bus = load_rig(out / "rig_variant.yaml").bus
    channels = vcan_channels(len(bus.channels))
    cyclic = defaultdict(list)   # channel -> ids of SYNC, TPDO1, RPDO1 frames in order
    heartbeats = defaultdict(set)
    host_frames = 0
    for msg in can.CanutilsLogReader(capture):
        if msg.arbitration_id == CANDUMP_PROBE_ID:
            continue
        assert msg.channel in channels, msg.channel
        cob = msg.arbitration_id
        if cob == od.SYNC_COB_ID or od.TPDO1_BASE < cob < od.RPDO1_BASE + 0x80:
            cyclic[msg.channel].append(cob)
            host_frames += cob == od.SYNC_COB_ID or cob > od.RPDO1_BASE
        elif od.HEARTBEAT_BASE < cob < od.HEARTBEAT_BASE + 0x80:
            heartbeats[msg.channel].add(cob - od.HEARTBEAT_BASE)
    # the capture has every frame of the cyclic path the harness counted as sent
    assert host_frames == bus_stats["frames_sent"]
    # SYNCs: the enable's period, the run's, and the disable's two
    syncs = periods + 3
    for channel, labels in zip(channels, bus.channels):
        frames = cyclic[channel]
        nodes = labels.node_ids
        tpdos = sorted(od.TPDO1_BASE + n for n in nodes)
        rpdos = sorted(od.RPDO1_BASE + n for n in nodes)
        at = [k for k, cob in enumerate(frames) if cob == od.SYNC_COB_ID]
        assert len(at) == syncs, (channel, len(at), syncs)
        assert sorted(frames[:at[0]]) == rpdos, channel   # the enable's RPDOs
        for k in range(syncs - 2):   # the answer to SYNC k, then period k + 1's RPDOs
            window = frames[at[k] + 1:at[k + 1]]
            assert (sorted(window[:len(nodes)]) == tpdos
                    and sorted(window[len(nodes):]) == rpdos), (channel, k, window)
        # the disable's two periods at once, both answered
        tail = [cob for cob in frames[at[-2] + 1:] if cob != od.SYNC_COB_ID]
        assert sorted(tail) == sorted(rpdos + 2 * tpdos), (channel, tail)
        # the host's heartbeat (node 127) and every drive's on their channel
        assert heartbeats[channel] >= {127, *nodes}, (channel, heartbeats[channel])
