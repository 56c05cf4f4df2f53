"""``wdpr-hil simulate`` and ``wdpr-hil pitch-test``: a closed-loop run in simulation or
over CAN (HIL), its summary, log and report."""

import json
import platform
import shlex
import sys
from datetime import datetime, timezone
from pathlib import Path

from wdpr_hil.can.host_link import MODES, PACED
from wdpr_hil.cli.arguments import (add_input_arguments, existing_path, input_file,
                                    nonnegative_float, nonnegative_int, positive_float)
from wdpr_hil.cli.bus_options import add_bus_argument, can_channels, rig_with_bus_option
from wdpr_hil.cli.check_trajectory import check_before_run
from wdpr_hil.cli.exit_codes import EXIT_REPORT_FAILED


def add_run_arguments(parser, trajectory_default=None):
    """Options of ``simulate`` and ``pitch-test`` (``trajectory_default`` None: required)."""
    add_input_arguments(parser, trajectory_default=trajectory_default)
    parser.add_argument("--duration", type=positive_float, default=None,
                        help="simulated seconds (default: the trajectory's duration_s)")
    parser.add_argument("--wire-model", default=None,
                        choices=["elastic", "bilateral_rigid"],
                        help="plant wire model (default: the rig file's wires.model; the "
                             "shipped rig's is elastic, unilateral)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--progress-every", type=positive_float, default=1.0,
                        help="wall s between two progress lines (default 1)")
    parser.add_argument("--no-report", action="store_true",
                        help="write summary.json and run.mcap only (`wdpr-hil report` makes "
                             "the report later)")
    parser.add_argument("--jacobian-table", type=existing_path, default=None,
                        help="offline J / (J^T)^+ table (`wdpr-hil tables build`); "
                             "HIL runs use (and build if missing) the default table of the "
                             "rig and trajectory")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period override, s (default: the rig's)")
    parser.add_argument("--feedback-age", type=nonnegative_int, default=None, metavar="N",
                        help="simulation only: the drives' feedback (encoder counts and "
                             "speeds, and the pose from them) N control periods late, as a "
                             "paced HIL run whose feedback missed its period (default: the "
                             "rig's sensor.feedback_age_periods, 0 in the shipped rig)")
    parser.add_argument("--period-jitter", type=nonnegative_float, default=None,
                        metavar="S",
                        help="simulation only: each torque command arrives late at the "
                             "drives by |S n| (n standard normal, clipped to half a period), "
                             "s, as a host's period jitter (default: none, or the campaign "
                             "run's)")
    parser.add_argument("--jitter-seed", type=nonnegative_int, default=None,
                        help="seed of --period-jitter's delays (default 0)")
    parser.add_argument("--campaign", type=input_file("campaign"), default=None,
                        help="simulation only: draw the plant's parameters as run "
                             "--campaign-run of this campaign file (`wdpr-hil campaign`)")
    parser.add_argument("--campaign-seed", type=nonnegative_int, default=None,
                        help="seed of that campaign (default: the campaign file's)")
    parser.add_argument("--campaign-run", type=nonnegative_int, default=None,
                        help="index of the campaign run to reproduce")


def add_hil_arguments(parser):
    """Options of ``pitch-test`` for a run over CAN (``--target hil``)."""
    parser.add_argument("--target", choices=["sim", "hil"], default="sim",
                        help="sim (the plant model) or hil (the rig, or its emulator, over CAN)")
    parser.add_argument("--can-interface", default=None,
                        help="python-can interface for --target hil (socketcan, virtual, "
                             "remote, ...)")
    parser.add_argument("--can-channel", default=None,
                        help="CAN channel(s), one per channel of the bus file, comma-separated "
                             "in its order, e.g. vcan0 (remote: ws://127.0.0.1:PORT/)")
    add_bus_argument(parser, "the HIL run")
    parser.add_argument("--mode", choices=MODES, default=PACED,
                        help="HIL: paced to the wall clock (default) or lockstep with an "
                             "emulator in lock-step mode")
    parser.add_argument("--inject-fault", action="append", default=[],
                        metavar="KIND[@T]",
                        help="HIL fault injection on the host side (repeatable); imac bus: "
                             "drop=FRACTION, corrupt-checksum@T, stop-commands@T, "
                             "unknown-frame@T, wrong-length@T, emergency-stop@T, "
                             "encoder-slip@T; cia402 bus: stop-heartbeat@T, stop-sync@T, "
                             "nmt-stop=NODE@T")
    parser.add_argument("--fault-seed", type=nonnegative_int, default=0,
                        help="seed of the random frame drops")
    parser.add_argument("--no-fault-reset", action="store_true",
                        help="HIL, cia402 bus: refuse to start when a drive is in Fault "
                             "(default: a fault reset before the enable)")
    parser.add_argument("--realtime-priority", type=nonnegative_int, default=0, metavar="N",
                        help="HIL: run the loop under SCHED_FIFO at priority N while the "
                             "drives are enabled (needs root or CAP_SYS_NICE; default 0: "
                             "normal scheduling)")
    parser.add_argument("--host-probe", choices=["auto", "around", "off"], default="auto",
                        help="HIL, paced: measure the host with cyclictest (rt-tests) beside "
                             "the loop on a CPU of its own (or before and after it where the "
                             "process may use one CPU), and before the loop for the "
                             "pre-flight of the watchdogs; summary.json's timing.host beside "
                             "timing.harness (default auto; around: before and after the "
                             "loop only, where the other CPUs are an emulator's; off: not "
                             "measured)")
    parser.add_argument("--host-probe-cpu", type=nonnegative_int, default=None, metavar="N",
                        help="HIL, paced: the CPU the probe measures on beside the loop "
                             "(default: the last CPU this process may use other than the "
                             "loop's, which is the first)")
    parser.add_argument("--host-probe-before", type=nonnegative_float, default=None,
                        metavar="S",
                        help="HIL, paced: seconds of the probe before the loop (and after "
                             "it, with no CPU beside it); default: run_probe_before_s of "
                             "rigs/host/check_host.yaml; 0: none")
    parser.add_argument("--connect-timeout", type=positive_float, default=10.0,
                        help="HIL: seconds to wait for the rig to answer (default 10)")
    parser.add_argument("--force", action="store_true",
                        help="HIL: start even though the trajectory fails its pre-flight "
                             "check (`wdpr-hil check-trajectory`); recorded in the summary")


def timing_text(timing):
    """The lines of summary.json's ``timing``: host and harness wake-up latency, and each
    hygiene step that did not take effect."""
    def figures(side):
        entry = timing.get(side) or {}
        if not entry.get("measured"):
            return f"{side}: not measured ({entry.get('reason', 'lock-step')})"
        q = entry["wake_up_latency_us"]
        return (f"{side}: wake-up latency p50 / p99 / p99.9 / max {q['p50']:.0f} / "
                f"{q['p99']:.0f} / {q['p99.9']:.0f} / {q['max']:.0f} us, "
                f"{entry['late_periods']} late periods"
                + (f" ({entry['placement']}, CPU {entry['cpu']})" if side == "host" else ""))
    lines = [f"  timing: {figures('host')}; {figures('harness')}"]
    for step in timing.get("hygiene", []):
        if not step["took_effect"]:
            lines.append(f"  hygiene: {step['step']}: {step['why_not']}")
    return "\n".join(lines)


def software_versions():
    import importlib.metadata as md
    versions = {"python": platform.python_version()}
    for name in ("wdpr-hil", "drake", "numpy", "scipy", "numba", "cvxpy", "python-can",
                 "cantools", "mcap", "matplotlib"):
        try:
            versions[name] = md.version(name)
        except md.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


# The options of simulate / pitch-test that a reproducing command spells out (--out and
# --quiet are left to the person running it again).
RUN_OPTIONS = ["target", "rig", "gains", "trajectory", "acceptance", "duration", "wire_model",
               "period", "feedback_age", "period_jitter", "jitter_seed", "jacobian_table",
               "campaign", "campaign_seed", "campaign_run",
               "can_interface", "can_channel", "bus", "mode", "inject_fault", "fault_seed",
               "no_fault_reset", "connect_timeout", "realtime_priority", "host_probe",
               "host_probe_cpu", "host_probe_before", "force"]


HIL_OPTIONS = {"can_interface", "can_channel", "bus", "mode", "inject_fault", "fault_seed",
               "no_fault_reset", "connect_timeout", "realtime_priority", "host_probe",
               "host_probe_cpu", "host_probe_before", "force"}


def reproducing_command(args, duration, target):
    """The command that runs this run again, every option spelled out (the defaults of
    the day included), with ``--out NEW_DIR`` so it does not overwrite this run."""
    words = ["wdpr-hil", args.command]
    for name in RUN_OPTIONS:
        value = duration if name == "duration" else getattr(args, name, None)
        if (value is None or value == [] or value is False
                or (target != "hil" and name in HIL_OPTIONS)):
            continue
        flag = "--" + name.replace("_", "-")
        if value is True:
            words.append(flag)
            continue
        for item in value if isinstance(value, list) else [value]:
            words += [flag, repr(item) if isinstance(item, float) else str(item)]
    return " ".join(shlex.quote(w) for w in words + ["--out", "NEW_DIR"])


def jacobian_table_of_run(args, rig, trajectory, target):
    """(table, path) the run uses: --jacobian-table, or for HIL the default one (built
    when missing or made for another rig, before anything is opened or sent on the bus);
    (None, None) for a simulation without."""
    from wdpr_hil.cli.tables import load_or_build_table
    from wdpr_hil.model.jacobian_tables import load_jacobian_table
    if args.jacobian_table is not None:
        return load_jacobian_table(args.jacobian_table, rig), str(args.jacobian_table)
    if target != "hil":
        return None, None
    table, path = load_or_build_table(rig, trajectory)
    return table, str(path)


def plant_of_run(args, rig, target):
    """(plant, campaign_run) of a simulation: the rig with its aerodynamic load and no
    jitter, or with --campaign the plant of run --campaign-run drawn as the campaign drew
    it, and the summary's ``campaign_run`` entry (None without --campaign)."""
    from wdpr_hil.config.campaign import PlantVariation
    from wdpr_hil.model.period_jitter import PeriodJitter
    jitter = getattr(args, "period_jitter", None)
    if jitter is not None and target != "sim":
        raise ValueError("--period-jitter is the simulated host's: only with --target sim "
                         "(a HIL run has its host's own)")
    if args.campaign is None:
        if args.campaign_seed is not None or args.campaign_run is not None:
            raise ValueError("--campaign-seed and --campaign-run need --campaign")
        return PlantVariation(plant_rig=rig, external_wrench=rig.aero_wrench_W,
                              period_jitter=PeriodJitter(
                                  std_s=jitter or 0.0, seed=args.jitter_seed or 0)), None
    if target != "sim":
        raise ValueError("--campaign draws a simulated plant: only with --target sim")
    if jitter is not None:
        raise ValueError("--period-jitter with --campaign: the campaign run draws its own "
                         "jitter (give one or the other)")
    if args.campaign_run is None:
        raise ValueError("--campaign needs --campaign-run K (K >= 0)")
    from wdpr_hil.config.campaign import draw_parameters, load_campaign, plant_for
    campaign = load_campaign(args.campaign)
    seed = campaign.seed if args.campaign_seed is None else args.campaign_seed
    parameters = draw_parameters(campaign, rig, args.campaign_run, seed)
    return plant_for(rig, parameters), {
        "campaign": args.campaign, "campaign_sha256": campaign.sha256, "seed": seed,
        "index": args.campaign_run, "parameters": parameters}


def hil_fault_plan(args, rig):
    """The host-side fault plan of ``--inject-fault`` for the bus's profile (ValueError,
    exit 2, for a kind the profile does not have or an option it does not take)."""
    from wdpr_hil.runs.hil_link import parse_fault_plan
    if args.no_fault_reset and rig.bus.profile != "cia402":
        raise ValueError("--no-fault-reset: a cia402 bus only (the IMAC-style rig's fault "
                         "is cleared by the harness's connect)")
    return parse_fault_plan(rig.bus, args.inject_fault, seed=args.fault_seed)


def _run_hil(args, rig, gains, trajectory, duration, acceptance, table, progress, on_block):
    """The HIL run of ``pitch-test --target hil``: (RunResult, bus statistics)."""
    from wdpr_hil.runs.hil import HilSettings, run_hil
    channels = can_channels(rig.bus, args.can_channel)  # one per channel of the bus file
    settings = HilSettings(interface=args.can_interface, channel=",".join(channels),
                           mode=args.mode,
                           connect_timeout_s=args.connect_timeout,
                           realtime_priority=args.realtime_priority,
                           host_probe=args.host_probe, host_probe_cpu=args.host_probe_cpu,
                           host_probe_before_s=args.host_probe_before,
                           reset_faults=not args.no_fault_reset)
    plan = hil_fault_plan(args, rig)
    print(f"wdpr-hil: {trajectory.name} for {duration:g} s, rig {rig.name}, gains "
          f"{gains.name}, HIL over {settings.interface}:{settings.channel} "
          f"({settings.mode}, bus {rig.bus.name}: {rig.bus.profile} {rig.bus.variant}, "
          f"{rig.period_s * 1e3:g} ms), faults: {plan.describe()}", file=sys.stderr)
    return run_hil(rig, gains, trajectory, duration, acceptance, settings, plan, table,
                   progress=progress, on_block=on_block,
                   progress_every_s=args.progress_every)


def run_simulation_command(args, target="sim"):
    """simulate / pitch-test: run (sim or HIL), summarise, write outputs."""
    from wdpr_hil.config.acceptance import load_acceptance
    from wdpr_hil.config.gains import load_gains
    from wdpr_hil.config.rig import load_rig, with_feedback_age, with_period
    from wdpr_hil.runs.live_log import LiveRunLog
    from wdpr_hil.runs.outputs import log_metadata, write_summary
    from wdpr_hil.runs.simulation import run_simulation
    from wdpr_hil.config.desired_motion import load_desired_motion
    from wdpr_hil.config.aero import aero_loading_for, aero_summary

    rig = rig_with_bus_option(with_period(load_rig(args.rig), args.period), args)
    if getattr(args, "feedback_age", None) is not None:
        if target != "sim":
            raise ValueError("--feedback-age is the simulated feedback's: only with --target "
                             "sim (a HIL run's feedback is as old as its bus makes it)")
        rig = with_feedback_age(rig, args.feedback_age)
    if target == "hil":   # refused before anything is built or sent
        if not (args.can_interface and args.can_channel):
            raise ValueError("--target hil needs --can-interface and --can-channel")
        can_channels(rig.bus, args.can_channel)
        hil_fault_plan(args, rig)
    gains = load_gains(args.gains)
    trajectory = load_desired_motion(args.trajectory, rig)
    acceptance = load_acceptance(args.acceptance)
    duration = args.duration if args.duration is not None else trajectory.duration_s
    if args.wire_model is None:   # the rig's own, spelled out in the reproducing command
        args.wire_model = rig.wire_model
    plant, campaign_run = plant_of_run(args, rig, target)
    preflight = check_before_run(rig, gains, trajectory, duration, hil=target == "hil",
                                 force=getattr(args, "force", False))
    if campaign_run is not None:   # and the drawn plant's, as the campaign recorded it
        from wdpr_hil.runs.campaign import plant_preflight
        campaign_run["plant_preflight"] = plant_preflight(plant, trajectory,
                                                          gains.tension_reference_N, duration)
    table, table_path = jacobian_table_of_run(args, rig, trajectory, target)
    # the wind's load on the simulated plant (None: wind off, the constant wrench); in HIL
    # the emulated rig applies it (`emulate-rig --trajectory`), the harness is not told
    aero = plant.aero_loading(aero_loading_for(rig, trajectory)) if target == "sim" else None
    progress = None if args.quiet else sys.stderr
    wire_model = "rig" if target == "hil" else args.wire_model
    metadata = {"command": " ".join(shlex.quote(a) for a in ["wdpr-hil", *args.argv]),
                "reproduce": reproducing_command(args, duration, target),
                "run_kind": args.command, "acceptance": str(args.acceptance),
                "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
                "trajectory": trajectory.path, "target": target,
                "wire_model": wire_model, "control_period_s": repr(rig.period_s),
                "software": json.dumps(software_versions())}
    if target == "hil":
        metadata.update(bus_file=rig.bus.path, bus_file_sha256=rig.bus.sha256,
                        bus_name=rig.bus.name)
    inputs = {"rig": rig.path, "gains": gains.path, "trajectory": trajectory.path,
              "acceptance": args.acceptance}
    if target == "hil":
        if rig.bus.profile == "imac":
            inputs["can_database"] = rig.dbc_path
        else:
            inputs["eds"] = rig.bus.eds_path
        if rig.bus.path != rig.path:   # a bus file (not a rig file's legacy can section)
            inputs["bus_file"] = rig.bus.path
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap_path = out / "run.mcap"
    # the log is written while the run goes on, by a process of its own
    meta, attachments = log_metadata(metadata, inputs)
    live = LiveRunLog(mcap_path, meta, attachments, rig, gains, trajectory, acceptance,
                      duration, wire_model, target)
    bus = None
    try:
        if target == "hil":
            result, bus = _run_hil(args, rig, gains, trajectory, duration, acceptance, table,
                                   progress, live.add_block)
        else:
            print(f"wdpr-hil: {trajectory.name} for {duration:g} s, rig {rig.name}, gains "
                  f"{gains.name}, {args.wire_model} wires, {target}", file=sys.stderr)
            result = run_simulation(rig, gains, trajectory, duration, acceptance,
                                    args.wire_model, progress=progress, jacobian_table=table,
                                    external_wrench=(plant.external_wrench
                                                     if aero is None else None),
                                    aero=aero, plant_rig=plant.plant_rig,
                                    period_jitter=plant.period_jitter,
                                    on_block=live.add_block,
                                    progress_every_s=args.progress_every)
        summary = live.summary(result, progress=progress)
    except BaseException:
        live.abandon()   # the writer judges and closes what it has
        raise
    summary["jacobian_table"] = table_path
    summary["preflight"] = preflight
    if target == "sim" and aero is None:   # the constant load the simulated plant carried
        summary["aero_wrench_W"] = [float(v) for v in plant.external_wrench]
    elif aero is not None:   # the aerodynamic load's inputs (what it applied: /aero/applied)
        summary["aero"] = aero_summary(aero)
    if campaign_run is not None:
        summary["campaign_run"] = campaign_run
    if bus is not None:
        summary["timing"] = bus.pop("timing", None)
        summary["bus"] = bus
    summary_path = write_summary(out, summary)
    live.close(log_metadata(metadata, inputs, summary)[0])
    for c in summary["criteria"]:
        print(f"  {'PASS' if c['pass'] else 'FAIL'}  {c['name']}: {c['value']:.6g} "
              f"(limit {c['limit']})" if isinstance(c["value"], float) else
              f"  {'PASS' if c['pass'] else 'FAIL'}  {c['name']}: {c['value']}")
    if bus is not None:
        print(f"  bus: {bus['frames_sent']} frames sent, {bus['frames_received']} received, "
              f"{bus['feedback_lost']} feedback lost, {bus['feedback_late']} late, "
              f"{bus['bad_checksum']} bad checksums, {bus['deadline_misses']} deadline misses; "
              + (f"drives: {bus.get('drives_disabled')}" if bus["profile"] == "cia402" else
                 f"rig: {bus.get('rig_commands_lost')} commands lost, "
                 f"{bus.get('rig_checksum_errors')} checksum errors, "
                 f"{bus.get('rig_bad_frames')} bad frames"))
    if bus is not None and summary["timing"] is not None:
        print(timing_text(summary["timing"]))
    print(f"  {summary['stop_reason']}; realtime factor {summary['realtime_factor']:.2f}; "
          f"{'PASS' if summary['pass'] else 'FAIL'}")
    if args.no_report:
        print(f"  wrote {summary_path} and {mcap_path} (no report: --no-report)")
        return 0
    if not args.quiet:
        print("wdpr-hil: writing the report (index.html) ...", file=sys.stderr)
    from wdpr_hil.report.run_page import discard_report, write_report
    try:
        report_path = write_report(mcap_path, args.out)
    except Exception as err:  # noqa: BLE001 - the run's outputs are already safe on disk
        discard_report(args.out)  # no earlier run's page next to this run's outputs
        print(f"wdpr-hil: the report failed ({type(err).__name__}: {err}); the run's "
              f"{summary_path} and {mcap_path} are complete: make the report again with "
              f"`wdpr-hil report {mcap_path} --out {args.out}`", file=sys.stderr)
        return EXIT_REPORT_FAILED
    print(f"  wrote {summary_path}, {mcap_path} and {report_path}")
    return 0
