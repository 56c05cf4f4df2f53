"""``wdpr-hil bus-load``: the CAN bus load of the rig's protocol at its control period."""

import sys

from wdpr_hil import defaults
from wdpr_hil.can.bus_load import bus_load_for_rig, require_bus_capacity
from wdpr_hil.cli.arguments import input_file, positive_float
from wdpr_hil.cli.exit_codes import EXIT_BUS_OVERLOADED
from wdpr_hil.config.rig import load_rig
from wdpr_hil.errors import BusOverloadError


def add_bus_load_arguments(parser):
    """Add the options of ``wdpr-hil bus-load`` to an argparse parser."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file (a bundled name or a path; default {defaults.DEFAULT_RIG})")
    parser.add_argument("--variant", choices=["fd", "classic"], default=None,
                        help="protocol variant (default: the rig's can.variant)")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period, s (default: the rig's control.period_s)")
    return parser


def bus_load_main(args) -> int:
    """Run ``wdpr-hil bus-load``: print the load table of ``args.rig``.

    Returns 0 when the load is within ``can.max_bus_load``, 3 (after saying
    why on stderr) when the bus would be overloaded.
    """
    report = bus_load_for_rig(load_rig(args.rig), args.variant, args.period)
    print(report.format())
    try:
        require_bus_capacity(report)
    except BusOverloadError as err:
        print(f"wdpr-hil bus-load: {err}", file=sys.stderr)
        return EXIT_BUS_OVERLOADED
    return 0
