"""Command line of the harness: ``wdpr-hil <command> ...``."""

import argparse
import json
import platform
import shlex
import sys
from datetime import datetime, timezone

import can

from wdpr_hil.preflight_command import EXIT_CHECK_FAILED, PreflightRefused, check_before_run

DEFAULT_RIG = "rigs/wind_tunnel_8w.yaml"
DEFAULT_GAINS = "rigs/gains/designed_sampled.yaml"
DEFAULT_ACCEPTANCE = "rigs/acceptance/paper_section6.yaml"
PITCH_TRAJECTORY = "rigs/trajectories/pitch_sine.yaml"


def _add_run_arguments(parser, trajectory_default=None):
    parser.add_argument("--rig", default=DEFAULT_RIG, help="rig file (YAML)")
    parser.add_argument("--gains", default=DEFAULT_GAINS, help="gain file (YAML)")
    parser.add_argument("--trajectory", default=trajectory_default,
                        required=trajectory_default is None, help="trajectory file (YAML)")
    parser.add_argument("--acceptance", default=DEFAULT_ACCEPTANCE,
                        help="pass/fail criteria file (YAML)")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds (default: the trajectory's duration_s)")
    parser.add_argument("--wire-model", default="elastic",
                        choices=["elastic", "bilateral_rigid"],
                        help="plant wire model (default: elastic, unilateral)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--no-report", action="store_true",
                        help="write summary.json and run.mcap only (`wdpr-hil report` makes "
                             "the report later)")
    parser.add_argument("--jacobian-table", default=None,
                        help="offline J / (J^T)^+ table (`wdpr-hil tables build`); "
                             "HIL runs use (and build if missing) the default table of the "
                             "rig and trajectory")
    parser.add_argument("--period", type=float, default=None,
                        help="control period override, s (default: the rig's)")
    parser.add_argument("--campaign", default=None,
                        help="simulation only: draw the plant's parameters as run "
                             "--campaign-run of this campaign file (`wdpr-hil campaign`)")
    parser.add_argument("--campaign-seed", type=int, default=None,
                        help="seed of that campaign (default: the campaign file's)")
    parser.add_argument("--campaign-run", type=int, default=None,
                        help="index of the campaign run to reproduce")


def _add_hil_arguments(parser):
    parser.add_argument("--target", choices=["sim", "hil"], default="sim",
                        help="sim (the plant model) or hil (the rig, or its emulator, over CAN)")
    parser.add_argument("--can-interface", default=None,
                        help="python-can interface for --target hil (socketcan, virtual, ...)")
    parser.add_argument("--can-channel", default=None, help="CAN channel, e.g. vcan0")
    parser.add_argument("--mode", choices=["lockstep", "paced"], default="paced",
                        help="HIL: paced to the wall clock (default) or lockstep with an "
                             "emulator in lock-step mode")
    parser.add_argument("--inject-fault", action="append", default=[],
                        metavar="KIND[@T]",
                        help="HIL fault injection on the host side: drop=FRACTION, "
                             "corrupt-checksum@T, stop-commands@T, unknown-frame@T, "
                             "wrong-length@T, emergency-stop@T, encoder-slip@T (repeatable)")
    parser.add_argument("--fault-seed", type=int, default=0,
                        help="seed of the random frame drops")
    parser.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                        help="HIL: run the loop under SCHED_FIFO at priority N (needs root or "
                             "CAP_SYS_NICE; default 0: normal scheduling)")
    parser.add_argument("--connect-timeout", type=float, default=10.0,
                        help="HIL: seconds to wait for the rig to answer (default 10)")
    parser.add_argument("--force", action="store_true",
                        help="HIL: start even though the trajectory fails its pre-flight "
                             "check (`wdpr-hil check-trajectory`); recorded in the summary")


def _software_versions():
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
               "period", "jacobian_table", "campaign", "campaign_seed", "campaign_run",
               "can_interface", "can_channel", "mode", "inject_fault", "fault_seed",
               "connect_timeout", "realtime_priority", "force"]


HIL_OPTIONS = {"can_interface", "can_channel", "mode", "inject_fault", "fault_seed",
               "connect_timeout", "realtime_priority", "force"}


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


