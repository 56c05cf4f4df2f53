"""The campaign's table and summary page, from synthetic run records.

Ten runs asked, eight finished (5 and 9 missing): four pass, two fail on the
motor #1 velocity error, one diverged (its values None), one crashed (no
criteria, an error text).  The drawn plants of runs 2 and 6 fail their pre-flight
check; the crashed run 3 has none.  The worst-run rule ranks them 3 (crashed),
2 (diverged), 8 and 6 (failing, value / limit 1.8 and 1.3), then 1 (the passing
run closest to a limit: 0.8).
"""

import base64
import csv

import numpy as np
import pytest

from html_support import ReportPage, read_page
from wdpr_hil.report import html as H
from wdpr_hil.report.campaign_page import (build_campaign_page, outcome_counts, worst_runs,
                                      write_campaign_report, write_runs_table)

SAMPLES = 10
LIMITS = {"pitch_error": 0.05, "attitude_error": 0.05, "position_error": 5e-4,
          "motor1_velocity_error": 0.1, "torque": 0.6, "tension_min": 0.0}
PAPER = {"pitch_error": 0.05, "motor1_velocity_error": 0.1, "torque": 0.6}
NAMES = {"completed": "run completed without divergence", "pitch_error": "pitch error max (deg)",
         "attitude_error": "roll and yaw error max (deg)",
         "position_error": "position error max (m)",
         "motor1_velocity_error": "motor #1 velocity error max (rad/s)",
         "torque": "|torque| max (N m), rated",
         "tension_min": "tension min (N) above floor (no slack wire)"}
NOMINAL = {"pitch_error": 0.01, "attitude_error": 0.004, "position_error": 1e-4,
           "motor1_velocity_error": 0.05, "torque": 0.24, "tension_min": 2.0}
DIVERGED_REASON = "diverged: pose error 0.4 rad > 0.35 rad <limit> at t = 3.2 s"
CRASH_REASON = "crashed: ValueError: <bad> & worse"
CRASH_TEXT = "Traceback (most recent call last):\n  ...\nValueError: <bad> & worse"
WORST_ORDER = [3, 2, 8, 6, 1]
INFEASIBLE_PLANTS = (2, 6)
PLANT_PREFLIGHT_COLUMNS = ["plant_preflight_pass", "plant_preflight_failed",
                           "plant_wrench_infeasible_fraction", "plant_tension_margin_min_N"]


def criteria(values, completed=True):
    """The criteria list of a run: NOMINAL values overridden by ``values``."""
    out = [{"id": "completed", "name": NAMES["completed"], "limit": True, "value": completed,
            "pass": completed, "paper_limit": None}]
    for ident, limit in LIMITS.items():
        value = values.get(ident, NOMINAL[ident]) if completed else None
        passed = value is not None and (value > limit if ident == "tension_min"
                                        else value <= limit)
        out.append({"id": ident, "name": NAMES[ident], "limit": limit, "value": value,
                    "pass": passed, "paper_limit": PAPER.get(ident)})
    return out


def parameters(index, rng):
    """Drawn parameters of run ``index``; run 0 records no period jitter."""
    p = {"mass_kg": float(rng.uniform(0.9, 1.1)),
         "inertia_diag_kg_m2": [float(v) for v in rng.uniform(0.002, 0.02, 3)],
         "wire_axial_stiffness_N": float(rng.uniform(3e4, 5e4)),
         "aero_wrench_W": [float(rng.normal()), 0.0, float(rng.normal()), 0.0, 0.0, 0.0],
         "period_jitter_s": float(rng.uniform(0, 5e-5)), "sensor_seed": 100 + index}
    if index == 0:
        del p["period_jitter_s"]
    return p


def plant_preflight(index):
    """The drawn plant's pre-flight entry of run ``index``."""
    feasible = index not in INFEASIBLE_PLANTS
    return {"pass": feasible, "failed": [] if feasible else ["wrench_feasible", "torque_peak"],
            "wrench_infeasible_fraction": 0.0 if feasible else 0.125 * index,
            "tension_margin_min_N": 10.0 - index}


def run_record(index, status, values=None, rng=None, stop_reason="completed"):
    completed = status == "completed"
    crit = [] if status == "crashed" else criteria(values or {}, completed)
    return {"index": index, "status": status, "pass": bool(crit) and all(c["pass"] for c in crit),
            "stop_reason": stop_reason, "parameters": parameters(index, rng), "criteria": crit,
            "figures": {}, "simulated_s": 10.0 if completed else 3.2,
            "wall_time_s": 8.0 + index / 10, "worker": "tcp://127.0.0.1:40211",
            "reproduce": f"wdpr-hil simulate --campaign-run {index} --out 'run <{index}>'",
            "error": CRASH_TEXT if status == "crashed" else None,
            "plant_preflight": None if status == "crashed" else plant_preflight(index)}


