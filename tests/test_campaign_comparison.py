"""The page of a campaign of several gain sets, from synthetic run records.

Three gain sets on six plants (0-5): ``with`` (the observer on) passes plants 0-3,
``without`` (the same set, observer off) passes 0-1 and has a larger pitch error,
``baseline`` (computed torque) passes none; ``without`` has no record of plant 5 (an
interrupted campaign), so the pairs with it are judged on plants 0-4.
"""

import csv

import numpy as np
import pytest
from numpy.testing import assert_allclose

from html_support import read_page
from test_campaign_report import CAMPAIGN, LIMITS, run_record
from wdpr_hil.report.campaign_comparison import (build_comparison_report, comparison_pairs,
                                                 gain_set_campaign, observer_answer,
                                                 paired_comparison, write_campaign_pages)

PLANTS = 6
SETS = ("with", "without", "baseline")
META = dict(CAMPAIGN, samples=PLANTS,
            gains=[f"rigs/gains/{n}.yaml" for n in SETS],
            gains_sha256=["a1" * 32, "b2" * 32, "c3" * 32],
            preflight={n: {"pass": True} for n in SETS},
            gain_sets=[{"name": "with", "controller": "backstepping_smc",
                        "observer_enabled": True},
                       {"name": "without", "controller": "backstepping_smc",
                        "observer_enabled": False},
                       {"name": "baseline", "controller": "computed_torque",
                        "observer_enabled": False}],
            observer_pairs=[["with", "without"]])


def pitch(name, k):
    """The pitch error of plant k with gain set ``name`` (limit 0.05 deg)."""
    return {"with": 0.02 + 0.01 * k, "without": 0.025 + 0.015 * k, "baseline": 0.3 + k}[name]


def records(name, plants=range(PLANTS)):
    out = []
    for k in plants:
        values = {"pitch_error": pitch(name, k)}
        if name == "without" and k >= 2:
            values["motor1_velocity_error"] = 0.2       # fails: 0-1 pass only
        out.append(dict(run_record(k, "completed", values, np.random.default_rng(k)),
                        gains=name))
    return out


def make_runs():
    return records("with") + records("without", range(PLANTS - 1)) + records("baseline")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("compared")
    index = write_campaign_pages(META, make_runs(), out)
    return out, read_page(index)


def test_paired_comparison_counts_and_medians():
    runs = make_runs()
    a = [r for r in runs if r["gains"] == "with"]
    b = [r for r in runs if r["gains"] == "without"]
    c = paired_comparison(a, b)
    assert c["plants"] == [0, 1, 2, 3, 4]                 # plant 5: without has none
    assert (c["pass_a"], c["pass_b"], c["both"], c["only_a"], c["only_b"]) == (4, 2, 2, 2, 0)
    with_p = np.array([pitch("with", k) for k in range(5)])
    without_p = np.array([pitch("without", k) for k in range(5)])
    p = c["criteria"]["pitch_error"]
    assert_allclose([p["median_a"], p["median_b"], p["median_difference"]],
                    [np.median(with_p), np.median(without_p), np.median(with_p - without_p)],
                    rtol=1e-12)
    assert p["a_better"] == 5 and p["n"] == 5
    assert c["criteria"]["torque"]["a_better"] == 0        # equal values: not better
    assert c["headline"] == ["pitch_error", "motor1_velocity_error", "torque"]  # paper limits
    assert c["a_better"] is True


def test_equal_pass_counts_are_decided_by_the_paired_medians():
    """Both pass no plant: the set whose headline medians are lower on most criteria is
    better; one lower on one criterion of three is not."""
    def failing(name, pitch_value, motor_value):
        return [dict(run_record(k, "completed", {"pitch_error": pitch_value + k,
                                                 "motor1_velocity_error": motor_value},
                                np.random.default_rng(k)), gains=name) for k in range(3)]
    a = failing("a", 1.0, 0.5)
    b = failing("b", 2.0, 0.6)
    c = paired_comparison(a, b)
    assert c["pass_a"] == c["pass_b"] == 0 and c["a_better"] is True
    text = observer_answer(a + b, c, "a", "b")
    assert text.startswith("Does the observer help? Not in the pass rate, but it lowers "
                           "the errors: on the same 3 plants, 0 pass with it (a) and 0 "
                           "without it (b)")
    worse_motor = failing("b", 2.0, 0.4)
    c = paired_comparison(a, worse_motor)
    assert c["a_better"] is False              # pitch lower, motor higher, torque equal
    assert observer_answer(a + worse_motor, c, "a", "b").startswith(
        "Does the observer help? No: ")


