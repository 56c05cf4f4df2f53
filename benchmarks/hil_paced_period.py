"""The fastest control period a paced (real-time) HIL pitch test holds on this machine.

Runs ``wdpr-hil emulate-rig --mode paced`` and ``wdpr-hil pitch-test --target hil
--mode paced`` as two processes over SocketCAN for each period asked, and prints,
per period: whether the run completed, the deadline misses, the periods that
ran without fresh feedback, the period jitter (median / p99 / max), the CAN
round trip, and the pitch error (max and RMS).  Needs a kernel vcan: on a
machine without one run it inside user-mode-linux::

    python3 -m wdpr_hil.cli.uml_vcan -- python3 benchmarks/hil_paced_period.py

Options: ``--periods 0.001 0.002 ...`` (s), ``--duration S`` (simulated s per
run), ``--channel vcan0``, ``--gains G`` (a gain set for slower periods, e.g.
``rigs/gains/designed_sampled_5ms.yaml``).
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_at(period_s, duration_s, channel, out, gains=None):
    """One paced run; returns its summary dict (or None and the emulator's output)."""
    emulator = subprocess.Popen(
        [sys.executable, "-m", "wdpr_hil.cli.app", "emulate-rig", "--can-interface", "socketcan",
         "--can-channel", channel, "--mode", "paced", "--period", repr(period_s),
         "--log", str(out / "rig_emulator.mcap"), "--once", "--idle-exit", "20"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    harness = subprocess.run(
        [sys.executable, "-m", "wdpr_hil.cli.app", "pitch-test", "--target", "hil",
         "--mode", "paced", "--can-interface", "socketcan", "--can-channel", channel,
         "--period", repr(period_s), "--duration", repr(duration_s), "--out", str(out),
         "--quiet"] + ([] if gains is None else ["--gains", gains]),
        cwd=ROOT, capture_output=True, text=True)
    try:
        emulator_output, _ = emulator.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        emulator.kill()
        emulator_output, _ = emulator.communicate()
    summary_path = out / "summary.json"
    if not summary_path.exists():
        return None, harness.stderr + emulator_output
    return json.loads(summary_path.read_text()), emulator_output


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--periods", type=float, nargs="+",
                        default=[0.001, 0.002, 0.004, 0.005, 0.008, 0.010])
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--gains", default=None, help="gain file (default: the harness's)")
    args = parser.parse_args(argv)
    print(f"{'period ms':>9} {'done':>5} {'periods':>7} {'missed':>6} {'no fb':>6} "
          f"{'jit med us':>10} {'jit p99 us':>10} {'jit max ms':>10} {'rtt med us':>10} "
          f"{'pitch max':>9} {'pitch rms':>9}  stop  (pitch error in deg, after 1 s)")
    held = []
    for period in args.periods:
        with tempfile.TemporaryDirectory() as tmp:
            summary, why = run_at(period, args.duration, args.channel, Path(tmp), args.gains)
        if summary is None:
            print(f"{period * 1e3:9.1f}  no summary: {why.strip().splitlines()[-1:]}")
            continue
        bus = summary["bus"]
        done = summary["stop_reason"] == "completed"
        miss_fraction = bus["deadline_misses"] / max(1, bus["periods"])
        if done and miss_fraction < 0.01:
            held.append(period)

        def us(key, scale=1e6):
            v = bus.get(key)
            return float("nan") if v is None else v * scale
        pitch, pitch_rms = (float("nan") if v is None else v for v in (
            summary["pose_error_max"]["pitch_deg"], summary["pose_error_rms"]["pitch_deg"]))
        print(f"{period * 1e3:9.1f} {str(done):>5} {bus['periods']:7d} "
              f"{bus['deadline_misses']:6d} {bus['periods_without_feedback']:6d} "
              f"{us('period_jitter_median_s'):10.0f} {us('period_jitter_p99_s'):10.0f} "
              f"{us('period_jitter_max_s', 1e3):10.2f} {us('round_trip_median_s'):10.0f} "
              f"{pitch:9.4f} {pitch_rms:9.4f}  {summary['stop_reason'][:70]}")
    print("fastest period held (completed, < 1 % deadline misses): "
          + (f"{min(held) * 1e3:g} ms" if held else "none of those tried"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
