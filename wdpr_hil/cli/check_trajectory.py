"""``wdpr-hil check-trajectory``: the pre-flight check of :mod:`wdpr_hil.design.preflight`.

Imported whenever the command line starts, so it imports nothing heavy at
module level (the check's modules load inside :func:`check_trajectory_main`).
"""

import json
import sys

from wdpr_hil.cli.arguments import add_input_arguments, finite_float, positive_float
from wdpr_hil.cli.exit_codes import EXIT_CHECK_FAILED
from wdpr_hil.errors import PreflightRefused


def add_check_trajectory_arguments(parser):
    """Add the options of ``wdpr-hil check-trajectory`` to an argparse parser."""
    add_input_arguments(parser, acceptance=False,
                        gains_help="gain file, of which only tension_reference_N is used (the "
                                   "reference tension of the controller's tension "
                                   "distribution)")
    parser.add_argument("--duration", type=positive_float, default=None, metavar="S",
                        help="checked seconds (default: the trajectory's duration_s)")
    parser.add_argument("--aero-wrench", type=finite_float, nargs=6, default=None,
                        metavar=("FX", "FY", "FZ", "MX", "MY", "MZ"),
                        help="aerodynamic wrench on the model, [f; m about P] in W, N and N m "
                             "(default: the rig's preflight.aero_wrench_W)")
    parser.add_argument("--json", action="store_true",
                        help="print the JSON document on stdout instead of the text")
    parser.set_defaults(handler=check_trajectory_main)
    return parser


def check_trajectory_main(args) -> int:
    """Run the check for an argparse Namespace; 0 when it passes, 6 when it fails."""
    from wdpr_hil.config.gains import load_gains
    from wdpr_hil.design.preflight import check_trajectory
    from wdpr_hil.config.rig import load_rig
    from wdpr_hil.config.desired_motion import load_desired_motion

    rig = load_rig(args.rig)
    trajectory = load_desired_motion(args.trajectory, rig)
    gains = load_gains(args.gains)
    result = check_trajectory(rig, trajectory, gains.tension_reference_N,
                              duration_s=args.duration, aero_wrench_W=args.aero_wrench)
    if args.json:
        print(json.dumps(result.to_dict(), indent=1, allow_nan=False))
    else:
        print("\n".join(result.text()))
    return 0 if result.passed else EXIT_CHECK_FAILED


def check_before_run(rig, gains, trajectory, duration_s, hil=False, force=False,
                     stream=None):
    """The pre-flight check every simulate, pitch-test, HIL run and campaign runs first.

    The verdict (and on failure the explanation) goes to ``stream`` (default: stderr).  A simulation
    runs whatever the verdict; a HIL run (``hil``) refuses a failed check unless
    ``force``.

    Returns
    -------
    dict
        The summary's ``preflight`` entry (``pass``, ``failed``,
        ``wrench_infeasible_fraction``, ``tension_margin_min_N``, ``forced``).

    Raises
    ------
    PreflightRefused
        When ``hil`` and the check fails without ``force``.
    """
    from wdpr_hil.design.preflight import check_trajectory
    stream = sys.stderr if stream is None else stream
    result = check_trajectory(rig, trajectory, gains.tension_reference_N, duration_s=duration_s)
    forced = hil and force and not result.passed
    print(f"wdpr-hil: pre-flight check of {trajectory.name}: "
          f"{'PASS' if result.passed else 'FAIL'}"
          f"{' (starting anyway: --force)' if forced else ''}", file=stream)
    if not result.passed:
        print("\n".join(result.text()), file=stream)
        if hil and not force:
            raise PreflightRefused(
                f"{trajectory.path} fails its pre-flight check on {rig.path}; the rig is not "
                "moved (see `wdpr-hil check-trajectory`; --force starts anyway)")
    return dict(result.summary_entry(), forced=bool(forced))