def _jacobian_table(args, rig, trajectory, target):
    """(table, path) the run uses: --jacobian-table, or for HIL the default one (built
    when missing or made for another rig); (None, None) for a simulation without."""
    from wdpr_hil.jacobian_tables import (JacobianTableError, build_jacobian_table,
                                          default_table_path, load_jacobian_table)
    if args.jacobian_table is not None:
        return load_jacobian_table(args.jacobian_table, rig), str(args.jacobian_table)
    if target != "hil":
        return None, None
    path = default_table_path(rig, trajectory)
    try:
        return load_jacobian_table(path, rig), str(path)
    except (FileNotFoundError, JacobianTableError) as why:
        print(f"wdpr-hil: building the Jacobian table {path} ({why})", file=sys.stderr)
        table = build_jacobian_table(rig, trajectory)
        table.save(path)
        return table, str(path)


def _plant_of_run(args, rig, target):
    """(plant, campaign_run) of a simulation: the rig with its aerodynamic load and no
    jitter, or with --campaign the plant of run --campaign-run drawn as the campaign drew
    it, and the summary's ``campaign_run`` entry (None without --campaign)."""
    from wdpr_hil.campaign_config import PlantVariation
    from wdpr_hil.period_jitter import PeriodJitter
    if args.campaign is None:
        if args.campaign_seed is not None or args.campaign_run is not None:
            raise ValueError("--campaign-seed and --campaign-run need --campaign")
        return PlantVariation(plant_rig=rig, external_wrench=rig.aero_wrench_W,
                              period_jitter=PeriodJitter()), None
    if target != "sim":
        raise ValueError("--campaign draws a simulated plant: only with --target sim")
    if args.campaign_run is None or args.campaign_run < 0:
        raise ValueError("--campaign needs --campaign-run K (K >= 0)")
    from wdpr_hil.campaign_config import draw_parameters, load_campaign, plant_for
    campaign = load_campaign(args.campaign)
    seed = campaign.seed if args.campaign_seed is None else args.campaign_seed
    parameters = draw_parameters(campaign, rig, args.campaign_run, seed)
    return plant_for(rig, parameters), {
        "campaign": args.campaign, "campaign_sha256": campaign.sha256, "seed": seed,
        "index": args.campaign_run, "parameters": parameters}