def make_runs():
    rng = np.random.default_rng(7)
    runs = [run_record(0, "completed", {}, rng),
            run_record(1, "completed", {"motor1_velocity_error": 0.08}, rng),
            run_record(2, "diverged", None, rng, DIVERGED_REASON),
            run_record(3, "crashed", None, rng, CRASH_REASON),
            run_record(4, "completed", {"motor1_velocity_error": 0.06, "torque": 0.42}, rng),
            run_record(6, "completed", {"motor1_velocity_error": 0.13}, rng),
            run_record(7, "completed", {"pitch_error": 0.03}, rng),
            run_record(8, "completed", {"motor1_velocity_error": 0.18}, rng)]
    return runs[::-1]  # the campaign may hand them in any order


CAMPAIGN = {"name": "pitch_robustness", "campaign_file": "rigs/campaigns/pitch_robustness.yaml",
            "campaign_sha256": "ab" * 32, "seed": 20261215, "samples": SAMPLES,
            "rig": "rigs/wind_tunnel_8w.yaml", "rig_sha256": "cd" * 32,
            "gains": "rigs/gains/designed_sampled.yaml", "gains_sha256": "ef" * 32,
            "trajectory": "rigs/trajectories/pitch_sine.yaml",
            "acceptance": "rigs/acceptance/paper_section6.yaml", "duration_s": 10.0,
            "wire_model": "elastic", "preflight": {"pass": True, "infeasible_fraction": 0.0},
            "extra_key": "<kept>", "scheduler": "local cluster, 2 workers",
            "command": "wdpr-hil campaign --samples 10 --out <dir>",
            "started_utc": "2026-12-15T06:00:00+00:00",
            "distributions": {"mass_scale": "Uniform(min=0.9, max=1.1)",
                              "wire_stiffness_scale": "Gaussian(mean=1, stddev=0.1)"}}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """(runs, out dir, parsed page, page text) of the campaign above, written once."""
    runs = make_runs()
    out = tmp_path_factory.mktemp("campaign")
    index = write_campaign_report(CAMPAIGN, runs, out)
    assert index == out / "index.html"
    return runs, out, read_page(index), index.read_text(encoding="utf-8")


def flat_names(runs):
    names = []
    for run in sorted(runs, key=lambda r: r["index"]):
        for name, value in run["parameters"].items():
            flat = ([f"{name}[{i}]" for i in range(len(value))] if isinstance(value, list)
                    else [name])
            names += [n for n in flat if n not in names]
    return names


def finite(runs, ident):
    return np.array([c["value"] for r in runs for c in r["criteria"]
                     if c["id"] == ident and c["value"] is not None])


def test_runs_table_has_a_row_per_run_and_every_column(report):
    runs, out, _, _ = report
    with (out / "runs.csv").open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    idents = ["completed"] + list(LIMITS)
    assert reader.fieldnames == (["index", "gains", "status", "pass", "stop_reason"]
                                 + PLANT_PREFLIGHT_COLUMNS + flat_names(runs)
                                 + [c for i in idents for c in (i, f"{i}_pass")]
                                 + ["simulated_s", "wall_time_s", "worker", "reproduce"])
    by_index = {r["index"]: r for r in runs}
    assert [int(r["index"]) for r in rows] == sorted(by_index)
    for row in rows:
        run = by_index[int(row["index"])]
        assert row["status"] == run["status"] and row["pass"] == str(run["pass"])
        assert row["stop_reason"] == run["stop_reason"]
        assert row["reproduce"] == run["reproduce"]
        assert float(row["wall_time_s"]) == run["wall_time_s"]
        assert float(row["mass_kg"]) == run["parameters"]["mass_kg"]
        assert float(row["inertia_diag_kg_m2[2]"]) == run["parameters"]["inertia_diag_kg_m2"][2]
        assert int(row["sensor_seed"]) == run["parameters"]["sensor_seed"]
        check = run["plant_preflight"]
        if check is None:
            assert all(row[c] == "" for c in PLANT_PREFLIGHT_COLUMNS)
        else:
            assert row["plant_preflight_pass"] == str(check["pass"])
            assert row["plant_preflight_failed"].split() == check["failed"]
            assert float(row["plant_wrench_infeasible_fraction"]) == \
                check["wrench_infeasible_fraction"]
            assert float(row["plant_tension_margin_min_N"]) == check["tension_margin_min_N"]
        crit = {c["id"]: c for c in run["criteria"]}
        for ident in idents:
            c = crit.get(ident)
            if c is None or c["value"] is None:
                assert row[ident] == ""
            elif ident != "completed":
                assert float(row[ident]) == c["value"]
            assert row[f"{ident}_pass"] == ("" if c is None else str(c["pass"]))
    assert rows[0]["period_jitter_s"] == ""  # run 0 records none
    assert rows[3]["completed"] == "" and rows[3]["status"] == "crashed"


