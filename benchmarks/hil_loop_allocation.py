"""What the harness's control loop allocates a period (issue 21, item 7), by tracemalloc.

Run: ``python3 benchmarks/hil_loop_allocation.py [--periods 1000] [--period S]``.  Builds
the HIL run's Diagram on a resting link (every system of the loop and the signal logger,
drained as a run drains it, but not the bus: :mod:`wdpr_hil.runs.loop_allocation`),
warms it up and freezes the heap as a run does, runs ``--periods`` untraced, then as many
under ``tracemalloc``, and prints the bytes and blocks a period the loop keeps (net), the
traced peak above the start, and the sites that keep the most.  A benchmark prints
figures; it fails on none.
"""

import argparse
import os
import sys
from pathlib import Path

# The checkout this script is in, after the PYTHONPATH entries and before site-packages.
_PYTHONPATH = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
sys.path.insert(1 + len(_PYTHONPATH), str(Path(__file__).resolve().parents[1]))

from wdpr_hil import defaults  # noqa: E402
from wdpr_hil.cli.tables import load_or_build_table  # noqa: E402
from wdpr_hil.config.desired_motion import load_desired_motion  # noqa: E402
from wdpr_hil.config.gains import load_gains  # noqa: E402
from wdpr_hil.config.rig import load_rig, with_period  # noqa: E402
from wdpr_hil.runs.loop_allocation import measure_loop_allocation  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=1000)
    parser.add_argument("--period", type=float, default=None, help="s (default: the rig's)")
    args = parser.parse_args()
    rig = with_period(load_rig(defaults.resolve_input("rig", defaults.DEFAULT_RIG)),
                      args.period)
    gains = load_gains(defaults.resolve_input("gains", defaults.DEFAULT_GAINS))
    trajectory = load_desired_motion(
        defaults.resolve_input("trajectory", defaults.PITCH_TRAJECTORY), rig)
    table, _ = load_or_build_table(rig, trajectory)
    out = measure_loop_allocation(rig, gains, trajectory, args.periods, table)
    print(f"loop on a resting link, {rig.period_s * 1e3:g} ms, {out['periods']} periods "
          f"traced (after as many untraced):")
    print(f"  kept: {out['bytes_per_period']:+.1f} bytes a period, "
          f"{out['blocks_per_period']:+.3f} blocks a period "
          f"({out['traced_growth_bytes']:+d} bytes traced in all)")
    print(f"  traced peak above the start: {out['peak_above_start_bytes']:,} bytes")
    print("  sites keeping the most (file:line, bytes, blocks):")
    for site in out["sites"]:
        print(f"    {site['site']}: {site['bytes']:+,} B, {site['blocks']:+d}")


if __name__ == "__main__":
    main()