def run_simulation_command(args, target="sim"):
    """simulate / pitch-test: run (sim or HIL), summarise, write outputs."""
    from wdpr_hil.acceptance import load_acceptance
    from wdpr_hil.gains import load_gains
    from wdpr_hil.rig import load_rig, with_period
    from wdpr_hil.run_outputs import write_run_outputs
    from wdpr_hil.run_summary import summarize
    from wdpr_hil.sim_run import run_simulation
    from wdpr_hil.trajectory import load_trajectory

    rig = with_period(load_rig(args.rig), args.period)
    gains = load_gains(args.gains)
    trajectory = load_trajectory(args.trajectory)
    acceptance = load_acceptance(args.acceptance)
    duration = args.duration if args.duration is not None else trajectory.duration_s
    if not duration > 0:
        raise SystemExit("error: --duration must be > 0")
    plant, campaign_run = _plant_of_run(args, rig, target)
    preflight = check_before_run(rig, gains, trajectory, duration, hil=target == "hil",
                                 force=getattr(args, "force", False))
    if campaign_run is not None:   # and the drawn plant's, as the campaign recorded it
        from wdpr_hil.campaign import plant_preflight
        campaign_run["plant_preflight"] = plant_preflight(plant, trajectory,
                                                          gains.tension_reference_N, duration)
    table, table_path = _jacobian_table(args, rig, trajectory, target)
    progress = None if args.quiet else sys.stderr
    bus = None
    if target == "hil":
        from wdpr_hil.hil_run import HilSettings, run_hil
        from wdpr_hil.host_link import FaultPlan
        if not args.can_interface or not args.can_channel:
            raise SystemExit("error: --target hil needs --can-interface and --can-channel")
        settings = HilSettings(interface=args.can_interface, channel=args.can_channel,
                               mode=args.mode, connect_timeout_s=args.connect_timeout)
        plan = FaultPlan.parse(args.inject_fault, seed=args.fault_seed)
        from wdpr_hil.rig_emulator import request_realtime_priority
        request_realtime_priority(args.realtime_priority, who="wdpr-hil")
        print(f"wdpr-hil: {trajectory.name} for {duration:g} s, rig {rig.name}, gains "
              f"{gains.name}, HIL over {settings.interface}:{settings.channel} "
              f"({settings.mode}, {rig.can.variant}, {rig.period_s * 1e3:g} ms), "
              f"faults: {plan.describe()}", file=sys.stderr)
        result, bus = run_hil(rig, gains, trajectory, duration, acceptance, settings, plan,
                              table, progress=progress)
        wire_model = "rig"
    else:
        print(f"wdpr-hil: {trajectory.name} for {duration:g} s, rig {rig.name}, gains "
              f"{gains.name}, {args.wire_model} wires, {target}", file=sys.stderr)
        result = run_simulation(rig, gains, trajectory, duration, acceptance, args.wire_model,
                                progress=progress, jacobian_table=table,
                                external_wrench=plant.external_wrench,
                                plant_rig=plant.plant_rig, period_jitter=plant.period_jitter)
        wire_model = args.wire_model
    summary = summarize(result, rig, gains, trajectory, acceptance, duration,
                        wire_model, target=target)
    summary["jacobian_table"] = table_path
    summary["preflight"] = preflight
    if target == "sim":   # the load the simulated plant carried (on the rig: the wind's)
        summary["aero_wrench_W"] = [float(v) for v in plant.external_wrench]
    if campaign_run is not None:
        summary["campaign_run"] = campaign_run
    if bus is not None:
        summary["bus"] = bus
    metadata = {"command": " ".join(shlex.quote(a) for a in ["wdpr-hil", *args.argv]),
                "reproduce": reproducing_command(args, duration, target),
                "run_kind": args.command, "acceptance": str(args.acceptance),
                "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
                "trajectory": trajectory.path, "target": target,
                "wire_model": wire_model, "control_period_s": repr(rig.period_s),
                "software": json.dumps(_software_versions())}
    inputs = {"rig": rig.path, "gains": gains.path, "trajectory": trajectory.path,
              "acceptance": args.acceptance}
    if target == "hil":
        inputs["can_database"] = rig.dbc_path
    summary_path, mcap_path = write_run_outputs(args.out, result, rig, summary, metadata,
                                                input_files=inputs)
    for c in summary["criteria"]:
        print(f"  {'PASS' if c['pass'] else 'FAIL'}  {c['name']}: {c['value']:.6g} "
              f"(limit {c['limit']})" if isinstance(c["value"], float) else
              f"  {'PASS' if c['pass'] else 'FAIL'}  {c['name']}: {c['value']}")
    if bus is not None:
        print(f"  bus: {bus['frames_sent']} frames sent, {bus['frames_received']} received, "
              f"{bus['feedback_lost']} feedback lost, {bus['feedback_late']} late, "
              f"{bus['bad_checksum']} bad checksums, {bus['deadline_misses']} deadline misses; "
              f"rig: {bus.get('rig_commands_lost')} commands lost, "
              f"{bus.get('rig_checksum_errors')} checksum errors, "
              f"{bus.get('rig_bad_frames')} bad frames")
    print(f"  {summary['stop_reason']}; realtime factor {summary['realtime_factor']:.2f}; "
          f"{'PASS' if summary['pass'] else 'FAIL'}")
    if args.no_report:
        print(f"  wrote {summary_path} and {mcap_path} (no report: --no-report)")
        return 0
    if not args.quiet:
        print("wdpr-hil: writing the report (index.html) ...", file=sys.stderr)
    from wdpr_hil.report import discard_report, write_report
    try:
        report_path = write_report(mcap_path, args.out)
    except Exception as err:  # noqa: BLE001 - the run's outputs are already safe on disk
        discard_report(args.out)  # no earlier run's page next to this run's outputs
        print(f"wdpr-hil: the report failed ({type(err).__name__}: {err}); the run's "
              f"{summary_path} and {mcap_path} are complete: make the report again with "
              f"`wdpr-hil report {mcap_path} --out {args.out}`", file=sys.stderr)
        return 5
    print(f"  wrote {summary_path}, {mcap_path} and {report_path}")
    return 0


def _report_command(args):
    """``wdpr-hil report RUN.mcap --out DIR``."""
    from wdpr_hil.report import write_report
    print(f"wdpr-hil: wrote {write_report(args.log, args.out)}", file=sys.stderr)
    return 0


