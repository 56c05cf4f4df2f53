"""Make the picture of docs/paper_simulation.md (docs/paper_simulation_fig04.png).

    python3 scripts/docs_paper_simulation_png.py [--run reports/paper_simulation]

Takes the folder of ``wdpr-hil paper-simulation --out DIR`` (default:
``reports/paper_simulation``) and saves, through headless Chromium, its Figure 4 (the
paper's assumptions beside the shipped rig) as ``docs/paper_simulation_fig04.png``.
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wdpr_hil.testing.headless_browser import HeadlessChromium  # noqa: E402

WINDOW = (1900, 1400)  # px: the page's pairs of figures are 1840 px wide


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default=str(ROOT / "reports" / "paper_simulation"),
                        help="folder of wdpr-hil paper-simulation, with index.html")
    parser.add_argument("--docs", default=str(ROOT / "docs"), help="where the PNG goes")
    args = parser.parse_args()
    page = Path(args.run) / "index.html"
    if not page.is_file():
        raise SystemExit(f"{page}: no page; run `wdpr-hil paper-simulation --out {args.run}` "
                         "first")
    out = Path(args.docs) / "paper_simulation_fig04.png"
    with HeadlessChromium(window=WINDOW) as browser:
        browser.screenshot(page, out, element_id="fig04_pose_error")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
