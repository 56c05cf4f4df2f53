"""``wdpr-hil check-host``: measure this host's wake-up latency with cyclictest at the
paced run's period, CPU and scheduling, and say which watchdogs it holds."""

import json
import sys
from pathlib import Path

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import input_file, nonnegative_int, positive_float
from wdpr_hil.cli.bus_options import add_bus_argument, rig_with_bus_option
from wdpr_hil.cli.exit_codes import EXIT_BAD_INPUT, EXIT_HOST_NOT_HELD
from wdpr_hil.config.bus_writer import write_bus_with_watchdogs
from wdpr_hil.config.host_check import load_host_check
from wdpr_hil.config.rig import load_rig
from wdpr_hil.runs.cyclictest import (CyclictestError, measurement_plan, paced_harness_cpu,
                                      run_cyclictest)
from wdpr_hil.runs.host_check import bus_watchdogs, check_host

def add_check_host_arguments(parser):
    """Add the options of ``wdpr-hil check-host`` to an argparse parser."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file: its period and bus (a bundled name or a path; "
                             f"default {defaults.DEFAULT_RIG})")
    add_bus_argument(parser, "the watchdogs checked")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period, s (default: the rig's control.period_s)")
    parser.add_argument("--duration", type=positive_float, default=None,
                        help="measurement time, s, whole seconds (default: the rules' "
                             "duration_s, 30)")
    parser.add_argument("--cpu", type=nonnegative_int, default=None,
                        help="CPU to measure on (default: the one a paced run pins its "
                             "harness to, the first this process may use, where it may use "
                             "2 or more; else not pinned)")
    parser.add_argument("--priority", type=nonnegative_int,
                        default=defaults.PACED_REALTIME_PRIORITY,
                        help="SCHED_FIFO priority (default "
                             f"{defaults.PACED_REALTIME_PRIORITY}, scripts/paced_hil_native.sh's;"
                             " 0: normal scheduling; where not permitted, normal scheduling "
                             "and a line saying how to permit it)")
    parser.add_argument("--rules", type=input_file("host_check"),
                        default=defaults.DEFAULT_HOST_CHECK,
                        help="rules of the extrapolation and verdict (rigs/host/; default "
                             f"{defaults.DEFAULT_HOST_CHECK})")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="write DIR/host.json, DIR/host_latency.png (the histogram with "
                             "the watchdogs) and DIR/cyclictest_histogram.txt")
    parser.add_argument("--write-bus", nargs=2, metavar=("B", "OUT"), default=None,
                        help="write a copy of bus file B (a bundled name or a path) to OUT "
                             "with the recommended watchdogs, in seconds")
    parser.set_defaults(handler=check_host_main)
    return parser


def check_host_main(args):
    """Run ``wdpr-hil check-host``; 0 when the host holds the bus file's watchdogs, 1 when
    not (the figures and the watchdog it would hold are printed either way), 2 on a bad
    input or where cyclictest is missing or fails."""
    rig = rig_with_bus_option(load_rig(args.rig), args)
    rules = load_host_check(args.rules)
    period_s = rig.period_s if args.period is None else args.period
    write_source = (None if args.write_bus is None
                    else defaults.resolve_input("bus", args.write_bus[0]))
    cpu = paced_harness_cpu() if args.cpu is None else args.cpu
    plan = measurement_plan(period_s, rules.duration_s if args.duration is None
                            else args.duration, cpu, args.priority, rules.histogram_range_us)
    notes = [n for n in (plan.fifo_refused and f"{plan.fifo_refused}; measured under normal "
                         "scheduling (SCHED_OTHER)", plan.mlock_refused) if n]
    for note in notes:
        print(f"wdpr-hil check-host: {note}", file=sys.stderr)
    out = args.out
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    try:
        histogram, command = run_cyclictest(
            plan, None if out is None else out / "cyclictest_histogram.txt")
    except CyclictestError as err:
        print(f"wdpr-hil check-host: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    period_s = plan.interval_us * 1e-6   # what was measured (whole us)
    check = check_host(histogram, period_s, bus_watchdogs(rig.bus, period_s), rules,
                       measured_s=max(plan.duration_s, histogram.total * period_s))
    figures = {"command": command, "cpu": plan.cpu,
               "scheduling": (f"SCHED_FIFO {plan.priority}" if plan.priority
                              else "SCHED_OTHER"),
               "mlockall": plan.mlockall, "notes": notes, "duration_s": plan.duration_s,
               "bus": {"name": rig.bus.name, "path": rig.bus.path},
               **check.as_dict(),
               "rules": {"path": str(args.rules), "fires_per_hour_limit":
                         rules.fires_per_hour_limit,
                         "recommendation_margin": rules.recommendation_margin}}
    if write_source is not None:
        written = write_bus_with_watchdogs(
            write_source, args.write_bus[1], check.recommended_s, check.recommended_s,
            note=(f"(wdpr-hil check-host: {check.recommended_s * 1e3:g} ms, "
                  f"{check.recommended_periods} periods of {period_s * 1e3:g} ms; host max "
                  f"{check.max_us:g} us, p99.99 {check.quantiles_us['p99.99']:g} us over "
                  f"{plan.duration_s} s)"))
        figures["written_bus"] = written.path
    if out is not None:
        from wdpr_hil.report.host_figure import host_latency_figure
        (out / "host.json").write_text(json.dumps(figures, indent=1) + "\n")
        (out / "host_latency.png").write_bytes(host_latency_figure(histogram, check).png)
    if args.json:
        print(json.dumps(figures, indent=1))
    else:
        print(_text(figures, check, rig.bus, rules, plan))
    return 0 if check.holds else EXIT_HOST_NOT_HELD


def _us(value):
    """A latency in us as text: us below 1 ms, ms above."""
    return f"{value:.0f} us" if value < 1000 else f"{value / 1000:.2f} ms"


def _rate(value):
    return "n/a" if value is None else f"{value:,.3g}"


def _text(figures, check, bus, rules, plan):
    """The human-readable report of ``figures``."""
    p_ms = check.period_s * 1e3
    q = check.quantiles_us
    lines = [f"check-host: cyclictest {plan.duration_s} s at {p_ms:g} ms, "
             f"CPU {'not pinned' if plan.cpu is None else plan.cpu}, {figures['scheduling']}"
             f"{', mlockall' if plan.mlockall else ''}",
             f"  {figures['command']}",
             f"  {check.wakeups:,} wake-ups in {check.measured_s:g} s; latency p50 "
             f"{_us(q['p50'])}, p99 {_us(q['p99'])}, p99.9 {_us(q['p99.9'])}, p99.99 {_us(q['p99.99'])}, max {_us(check.max_us)}"]
    for note in figures["notes"]:
        lines.append(f"  note: {note}")
    tail = check.tail
    if tail is not None:
        lines.append(f"  tail: exponential above {_us(tail.threshold_us)} ({tail.samples} "
                     f"wake-ups, {100 * tail.fraction:.3g} %), mean excess "
                     f"{_us(tail.mean_excess_us)}")
    lines.append(f"bus {bus.name} ({bus.path}): wake-ups an hour outlasting each watchdog "
                 f"(later than W - {p_ms:g} ms; estimate: the larger of the measured rate "
                 "and the exponential tail's)")
    for w in check.watchdogs:
        lines.append(f"  {w.name} ({w.field}) {w.seconds * 1e3:g} ms: {_rate(w.per_hour)} "
                     f"an hour (measured {_rate(w.measured_per_hour)}, tail "
                     f"{_rate(w.as_dict()['model_per_hour'])}) "
                     f"{'held' if w.held else 'FIRES'}")
    limit = rules.fires_per_hour_limit
    held_by = (f"it holds a watchdog of {check.recommended_s * 1e3:g} ms "
               f"({check.recommended_periods} periods): estimated under "
               f"{limit / rules.recommendation_margin:g} an hour, the limit of {limit:g} with a "
               f"margin of {rules.recommendation_margin:g}")
    if check.holds:
        lines.append(f"verdict: this host holds {p_ms:g} ms with the bus file's watchdogs "
                     f"(each under {limit:g} an hour); {held_by}")
    else:
        lines.append(f"verdict: this host does NOT hold {p_ms:g} ms with the bus file's "
                     f"watchdogs (some fire {limit:g} or more times an hour); {held_by}; "
                     f"`wdpr-hil check-host --write-bus {bus.name} OUT` writes a bus file "
                     "with it")
    if "written_bus" in figures:
        lines.append(f"wrote {figures['written_bus']} (both watchdogs "
                     f"{check.recommended_s * 1e3:g} ms)")
    lines.append(f"The hour figures are an estimate, extrapolated from the measured tail "
                 f"(wdpr_hil/runs/host_check.py): an hour holds "
                 f"{3600.0 / check.measured_s:,.0f} times the time measured, and a busier "
                 "hour of this host gives more.")
    return "\n".join(lines)
