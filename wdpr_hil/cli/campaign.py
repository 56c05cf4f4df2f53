"""``wdpr-hil campaign``: the command line of robustness campaigns.

Imported whenever the command line starts, so nothing heavy is imported at
module level (Dask, Drake and the simulation are imported when a campaign runs).
"""

import shlex
import sys

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import (add_input_arguments, input_file, nonnegative_int,
                                    positive_float, positive_int)
from wdpr_hil.cli.bus_options import add_bus_argument, rig_with_bus_option
from wdpr_hil.cli.check_trajectory import check_before_run
from wdpr_hil.cli.exit_codes import EXIT_INTERRUPTED, EXIT_REPORT_FAILED



def add_campaign_arguments(parser):
    """The options of ``wdpr-hil campaign`` (sets the handler)."""
    add_input_arguments(parser)
    parser.add_argument("--campaign", type=input_file("campaign"),
                        default=defaults.DEFAULT_CAMPAIGN,
                        help="distributions of the uncertain parameters (a bundled name or a "
                             f"path; default {defaults.DEFAULT_CAMPAIGN})")
    parser.add_argument("--samples", type=positive_int, required=True, help="number of runs")
    parser.add_argument("--seed", type=nonnegative_int, default=None,
                        help="campaign seed (default: the campaign file's)")
    parser.add_argument("--duration", type=positive_float, default=None,
                        help="simulated seconds of each run (default: the trajectory's)")
    parser.add_argument("--wire-model", default=None,
                        choices=["elastic", "bilateral_rigid"],
                        help="plant wire model (default: the rig file's wires.model)")
    parser.add_argument("--out", required=True, help="output folder")
    add_bus_argument(parser, "the rig (recorded only: a campaign is simulations)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on the existing Dask cluster of this scheduler "
                             "(tcp://host:8786); default: a local cluster on all cores")
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="worker processes of the local cluster (default: all cores)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the campaign in --out: run only the missing runs")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(handler=campaign_main)


def reproduce_prefix(args, seed, duration):
    """``wdpr-hil simulate ...`` of one run of this campaign, without
    ``--campaign-run K --out NEW_DIR``."""
    words = ["wdpr-hil", "simulate", "--rig", args.rig, "--gains", args.gains,
             "--trajectory", args.trajectory, "--acceptance", args.acceptance,
             "--duration", repr(float(duration)), "--wire-model", args.wire_model,
             "--campaign", args.campaign, "--campaign-seed", str(seed)]
    return " ".join(shlex.quote(w) for w in words)


def campaign_main(args):
    """Run (or continue) a campaign; 0 when every run finished, 130 when interrupted."""
    from wdpr_hil.config.acceptance import load_acceptance
    from wdpr_hil.runs.campaign import CampaignInputs, run_campaign
    from wdpr_hil.config.campaign import load_campaign
    from wdpr_hil.config.gains import load_gains
    from wdpr_hil.config.rig import file_sha256, load_rig
    from wdpr_hil.config.trajectory import load_trajectory

    rig, gains = rig_with_bus_option(load_rig(args.rig), args), load_gains(args.gains)
    trajectory, acceptance = load_trajectory(args.trajectory), load_acceptance(args.acceptance)
    campaign = load_campaign(args.campaign)
    seed = campaign.seed if args.seed is None else args.seed
    duration = trajectory.duration_s if args.duration is None else args.duration
    if args.wire_model is None:   # the rig's own, spelled out in the reproducing commands
        args.wire_model = rig.wire_model
    # a campaign is simulations: it runs whatever the verdict, recorded in campaign.json
    preflight = check_before_run(rig, gains, trajectory, duration)
    inputs = CampaignInputs(rig=rig, gains=gains, trajectory=trajectory, acceptance=acceptance,
                            seed=seed, duration_s=float(duration),
                            wire_model=args.wire_model,
                            reproduce_prefix=reproduce_prefix(args, seed, duration))
    identity = {
        "name": campaign.name, "campaign_file": campaign.path,
        "campaign_sha256": campaign.sha256, "seed": seed, "samples": args.samples,
        "rig": rig.path, "rig_sha256": rig.sha256, "gains": gains.path,
        "gains_sha256": file_sha256(gains.path), "trajectory": trajectory.path,
        "trajectory_sha256": file_sha256(trajectory.path), "acceptance": args.acceptance,
        "acceptance_sha256": file_sha256(args.acceptance), "duration_s": float(duration),
        "wire_model": args.wire_model,
        # recorded only (the runs are simulations): the bus a HIL run of this rig would use
        "bus_file": rig.bus.path, "bus_file_sha256": rig.bus.sha256,
        "bus_profile": f"{rig.bus.name}: {rig.bus.profile} {rig.bus.variant}",
        "command": " ".join(shlex.quote(a) for a in ["wdpr-hil", *args.argv]),
        "distributions": campaign.distributions(), "preflight": preflight}
    progress = None if args.quiet else sys.stderr
    records, interrupted = run_campaign(inputs, campaign, args.samples, args.out, identity,
                                        scheduler=args.scheduler, workers=args.workers,
                                        resume=args.resume, progress=progress)
    return _finish(args, records, interrupted)


def _finish(args, records, interrupted):
    """Write the table and the summary page of the finished runs; print the verdict."""
    import json
    from pathlib import Path

    from wdpr_hil.runs.campaign import CAMPAIGN_FILE
    from wdpr_hil.report.campaign_page import plant_preflight_counts, write_campaign_report
    campaign = json.loads((Path(args.out) / CAMPAIGN_FILE).read_text())
    runs = [records[k] for k in sorted(records)]
    try:
        page = write_campaign_report(campaign, runs, args.out)
        checked, feasible, _, _ = plant_preflight_counts(runs)
    except Exception as err:  # noqa: BLE001 - the records are safe on disk
        print(f"wdpr-hil: the campaign's table or page failed ({type(err).__name__}: {err}); "
              f"the {len(runs)} run records in {Path(args.out) / 'runs'} are complete: make "
              "them again with the same command and --resume", file=sys.stderr)
        return EXIT_REPORT_FAILED
    passed = sum(1 for r in runs if r["pass"])
    print(f"  {passed} of {len(runs)} finished runs pass ({campaign['samples']} asked); "
          f"{feasible} of {checked} drawn plants pass the pre-flight check; "
          f"wrote {page} and {Path(args.out) / 'runs.csv'}")
    if interrupted:
        print(f"wdpr-hil: campaign interrupted: {len(runs)} of {campaign['samples']} runs are "
              f"finished and kept in {Path(args.out) / 'runs'}; continue with the same "
              "command and --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0
