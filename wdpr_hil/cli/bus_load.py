"""``wdpr-hil bus-load``: the CAN bus load of each channel of the rig's bus (or
``--bus``) at its control period."""

import sys

from wdpr_hil import defaults
from wdpr_hil.can.bus_load import bus_load_for_bus, require_channels_capacity
from wdpr_hil.cli.arguments import input_file, positive_float
from wdpr_hil.cli.bus_options import add_bus_argument, rig_with_bus_option
from wdpr_hil.cli.exit_codes import EXIT_BUS_OVERLOADED
from wdpr_hil.config.rig import load_rig
from wdpr_hil.errors import BusOverloadError


def add_bus_load_arguments(parser):
    """Add the options of ``wdpr-hil bus-load`` to an argparse parser."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file (a bundled name or a path; default {defaults.DEFAULT_RIG})")
    add_bus_argument(parser)
    parser.add_argument("--variant", choices=["fd", "classic"], default=None,
                        help="imac buses: protocol variant (default: the bus file's)")
    parser.add_argument("--period", type=positive_float, default=None,
                        help="control period, s (default: the rig's control.period_s)")
    return parser


def bus_load_main(args) -> int:
    """Run ``wdpr-hil bus-load``: print the load table of each channel of the bus.

    Returns 0 when every channel's load is within the bus file's ``max_bus_load``, 3
    (after saying why on stderr) when any channel would be overloaded.
    """
    rig = rig_with_bus_option(load_rig(args.rig), args)
    period_s = rig.period_s if args.period is None else args.period
    reports = bus_load_for_bus(rig.bus, period_s, args.variant)
    bus = rig.bus
    print(f"bus {bus.name} ({bus.path}): {bus.profile} {args.variant or bus.variant}, "
          f"{len(bus.channels)} channel(s), ceiling {100 * bus.max_bus_load:.0f} %")
    for report in reports:
        print()
        print(report.format())
    if len(reports) > 1:
        print()
        print("channels: " + ", ".join(
            f"{r.channel} {100 * r.load:.1f} % {'OK' if r.ok else 'OVERLOADED'}"
            for r in reports))
    try:
        require_channels_capacity(reports)
    except BusOverloadError as err:
        print(f"wdpr-hil bus-load: {err}", file=sys.stderr)
        return EXIT_BUS_OVERLOADED
    return 0
