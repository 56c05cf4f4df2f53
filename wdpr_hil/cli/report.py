"""``wdpr-hil report`` and ``wdpr-hil compare``: HTML pages from run logs alone.

The report modules import matplotlib: only when a page is made (an emulator process in a
slow guest must not pay for it at start).
"""

import sys

from wdpr_hil.cli.arguments import existing_path


def report_command(args):
    """``wdpr-hil report RUN.mcap --out DIR``."""
    from wdpr_hil.report.run_page import write_report
    print(f"wdpr-hil: wrote {write_report(args.log, args.out)}", file=sys.stderr)
    return 0


def compare_command(args):
    """``wdpr-hil compare DIR1 DIR2 ... --out DIR``."""
    from wdpr_hil.report.compare import write_comparison
    print(f"wdpr-hil: wrote {write_comparison(args.runs, args.out, args.label)}",
          file=sys.stderr)
    return 0




def add_report_arguments(parser):
    """Arguments of ``wdpr-hil report RUN.mcap --out DIR``."""
    parser.add_argument("log", type=existing_path,
                        help="run log (run.mcap, or the run folder holding it)")
    parser.add_argument("--out", required=True, help="output folder for index.html")
    parser.set_defaults(handler=report_command)


def add_compare_arguments(parser):
    """Arguments of ``wdpr-hil compare DIR1 DIR2 ... --out DIR``."""
    parser.add_argument("runs", nargs="+", type=existing_path,
                        help="run folders (or their run.mcap), two or more")
    parser.add_argument("--out", required=True, help="output folder for index.html")
    parser.add_argument("--label", action="append", default=None,
                        help="label of each run, in order (default: the folder names)")
    parser.set_defaults(handler=compare_command)
