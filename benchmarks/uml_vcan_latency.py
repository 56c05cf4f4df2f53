"""Boot time of the user-mode-linux vcan guest and CAN FD round-trip latency in it.

Usage::

    python benchmarks/uml_vcan_latency.py [--trips 2000] [--warmup 200] [--timeout 600]

Boots UML (wdpr_hil.testing.uml_vcan.run_in_uml) with vcan0 at mtu 72 and runs this script's
inner part there: a "ping" process sends a 64-byte CAN FD frame (id 0x100, BRS) through
a python-can socketcan Bus, an "echo" process (a second OS process with its own Bus)
sends it back as id 0x101, and the ping side times send -> echoed frame received with
time.perf_counter.  Printed: UML boot time (launch until the command starts), wall time,
and the median / p99 / max of ``--trips`` round trips after ``--warmup`` untimed ones.
If the host kernel has vcan0 itself (host_has_vcan), the same measurement also runs
natively for comparison.  Note UML is a single virtual CPU: each round trip includes
two guest context switches.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from wdpr_hil.testing import uml_vcan  # noqa: E402

PING_ID, ECHO_ID = 0x100, 0x101


def open_bus(channel, can_id):
    """A python-can socketcan FD Bus on ``channel`` receiving only ``can_id``."""
    import can

    return can.Bus(interface="socketcan", channel=channel, fd=True,
                   can_filters=[{"can_id": can_id, "can_mask": 0x7FF, "extended": False}])


def echo(channel, count):
    """Echo ``count`` ping frames back as ECHO_ID frames, then exit."""
    import can

    bus = open_bus(channel, PING_ID)
    print("ready", flush=True)
    for _ in range(count):
        msg = bus.recv(10.0)
        if msg is None:
            break
        bus.send(can.Message(arbitration_id=ECHO_ID, data=msg.data, is_fd=True,
                             bitrate_switch=True, is_extended_id=False))
    bus.shutdown()


def ping(channel, trips, warmup):
    """Round-trip times (s) of ``trips`` timed ping/echo exchanges with a child echo process."""
    import can

    bus = open_bus(channel, ECHO_ID)
    child = subprocess.Popen([sys.executable, __file__, "--echo", "--channel", channel,
                              "--count", str(trips + warmup)],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready", "echo process did not start"
    times = []
    for i in range(trips + warmup):
        payload = (i % 256).to_bytes(1, "little") * 64
        msg = can.Message(arbitration_id=PING_ID, data=payload, is_fd=True,
                          bitrate_switch=True, is_extended_id=False)
        t0 = time.perf_counter()
        bus.send(msg)
        got = bus.recv(5.0)
        dt = time.perf_counter() - t0
        if got is None or bytes(got.data) != payload:
            raise RuntimeError(f"round trip {i} failed: {got}")
        if i >= warmup:
            times.append(dt)
    child.wait(10)
    bus.shutdown()
    return times


def stats_ms(times):
    """median, p99 and max of a list of seconds, in ms."""
    s = sorted(times)
    return {"median_ms": s[len(s) // 2] * 1e3, "p99_ms": s[min(len(s) - 1, int(len(s) * 0.99))] * 1e3,
            "max_ms": s[-1] * 1e3, "n": len(s)}


def inner(channel, trips, warmup):
    """Measure and print one JSON line (run inside the guest or natively)."""
    times = ping(channel, trips, warmup)
    print(json.dumps(stats_ms(times)), flush=True)


def parse_report(output):
    """The JSON line of an inner run's output."""
    lines = [line for line in output.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"no result in output:\n{output}")
    return json.loads(lines[-1])


def print_stats(label, st):
    """One line of figures."""
    print(f"{label:<28} median {st['median_ms']:.3f} ms   p99 {st['p99_ms']:.3f} ms   "
          f"max {st['max_ms']:.3f} ms   ({st['n']} round trips, 64-byte CAN FD)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trips", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--timeout", type=float, default=600)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--count", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.echo:
        echo(args.channel, args.count)
        return 0
    if args.inner:
        inner(args.channel, args.trips, args.warmup)
        return 0

    ok, why = uml_vcan.uml_available()
    if not ok:
        print(f"user-mode-linux not usable: {why}")
        return 1
    result = uml_vcan.run_in_uml(
        [sys.executable, __file__, "--inner", "--channel", args.channel,
         "--trips", str(args.trips), "--warmup", str(args.warmup)],
        cwd=ROOT, timeout_s=args.timeout, channels=(args.channel,))
    if result.returncode != 0:
        print(result.output)
        return result.returncode
    print(f"UML boot (launch -> command start, vcan up): {result.boot_s:.2f} s; "
          f"whole run {result.wall_s:.2f} s")
    print_stats("UML guest, two processes:", parse_report(result.output))
    if uml_vcan.host_has_vcan(args.channel):
        native = subprocess.run([sys.executable, __file__, "--inner", "--channel", args.channel,
                                 "--trips", str(args.trips), "--warmup", str(args.warmup)],
                                capture_output=True, text=True, timeout=args.timeout)
        print_stats("host kernel, two processes:", parse_report(native.stdout))
    else:
        print("host kernel has no vcan: no native figure")
    return 0


if __name__ == "__main__":
    sys.exit(main())
