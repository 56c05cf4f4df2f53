"""Per-period cost of the CiA 402 cyclic exchange, each side, over python-can ``virtual``.

Usage::

    python benchmarks/cia402_cycle.py [--periods 2000] [--layouts 4x2 1x8]

For each bus layout (4 channels of 2 drives, 1 channel of 8) the harness's link
(:class:`wdpr_hil.can.cia402.drive_link.CanopenDriveLink`) runs ``--periods`` lock-step
periods against the emulated drives in this process, whose mechanism costs nothing
(a stand-in that returns fixed arrays), and prints, in us per period:

* ``wall``: one period's exchange, both sides (in one interpreter the two sides take
  turns on the GIL, so this is their sum plus the thread hand-offs, not what a harness
  and drives in separate processes would see);
* ``harness``: CPU of the link's thread: RPDOs (struct) and SYNC sent, TPDOs read and
  unpacked, heartbeats and EMCY looked at; python-can's virtual bus copies each frame
  (``deepcopy``) as it sends it, which is part of this figure;
* ``drives``: CPU of the emulated drives' threads (canopen's notifier thread per
  channel: RPDO into the object dictionary, SYNC: latch, state machine, TPDO sent);
* ``codec``: the harness's own work without any bus: 8 RPDOs packed into messages and
  8 TPDOs unpacked (what a socketcan harness adds to the kernel's send and receive);
* ``virtual``: what python-can's virtual bus itself costs for the period's frames
  (8 RPDOs and a SYNC per channel sent, 8 TPDOs received), timed on an idle channel;
* ``library``: the same period on canopen's own PDO path (``PdoVariable.raw`` then
  ``PdoMap.transmit()`` per RPDO, ``network.sync.transmit()``, the TPDOs received by
  the library's notifier thread and waited for with ``PdoMap.wait_for_reception`` and
  read with ``.raw``), wall and CPU of every thread of the harness's side.

The harness's thread CPU comes from ``time.thread_time``, the other threads' from psutil
(per thread of this process, in clock ticks of 10 ms: over 2000 periods a resolution
of 5 us a period).  The medians over ``--batches`` batches are printed; timings on a
shared machine are noisy.
"""

import argparse
import statistics
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from cia402_support import StandInRig, bus_1x8, bus_4x2  # noqa: E402
from wdpr_hil.can.cia402 import objects as od  # noqa: E402
from wdpr_hil.can.cia402.drive_link import CanopenDriveLink  # noqa: E402
from wdpr_hil.can.cia402.emulated_drives import EmulatedDrives  # noqa: E402

LAYOUTS = {"4x2": bus_4x2, "1x8": bus_1x8}


class FreeMechanism:
    """A mechanism that costs nothing: the same counts and speeds every period."""

    def __init__(self):
        self.counts = np.arange(8, dtype=np.int64) * 1000
        self.speeds = np.linspace(-10.0, 10.0, 8)

    def step(self, torques_N_m):
        return self.counts, self.speeds


def thread_cpu():
    """native thread id -> CPU s (user + system) of every thread of this process."""
    return {t.id: t.user_time + t.system_time for t in psutil.Process().threads()}


def open_buses(bus_config):
    tag = uuid.uuid4().hex[:8]
    names = [f"bench-{tag}-{c.name}" for c in bus_config.channels]
    return ([can.Bus(interface="virtual", channel=n) for n in names],
            [can.Bus(interface="virtual", channel=n) for n in names])


def per_period(before, after, ids, periods):
    return sum(after.get(i, 0.0) - before.get(i, 0.0) for i in ids) / periods * 1e6


def measure_link(link, drives, periods, batches, rig):
    torque = np.full(8, 0.1)
    main = threading.get_native_id()
    drive_ids = {t.native_id for t in threading.enumerate()
                 if t.native_id != main and "Notifier" in t.name}
    walls, harness, drive_cpu = [], [], []
    k = 0
    for _ in range(batches):
        c0, w0, t0 = thread_cpu(), time.perf_counter(), time.thread_time()
        for _ in range(periods):
            link.step(k * rig.period_s, torque)
            k += 1
        w1, t1, c1 = time.perf_counter(), time.thread_time(), thread_cpu()
        walls.append((w1 - w0) / periods * 1e6)
        harness.append((t1 - t0) / periods * 1e6)
        drive_cpu.append(per_period(c0, c1, drive_ids, periods))
    return statistics.median(walls), statistics.median(harness), statistics.median(drive_cpu)