def test_runs_table_alone(tmp_path):
    path = write_runs_table(make_runs()[:2], tmp_path / "t.csv")
    assert path == tmp_path / "t.csv"
    with path.open(newline="") as f:
        assert [r["index"] for r in csv.DictReader(f)] == ["7", "8"]


def test_pass_rate_and_outcomes(report):
    runs, _, page, _ = report
    passed = sum(r["pass"] for r in runs)
    assert page.texts["pass-rate"] == (f"{passed} of {len(runs)} finished runs pass "
                                       f"({100 * passed / len(runs):.1f} %)")
    counts = {label: int(n) for label, n, _ in page.tables["outcomes"][1:]}
    completed = [r for r in runs if r["status"] == "completed"]
    assert counts == {"completed, pass": sum(r["pass"] for r in completed),
                      "completed, fail": sum(not r["pass"] for r in completed),
                      "diverged": sum(r["status"] == "diverged" for r in runs),
                      "stopped": 0, "crashed": sum(r["status"] == "crashed" for r in runs)}
    assert counts == {"completed, pass": 4, "completed, fail": 2, "diverged": 1, "stopped": 0,
                      "crashed": 1}


def test_drawn_plants_failing_their_preflight_check_are_counted(report):
    runs, _, page, _ = report
    checked = [r for r in runs if r["plant_preflight"] is not None]
    failed = [r for r in checked if not r["pass"]]
    assert len(checked) == 7 and sorted(r["index"] for r in failed) == [2, 6, 8]
    assert page.texts["plant-preflight"] == (
        "5 of 7 drawn plants pass the pre-flight check (their masses, friction and "
        "aerodynamic load against the wire tension bounds and the drives' limits); 2 of the "
        "3 failed runs among them had a plant that fails it; not checked: 1 (crashed or lost "
        "before the check, the check itself failed, or recorded by an older version).")
    # a record of an older version has no entry, and a check that raised has no verdict
    older = [{k: v for k, v in r.items() if k != "plant_preflight"} if r["index"] == 6
             else dict(r, plant_preflight={"pass": None, "error": "ValueError: x"})
             if r["index"] == 0 else r for r in runs]
    text = ReportPage(build_campaign_page(CAMPAIGN, older)).texts["plant-preflight"]
    assert text.startswith("4 of 5 drawn plants pass the pre-flight check")
    assert "; 1 of the 2 failed runs among them had a plant that fails it; not checked: 3 (" \
        in text


def test_missing_runs_are_reported(report):
    runs, _, page, _ = report
    missing = sorted(set(range(SAMPLES)) - {r["index"] for r in runs})
    assert missing == [5, 9]
    assert page.texts["missing-runs"] == (
        "2 of 10 runs not finished (interrupted: continue with --resume): 5, 9")
    complete = [run_record(i, "completed", {}, np.random.default_rng(i)) for i in range(3)]
    text = build_campaign_page(dict(CAMPAIGN, samples=3), complete)
    assert 'id="missing-runs"' not in text


def test_identity_and_distributions(report):
    _, _, page, _ = report
    identity = page.table_dict("identity")
    assert identity["campaign file"] == ("rigs/campaigns/pitch_robustness.yaml (SHA-256 "
                                         + "ab" * 32 + ")")
    assert identity["rig file"] == "rigs/wind_tunnel_8w.yaml (SHA-256 " + "cd" * 32 + ")"
    assert identity["samples"] == "10 asked, 8 finished"
    assert identity["seed"] == "20261215"
    assert identity["gains"] == "rigs/gains/designed_sampled.yaml (SHA-256 " + "ef" * 32 + ")"
    assert identity["trajectory"] == CAMPAIGN["trajectory"]
    assert identity["wire model"] == "elastic"
    assert identity["pre-flight check"] == "pass: yes; infeasible_fraction: 0"
    assert identity["extra_key"] == "<kept>"
    assert identity["Dask scheduler"] == "local cluster, 2 workers"
    assert identity["command"] == CAMPAIGN["command"]
    assert identity["started (UTC)"] == CAMPAIGN["started_utc"]
    assert not {"campaign_sha256", "gains_sha256", "distributions"} & set(identity)
    assert len(identity) == len(CAMPAIGN) - 4  # the three SHA-256 beside their files
    assert page.table_dict("distributions") == CAMPAIGN["distributions"]


