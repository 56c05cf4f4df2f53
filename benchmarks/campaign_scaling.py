"""Scaling of a robustness campaign with the number of Dask workers.

Runs the same campaign (default: 64 runs of the pitch test, 2 simulated seconds each)
with ``wdpr-hil campaign --workers 1`` and ``--workers 2`` (a local cluster each time,
start-up included) and prints the wall times and their ratio, plus the sum of the
runs' own wall times (the work) and the overhead of Dask and the start-up.

    python3 benchmarks/campaign_scaling.py [--samples 64] [--duration 2] [--workers 1 2]
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def time_campaign(workers, samples, duration, trajectory, out):
    command = [sys.executable, "-m", "wdpr_hil.cli.app", "campaign", "--trajectory", trajectory,
               "--samples", str(samples), "--duration", str(duration), "--workers",
               str(workers), "--out", str(out), "--quiet"]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"campaign failed (exit {done.returncode}):\n{done.stderr}")
    runs = [json.loads(p.read_text()) for p in (out / "runs").glob("run_*.json")]
    assert len(runs) == samples, f"{len(runs)} of {samples} runs recorded"
    return wall, sum(r["wall_time_s"] for r in runs), sum(r["pass"] for r in runs)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per run")
    parser.add_argument("--trajectory", default="pitch_sine", help="bundled name or path")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    print(f"campaign of {args.samples} runs x {args.duration:g} s of {args.trajectory}")
    walls = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.workers:
            wall, work, passed = time_campaign(n, args.samples, args.duration,
                                               args.trajectory, Path(tmp) / f"w{n}")
            walls[n] = wall
            print(f"  {n} worker(s): wall {wall:7.1f} s, runs' own time {work:7.1f} s, "
                  f"{wall / args.samples:5.2f} s per run, {passed}/{args.samples} pass")
    base = args.workers[0]
    for n in args.workers[1:]:
        print(f"  speed-up {base} -> {n} workers: {walls[base] / walls[n]:.2f}x "
              f"(ideal {n / base:.0f}x)")


if __name__ == "__main__":
    main()
