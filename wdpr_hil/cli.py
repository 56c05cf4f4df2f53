"""Command line of the harness: ``wdpr-hil <command> ...``."""

import argparse
import json
import platform
import shlex
import sys
from datetime import datetime, timezone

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


def _software_versions():
    import importlib.metadata as md
    versions = {"python": platform.python_version()}
    for name in ("wdpr-hil", "drake", "numpy", "numba", "mcap", "cvxpy"):
        try:
            versions[name] = md.version(name)
        except md.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def run_simulation_command(args, target="sim"):
    """simulate / pitch-test --target sim: run, summarise, write outputs."""
    from wdpr_hil.acceptance import load_acceptance
    from wdpr_hil.gains import load_gains
    from wdpr_hil.rig import load_rig
    from wdpr_hil.run_outputs import write_run_outputs
    from wdpr_hil.run_summary import summarize
    from wdpr_hil.sim_run import run_simulation
    from wdpr_hil.trajectory import load_trajectory

    rig = load_rig(args.rig)
    gains = load_gains(args.gains)
    trajectory = load_trajectory(args.trajectory)
    acceptance = load_acceptance(args.acceptance)
    duration = args.duration if args.duration is not None else trajectory.duration_s
    if not duration > 0:
        raise SystemExit("error: --duration must be > 0")
    print(f"wdpr-hil: {trajectory.name} for {duration:g} s, rig {rig.name}, gains {gains.name}, "
          f"{args.wire_model} wires, {target}", file=sys.stderr)
    result = run_simulation(rig, gains, trajectory, duration, acceptance, args.wire_model,
                            progress=None if args.quiet else sys.stderr)
    summary = summarize(result, rig, gains, trajectory, acceptance, duration,
                        args.wire_model, target=target)
    metadata = {"command": " ".join(shlex.quote(a) for a in ["wdpr-hil"] + sys.argv[1:]),
                "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
                "trajectory": trajectory.path, "target": target,
                "wire_model": args.wire_model,
                "software": json.dumps(_software_versions())}
    summary_path, mcap_path = write_run_outputs(args.out, result, rig, summary, metadata)
    for c in summary["criteria"]:
        print(f"  {'PASS' if c['pass'] else 'FAIL'}  {c['name']}: {c['value']:.6g} "
              f"(limit {c['limit']})" if isinstance(c["value"], float) else
              f"  {'PASS' if c['pass'] else 'FAIL'}  {c['name']}: {c['value']}")
    print(f"  {summary['stop_reason']}; realtime factor {summary['realtime_factor']:.2f}; "
          f"{'PASS' if summary['pass'] else 'FAIL'}")
    print(f"  wrote {summary_path} and {mcap_path}")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="wdpr-hil", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="run the closed loop in simulation")
    _add_run_arguments(p)
    p.set_defaults(handler=run_simulation_command)
    p = sub.add_parser("pitch-test", help="the single-DOF pitch test of Section 6")
    _add_run_arguments(p, trajectory_default=PITCH_TRAJECTORY)
    p.add_argument("--target", choices=["sim"], default="sim",
                   help="sim (the HIL target over CAN is not built yet)")
    p.set_defaults(handler=lambda a: run_simulation_command(a, target=a.target))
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
    from wdpr_hil.config_loading import ConfigError
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args) or 0
    except ConfigError as err:
        print(f"wdpr-hil: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
