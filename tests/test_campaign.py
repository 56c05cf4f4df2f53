"""Robustness campaigns end to end: Dask clusters, records, crashes, Ctrl-C, --resume,
an existing scheduler, and reproducing a run from its record."""

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

from conftest import ROOT, read_summary
from test_campaign_config import CAMPAIGN_PATH, campaign_variant
from wdpr_hil.runs.campaign import plant_preflight
from wdpr_hil.config.campaign import PlantVariation, draw_parameters, load_campaign
from wdpr_hil.model.period_jitter import PeriodJitter
from wdpr_hil.config.trajectory import load_trajectory

PITCH = "rigs/trajectories/pitch_sine.yaml"
RUN_S = 0.3          # simulated seconds per run: the machinery, not the controller, is tested
SAMPLES = 4


def campaign_command(out, *extra, samples=SAMPLES, duration=RUN_S):
    return [sys.executable, "-m", "wdpr_hil.cli.app", "campaign", "--trajectory", PITCH,
            "--samples", str(samples), "--duration", str(duration), "--out", str(out), *extra]


def run_cli(args, timeout=600):
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def records(out):
    return {int(p.stem.split("_")[1]): json.loads(p.read_text())
            for p in sorted((out / "runs").glob("run_*.json"))}


@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory):
    """A 4-run campaign on a local cluster of 2 workers started by the command."""
    out = tmp_path_factory.mktemp("campaign_local")
    done = run_cli(campaign_command(out, "--workers", "2"))
    assert done.returncode == 0, done.stderr
    return out, done


def test_every_run_is_recorded_with_its_drawn_parameters(local_campaign, rig):
    out, done = local_campaign
    runs = records(out)
    assert sorted(runs) == list(range(SAMPLES))
    meta = json.loads((out / "campaign.json").read_text())
    campaign = load_campaign(CAMPAIGN_PATH)
    assert meta["seed"] == campaign.seed and meta["samples"] == SAMPLES
    assert meta["scheduler"] == "local Dask cluster, 2 worker processes"
    assert meta["preflight"]["pass"] is True
    timing = meta["timing"]           # the throughput of the command's runs
    assert timing["runs"] == SAMPLES
    assert timing["simulated_s"] == pytest.approx(SAMPLES * RUN_S)
    assert 0 < timing["cluster_start_s"] and 0 < timing["runs_wall_s"]
    assert timing["simulated_s_per_wall_s"] == pytest.approx(
        timing["simulated_s"] / timing["runs_wall_s"])
    assert timing["simulated_s_per_wall_s_with_start"] < timing["simulated_s_per_wall_s"]
    assert timing["run_wall_time_s_sum"] == pytest.approx(sum(r["wall_time_s"]
                                                              for r in runs.values()))
    for k, r in runs.items():
        assert r["parameters"] == pytest.approx(draw_parameters(campaign, rig, k), rel=1e-15)
        assert r["status"] == "completed" and r["stop_reason"] == "completed"
        assert {c["id"] for c in r["criteria"]} >= {"pitch_error", "motor1_velocity_error"}
        assert r["simulated_s"] == pytest.approx(RUN_S)
        # the drawn plant (a few per cent off the nominal) can follow the trajectory
        assert r["plant_preflight"]["pass"] is True and r["plant_preflight"]["failed"] == []
        assert r["plant_preflight"]["tension_margin_min_N"] > 0
    # the work was spread over the two worker processes the command started
    assert len({r["worker"] for r in runs.values()}) == 2
    assert done.stderr.count("left)") == SAMPLES     # one progress line per finished run
    passed = sum(r["pass"] for r in runs.values())
    assert (f"{passed} of {SAMPLES} finished runs pass ({SAMPLES} asked); {SAMPLES} of "
            f"{SAMPLES} drawn plants pass the pre-flight check") in done.stdout


def test_table_and_summary_page_cover_every_run(local_campaign):
    out, _ = local_campaign
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["index"]) for r in rows] == list(range(SAMPLES))
    runs = records(out)
    for row in rows:
        r = runs[int(row["index"])]
        assert row["status"] == r["status"]
        assert float(row["mass_kg"]) == pytest.approx(r["parameters"]["mass_kg"], rel=1e-12)
    assert (out / "index.html").is_file()    # its content: tests/test_campaign_report.py


