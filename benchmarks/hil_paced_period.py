"""The fastest control period a paced (real-time) HIL pitch test holds on this machine.

Runs ``wdpr-hil emulate-rig --mode paced`` and ``wdpr-hil pitch-test --target hil
--mode paced`` as two processes over SocketCAN, ``--repeats`` times for each period
asked, and prints, per run: whether it completed, the deadline misses, the periods
that ran without fresh feedback, the period jitter (median / p99 / max), the CAN
round trip, the pitch error (median, max and RMS after the settling second), the
harness's CPU time per period while its loop ran (to the guest's 10-ms accounting tick
in user-mode-linux), its garbage collections, the emulator's overruns (periods it
started more than one period late) and why the run stopped; per period: completed k of
N and the figures' ranges.  Needs a kernel vcan: on a machine without one run it inside
user-mode-linux, with the runs' files on the guest's tmpfs (``TMPDIR=/dev/shm``; the
guest's ``/tmp`` is the host's, through hostfs)::

    python3 -m wdpr_hil.cli.uml_vcan -- env TMPDIR=/dev/shm python3 \\
        benchmarks/hil_paced_period.py --periods 0.002 --repeats 10 \\
        --gains rigs/gains/designed_sampled_2ms.yaml --realtime-priority 10 \\
        --rig-realtime-priority 20

Options: ``--periods 0.001 0.002 ...`` (s), ``--repeats N`` (runs per period),
``--duration S`` (simulated s per run), ``--channel vcan0``, ``--gains G`` (a gain set
for the period, e.g. ``rigs/gains/designed_sampled_5ms.yaml``), ``--realtime-priority
N`` and ``--rig-realtime-priority N`` (SCHED_FIFO priority of the harness's and of the
emulator's loop, 0: normal scheduling), ``--watchdog-periods N`` (both watchdogs of
each run, control periods of its period, in a copy of the rig's bus given with
``--bus``; default 3, the shipped buses' 3 ms at 1 ms), ``--keep DIR`` (keep each run's
summary, logs and the emulator's output there).
"""

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wdpr_hil.config.bus_writer import write_bus_with_watchdogs  # noqa: E402
from wdpr_hil.config.rig import load_rig  # noqa: E402
from wdpr_hil.log.mcap_log import read_run_log  # noqa: E402

# Wall time without any frame after which the emulator exits, s (the harness's first run
# in a fresh guest builds its Diagram and loads its kernels for more than 20 s).
EMULATOR_IDLE_EXIT_S = 120.0
# Wall time allowed for the emulator to end after the harness, s.
EMULATOR_END_TIMEOUT_S = 60.0
# Deadline misses a held run may have, fraction of its periods.
HELD_MISS_FRACTION = 0.01


