"""One-way latency of python-can-remote on the loopback address, with a rig-like load.

Two processes, as ``scripts/paced_hil_native.sh`` runs them: a "rig" that hosts
python-can-remote's ``RemoteServer`` on its own ``virtual`` channel (bound to
127.0.0.1) and, every period, publishes a 64-byte and a 32-byte CAN FD frame stamped
with ``time.monotonic()``, then busies its interpreter for ``--work`` (the emulator's
mechanism step) while a second thread busies it ``--log-work`` per period (the
emulator's log thread); and a "host" that blocks on ``recv``, notes each frame's
one-way latency, and answers every 64-byte frame with a stamped 20-byte command at
once, whose latency the rig notes when it reads it.  With ``--separate-server`` the
server is its own process (``python -m can_remote``) and both are clients.

Prints the latency percentiles both ways (us) and the number above 1 and 3 periods.
Run from the project root::

    python3 benchmarks/remote_can_latency.py [--period S] [--seconds S] [--work S]
                                             [--log-work S] [--separate-server]
"""

import argparse
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import can
import numpy as np

STAMP = struct.Struct("<d")


def _busy(seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def rig(args, url_file):
    """The rig process: server (unless separate), paced publisher, load."""
    if args.separate_server:
        bus = can.Bus(interface="remote", channel=args.url, fd=True,
                      receive_own_messages=False)
    else:
        from can_remote import RemoteServer
        bus = can.Bus(interface="virtual", channel="bench", fd=True,
                      receive_own_messages=False)
        server = RemoteServer("127.0.0.1", 0, interface="virtual", channel="bench", fd=True,
                              receive_own_messages=False)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        with open(url_file, "w") as f:
            f.write(f"ws://127.0.0.1:{server.server_address[1]}/")
    sys.setswitchinterval(args.switch_interval)
    stop = threading.Event()
    if args.log_work > 0:
        def log_load():
            while not stop.is_set():
                time.sleep(args.period)
                _busy(args.log_work)
        threading.Thread(target=log_load, daemon=True).start()
    # wait for the host's first frame, then run
    while bus.recv(1.0) is None:
        pass
    latencies = []
    h = args.period
    next_tick = time.perf_counter() + h
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        while True:
            msg = bus.recv(max(0.0, next_tick - time.perf_counter()))
            if msg is not None and msg.arbitration_id == 0x110:
                latencies.append(time.monotonic() - STAMP.unpack_from(msg.data)[0])
            if msg is None and time.perf_counter() >= next_tick:
                break
        _busy(args.work)
        for arb, size in ((0x190, 64), (0x191, 32)):
            data = STAMP.pack(time.monotonic()) + bytes(size - STAMP.size)
            bus.send(can.Message(arbitration_id=arb, data=data, is_fd=True,
                                 bitrate_switch=True, is_extended_id=False))
        next_tick += h
        if time.perf_counter() > next_tick + h:
            next_tick = time.perf_counter() + h
    stop.set()
    bus.send(can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False))
    time.sleep(0.2)
    np.save(args.out + ".rig.npy", np.asarray(latencies))


def host(args):
    """The host process: blocking recv, answer each motion frame with a command."""
    bus = can.Bus(interface="remote", channel=args.url, fd=True, receive_own_messages=False)
    bus.send(can.Message(arbitration_id=0x7E0, data=bytes(8), is_extended_id=False))
    latencies = []
    while True:
        msg = bus.recv(5.0)
        if msg is None or msg.arbitration_id == 0x7FF:
            break
        if msg.arbitration_id in (0x190, 0x191):
            latencies.append(time.monotonic() - STAMP.unpack_from(msg.data)[0])
        if msg.arbitration_id == 0x190:
            bus.send(can.Message(arbitration_id=0x110,
                                 data=STAMP.pack(time.monotonic()) + bytes(12), is_fd=True,
                                 bitrate_switch=True, is_extended_id=False))
    np.save(args.out + ".host.npy", np.asarray(latencies))
    bus.shutdown()


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_listening(port, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise RuntimeError(f"nothing listens on 127.0.0.1:{port}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--period", type=float, default=0.001, help="s")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--work", type=float, default=0.0003,
                        help="rig's busy time per period, s")
    parser.add_argument("--log-work", type=float, default=0.0,
                        help="busy time per period of a second rig thread, s")
    parser.add_argument("--switch-interval", type=float, default=5e-4,
                        help="rig's sys.setswitchinterval, s")
    parser.add_argument("--separate-server", action="store_true")
    parser.add_argument("--role", choices=["rig", "host"], help=argparse.SUPPRESS)
    parser.add_argument("--url", help=argparse.SUPPRESS)
    parser.add_argument("--out", default=f"/tmp/remote_can_latency_{os.getpid()}",
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == "rig":
        return rig(args, args.out + ".url")
    if args.role == "host":
        return host(args)
    me = [sys.executable, os.path.abspath(__file__)] + (argv if argv is not None
                                                        else sys.argv[1:])
    cpus = sorted(os.sched_getaffinity(0))
    pin = (lambda k: ["taskset", "-c", str(cpus[k % len(cpus)])]) if len(cpus) >= 2 \
        else (lambda k: [])
    procs = []
    try:
        if args.separate_server:
            port = _free_port()
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "can_remote", "-i", "virtual", "-c", "bench", "-H",
                 "127.0.0.1", "-p", str(port), "--fd"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            _wait_listening(port)
            url = f"ws://127.0.0.1:{port}/"
            procs.append(subprocess.Popen(pin(1) + me + ["--role", "rig", "--url", url,
                                                         "--out", args.out]))
        else:
            procs.append(subprocess.Popen(pin(1) + me + ["--role", "rig", "--out", args.out]))
            while not os.path.exists(args.out + ".url"):
                time.sleep(0.05)
            time.sleep(0.1)
            url = open(args.out + ".url").read()
            os.remove(args.out + ".url")
        procs.append(subprocess.Popen(pin(0) + me + ["--role", "host", "--url", url,
                                                     "--out", args.out]))
        procs[-1].wait()
        procs[-2].wait()
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
                p.wait()
    h = args.period
    for name, path in (("rig -> host (feedback)", args.out + ".host.npy"),
                       ("host -> rig (command)", args.out + ".rig.npy")):
        lat = np.load(path) * 1e6
        os.remove(path)
        p50, p99, p999, top = np.percentile(lat, [50, 99, 99.9, 100])
        print(f"{name}: {lat.size} frames, median {p50:.0f} us, p99 {p99:.0f}, "
              f"p99.9 {p999:.0f}, max {top:.0f}; > 1 period {int((lat > h * 1e6).sum())}, "
              f"> 3 periods {int((lat > 3 * h * 1e6).sum())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