def test_a_record_reproduces_with_its_command(local_campaign, tmp_path):
    """The command in a run's record runs that very plant again: same criteria."""
    out, _ = local_campaign
    record = records(out)[2]
    words = record["reproduce"].split()
    assert words[:2] == ["wdpr-hil", "simulate"] and words[-2:] == ["--out", "NEW_DIR"]
    again = tmp_path / "again"
    done = run_cli([sys.executable, "-m", "wdpr_hil.cli.app", *words[1:-1], str(again),
                    "--no-report", "--quiet"])
    assert done.returncode == 0, done.stderr
    summary = read_summary(again)
    assert summary["campaign_run"]["index"] == 2
    assert summary["campaign_run"]["parameters"] == record["parameters"]
    assert summary["campaign_run"]["plant_preflight"] == record["plant_preflight"]
    assert summary["campaign_run"]["campaign_sha256"] == load_campaign(CAMPAIGN_PATH).sha256
    assert summary["aero_wrench_W"] == record["parameters"]["aero_wrench_W"]
    assert len(summary["criteria"]) == len(record["criteria"])
    for mine, theirs in zip(summary["criteria"], record["criteria"]):
        assert mine["id"] == theirs["id"]
        if isinstance(mine["value"], float):
            assert_allclose(mine["value"], theirs["value"], rtol=1e-12)
        else:
            assert mine["value"] == theirs["value"]


def test_a_folder_holding_a_campaign_is_not_overwritten(local_campaign):
    out, _ = local_campaign
    before = {p.name: p.read_bytes() for p in (out / "runs").iterdir()}
    done = run_cli(campaign_command(out, "--workers", "1"))
    assert done.returncode == 2 and "--resume" in done.stderr
    done = run_cli(campaign_command(out, "--workers", "1", "--resume", "--seed", "5"))
    assert done.returncode == 2 and "seed" in done.stderr
    assert before == {p.name: p.read_bytes() for p in (out / "runs").iterdir()}


def test_crashing_and_diverging_runs_are_recorded_and_the_campaign_goes_on(tmp_path):
    """A mass scale drawn around 0 (negative masses crash their runs: no physical plant)
    and a lift of 0 or 200 N (more than the wires can take: those runs diverge, and the
    pre-flight check of their drawn plant says so): every run gets a record with its
    parameters, and the campaign finishes."""
    path = campaign_variant(tmp_path, {
        "mass_scale: !Uniform {min: 0.97, max: 1.03}":
            "mass_scale: !Gaussian {mean: 1.0, stddev: 0.6}",
        "  - !Gaussian {mean: 0.0, stddev: 0.3}\n":
            "  - !UniformDiscrete {values: [0.0, -200.0]}\n"})
    out = tmp_path / "campaign"
    done = run_cli(campaign_command(out, "--workers", "2", "--campaign", str(path),
                                    samples=8, duration=0.5))
    assert done.returncode == 0, done.stderr
    runs = records(out)
    assert sorted(runs) == list(range(8))
    crashed = [r for r in runs.values() if r["parameters"]["mass_kg"] <= 0]
    lifted = [r for r in runs.values()
              if r["parameters"]["mass_kg"] > 0 and r["parameters"]["aero_wrench_W"][2] < 0]
    assert crashed and lifted, "the seed should draw negative masses and lifted runs"
    for r in crashed:
        assert r["status"] == "crashed" and r["pass"] is False
        assert "InvalidDraw" in r["stop_reason"] and "mass_kg" in r["error"]
        assert r["criteria"] == [] and r["plant_preflight"] is None
    for r in lifted:
        assert r["status"] == "diverged" and r["pass"] is False
        assert r["stop_reason"].startswith("diverged: ") and r["simulated_s"] < 0.5
        assert r["criteria"]         # judged up to the divergence
        check = r["plant_preflight"]
        assert check["pass"] is False and "wrench_feasible" in check["failed"]
        assert check["wrench_infeasible_fraction"] == 1.0 and check["tension_margin_min_N"] < 0


def test_a_plant_check_that_cannot_be_computed_is_recorded_not_raised(rig):
    """The drawn plant's pre-flight check must never cost its run: an error in the check
    is an entry with no verdict and the error text."""
    trajectory = load_trajectory(ROOT / PITCH)
    fine = PlantVariation(plant_rig=rig, external_wrench=np.zeros(6),
                          period_jitter=PeriodJitter())
    entry = plant_preflight(fine, trajectory, 10.0, 0.5)
    assert entry["pass"] is True and entry["tension_margin_min_N"] > 0
    broken = dataclasses.replace(fine, external_wrench=np.array([np.nan, 0, 0, 0, 0, 0]))
    entry = plant_preflight(broken, trajectory, 10.0, 0.5)
    assert entry["pass"] is None and entry["failed"] == []
    assert entry["error"].startswith("ValueError: aero wrench must be 6 finite numbers")