def test_criteria_statistics_match_numpy(report):
    runs, _, page, _ = report
    rows = {row[1]: row for row in page.tables["criteria"][1:]}
    assert list(rows) == ["completed"] + list(LIMITS)
    judged = [r for r in runs if r["criteria"]]
    for ident in LIMITS:
        values = finite(runs, ident)
        row = rows[ident]
        expected = [values.min(), np.median(values), np.percentile(values, 90), values.max()]
        np.testing.assert_allclose([float(v) for v in row[6:10]], expected, rtol=1e-5)
        passed = sum(c["pass"] for r in judged for c in r["criteria"] if c["id"] == ident)
        assert row[4] == f"{passed} / {len(judged)}"
        assert row[10] == str(len(judged) - len(values))  # the diverged run: n/a
        assert row[2] == H.format_value(LIMITS[ident])
    assert rows["motor1_velocity_error"][4] == "4 / 7"  # 6, 8 and the diverged run fail
    assert rows["pitch_error"][3] == "0.05" and rows["attitude_error"][3] == "not stated"
    assert rows["completed"][6:10] == ["n/a"] * 4


def test_worst_runs_with_reproduce_commands_escaped(report):
    runs, _, page, text = report
    by_index = {r["index"]: r for r in runs}
    rows = page.tables["worst-runs"][1:]
    assert [int(row[1]) for row in rows] == WORST_ORDER
    # Independently: failing completed runs by their motor #1 speed error / limit.
    ratios = {i: by_index[i]["criteria"][4]["value"] / LIMITS["motor1_velocity_error"]
              for i in (8, 6, 1)}
    assert ratios[8] > ratios[6] > 1 > ratios[1]
    assert [row[5] for row in rows[2:]] == [f"{ratios[i]:.3g} (motor1_velocity_error)"
                                           for i in (8, 6, 1)]
    assert rows[1][5] == "not finite (pitch_error)" and rows[0][5] == "n/a"
    for row in rows:
        run = by_index[int(row[1])]
        assert row[2] == run["status"] and row[3] == run["stop_reason"]
        assert row[-1] == run["reproduce"]
        assert f"<code>{H.escape(run['reproduce'])}</code>" in text
    assert rows[2][4] == "motor #1 velocity error max (rad/s) = 0.18 (limit 0.1)"
    assert rows[4][4] == "none"
    for raw in ("<limit>", "<bad>", "<dir>", "<1>"):
        assert raw not in text
    params = {row[0]: row[2:] for row in page.tables["worst-parameters"][1:]}
    assert params["mass_kg"] == [H.format_value(by_index[i]["parameters"]["mass_kg"])
                                 for i in WORST_ORDER]


def test_crashed_runs_error_text_collapsed(report):
    runs, _, _, text = report
    (crashed,) = [r for r in runs if r["status"] == "crashed"]
    assert H.details(f"run 3 on tcp://127.0.0.1:40211: {CRASH_REASON}",
                     CRASH_TEXT + "\n\nReproduce: " + crashed["reproduce"]) in text


def test_figures_are_embedded_pngs(report):
    _, out, page, _ = report
    assert page.figures == ["hist_pitch_error", "hist_motor1_velocity_error", "hist_torque",
                            "hist_tension_min", "scatter_motor1_velocity_error"]
    assert len(page.images) == len(page.figures)
    for slug, src in zip(page.figures, page.images):
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        png = base64.b64decode(src[len(prefix):])
        assert png.startswith(b"\x89PNG") and png == (out / "figures" / f"{slug}.png").read_bytes()


def test_scatter_leaves_out_constant_parameters(report):
    _, _, _, text = report
    assert ("Not drawn (the same in every run): aero_wrench_W[1], aero_wrench_W[3], "
            "aero_wrench_W[4], aero_wrench_W[5].") in text
    assert "1 run(s) with no finite value (n/a) left out." in text


def test_a_campaign_without_finished_runs():
    text = build_campaign_page(CAMPAIGN, [])
    page = ReportPage(text)
    assert page.texts["pass-rate"] == "0 of 0 finished runs pass (n/a)"
    assert page.texts["missing-runs"].startswith("10 of 10 runs not finished")
    assert page.figures == []


def test_worst_rule_status_then_verdict_then_ratio():
    """A stopped run ranks between diverged and completed; a completed run failing only
    the tension floor (every ratio below 1) ranks above a passing run nearer its limits."""
    rng = np.random.default_rng(1)
    runs = [run_record(0, "completed", {"motor1_velocity_error": 0.09}, rng),
            run_record(1, "completed", {"tension_min": -1.0}, rng),
            run_record(2, "stopped", None, rng, "stopped: wall time"),
            run_record(3, "diverged", None, rng, "diverged"),
            run_record(4, "completed", {"pitch_error": float("inf")}, rng),
            run_record(5, "completed", {"pitch_error": 0.06}, rng)]
    assert [r["index"] for r in worst_runs(runs, count=len(runs))] == [3, 2, 4, 5, 1, 0]
    assert outcome_counts(runs) == {"completed, pass": 1, "completed, fail": 3, "diverged": 1,
                                    "stopped": 1, "crashed": 0}
