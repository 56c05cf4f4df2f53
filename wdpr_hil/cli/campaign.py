"""``wdpr-hil campaign``: the command line of robustness campaigns.

Imported whenever the command line starts, so nothing heavy is imported at
module level (Dask, Drake and the simulation are imported when a campaign runs).
"""

import shlex
import sys

from wdpr_hil import defaults
from wdpr_hil.cli.arguments import (add_input_arguments, gain_files, input_file,
                                    nonnegative_int, positive_float, positive_int)
from wdpr_hil.cli.bus_options import add_bus_argument, rig_with_bus_option
from wdpr_hil.cli.check_trajectory import check_before_run
from wdpr_hil.cli.exit_codes import EXIT_INTERRUPTED, EXIT_REPORT_FAILED



def add_campaign_arguments(parser):
    """The options of ``wdpr-hil campaign`` (sets the handler)."""
    add_input_arguments(parser, repeat_gains=True,
                        gains_help="gain file (or controller) flown on every drawn plant")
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


def reproduce_prefix(args, gains_path, seed, duration):
    """``wdpr-hil simulate ...`` of one run of this campaign with the gain file
    ``gains_path``, without ``--campaign-run K --out NEW_DIR``."""
    words = ["wdpr-hil", "simulate", "--rig", args.rig, "--gains", gains_path,
             "--trajectory", args.trajectory, "--acceptance", args.acceptance,
             "--duration", repr(float(duration)), "--wire-model", args.wire_model,
             "--campaign", args.campaign, "--campaign-seed", str(seed)]
    return " ".join(shlex.quote(w) for w in words)


def campaign_main(args):
    """Run (or continue) a campaign; 0 when every run finished, 130 when interrupted."""
    from wdpr_hil.config.acceptance import load_acceptance
    from wdpr_hil.runs.campaign import (CampaignInputs, check_gain_set_names, gain_set_name,
                                        run_campaign)
    from wdpr_hil.config.campaign import load_campaign
    from wdpr_hil.config.gains import load_gains, observer_ablation_pairs
    from wdpr_hil.config.rig import file_sha256, load_rig
    from wdpr_hil.config.desired_motion import load_desired_motion

    rig = rig_with_bus_option(load_rig(args.rig), args)
    gain_sets = [load_gains(path) for path in gain_files(args)]
    names = [gain_set_name(g) for g in gain_sets]
    check_gain_set_names(names)
    trajectory = load_desired_motion(args.trajectory, rig)
    acceptance = load_acceptance(args.acceptance)
    campaign = load_campaign(args.campaign)
    seed = campaign.seed if args.seed is None else args.seed
    duration = trajectory.duration_s if args.duration is None else args.duration
    if args.wire_model is None:   # the rig's own, spelled out in the reproducing commands
        args.wire_model = rig.wire_model
    # a campaign is simulations: it runs whatever the verdict, recorded in campaign.json
    preflight = {name: check_before_run(rig, gains, trajectory, duration)
                 for name, gains in zip(names, gain_sets)}
    inputs = [CampaignInputs(rig=rig, gains=gains, trajectory=trajectory,
                             acceptance=acceptance, seed=seed, duration_s=float(duration),
                             wire_model=args.wire_model,
                             reproduce_prefix=reproduce_prefix(args, gains.path, seed, duration),
                             gain_set=name)
              for name, gains in zip(names, gain_sets)]
    identity = {
        "name": campaign.name, "campaign_file": campaign.path,
        "campaign_sha256": campaign.sha256, "seed": seed, "samples": args.samples,
        "rig": rig.path, "rig_sha256": rig.sha256, **_gains_identity(gain_sets, names),
        "trajectory": trajectory.path,
        "trajectory_sha256": file_sha256(trajectory.path), "acceptance": args.acceptance,
        "acceptance_sha256": file_sha256(args.acceptance), "duration_s": float(duration),
        "wire_model": args.wire_model,
        # recorded only (the runs are simulations): the bus a HIL run of this rig would use
        "bus_file": rig.bus.path, "bus_file_sha256": rig.bus.sha256,
        "bus_profile": f"{rig.bus.name}: {rig.bus.profile} {rig.bus.variant}",
        "command": " ".join(shlex.quote(a) for a in ["wdpr-hil", *args.argv]),
        "distributions": campaign.distributions(),
        "preflight": preflight[names[0]] if len(names) == 1 else preflight}
    if len(names) > 1:
        identity["observer_pairs"] = [list(pair) for pair in observer_ablation_pairs(
            dict(zip(names, gain_sets)))]
    progress = None if args.quiet else sys.stderr
    records, interrupted = run_campaign(inputs, campaign, args.samples, args.out, identity,
                                        scheduler=args.scheduler, workers=args.workers,
                                        resume=args.resume, progress=progress)
    return _finish(args, records, interrupted)


def _gains_identity(gain_sets, names):
    """campaign.json's gain-set keys: ``gains`` and ``gains_sha256`` as a campaign of one
    gain set always had them; with several, both are lists (in ``--gains`` order, so
    ``--resume`` needs the same files in the same order) and ``gain_sets`` says what
    each is (name, controller, observer on or off)."""
    from wdpr_hil.config.rig import file_sha256
    if len(gain_sets) == 1:
        return {"gains": gain_sets[0].path, "gains_sha256": file_sha256(gain_sets[0].path)}
    return {"gains": [g.path for g in gain_sets],
            "gains_sha256": [file_sha256(g.path) for g in gain_sets],
            "gain_sets": [{"name": name, "controller": g.controller,
                           "observer_enabled": g.observer_enabled}
                          for name, g in zip(names, gain_sets)]}


def _finish(args, records, interrupted):
    """Write the table and the summary page of the finished runs; print the verdict (one
    line per gain set when there are several)."""
    import json
    from pathlib import Path

    from wdpr_hil.runs.campaign import CAMPAIGN_FILE
    from wdpr_hil.report.campaign_comparison import write_campaign_pages
    from wdpr_hil.report.campaign_page import plant_preflight_counts
    campaign = json.loads((Path(args.out) / CAMPAIGN_FILE).read_text())
    runs = [r for by_index in records.values() for _, r in sorted(by_index.items())]
    try:
        page = write_campaign_pages(campaign, runs, args.out)
        counts = {name: plant_preflight_counts(list(by_index.values()))
                  for name, by_index in records.items()}
    except Exception as err:  # noqa: BLE001 - the records are safe on disk
        print(f"wdpr-hil: the campaign's table or page failed ({type(err).__name__}: {err}); "
              f"the {len(runs)} run records in {Path(args.out)} are complete: make "
              "them again with the same command and --resume", file=sys.stderr)
        return EXIT_REPORT_FAILED
    several = len(records) > 1
    for name, by_index in records.items():
        checked, feasible, _, _ = counts[name]
        passed = sum(1 for r in by_index.values() if r["pass"])
        print(f"  {name + ': ' if several else ''}{passed} of {len(by_index)} finished runs "
              f"pass ({campaign['samples']} asked); {feasible} of {checked} drawn plants "
              "pass the pre-flight check"
              + ("" if several else f"; wrote {page} and {Path(args.out) / 'runs.csv'}"))
    if several:
        print(f"  wrote {page} (the gain sets compared) and {Path(args.out) / 'runs.csv'}")
    if interrupted:
        asked = campaign["samples"] * len(records)
        print(f"wdpr-hil: campaign interrupted: {len(runs)} of {asked} runs are "
              f"finished and kept in {Path(args.out)}; continue with the same "
              "command and --resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0
