"""Memory of a long run over time: the unique set size (USS) of the harness, its log
writer and (HIL) the rig emulator, sampled every few seconds, with the slope of each.

``--target hil`` (default) starts ``wdpr-hil emulate-rig`` with a python-can-remote
server on the loopback address and ``wdpr-hil pitch-test --target hil`` over it, each a
process of its own (``--mode paced`` keeps to the wall clock; ``lockstep`` waits for each
feedback: the same code and log paths without the clock, for machines where a paced run
does not hold for long).  ``--target sim`` runs the simulation (as fast as it goes).
Prints one line per sample and, per process, the least-squares slope of its USS over the
second half of the run (MB per hour) and its range there: a flat memory is a slope near
0.  Every process it started is ended by its id.

    python3 benchmarks/memory_over_time.py --minutes 60 [--target hil|sim]
        [--mode paced|lockstep] [--period S] [--gains G]
"""

import argparse
import contextlib
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
WDPR = [sys.executable, "-m", "wdpr_hil.cli.app"]


def free_loopback_port():
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_for_listener(port, process, timeout_s=120.0):
    """Wait until something listens on 127.0.0.1:``port`` (``process`` must live)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise SystemExit("the emulator ended before its server listened")
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise SystemExit(f"nothing listens on 127.0.0.1:{port} after {timeout_s} s")


def slope_mb_per_hour(times_s, rss_mb):
    """Least-squares slope (MB/h) and range (MB) of the second half of a series."""
    t, r = np.asarray(times_s), np.asarray(rss_mb)
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    if half.sum() < 3:
        return float("nan"), float("nan")
    return float(np.polyfit(t[half], r[half], 1)[0] * 3600.0), float(np.ptp(r[half]))


def rss_mb(process):
    """Unique set size of ``process``, MB: the memory only it holds (not the pages it
    shares, such as the fixed-size ring between the harness and its log writer); None
    once it has gone."""
    try:
        return process.memory_full_info().uss / 1e6
    except psutil.Error:
        return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="run time, min")
    parser.add_argument("--target", choices=["hil", "sim"], default="hil")
    parser.add_argument("--mode", choices=["paced", "lockstep"], default="paced")
    parser.add_argument("--period", type=float, default=None, help="control period, s")
    parser.add_argument("--gains", default=None, help="gain set (bundled name or path)")
    parser.add_argument("--every", type=float, default=5.0, help="sampling interval, s")
    parser.add_argument("--out", default=None, help="run folder (default: a temporary one)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="wdpr-memory-"))
    shared = (["--period", repr(args.period)] if args.period else []) + \
             (["--gains", args.gains] if args.gains else [])
    started = []
    try:
        harness_command = WDPR + ["pitch-test", "--target", args.target, "--duration",
                                  repr(args.minutes * 60.0), "--out", str(out / "run"),
                                  "--quiet", "--no-report", *shared]
        if args.target == "hil":
            port = free_loopback_port()
            emulator = subprocess.Popen(
                WDPR + ["emulate-rig", "--mode", args.mode, "--can-interface", "virtual",
                        "--can-channel", f"memory-{os.getpid()}", "--serve-remote",
                        f"127.0.0.1:{port}", "--log", str(out / "rig_emulator.mcap"),
                        "--once", "--idle-exit", "30", *shared],
                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
            started.append(("emulator", emulator))
            wait_for_listener(port, emulator)
            harness_command += ["--mode", args.mode, "--can-interface", "remote",
                                "--can-channel", f"ws://127.0.0.1:{port}/"]
        harness = subprocess.Popen(harness_command, cwd=ROOT, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        started.insert(0, ("harness", harness))
        series = {}
        start = time.monotonic()
        roles = [name for name, _ in started] + ["log writer"]
        print(f"{'t (s)':>8} " + " ".join(f"{role + ' (MB)':>16}" for role in roles))
        while harness.poll() is None:
            now = time.monotonic() - start
            processes = {name: psutil.Process(p.pid) for name, p in started}
            writers = []
            with contextlib.suppress(psutil.Error):
                writers = [c for c in processes["harness"].children()
                           if "spawn_main" in " ".join(c.cmdline())]
            if writers:       # (the other child is multiprocessing's resource tracker)
                processes["log writer"] = writers[0]
            row = []
            for role in roles:
                value = rss_mb(processes[role]) if role in processes else None
                if value is not None:
                    series.setdefault(role, ([], []))
                    series[role][0].append(now)
                    series[role][1].append(value)
                row.append(f"{value:16.1f}" if value is not None else f"{'-':>16}")
            print(f"{now:8.0f} " + " ".join(row), flush=True)
            time.sleep(args.every)
        print(harness.stdout.read()[-1500:])
        print(f"run folder: {out}")
        for role, (t, r) in series.items():
            if len(t) >= 6:
                slope, spread = slope_mb_per_hour(t, r)
                print(f"{role:12s}: {len(t)} samples over {t[-1] - t[0]:.0f} s; second half: "
                      f"slope {slope:+.2f} MB/h, range {spread:.2f} MB, last {r[-1]:.1f} MB")
        return harness.returncode
    finally:
        for _, process in started:
            if process.poll() is None:
                process.terminate()
                process.wait(30)


if __name__ == "__main__":
    sys.exit(main())