def test_a_local_cluster_runs_the_drivers_own_wdpr_hil(monkeypatch):
    """The workers of the local cluster import the driver's wdpr_hil (a spawned worker
    does not inherit the driver's sys.path: from a checkout beside an editable install
    elsewhere it ran the installed code)."""
    import wdpr_hil
    from wdpr_hil.runs.campaign import _cluster_client
    monkeypatch.setenv("PYTHONPATH", "/nonexistent-elsewhere")
    client, _, cluster = _cluster_client(None, 1, 60)
    try:
        def where():
            import os
            import wdpr_hil as theirs
            return theirs.__file__, os.environ["PYTHONPATH"]
        (path, pythonpath), = client.run(where).values()
    finally:
        client.close()
        cluster.close()
    assert path == wdpr_hil.__file__
    assert pythonpath.split(os.pathsep) == [str(ROOT), "/nonexistent-elsewhere"]

def test_the_drawn_plant_check_carries_the_drawn_aero_scales(rig):
    """With the wind on, a drawn plant is checked under its own load: the aero model's
    loads along the program at the drawn q, times the drawn coefficient scale (as the run
    applies them), not the rig's nominal ones."""
    from wdpr_hil.config.desired_motion import load_desired_motion
    from wdpr_hil.design.preflight import check_trajectory
    program = load_desired_motion(ROOT / "rigs" / "programs" / "alpha_sweep_pitch_pause.yaml",
                                  rig)
    nominal = PlantVariation(plant_rig=rig, external_wrench=np.zeros(6),
                             period_jitter=PeriodJitter())
    windier = dataclasses.replace(nominal, aero_coefficient_scale=3.0,
                                  dynamic_pressure_scale=2.0)
    base = plant_preflight(nominal, program, 10.0, 8.0)
    entry = plant_preflight(windier, program, 10.0, 8.0)
    assert entry["tension_margin_min_N"] < base["tension_margin_min_N"]
    assert entry == check_trajectory(rig, program, 10.0, duration_s=8.0,
                                     aero_wrench_W=np.zeros(6), aero_coefficient_scale=3.0,
                                     dynamic_pressure_scale=2.0).summary_entry()

def test_ctrl_c_keeps_finished_runs_and_resume_completes_the_campaign(tmp_path):
    """Ctrl-C in a terminal reaches the whole process group (driver, nannies, workers):
    the driver closes the cluster, keeps every finished record and exits 130; --resume
    with more samples runs only the missing ones."""
    out = tmp_path / "campaign"
    samples = 6
    proc = subprocess.Popen(campaign_command(out, "--workers", "1", samples=samples,
                                             duration=1.0),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list((out / "runs").glob("run_*.json"))) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no run finished in time"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert "--resume" in stderr
    kept = records(out)
    assert 2 <= len(kept) < samples, "each 1-s run takes ~1.5 s: Ctrl-C came mid-campaign"
    assert all(r["status"] == "completed" for r in kept.values())
    kept_bytes = {k: (out / "runs" / f"run_{k:05d}.json").read_bytes() for k in kept}
    with open(out / "runs.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == len(kept)
    more = samples + 1
    done = run_cli(campaign_command(out, "--workers", "1", "--resume", samples=more,
                                    duration=1.0))
    assert done.returncode == 0, done.stderr
    assert f"{more - len(kept)} of {more} runs to do" in done.stderr
    assert sorted(records(out)) == list(range(more))
    for k, data in kept_bytes.items():       # finished runs were not run again
        assert (out / "runs" / f"run_{k:05d}.json").read_bytes() == data
    meta = json.loads((out / "campaign.json").read_text())
    assert meta["samples"] == more and len(meta["resumed"]) == 1
    assert "--resume" not in meta["command"] and "--resume" in meta["resumed"][0]["command"]


def test_an_existing_dask_cluster_runs_the_campaign(tmp_path):
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        worker = next(iter(client.scheduler_info()["workers"]))
        out = tmp_path / "campaign"
        done = run_cli(campaign_command(out, "--scheduler", cluster.scheduler_address,
                                        samples=2))
        assert done.returncode == 0, done.stderr
        meta = json.loads((out / "campaign.json").read_text())
        assert meta["scheduler"] == f"Dask cluster at {cluster.scheduler_address} (1 workers)"
        assert {r["worker"] for r in records(out).values()} == {worker}
        # the command leaves the cluster it did not start running
        assert len(client.scheduler_info()["workers"]) == 1


@pytest.mark.parametrize("change, words", [
    (("--samples", "0"), "argument --samples: must be an integer >= 1"),
    (("--workers", "0"), "argument --workers: must be an integer >= 1"),
    (("--campaign", "rigs/campaigns/missing.yaml"), "missing.yaml"),
])
def test_bad_campaign_arguments_exit_2_before_anything_runs(tmp_path, change, words):
    args = campaign_command(tmp_path / "out", "--workers", "1", "--campaign", str(CAMPAIGN_PATH))
    flag, value = change
    args[args.index(flag) + 1] = value
    done = run_cli(args)
    assert done.returncode == 2 and words in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()
