"""The page of a campaign of several gain sets, from synthetic run records.

Three gain sets on twelve plants (0-11): ``with`` (the observer on) passes plants 0-3,
``without`` (the same set, observer off) passes 0-1, has a larger pitch error on every
plant and fails the motor #1 speed from plant 2 on, ``baseline`` (computed torque)
passes none; ``without`` has no record of plant 11 (an interrupted campaign), so the
pairs with it are judged on plants 0-10.  The passes split 2 against 0 (sign test
p = 0.5: no verdict), so the criteria decide: pitch error better on 11 of 11 plants
(p = 0.001), motor #1 better on 9 (p = 0.004, two ties), torque tied everywhere.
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

PLANTS = 12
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


def test_paired_comparison_counts_medians_and_sign_tests():
    runs = make_runs()
    a = [r for r in runs if r["gains"] == "with"]
    b = [r for r in runs if r["gains"] == "without"]
    c = paired_comparison(a, b)
    common = list(range(PLANTS - 1))
    assert c["plants"] == common                           # plant 11: without has none
    assert (c["pass_a"], c["pass_b"], c["both"], c["only_a"], c["only_b"]) == (4, 2, 2, 2, 0)
    assert_allclose(c["pass_p"], 0.5, rtol=1e-12)          # 2 of 2 at 1/2 each, two-sided
    with_p = np.array([pitch("with", k) for k in common])
    without_p = np.array([pitch("without", k) for k in common])
    p = c["criteria"]["pitch_error"]
    assert_allclose([p["median_a"], p["median_b"], p["median_difference"]],
                    [np.median(with_p), np.median(without_p), np.median(with_p - without_p)],
                    rtol=1e-12)
    assert (p["a_better"], p["b_better"], p["n"]) == (11, 0, 11)
    assert_allclose(p["p"], 2 * 0.5 ** 11, rtol=1e-12)     # exact binomial, two-sided
    assert p["verdict"] == "better"
    motor = c["criteria"]["motor1_velocity_error"]
    assert (motor["a_better"], motor["b_better"], motor["verdict"]) == (9, 0, "better")
    torque = c["criteria"]["torque"]
    assert (torque["a_better"], torque["b_better"]) == (0, 0)   # equal values: ties
    assert torque["p"] == 1.0 and torque["verdict"] == "no clear difference"
    assert c["headline"] == ["pitch_error", "motor1_velocity_error", "torque"]  # paper limits
    assert c["verdict"] == "better"


def failing(name, plants, pitch_value, motor_value):
    """Runs of ``plants`` that all fail: pitch error pitch_value + k, motor #1 speed
    error motor_value, torque the nominal one."""
    return [dict(run_record(k, "completed", {"pitch_error": pitch_value + k,
                                             "motor1_velocity_error": motor_value},
                            np.random.default_rng(k)), gains=name) for k in range(plants)]


def test_without_a_pass_rate_verdict_the_significant_criteria_decide():
    """Both pass no plant: lower pitch and motor errors on all ten plants is better; a
    lower pitch error against a higher motor error is no clear difference, and so is
    any split of three plants (p >= 0.25)."""
    a = failing("a", 10, 1.0, 0.5)
    c = paired_comparison(a, failing("b", 10, 2.0, 0.6))
    assert c["pass_a"] == c["pass_b"] == 0 and c["pass_p"] == 1.0
    assert c["verdict"] == "better"
    text = observer_answer(a, c, "a", "b")
    assert text.startswith("Does the observer help? Yes: on the same 10 plants, 0 pass "
                           "with it (a) and 0 without it (b); 0 pass only with it, 0 only "
                           "without it (sign test p = 1); pitch error max (deg): median "
                           "5.5 with the observer against 6.5 without it, lower with the "
                           "observer on 10 of 10 plants (better, p = 0.002)")
    c = paired_comparison(a, failing("b", 10, 2.0, 0.4))
    assert c["criteria"]["motor1_velocity_error"]["verdict"] == "worse"
    assert c["verdict"] == "no clear difference"
    assert observer_answer(a, c, "a", "b").startswith(
        "Does the observer help? No clear difference: ")
    c = paired_comparison(failing("a", 3, 1.0, 0.5), failing("b", 3, 2.0, 0.6))
    assert {v["verdict"] for v in c["criteria"].values()} == {"no clear difference"}
    assert c["verdict"] == "no clear difference"
    worse = paired_comparison(failing("b", 10, 2.0, 0.6), a)
    assert worse["verdict"] == "worse"
    assert observer_answer(a, worse, "b", "a").startswith(
        "Does the observer help? No, it makes things worse: ")


def test_pairs_are_the_observer_pair_and_each_set_against_the_baseline():
    assert comparison_pairs(META, list(SETS)) == [
        ("observer", "with", "without"), ("baseline", "with", "baseline"),
        ("baseline", "without", "baseline")]


def test_gain_sets_table_and_answers(written):
    _, page = written
    rows = {row[0]: row for row in page.tables["gain-sets"][1:]}
    assert list(rows) == list(SETS)
    assert rows["with"][1:6] == ["backstepping_smc", "on", "12 of 12", "4", "33.3 %"]
    assert rows["without"][3:6] == ["11 of 12", "2", "18.2 %"]
    assert rows["baseline"][1:5] == ["computed_torque", "off", "12 of 12", "0"]
    assert page.texts["missing-runs"].endswith("without: 1")
    answer = page.texts["observer-answer-0"]
    assert answer.startswith("Does the observer help? Yes: on the same 11 plants, 4 pass "
                             "with it (with) and 2 without it (without); 2 pass only with "
                             "it, 0 only without it (sign test p = 0.5); pitch error max "
                             "(deg): median 0.07 with the observer against 0.1 without it, "
                             "lower with the observer on 11 of 11 plants (better, p = "
                             "0.00098)")
    assert page.texts["baseline-answer-1"].startswith(
        "with is better than the computed-torque baseline baseline: on the same 12 plants 4 "
        "pass with with and 0 with baseline; 4 pass only with with, 0 only with baseline "
        "(sign test p = 0.12)")
    paired = page.tables["paired-0"]
    assert paired[0][2:4] == ["median, with", "median, without"]
    assert paired[1][5:] == ["11 of 11", "0 of 11", "0.00098", "better"]


def test_criteria_side_by_side_match_numpy(written):
    runs = make_runs()
    _, page = written
    rates = {row[1]: row[2:] for row in page.tables["criteria-pass-rates"][1:]}
    assert rates["pitch_error"] == ["4 / 12 (33.3 %)", "2 / 11 (18.2 %)", "0 / 12 (0.0 %)"]
    assert rates["motor1_velocity_error"][1] == "2 / 11 (18.2 %)"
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
        (k, n) for k in range(PLANTS) for n in SETS if not (n == "without" and k == PLANTS - 1)]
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