def measure_codec(link, drives, repeats=2000):
    """The harness's and the drives' frame work of one period without a bus."""
    torque = np.full(8, 120, dtype=np.int64)
    tpdos = [d.tpdo_frame() for d in drives.drives]
    slots = [(link._tpdo_slots[d.channel][m.arbitration_id], m) for d, m in
             zip(link.drives, tpdos)]
    t0 = time.perf_counter()
    for _ in range(repeats):
        values = torque.tolist()
        for d in link.drives:
            d.rpdo_message.data = bytearray(d.pack_rpdo(0x0F, values[d.index]))
        for (i, unpack, _size), msg in slots:
            link._counts[i], link._velocity[i] = unpack(msg.data)
    host = (time.perf_counter() - t0) / repeats * 1e6
    rpdo = [d.rpdo_message.data for d in link.drives]
    t0 = time.perf_counter()
    for _ in range(repeats):
        with drives.lock:
            for d, data in zip(drives.drives, rpdo):
                d.on_rpdo(data)
            for d in drives.drives:
                d.latch()
            frames = [d.tpdo_frame() for d in drives.drives]
    assert all(f is not None for f in frames)
    device = (time.perf_counter() - t0) / repeats * 1e6
    return host, device


def measure_virtual(channels, repeats=2000):
    """python-can virtual's cost of one period's frames: (8 + channels) sends to one
    receiver and 8 receives, us."""
    name = f"bench-{uuid.uuid4().hex[:8]}"
    a, b = (can.Bus(interface="virtual", channel=name) for _ in range(2))
    msg = can.Message(arbitration_id=0x201, is_extended_id=False, data=bytes(4))
    try:
        t0 = time.perf_counter()
        for _ in range(repeats):
            a.send(msg)
        send = (time.perf_counter() - t0) / repeats
        t0 = time.perf_counter()
        for _ in range(repeats):
            b.recv(0.0)
        recv = (time.perf_counter() - t0) / repeats
    finally:
        a.shutdown()
        b.shutdown()
    return ((8 + channels) * send + 8 * recv) * 1e6


def measure_library(link, periods, batches, rig):
    """canopen's PDO path for the same period (the link's nodes, configured)."""
    before = {t.native_id for t in threading.enumerate()}
    link._go_library()
    nodes = [d.node for d in link.drives]
    rpdos = [n.rpdo[1] for n in nodes]
    tpdos = [n.tpdo[1] for n in nodes]
    networks = link.networks
    # the harness's side: this thread and the library's notifier threads it started
    harness_ids = {threading.get_native_id()} | {
        t.native_id for t in threading.enumerate() if t.native_id not in before}
    walls, cpus = [], []
    torque_pm = 79
    for _ in range(batches):
        c0, w0 = thread_cpu(), time.perf_counter()
        for _ in range(periods):
            for rpdo in rpdos:
                rpdo["Controlword"].raw = 0x0F
                rpdo["Target torque"].raw = torque_pm
                rpdo.transmit()
            for tpdo in tpdos:
                tpdo.is_received = False
            for network in networks:
                network.sync.transmit()
            for tpdo in tpdos:
                with tpdo.receive_condition:
                    if not tpdo.is_received:
                        tpdo.receive_condition.wait(rig.period_s * 200)
                if not tpdo.is_received:
                    raise RuntimeError(f"library path: {tpdo.name} not received")
                tpdo["Position actual value"].raw
                tpdo["Velocity actual value"].raw
        w1, c1 = time.perf_counter(), thread_cpu()
        walls.append((w1 - w0) / periods * 1e6)
        cpus.append(per_period(c0, c1, harness_ids, periods))
    return statistics.median(walls), statistics.median(cpus)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--periods", type=int, default=2000, help="periods per batch")
    parser.add_argument("--batches", type=int, default=3)
    parser.add_argument("--layouts", nargs="+", default=sorted(LAYOUTS), choices=sorted(LAYOUTS))
    args = parser.parse_args(argv)
    rig = StandInRig.from_rig_file()
    print(f"CiA 402 cyclic exchange, lock-step over python-can virtual, {args.batches} x "
          f"{args.periods} periods (medians, us per period)")
    for name in args.layouts:
        bus_config = LAYOUTS[name]()
        host, device = open_buses(bus_config)
        drives = EmulatedDrives(device, bus_config, rig, FreeMechanism(), stream=None).start()
        link = CanopenDriveLink(host, bus_config, rig, "lockstep")
        try:
            link.connect()
            link.enable(np.full(8, 0.1))
            wall, harness, drive_cpu = measure_link(link, drives, args.periods, args.batches,
                                                    rig)
            codec_host, codec_drives = measure_codec(link, drives)
            floor = measure_virtual(len(bus_config.channels))
            # the library's notifier threads read the link's buses from here on
            lib_wall, lib_cpu = measure_library(link, args.periods, args.batches, rig)
            print(f"{name}: wall {wall:5.0f}  harness {harness:4.0f} (codec {codec_host:3.0f}, "
                  f"virtual {floor:3.0f})  drives {drive_cpu:4.0f} (codec {codec_drives:3.0f})"
                  f"  library path: wall {lib_wall:5.0f}, harness CPU {lib_cpu:4.0f}")
            link._go_cyclic()  # (the library's notifiers off again: disable as after a run)
            link.disable()
        finally:
            link.close()
            drives.close()
            for bus in host + device:
                bus.shutdown()
    print(f"(SYNC COB-ID 0x{od.SYNC_COB_ID:03X}; the real-time issue's budget: the whole "
          "1-ms loop, ~90 us today)")


if __name__ == "__main__":
    main()