def run_at(period_s, duration_s, channel, out, gains=None, realtime_priority=0,
           rig_realtime_priority=0, watchdog_periods=3):
    """One paced run of ``duration_s`` s at ``period_s`` s over ``channel``, files in
    ``out``, the harness's loop at SCHED_FIFO ``realtime_priority`` and the emulator's
    at ``rig_realtime_priority`` (0: normal scheduling), both watchdogs
    ``watchdog_periods`` periods long; returns (summary dict or None, the emulator's
    output and, without a summary, the harness's stderr)."""
    bus_file = out / "bus.yaml"
    watchdog_s = watchdog_periods * period_s
    write_bus_with_watchdogs(load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml").bus.path, bus_file,
                             watchdog_s, watchdog_s)
    bus = ["--bus", str(bus_file)]
    priority = ["--realtime-priority", str(realtime_priority)] if realtime_priority else []
    rig_priority = (["--realtime-priority", str(rig_realtime_priority)]
                    if rig_realtime_priority else [])
    emulator = subprocess.Popen(
        [sys.executable, "-m", "wdpr_hil.cli.app", "emulate-rig", "--can-interface", "socketcan",
         "--can-channel", channel, "--mode", "paced", "--period", repr(period_s),
         "--log", str(out / "rig_emulator.mcap"), "--once",
         "--idle-exit", repr(EMULATOR_IDLE_EXIT_S)] + rig_priority + bus,
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    harness = subprocess.run(
        [sys.executable, "-m", "wdpr_hil.cli.app", "pitch-test", "--target", "hil",
         "--mode", "paced", "--can-interface", "socketcan", "--can-channel", channel,
         "--period", repr(period_s), "--duration", repr(duration_s), "--out", str(out),
         "--quiet", "--no-report"] + priority + bus
        + ([] if gains is None else ["--gains", gains]),
        cwd=ROOT, capture_output=True, text=True)
    try:
        emulator_output, _ = emulator.communicate(timeout=EMULATOR_END_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        emulator.kill()
        emulator_output, _ = emulator.communicate()
    (out / "emulator.txt").write_text(emulator_output)
    (out / "harness.txt").write_text(harness.stderr)
    summary_path = out / "summary.json"
    if not summary_path.exists():
        return None, (f"{harness.stderr}harness exit code {harness.returncode}\n"
                      f"{emulator_output}")
    return json.loads(summary_path.read_text()), emulator_output


def pitch_error_median(out, settle_s):
    """Median |pitch error| after ``settle_s`` (s), deg, from the run log in ``out``
    (NaN when the run ended before it)."""
    errors = read_run_log(out / "run.mcap").groups["/pose_error"]
    pitch = np.abs(errors.values[:, errors.field_names.index("pitch_deg")])
    after = pitch[errors.times_s >= settle_s]
    return float(np.median(after)) if after.size else float("nan")


def emulator_overruns(out):
    """Periods the emulator started more than one period late (its log's last
    ``/rig/timing`` row; None when it logged none)."""
    try:
        timing = read_run_log(out / "rig_emulator.mcap").groups["/rig/timing"]
    except (KeyError, OSError, ValueError):
        return None
    if not len(timing.times_s):
        return None
    return int(timing.values[-1, timing.field_names.index("overruns")])


def _figure(bus, key, scale):
    value = bus.get(key)
    return float("nan") if value is None else value * scale


def _row(period, summary, median, overruns):
    bus = summary["bus"]
    pitch_max, pitch_rms = (float("nan") if v is None else v for v in (
        summary["pose_error_max"]["pitch_deg"], summary["pose_error_rms"]["pitch_deg"]))
    return (f"{period * 1e3:9.1f} {str(summary['stop_reason'] == 'completed'):>5} "
            f"{bus['periods']:7d} {bus['deadline_misses']:6d} "
            f"{bus['periods_without_feedback']:6d} "
            f"{_figure(bus, 'period_jitter_median_s', 1e6):10.0f} "
            f"{_figure(bus, 'period_jitter_p99_s', 1e6):10.0f} "
            f"{_figure(bus, 'period_jitter_max_s', 1e3):10.2f} "
            f"{_figure(bus, 'round_trip_median_s', 1e6):10.0f} "
            f"{median:9.4f} {pitch_max:9.4f} {pitch_rms:9.4f} "
            f"{_figure(bus, 'loop_cpu_s', 1e6 / max(1, bus['periods'])):8.0f} "
            f"{'-' if overruns is None else overruns:>7}  {summary['stop_reason'][:90]}")


def _span(values, fmt):
    values = [v for v in values if v is not None and np.isfinite(v)]
    if not values:
        return "-"
    return fmt.format(min(values)) + ("" if len(values) == 1 else
                                      " - " + fmt.format(max(values)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--periods", type=float, nargs="+",
                        default=[0.001, 0.002, 0.003, 0.005])
    parser.add_argument("--repeats", type=int, default=1, help="runs per period")
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--gains", default=None, help="gain file (default: the harness's)")
    parser.add_argument("--realtime-priority", type=int, default=0,
                        help="SCHED_FIFO priority of the harness's loop (0: normal scheduling)")
    parser.add_argument("--rig-realtime-priority", type=int, default=0,
                        help="SCHED_FIFO priority of the emulator's loop (0: normal scheduling)")
    parser.add_argument("--watchdog-periods", type=int, default=3,
                        help="both watchdogs, control periods of each run's period (default 3)")
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep each run's files in DIR/<period ms>ms_<run>")
    args = parser.parse_args(argv)
    print(f"gains {args.gains or 'default'}, {args.duration:g} s a run, "
          f"SCHED_FIFO priority: harness {args.realtime_priority}, emulator "
          f"{args.rig_realtime_priority} (0: normal scheduling)")
    print(f"{'period ms':>9} {'done':>5} {'periods':>7} {'missed':>6} {'no fb':>6} "
          f"{'jit med us':>10} {'jit p99 us':>10} {'jit max ms':>10} {'rtt med us':>10} "
          f"{'pitch med':>9} {'pitch max':>9} {'pitch rms':>9} {'cpu us':>8} {'rig ovr':>7}  stop  "
          "(pitch error in deg, after the settling second)", flush=True)
    held = []
    for period in args.periods:
        rows = []
        for run in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp)
                summary, why = run_at(period, args.duration, args.channel, out, args.gains,
                                      args.realtime_priority, args.rig_realtime_priority,
                                      args.watchdog_periods)
                if summary is None:
                    print(f"{period * 1e3:9.1f}  no summary: {why.strip().splitlines()[-4:]}",
                          flush=True)
                    rows.append(None)
                else:
                    median = pitch_error_median(out, summary["settle_s"])
                    overruns = emulator_overruns(out)
                    rows.append((summary, median, overruns))
                    print(_row(period, summary, median, overruns), flush=True)
                    faults = [line for line in why.splitlines() if "FAULT" in line]
                    if faults:
                        print(f"{'':9}  emulator: {faults[0][:140]}", flush=True)
                    bus = summary["bus"]
                    print(f"{'':9}  harness: {bus.get('gc_collections')} garbage collections "
                          f"in the loop, longest {_figure(bus, 'gc_pause_max_s', 1e3):.2f} ms",
                          flush=True)
                if args.keep is not None:
                    shutil.copytree(out, args.keep / f"{period * 1e3:g}ms_{run}",
                                    dirs_exist_ok=True)
        done = [r for r in rows if r is not None and r[0]["stop_reason"] == "completed"]
        complete = [r for r in done if r[0]["bus"]["deadline_misses"]
                    < HELD_MISS_FRACTION * max(1, r[0]["bus"]["periods"])]
        print(f"{period * 1e3:g} ms: completed {len(done)} of {args.repeats} "
              f"({len(complete)} with < {HELD_MISS_FRACTION:.0%} deadline misses); "
              f"completed runs: deadline misses "
              f"{_span([r[0]['bus']['deadline_misses'] for r in done], '{:.0f}')}, "
              f"no fresh feedback "
              f"{_span([r[0]['bus']['periods_without_feedback'] for r in done], '{:.0f}')}, "
              f"jitter p99 "
              f"{_span([_figure(r[0]['bus'], 'period_jitter_p99_s', 1e3) for r in done], '{:.2f}')}"
              f" ms, pitch median {_span([r[1] for r in done], '{:.4f}')}, max "
              f"{_span([r[0]['pose_error_max']['pitch_deg'] for r in done], '{:.3f}')} deg",
              flush=True)
        if args.repeats and len(complete) == args.repeats:
            held.append(period)
    print("fastest period held (every run completed, < 1 % deadline misses): "
          + (f"{min(held) * 1e3:g} ms" if held else "none of those tried"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
