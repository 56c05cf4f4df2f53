"""The report pages rendered in headless Chromium (Debian's, installed by scripts/install.sh).

For the simulated and the HIL pitch test, the ``simulate`` report and a
comparison: the page loads, every figure's image decodes and shows, and the
criteria table is on the page with one row per criterion.  A page with one
image broken on purpose shows that the check sees a figure that did not load.
Nothing here is skipped: CI installs Chromium, so a missing browser fails.
"""

import re

import pytest

from conftest import read_summary
from wdpr_hil.cli import app as cli
from wdpr_hil.testing.headless_browser import HeadlessChromium


@pytest.fixture(scope="module")
def browser():
    with HeadlessChromium() as chromium:
        yield chromium


def _criteria_count(run):
    return len(read_summary(run)["criteria"])


def _assert_page_complete(check, figures_expected, criteria_rows):
    assert check.ready_state == "complete"
    assert check.figures == figures_expected
    assert len(check.images) == figures_expected
    assert check.images_not_loaded() == []
    assert all(i["natural_width"] == 900 for i in check.images)  # 9 in at 100 dpi
    assert check.table_rows["criteria"] == criteria_rows
    assert check.tables_shown["criteria"]


@pytest.mark.parametrize("run_fixture, figures, extra_tables", [
    ("sim_pitch_report_run", 14, {"identity"}),
    ("simulate_report_run", 9, {"identity"}),
    ("hil_pitch_report_run", 15, {"identity", "bus-statistics"}),
])
def test_report_renders_every_figure_and_the_criteria_table(browser, request, run_fixture,
                                                            figures, extra_tables):
    run = request.getfixturevalue(run_fixture)
    check = browser.check(run / "index.html")
    _assert_page_complete(check, figures, _criteria_count(run))
    for table in extra_tables:
        assert check.tables_shown[table] and check.table_rows[table] > 3, table


def test_comparison_renders(browser, sim_pitch_report_run, hil_pitch_report_run, tmp_path):
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(sim_pitch_report_run), str(hil_pitch_report_run),
                     "--out", str(out)]) == 0
    check = browser.check(out / "index.html")
    # One row per criterion (matched by id across the runs), plus the overall verdicts.
    _assert_page_complete(check, 4, 7 + 1)


def test_the_check_sees_a_broken_figure(browser, sim_pitch_report_run, tmp_path):
    page = (sim_pitch_report_run / "index.html").read_text()
    first = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]{64})', page)
    broken = page.replace(first.group(1), "A" * 64, 1)  # the PNG signature is gone
    path = tmp_path / "index.html"
    path.write_text(broken)
    assert browser.check(path).images_not_loaded() == ["fig13_pose_tracking"]
