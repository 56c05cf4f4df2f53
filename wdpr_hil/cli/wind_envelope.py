"""``wdpr-hil wind-envelope``: for each attitude of a sweep, the highest dynamic pressure
at which the rig still holds the model with the tension margin of its tunnel section."""

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import finite_float, input_file, positive_float
from wdpr_hil.cli.exit_codes import EXIT_BAD_INPUT
from wdpr_hil.config.aero import load_aero_model
from wdpr_hil.config.rig import load_rig
from wdpr_hil.design.wind_envelope import AXIS_INDEX, gust_factor, wind_envelope
from wdpr_hil.errors import ConfigError
from wdpr_hil.json_values import json_safe
from wdpr_hil.report.wind_envelope_figure import wind_envelope_figure

# Axes whose sweep values the command takes in deg (the others in m).
ANGLE_AXES = ("roll", "pitch", "yaw")
# Highest q the search tries by default, Pa: 20 kPa is 180 m/s in sea-level air, beyond
# any low-speed tunnel, so the envelope of a real rig is found below it (a point where it
# is not is marked as reaching the limit).
DEFAULT_Q_LIMIT_PA = 20000.0


def add_wind_envelope_arguments(parser):
    """Add the options of ``wdpr-hil wind-envelope`` to an argparse parser."""
    parser.add_argument("--rig", type=input_file("rig"), default=defaults.DEFAULT_RIG,
                        help=f"rig file with a tunnel section (a bundled name or a path; "
                             f"default {defaults.DEFAULT_RIG})")
    parser.add_argument("--aero", type=input_file("aero"), default=None,
                        help="aero model file (a bundled name of rigs/aero or a path; "
                             "default: the one the rig's tunnel section names)")
    parser.add_argument("--axis", choices=sorted(AXIS_INDEX), default="pitch",
                        help="the swept pose axis (default pitch)")
    parser.add_argument("--from", dest="start", type=finite_float, default=-10.0,
                        help="first value of the sweep, deg (m for x, y, z; default -10)")
    parser.add_argument("--to", dest="stop", type=finite_float, default=20.0,
                        help="last value of the sweep, deg (m for x, y, z; default 20)")
    parser.add_argument("--step", type=positive_float, default=1.0,
                        help="spacing of the sweep, deg (m for x, y, z; default 1)")
    parser.add_argument("--q-limit", type=positive_float, default=DEFAULT_Q_LIMIT_PA,
                        help=f"highest q searched, Pa (default {DEFAULT_Q_LIMIT_PA:g})")
    parser.add_argument("--resolution", type=positive_float, default=1.0,
                        help="resolution of the envelope, Pa (default 1)")
    parser.add_argument("--plot", default="wind_envelope.png",
                        help="the figure's PNG file (default wind_envelope.png; '' for none)")
    parser.add_argument("--json", action="store_true",
                        help="print the envelope as JSON instead of a table")
    parser.set_defaults(handler=wind_envelope_main)
    return parser


def _tunnel(args):
    """The rig and its tunnel section (with --aero's model in place of its own)."""
    rig = load_rig(args.rig)
    if rig.tunnel is None:
        raise ConfigError(args.rig, "tunnel", "the rig file has no tunnel section: it runs "
                                               "with the wind off only, so it has no envelope")
    tunnel = rig.tunnel
    if args.aero is not None:
        tunnel = dataclasses.replace(tunnel, aero_model=load_aero_model(args.aero))
    return rig, tunnel


def sweep_values(args):
    """The sweep (k,) in the axis' unit (rad or m) from --from, --to, --step (--to at or
    above --from: checked by :func:`wind_envelope_main`)."""
    count = int(math.floor((args.stop - args.start) / args.step + 1e-9)) + 1
    values = args.start + args.step * np.arange(count)
    return np.radians(values) if args.axis in ANGLE_AXES else values


def wind_envelope_main(args) -> int:
    """Run ``wdpr-hil wind-envelope``: print the table (or JSON) and write the plot;
    2 when --to is below --from."""
    if args.stop < args.start:
        print(f"wdpr-hil wind-envelope: --to ({args.stop:g}) must not be below --from "
              f"({args.start:g})", file=sys.stderr)
        return EXIT_BAD_INPUT
    rig, tunnel = _tunnel(args)
    model = tunnel.aero_model
    still = np.zeros(6)

    def wrench_at(X, q):
        return model.aero_states(X, still, q, tunnel)[0, :6]

    peak = gust_factor(tunnel.turbulence_intensity)
    envelope = wind_envelope(rig, wrench_at, args.axis, sweep_values(args),
                             tunnel.tension_margin_N, args.q_limit, args.resolution,
                             peak_factor=peak)
    rho = tunnel.air_density_kg_m3
    unit = "deg" if args.axis in ANGLE_AXES else "m"
    shown = (np.degrees(envelope.angles_rad) if unit == "deg" else envelope.angles_rad)
    rows = [{args.axis + "_" + unit: float(a), "q_max_Pa": float(q),
             "speed_max_m_s": math.sqrt(2.0 * q / rho), "search_limit_reached": bool(lim),
             "binding_wires": wires}
            for a, q, lim, wires in zip(shown, envelope.q_max_Pa, envelope.limited,
                                        envelope.binding_wires)]
    if args.plot:
        Path(args.plot).write_bytes(wind_envelope_figure(envelope, rho).png)
    if args.json:
        print(json.dumps(json_safe({"rig": rig.path, "aero_model": model.path,
                                    "axis": args.axis, "margin_N": envelope.margin_N,
                                    "gust_factor": envelope.gust_factor,
                                    "q_limit_Pa": envelope.q_limit_Pa, "points": rows}),
                         indent=2))
    else:
        print(f"wind envelope of rig {rig.name} ({rig.path}) with aero model {model.name} "
              f"({model.path}): every wire at least {envelope.margin_N:g} N inside its "
              f"limits at the peak q (gust factor {envelope.gust_factor:.3f}, turbulence "
              f"intensity {tunnel.turbulence_intensity:g})")
        print(f"  {args.axis + ' (' + unit + ')':>12}  {'q max (Pa)':>11}  {'V max (m/s)':>11}"
              "  wires at their limits")
        for row, lim in zip(rows, envelope.limited):
            q_text = (">= " if lim else "") + f"{row['q_max_Pa']:.0f}"
            print(f"  {row[args.axis + '_' + unit]:12.3f}  {q_text:>11}  "
                  f"{row['speed_max_m_s']:11.1f}  "
                  f"{', '.join(map(str, row['binding_wires'])) or '-'}")
        q_low, at = envelope.lowest()
        print(f"  lowest: q {q_low:.0f} Pa (V {math.sqrt(2 * q_low / rho):.1f} m/s) at "
              f"{args.axis} {math.degrees(at) if unit == 'deg' else at:.3f} {unit}")
        if args.plot:
            print(f"  wrote {args.plot}", file=sys.stderr)
    return 0