def test_pairs_are_the_observer_pair_and_each_set_against_the_baseline():
    assert comparison_pairs(META, list(SETS)) == [
        ("observer", "with", "without"), ("baseline", "with", "baseline"),
        ("baseline", "without", "baseline")]


def test_gain_sets_table_and_answers(written):
    _, page = written
    rows = {row[0]: row for row in page.tables["gain-sets"][1:]}
    assert list(rows) == list(SETS)
    assert rows["with"][1:6] == ["backstepping_smc", "on", "6 of 6", "4", "66.7 %"]
    assert rows["without"][3:6] == ["5 of 6", "2", "40.0 %"]
    assert rows["baseline"][1:5] == ["computed_torque", "off", "6 of 6", "0"]
    assert page.texts["missing-runs"].endswith("without: 1")
    answer = page.texts["observer-answer-0"]
    assert answer.startswith("Does the observer help? Yes: on the same 5 plants, 4 pass "
                             "with it (with) and 2 without it (without); 2 pass only with "
                             "it, 0 only without it; median pitch error max (deg) 0.04 with "
                             "the observer against 0.055 without it (lower with the observer "
                             "on 5 of 5 plants)")
    assert page.texts["baseline-answer-1"].startswith(
        "with is better than the computed-torque baseline baseline: on the same 6 plants 4 "
        "pass with with and 0 with baseline")
    paired = page.tables["paired-0"]
    assert paired[0][2:4] == ["median, with", "median, without"]


def test_criteria_side_by_side_match_numpy(written):
    runs = make_runs()
    _, page = written
    rates = {row[1]: row[2:] for row in page.tables["criteria-pass-rates"][1:]}
    assert rates["pitch_error"] == ["4 / 6 (66.7 %)", "2 / 5 (40.0 %)", "0 / 6 (0.0 %)"]
    assert rates["motor1_velocity_error"][1] == "2 / 5 (40.0 %)"
    stats = {(row[0], row[1]): row[2:6] for row in page.tables["criteria-distributions"][1:]}
    for name in SETS:
        values = np.array([pitch(name, r["index"]) for r in runs if r["gains"] == name])
        assert_allclose([float(v) for v in stats[("pitch error max (deg)", name)]],
                        [values.min(), np.median(values), np.percentile(values, 90),
                         values.max()], rtol=1e-5)   # 6 significant digits on the page


def test_box_plots_draw_each_sets_values():
    runs = make_runs()
    _, figures = build_comparison_report(META, runs)
    (fig,) = figures
    assert fig.slug == "box_criteria"
    by_source = {t.source: t.y for t in fig.traces}
    for name in SETS:
        expected = [pitch(name, r["index"]) for r in runs if r["gains"] == name]
        assert_allclose(by_source[f"/runs.criteria.pitch_error.value[gains={name}]"],
                        expected, rtol=0, atol=0)
    assert len(by_source) == len(LIMITS) * len(SETS)   # every numeric criterion, every set


def test_each_set_gets_its_own_page_and_the_table_all_runs(written):
    out, _ = written
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["index"]), r["gains"]) for r in rows] == [
        (k, n) for k in range(PLANTS) for n in SETS if not (n == "without" and k == 5)]
    for k, name in enumerate(SETS):
        own = read_page(out / name / "index.html")
        identity = own.table_dict("identity")
        assert identity["gains"] == f"rigs/gains/{name}.yaml (SHA-256 {META['gains_sha256'][k]})"
        assert identity["pre-flight check"] == "pass: yes"
        assert "gain sets" not in identity
        assert own.texts["pass-rate"].startswith(
            f"{sum(r['pass'] for r in make_runs() if r['gains'] == name)} of ")
    assert gain_set_campaign(META, list(SETS), "baseline")["gains"] == "rigs/gains/baseline.yaml"


def test_one_gain_set_gets_the_page_of_before(tmp_path):
    runs = records("with")
    write_campaign_pages(CAMPAIGN, runs, tmp_path)
    page = read_page(tmp_path / "index.html")
    assert "gain-sets" not in page.tables and "pass-rate" in page.texts
    assert not (tmp_path / "with").exists()
