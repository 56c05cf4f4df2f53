"""Time to make a run's report from its log: reading the MCAP, judging, drawing, writing.

Usage::

    python benchmarks/report_speed.py [--run reports/pitch_test] [--repeat 3]

Takes a run folder (default ``reports/pitch_test``, the 10-s pitch test that
``scripts/run_pitch_test.sh`` writes) and prints, as medians over ``--repeat``
rounds: the log's size and message count, the time to read it into a
:class:`wdpr_hil.runs.record.RunRecord`, to measure the criteria from it, to
draw each figure group (PNG), and the whole ``write_report``; plus the ratio of
the report's time to the run's own wall time.
"""

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wdpr_hil.report.bus_figures import bus_figures  # noqa: E402
from wdpr_hil.report.run_page import write_report  # noqa: E402
from wdpr_hil.report.run_figures import pitch_test_figures, simulation_figures  # noqa: E402
from wdpr_hil.runs.record import load_run_record  # noqa: E402


def _timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default=str(ROOT / "reports" / "pitch_test"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", default=None,
                        help="folder for the written report (default: a temporary one)")
    args = parser.parse_args()
    log = Path(args.run) / "run.mcap"
    if not log.is_file():
        raise SystemExit(f"{log}: no run log; run scripts/run_pitch_test.sh first")
    t_read, record = _timed(lambda: load_run_record(log), args.repeat)
    messages = sum(len(g.times_s) for g in record.groups.values())
    print(f"log: {log.stat().st_size / 1e6:.1f} MB, {len(record.groups)} channels, "
          f"{messages} messages, {record.summary['simulated_s']:g} s of run")
    print(f"  read log          {t_read:7.2f} s  ({messages / t_read / 1e3:.0f} k messages/s)")
    t_judge, _ = _timed(record.criteria, args.repeat)
    print(f"  criteria          {t_judge * 1e3:7.2f} ms")
    groups = [("Figures 13-17", pitch_test_figures), ("Figures 3-11", simulation_figures),
              ("bus figures", bus_figures)]
    for name, draw in groups:
        if name == "Figures 13-17" and record.kind != "pitch-test":
            continue
        t_draw, figs = _timed(lambda: draw(record), args.repeat)
        if figs:
            print(f"  {name:<17} {t_draw:7.2f} s  ({len(figs)} figures, "
                  f"{t_draw / len(figs) * 1e3:.0f} ms each)")
    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or scratch
        t_all, _ = _timed(lambda: write_report(log, out), args.repeat)
    wall = json.loads(record.metadata["summary"])["wall_time_s"]
    print(f"  write_report      {t_all:7.2f} s  ({t_all / wall:.2f} x the run's wall time "
          f"of {wall:.1f} s)")


if __name__ == "__main__":
    main()