def _compare_command(args):
    """``wdpr-hil compare DIR1 DIR2 ... --out DIR``."""
    from wdpr_hil.report_compare import write_comparison
    print(f"wdpr-hil: wrote {write_comparison(args.runs, args.out, args.label)}",
          file=sys.stderr)
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="wdpr-hil", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="run the closed loop in simulation")
    _add_run_arguments(p)
    p.set_defaults(handler=run_simulation_command)
    p = sub.add_parser("pitch-test", help="the single-DOF pitch test of Section 6")
    _add_run_arguments(p, trajectory_default=PITCH_TRAJECTORY)
    _add_hil_arguments(p)
    p.set_defaults(handler=lambda a: run_simulation_command(a, target=a.target))
    from wdpr_hil.rig_emulator import add_emulate_rig_arguments, emulate_rig_main
    p = sub.add_parser("emulate-rig", help="the IMAC controller, drives and mechanism, "
                                           "emulated on a CAN bus")
    add_emulate_rig_arguments(p)
    p.set_defaults(handler=emulate_rig_main)
    from wdpr_hil.bus_load import add_bus_load_arguments, bus_load_main
    p = sub.add_parser("bus-load", help="bus load of the CAN protocol at the control period")
    add_bus_load_arguments(p)
    p.set_defaults(handler=bus_load_main)
    # The report modules import matplotlib: only when a report is made (an emulator
    # process in a slow guest must not pay for it at start).
    p = sub.add_parser("report", help="the HTML report of a run, from its MCAP log alone")
    p.add_argument("log", help="run log (run.mcap, or the run folder holding it)")
    p.add_argument("--out", required=True, help="output folder for index.html")
    p.set_defaults(handler=_report_command)
    p = sub.add_parser("compare", help="several runs side by side: overlaid traces and "
                                       "one table of their criteria")
    p.add_argument("runs", nargs="+", help="run folders (or their run.mcap), two or more")
    p.add_argument("--out", required=True, help="output folder for index.html")
    p.add_argument("--label", action="append", default=None,
                   help="label of each run, in order (default: the folder names)")
    p.set_defaults(handler=_compare_command)
    from wdpr_hil.campaign_command import add_campaign_arguments
    p = sub.add_parser("campaign", help="robustness campaign: N simulations with the rig's "
                                        "uncertain parameters drawn, on Dask")
    add_campaign_arguments(p)
    from wdpr_hil.preflight_command import add_check_trajectory_arguments
    p = sub.add_parser("check-trajectory",
                       help="pre-flight check of a trajectory on a rig: wrench feasibility, "
                            "drive limits, drum travel, interference, conditioning")
    add_check_trajectory_arguments(p)
    from wdpr_hil.jacobian_tables import add_tables_arguments
    p = sub.add_parser("tables", help="offline Jacobian tables")
    add_tables_arguments(p)
    try:
        from wdpr_hil.observer_design import (add_design_observer_arguments,
                                              design_observer_main)
    except ImportError:
        pass
    else:
        p = sub.add_parser("design-observer",
                           help="solve the observer LMI (eq. 38) with a sampling constraint")
        add_design_observer_arguments(p)
        p.set_defaults(handler=design_observer_main)
    return parser


def main(argv=None):
    from wdpr_hil.bus_load import BusOverloadError
    from wdpr_hil.config_loading import ConfigError
    from wdpr_hil.host_link import RigLinkError
    from wdpr_hil.jacobian_tables import JacobianTableError
    from wdpr_hil.run_record import RunRecordError
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv  # recorded in the run log: the command that reproduces the run
    try:
        return args.handler(args) or 0
    except (ConfigError, JacobianTableError, RunRecordError, FileNotFoundError,
            ValueError) as err:
        print(f"wdpr-hil: error: {err}", file=sys.stderr)
        return 2
    except PreflightRefused as err:
        print(f"wdpr-hil: refused: {err}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    except BusOverloadError as err:
        print(f"wdpr-hil: refused: {err}", file=sys.stderr)
        return 3
    except RigLinkError as err:
        print(f"wdpr-hil: rig: {err}", file=sys.stderr)
        return 4
    except can.CanError as err:
        print(f"wdpr-hil: CAN: {err}", file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
