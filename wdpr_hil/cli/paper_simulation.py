"""``wdpr-hil paper-simulation``: the paper's own simulation (Section 5, Figures 3-11) and
the shipped rig on the same trajectory, with one page
(:mod:`wdpr_hil.runs.paper_simulation`, :mod:`wdpr_hil.report.paper_simulation_page`).

Imported whenever the command line starts, so nothing heavy is imported at module level.
"""

import shlex
import sys
from pathlib import Path

from wdpr_hil.cli.arguments import positive_float
from wdpr_hil.cli.exit_codes import EXIT_REPORT_FAILED


def add_paper_simulation_arguments(parser):
    """The options of ``wdpr-hil paper-simulation`` (sets the handler)."""
    parser.add_argument("--out", required=True,
                        help="output folder: one folder per run (summary.json, run.mcap) "
                             "and the page index.html")
    parser.add_argument("--duration", type=positive_float, default=None, metavar="S",
                        help="simulated seconds of each run (default: the trajectory's, "
                             "10 s as the paper's figures)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(handler=paper_simulation_main)


def paper_simulation_main(args):
    """Run the paper's simulation and the shipped rig, then write the page; 0 when the
    page is written (whatever the runs' verdicts), 5 when the page failed."""
    from wdpr_hil.cli.run import software_versions
    from wdpr_hil.runs.paper_simulation import run_paper_simulation

    progress = None if args.quiet else sys.stderr
    command = " ".join(shlex.quote(a) for a in ["wdpr-hil", *args.argv])
    done = run_paper_simulation(args.out, args.duration, command=command,
                                software=software_versions(), progress=progress)
    for run, folder, summary in done:
        print(f"  {run.key} ({run.label}): {summary['stop_reason']}; "
              f"wrote {folder / 'summary.json'} and {folder / 'run.mcap'}")
    if progress is not None:
        print("wdpr-hil: writing the page (index.html) ...", file=progress)
    from wdpr_hil.report.paper_simulation_page import write_paper_simulation_page
    try:
        page = write_paper_simulation_page(args.out, [folder for _, folder, _ in done],
                                           [run.key for run, _, _ in done],
                                           [run.label for run, _, _ in done])
    except Exception as err:  # noqa: BLE001 - the runs' outputs are already safe on disk
        print(f"wdpr-hil: the page failed ({type(err).__name__}: {err}); the runs' "
              f"summaries and logs in {Path(args.out)} are complete", file=sys.stderr)
        return EXIT_REPORT_FAILED
    print(f"  wrote {page}")
    return 0
