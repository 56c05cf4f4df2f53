"""``wdpr-hil tables build``: precompute the offline Jacobian table of a rig and trajectory."""

from pathlib import Path

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import TRAJECTORY_KINDS, input_file, positive_float, positive_int
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.errors import JacobianTableError
from wdpr_hil.model.jacobian_tables import (DEFAULT_TOLERANCE, INTERP_HERMITE,
                                            INTERP_MULTILINEAR, build_jacobian_table,
                                            off_manifold_jacobian_error)


def default_table_path(rig, trajectory):
    """The table a HIL run uses (and builds when missing) for a rig and trajectory.

    Returns
    -------
    pathlib.Path
        ``<cache>/wdpr-hil/tables/<rig name>__<trajectory name>.npz``
        (:func:`wdpr_hil.defaults.table_cache_dir`).
    """
    return defaults.table_cache_dir() / f"{rig.name}__{trajectory.name}.npz"


def add_tables_arguments(parser):
    """Add ``wdpr-hil tables build --rig R --trajectory T [--out PATH] [--points N]``
    to an argparse parser (the ``build`` sub-command's handler is :func:`tables_main`)."""
    sub = parser.add_subparsers(dest="tables_command", required=True)
    build = sub.add_parser("build", help="precompute J, dJ/dq and (J^T)^+ along a trajectory")
    build.add_argument("--rig", type=input_file("rig"), required=True,
                       help="rig file (a bundled name, e.g. wind_tunnel_8w, or a path)")
    build.add_argument("--trajectory", type=input_file("trajectory"), required=True,
                       help=f"desired motion: {TRAJECTORY_KINDS} (a bundled name, e.g. "
                            "pitch_sine, or a path)")
    build.add_argument("--out", default=None,
                       help="table file (.npz); default <cache>/wdpr-hil/tables/<rig>__<trajectory>.npz")
    build.add_argument("--points", type=positive_int, default=None,
                       help="nodes per gridded axis (default: refine until the relative "
                            "interpolation error is below the tolerance)")
    build.add_argument("--tolerance", type=positive_float, default=None,
                       help="largest relative interpolation error of the automatic spacing "
                            f"(default {DEFAULT_TOLERANCE[INTERP_HERMITE]:g} for cubic "
                            f"Hermite, {DEFAULT_TOLERANCE[INTERP_MULTILINEAR]:g} multilinear)")
    build.set_defaults(handler=tables_main)
    return parser


def tables_main(args) -> int:
    """Run ``wdpr-hil tables build`` for an argparse Namespace; returns the exit code."""
    if args.tables_command != "build":
        raise JacobianTableError(f"unknown tables command {args.tables_command!r}")
    rig = load_rig(args.rig)
    trajectory = load_desired_motion(args.trajectory, rig)
    table = build_jacobian_table(rig, trajectory, points_per_axis=args.points,
                                 tolerance=getattr(args, "tolerance", None))
    out = Path(args.out) if args.out else default_table_path(rig, trajectory)
    table.save(out)
    for line in table.describe():
        print(line)
    off = off_manifold_jacobian_error(table, rig)
    if off:
        print("  J error off the trajectory's sub-manifold (held coordinate moved by "
              "1e-4 m / 1e-4 rad): " + ", ".join(f"{k} {v:.2e}" for k, v in off.items()))
    print(f"  wrote {out}")
    return 0
