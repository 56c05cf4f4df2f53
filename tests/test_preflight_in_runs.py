"""Every simulation runs the pre-flight check first and records its verdict."""

from conftest import read_summary


def test_simulated_pitch_test_records_a_passed_check(sim_pitch_report_run):
    preflight = read_summary(sim_pitch_report_run)["preflight"]
    assert preflight == {**preflight, "pass": True, "failed": [], "forced": False,
                         "wrench_infeasible_fraction": 0.0}
    assert preflight["tension_margin_min_N"] > 0
    page = (sim_pitch_report_run / "index.html").read_text()
    assert "<td>pre-flight check</td><td>PASS</td>" in page


def test_simulation_of_a_failing_trajectory_runs_and_records_the_failure(simulate_report_run):
    """A simulation moves nothing real: it runs whatever the check says, and says it."""
    summary = read_summary(simulate_report_run)
    preflight = summary["preflight"]
    assert preflight["pass"] is False and preflight["forced"] is False
    assert "wrench_feasible" in preflight["failed"]
    assert 0.2 < preflight["wrench_infeasible_fraction"] < 0.5
    assert preflight["tension_margin_min_N"] < 0
    assert summary["simulated_s"] > 0
    page = (simulate_report_run / "index.html").read_text()
    assert "<td>pre-flight check</td><td>FAIL: wrench_feasible" in page
