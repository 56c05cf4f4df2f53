"""Campaigns of several gain sets end to end: every set flies the same drawn plants, the
records, campaign.json, runs.csv and the pages, --resume, and names refused.

Short runs (0.3 s): the machinery, not the controllers, is tested (the page's figures:
tests/test_campaign_comparison.py).
"""

import csv
import json
import shutil

import pytest

from html_support import read_page
from test_campaign import PITCH, RUN_S, campaign_command, run_cli
from test_campaign_config import CAMPAIGN_PATH
from wdpr_hil.config.campaign import draw_parameters, load_campaign

SETS = ("paper_ndo_bsmc", "paper_bsmc_no_observer")
SAMPLES = 2


def gains_options(*names):
    return [word for name in names for word in ("--gains", name)]


def set_records(out, name):
    return {int(p.stem.split("_")[1]): json.loads(p.read_text())
            for p in sorted((out / name / "runs").glob("run_*.json"))}


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    """A campaign of the paper's set with and without its observer, 2 plants each."""
    out = tmp_path_factory.mktemp("campaign_sets") / "c"
    done = run_cli(campaign_command(out, "--workers", "2", *gains_options(*SETS),
                                    samples=SAMPLES))
    assert done.returncode == 0, done.stderr
    return out, done


def test_every_gain_set_flies_the_same_drawn_plants(two_sets, rig):
    out, done = two_sets
    campaign = load_campaign(CAMPAIGN_PATH)
    assert not (out / "runs").exists()      # each set has its own folder
    for name in SETS:
        runs = set_records(out, name)
        assert sorted(runs) == list(range(SAMPLES))
        for k, r in runs.items():
            assert r["gains"] == name and r["status"] == "completed"
            assert r["parameters"] == pytest.approx(draw_parameters(campaign, rig, k),
                                                    rel=1e-15)
            assert f"rigs/gains/{name}.yaml" in r["reproduce"]
            assert r["simulated_s"] == pytest.approx(RUN_S)
    first, second = (set_records(out, name) for name in SETS)
    assert all(first[k]["parameters"] == second[k]["parameters"] for k in range(SAMPLES))
    assert f"{SAMPLES * len(SETS)} of {SAMPLES * len(SETS)} runs to do (2 gain sets x " \
           f"{SAMPLES} plants)" in done.stderr
    assert done.stderr.count("left)") == SAMPLES * len(SETS)
    for name in SETS:
        assert f"  {name}: " in done.stdout and f"finished runs pass ({SAMPLES} asked)" \
            in done.stdout


def test_campaign_json_names_each_gain_set(two_sets):
    out, _ = two_sets
    meta = json.loads((out / "campaign.json").read_text())
    assert [p.rsplit("/", 1)[-1] for p in meta["gains"]] == [f"{n}.yaml" for n in SETS]
    assert len(meta["gains_sha256"]) == 2 and meta["gains_sha256"][0] != meta["gains_sha256"][1]
    assert meta["gain_sets"] == [
        {"name": SETS[0], "controller": "backstepping_smc", "observer_enabled": True},
        {"name": SETS[1], "controller": "backstepping_smc", "observer_enabled": False}]
    assert meta["observer_pairs"] == [list(SETS)]
    assert set(meta["preflight"]) == set(SETS)
    assert all(entry["pass"] is True for entry in meta["preflight"].values())


def test_table_and_pages_cover_every_gain_set(two_sets):
    out, _ = two_sets
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["index"]), r["gains"]) for r in rows] == [
        (k, name) for k in range(SAMPLES) for name in SETS]
    for name in SETS:
        with open(out / name / "runs.csv", newline="") as f:
            assert {r["gains"] for r in csv.DictReader(f)} == {name}
        own = read_page(out / name / "index.html").table_dict("identity")
        assert own["gains"].split(" (SHA-256")[0].endswith(f"rigs/gains/{name}.yaml")
    page = read_page(out / "index.html")
    assert [row[0] for row in page.tables["gain-sets"][1:]] == list(SETS)
    assert page.texts["observer-answer-0"].startswith("Does the observer help? ")
    assert f"on the same {SAMPLES} plants" in page.texts["observer-answer-0"]
    assert page.figures == ["box_criteria"]


def test_resume_runs_the_missing_plants_of_every_set(two_sets, tmp_path):
    out = tmp_path / "c"
    shutil.copytree(two_sets[0], out)
    kept = {(name, p.name): p.read_bytes() for name in SETS
            for p in (out / name / "runs").iterdir()}
    done = run_cli(campaign_command(out, "--workers", "1", "--resume",
                                    *gains_options(*reversed(SETS)), samples=SAMPLES))
    assert done.returncode == 2 and "gains_sha256" in done.stderr   # another order
    done = run_cli(campaign_command(out, "--workers", "1", "--resume", *gains_options(*SETS),
                                    samples=SAMPLES + 1))
    assert done.returncode == 0, done.stderr
    assert f"{len(SETS)} of {len(SETS) * (SAMPLES + 1)} runs to do" in done.stderr
    for name in SETS:
        assert sorted(set_records(out, name)) == list(range(SAMPLES + 1))
    for (name, file), data in kept.items():
        assert (out / name / "runs" / file).read_bytes() == data


@pytest.mark.parametrize("sets, words", [
    (("designed_sampled", "designed_sampled"), "gain set designed_sampled given twice"),
])
def test_gain_sets_that_cannot_share_a_folder_are_refused(tmp_path, sets, words):
    done = run_cli(campaign_command(tmp_path / "out", "--workers", "1", *gains_options(*sets)))
    assert done.returncode == 2 and words in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_one_gain_set_keeps_the_folder_of_before(tmp_path):
    """One --gains (not the default): records in DIR/runs, a gains key, the page of before."""
    out = tmp_path / "c"
    done = run_cli(campaign_command(out, "--workers", "1", "--gains", "computed_torque_pd",
                                    samples=1))
    assert done.returncode == 0, done.stderr
    (record,) = [json.loads(p.read_text()) for p in (out / "runs").glob("run_*.json")]
    assert record["gains"] == "computed_torque_pd" and record["status"] == "completed"
    meta = json.loads((out / "campaign.json").read_text())
    assert isinstance(meta["gains"], str) and "gain_sets" not in meta
    assert "pass-rate" in read_page(out / "index.html").texts
    assert PITCH in meta["command"]
