"""Memory of a long paced HIL run over time: RSS of the harness, its log writer and the
rig emulator, sampled every few seconds, with the slope of each.

Runs ``scripts/paced_hil_native.sh`` (harness and emulator as processes of their own over
python-can-remote on the loopback address) for ``--minutes`` of real time and prints one
line per sample and, per process, the least-squares slope of its RSS over the second
half of the run (MB per hour) and its range there.  A flat memory is a slope near 0.

    python3 benchmarks/memory_over_time.py --minutes 60 [--period 0.005] [--gains G]
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
# How each process of the run is recognised in its command line.
ROLES = {"harness": "pitch-test", "emulator": "emulate-rig",
         "log writer": "multiprocessing.spawn"}


def find_roles(root):
    """{role: psutil.Process} among the descendants of ``root``."""
    found = {}
    for child in root.children(recursive=True):
        try:
            cmdline = " ".join(child.cmdline())
        except psutil.Error:
            continue
        for role, marker in ROLES.items():
            if marker in cmdline and role not in found:
                found[role] = child
    return found


def slope_mb_per_hour(times_s, rss_mb):
    """Least-squares slope (MB/h) and range (MB) of the second half of a series."""
    t, r = np.asarray(times_s), np.asarray(rss_mb)
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    if half.sum() < 3:
        return float("nan"), float("nan")
    slope = np.polyfit(t[half], r[half], 1)[0] * 3600.0
    return float(slope), float(r[half].max() - r[half].min())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="run length, min")
    parser.add_argument("--period", type=float, default=None, help="control period, s")
    parser.add_argument("--gains", default=None, help="gain set (bundled name or path)")
    parser.add_argument("--every", type=float, default=5.0, help="sampling interval, s")
    parser.add_argument("--out", default=None, help="run folder (default: a temporary one)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="wdpr-memory-"))
    command = ["bash", str(ROOT / "scripts" / "paced_hil_native.sh"),
               repr(args.minutes * 60.0), str(out)]
    if args.period is not None:
        command += ["--period", repr(args.period)]
    if args.gains is not None:
        command += ["--gains", args.gains]
    script = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    root = psutil.Process(script.pid)
    series = {role: ([], []) for role in ROLES}
    start = time.monotonic()
    print(f"{'t (s)':>8} " + " ".join(f"{role + ' (MB)':>16}" for role in ROLES))
    while script.poll() is None:
        now = time.monotonic() - start
        row = []
        for role, process in find_roles(root).items():
            try:
                rss = process.memory_info().rss / 1e6
            except psutil.Error:
                continue
            series[role][0].append(now)
            series[role][1].append(rss)
        for role in ROLES:
            t, r = series[role]
            row.append(f"{r[-1]:16.1f}" if t and t[-1] == now else f"{'-':>16}")
        print(f"{now:8.0f} " + " ".join(row), flush=True)
        time.sleep(args.every)
    output = script.stdout.read()
    print(output[-1500:])
    print(f"run folder: {out}")
    for role, (t, r) in series.items():
        if len(t) >= 6:
            slope, spread = slope_mb_per_hour(t, r)
            print(f"{role:12s}: {len(t)} samples over {t[-1] - t[0]:.0f} s; second half: "
                  f"slope {slope:+.2f} MB/h, range {spread:.2f} MB, last {r[-1]:.1f} MB")
    return script.returncode


if __name__ == "__main__":
    sys.exit(main())
