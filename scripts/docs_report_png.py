"""Make the README's pictures of a pitch-test report (docs/pitch_test_*.png).

    python3 scripts/docs_report_png.py [--run reports/pitch_test]

Takes a run folder holding ``index.html`` (default: ``reports/pitch_test``, which
``scripts/run_pitch_test.sh`` writes) and saves, through headless Chromium, its
criteria section as ``docs/pitch_test_criteria.png`` and its Figures 13-17 as
``docs/pitch_test_figures.png``.
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wdpr_hil.testing.headless_browser import HeadlessChromium  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default=str(ROOT / "reports" / "pitch_test"),
                        help="run folder with index.html")
    parser.add_argument("--docs", default=str(ROOT / "docs"), help="where the PNGs go")
    args = parser.parse_args()
    page = Path(args.run) / "index.html"
    if not page.is_file():
        raise SystemExit(f"{page}: no report; run scripts/run_pitch_test.sh first")
    with HeadlessChromium() as browser:
        for element, name in (("criteria-section", "pitch_test_criteria.png"),
                              ("main-figures", "pitch_test_figures.png")):
            browser.screenshot(page, Path(args.docs) / name, element_id=element)
            print(f"wrote {Path(args.docs) / name}")


if __name__ == "__main__":
    main()
