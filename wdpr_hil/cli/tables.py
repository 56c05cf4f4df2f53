"""``wdpr-hil tables build``: precompute the offline Jacobian table of a rig and trajectory."""

import sys
import time
from pathlib import Path

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import TRAJECTORY_KINDS, input_file, positive_float, positive_int
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.errors import JacobianTableError
from wdpr_hil.model.jacobian_tables import (DEFAULT_TOLERANCE, INTERP_HERMITE,
                                            INTERP_MULTILINEAR, build_jacobian_table,
                                            load_jacobian_table, off_manifold_jacobian_error)


def default_table_path(rig, trajectory):
    """The table a HIL run uses (and builds when missing) for a rig and trajectory.

    Returns
    -------
    pathlib.Path
        ``<cache>/wdpr-hil/tables/<rig name>__<trajectory name>.npz``
        (:func:`wdpr_hil.defaults.table_cache_dir`).
    """
    return defaults.table_cache_dir() / f"{rig.name}__{trajectory.name}.npz"


def load_or_build_table(rig, trajectory, path=None, stream=None):
    """The table at ``path`` (default :func:`default_table_path`), built and saved first
    when it is missing or was made for another rig file, saying so on ``stream``
    (default stderr).

    A missing table is the normal first run for a rig and trajectory, not an error:
    "building the table (first run for this rig and trajectory)".

    Returns
    -------
    (JacobianTable, pathlib.Path)
    """
    stream = stream or sys.stderr
    path = Path(path) if path is not None else default_table_path(rig, trajectory)
    if not path.exists():
        print(f"wdpr-hil: building the table (first run for this rig and trajectory): "
              f"{path}", file=stream, flush=True)
    else:
        try:
            return load_jacobian_table(path, rig), path
        except JacobianTableError as why:
            print(f"wdpr-hil: building the table again ({why})", file=stream, flush=True)
    start = time.monotonic()
    table = build_jacobian_table(rig, trajectory)
    table.save(path)
    print(f"wdpr-hil: table built in {time.monotonic() - start:.1f} s: {path}", file=stream,
          flush=True)
    return table, path


def add_tables_arguments(parser):
    """Add ``wdpr-hil tables build [--rig R] [--trajectory T] [--out PATH] [--points N]
    [--if-missing]`` to an argparse parser (the ``build`` sub-command's handler is
    :func:`tables_main`)."""
    sub = parser.add_subparsers(dest="tables_command", required=True)
    build = sub.add_parser("build", help="precompute J, dJ/dq and (J^T)^+ along a trajectory")
    build.add_argument("--rig", type=input_file("rig"),
                       default=defaults.DEFAULT_RIG,
                       help="rig file (a bundled name, or a path; default: "
                            f"{defaults.DEFAULT_RIG}, as pitch-test)")
    build.add_argument("--trajectory", type=input_file("trajectory"),
                       default=defaults.PITCH_TRAJECTORY,
                       help=f"desired motion: {TRAJECTORY_KINDS} (a bundled name, or a path; "
                            f"default: {defaults.PITCH_TRAJECTORY}, as pitch-test)")
    build.add_argument("--if-missing", action="store_true",
                       help="only when the table is missing or was made for another rig "
                            "file (what a HIL pitch-test would build first; "
                            "scripts/paced_hil_native.sh runs it before the emulator)")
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
    if getattr(args, "if_missing", False):
        if args.points is not None or getattr(args, "tolerance", None) is not None:
            raise ValueError("--if-missing builds the table a run would (the automatic "
                             "spacing): without --points and --tolerance")
        _, path = load_or_build_table(rig, trajectory, args.out)
        print(f"  table {path}")
        return 0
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
