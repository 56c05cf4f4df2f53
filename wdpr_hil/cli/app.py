"""Command line of the harness: ``wdpr-hil <command> ...``.

Each command lives in its own module of this package; this one builds the parser and
maps the harness's exceptions (:mod:`wdpr_hil.errors`) to exit codes: 2 a bad file or
argument (argparse's own code; the message names the file and field), 3 a bus
configuration above its load limit, 4 the rig link, 5 a report that failed, 6 a run
refused by the pre-flight check, 7 a host that lacks what the run needs.
"""

import argparse
import sys

import can

from wdpr_hil import defaults
from wdpr_hil.cli import (bus_load, campaign, check_host, check_trajectory, design_gains,
                          design_observer, emulate_rig, paper_simulation, report, run, tables,
                          wind_envelope)
from wdpr_hil.cli.exit_codes import (EXIT_BAD_INPUT, EXIT_BUS_OVERLOADED, EXIT_CHECK_FAILED,
                                     EXIT_HOST_UNFIT, EXIT_RIG_LINK)
from wdpr_hil.errors import (BusOverloadError, ConfigError, HostResourceError,
                             JacobianTableError, PreflightRefused, RigLinkError,
                             RunRecordError)


def build_parser():
    """The ``wdpr-hil`` parser with every command (each sets its ``handler``)."""
    parser = argparse.ArgumentParser(prog="wdpr-hil", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="run the closed loop in simulation")
    run.add_run_arguments(p)
    p.set_defaults(handler=run.run_simulation_command)
    p = sub.add_parser("pitch-test", help="the single-DOF pitch test of Section 6")
    run.add_run_arguments(p, trajectory_default=defaults.PITCH_TRAJECTORY)
    run.add_hil_arguments(p)
    p.set_defaults(handler=lambda a: run.run_simulation_command(a, target=a.target))
    p = sub.add_parser("paper-simulation",
                       help="the paper's own simulation (Section 5, Figures 3-11) beside the "
                            "shipped rig on the same trajectory, one page")
    paper_simulation.add_paper_simulation_arguments(p)
    p = sub.add_parser("emulate-rig", help="the IMAC controller, drives and mechanism, "
                                           "emulated on a CAN bus")
    emulate_rig.add_emulate_rig_arguments(p)
    p = sub.add_parser("bus-load", help="bus load of the CAN protocol at the control period")
    bus_load.add_bus_load_arguments(p)
    p.set_defaults(handler=bus_load.bus_load_main)
    p = sub.add_parser("report", help="the HTML report of a run, from its MCAP log alone")
    report.add_report_arguments(p)
    p = sub.add_parser("compare", help="several runs side by side: overlaid traces and "
                                       "one table of their criteria")
    report.add_compare_arguments(p)
    p = sub.add_parser("campaign", help="robustness campaign: N simulations with the rig's "
                                        "uncertain parameters drawn, on Dask")
    campaign.add_campaign_arguments(p)
    p = sub.add_parser("check-trajectory",
                       help="pre-flight check of a trajectory on a rig: wrench feasibility, "
                            "drive limits, drum travel, interference, conditioning")
    check_trajectory.add_check_trajectory_arguments(p)
    p = sub.add_parser("check-host",
                       help="this host's wake-up latency (cyclictest, rt-tests) at the paced "
                            "period, the watchdogs it holds, and a bus file with them")
    check_host.add_check_host_arguments(p)
    p = sub.add_parser("tables", help="offline Jacobian tables")
    tables.add_tables_arguments(p)
    p = sub.add_parser("design-observer",
                       help="solve the observer LMI (eq. 38) with a sampling constraint")
    design_observer.add_design_observer_arguments(p)
    p.set_defaults(handler=design_observer.design_observer_main)
    p = sub.add_parser("design-gains",
                       help="derive the whole gain set from a rig file and a trajectory")
    design_gains.add_design_gains_arguments(p)
    p = sub.add_parser("wind-envelope",
                       help="the highest dynamic pressure at each attitude at which the rig "
                            "holds the model with its tension margin")
    wind_envelope.add_wind_envelope_arguments(p)
    return parser


def main(argv=None):
    """Run ``wdpr-hil`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv  # recorded in the run log: the command that reproduces the run
    try:
        return args.handler(args) or 0
    except (ConfigError, JacobianTableError, RunRecordError, FileNotFoundError,
            ValueError) as err:
        print(f"wdpr-hil: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PreflightRefused as err:
        print(f"wdpr-hil: refused: {err}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    except HostResourceError as err:
        print(f"wdpr-hil: refused: {err}", file=sys.stderr)
        return EXIT_HOST_UNFIT
    except BusOverloadError as err:
        print(f"wdpr-hil: refused: {err}", file=sys.stderr)
        return EXIT_BUS_OVERLOADED
    except RigLinkError as err:
        print(f"wdpr-hil: rig: {err}", file=sys.stderr)
        return EXIT_RIG_LINK
    except can.CanError as err:
        print(f"wdpr-hil: CAN: {err}", file=sys.stderr)
        return EXIT_RIG_LINK


if __name__ == "__main__":
    sys.exit(main())
