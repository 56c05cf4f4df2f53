"""``wdpr-hil compare``: runs side by side (conftest's shared short runs)."""

from conftest import read_summary
from html_support import read_page
from wdpr_hil.cli import app as cli
from wdpr_hil.defaults import DEFAULT_GAINS, resolve_input
from wdpr_hil.report.compare import comparison_figures
from wdpr_hil.runs.record import load_run_record


def test_compare_sim_against_hil(sim_pitch_report_run, hil_pitch_report_run, tmp_path):
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(sim_pitch_report_run), str(hil_pitch_report_run / "run.mcap"),
                     "--label", "sim", "--label", "hil", "--out", str(out)]) == 0
    page = read_page(out / "index.html")
    assert page.figures == ["cmp_pitch", "cmp_pitch_error", "cmp_motor1_velocity_error",
                            "cmp_motor1_torque"]
    rows = page.tables["criteria"]
    assert rows[0] == ["criterion", "limit", "sim", "hil"]
    assert len(rows) == 1 + 7 + 1  # the criteria (matched by id), then the overall verdicts
    for label, run in (("sim", sim_pitch_report_run), ("hil", hil_pitch_report_run)):
        column = rows[0].index(label)
        for row, c in zip(rows[1:], read_summary(run)["criteria"]):
            assert c["name"] in row[0]
            assert row[column] == (f"{c['value']:.6g}" if isinstance(c["value"], float)
                                   else "yes") + (" PASS" if c["pass"] else " FAIL")
        assert rows[-1][column] == ("PASS" if read_summary(run)["pass"] else "FAIL")
    # The tension criterion is the plant's in simulation and the commanded one on the rig.
    assert rows[7][0] == ("tension min (N) above floor (no slack wire) / commanded tension "
                          "min (N) above floor (rig: no tension sensors)")
    identity = {r[0]: r[1:] for r in page.tables["identity"][1:]}
    assert identity["target (differs)"][0] == "sim"
    assert identity["target (differs)"][1].startswith("hil (virtual, lockstep)")
    assert identity["gains"] == [str(resolve_input("gains", DEFAULT_GAINS))] * 2


def test_compare_overlays_each_run(sim_pitch_report_run, simulate_report_run):
    """A pitch test and a six-DOF simulation (other trajectory): every figure draws both
    runs, and each run's errors again from its own settle time on."""
    records = [load_run_record(r) for r in (sim_pitch_report_run, simulate_report_run)]
    figures = {f.slug: f for f in comparison_figures(records, ["pitch", "six_dof"])}
    assert figures["cmp_pitch_error"].sources == ["/pose_error.pitch_deg"]
    drawn = figures["cmp_pitch_error"].traces
    assert len(drawn) == 4  # two runs, whole and judged part
    settle = records[0].summary["settle_s"]
    assert all(t.t[0] >= settle - 1e-9 for t in drawn[1::2])
    assert len(figures["cmp_pitch"].traces) == 4  # desired and actual of each run


def test_compare_labels_are_shown_literally(sim_pitch_report_run, simulate_report_run,
                                            tmp_path):
    """Labels with HTML and mathtext characters, or a leading underscore, are shown as
    typed: escaped in the page, not parsed by matplotlib."""
    out = tmp_path / "cmp"
    labels = ["<b>designed</b> & $\\undefined$", "_scratch"]
    assert cli.main(["compare", str(sim_pitch_report_run), str(simulate_report_run),
                     "--label", labels[0], "--label", labels[1], "--out", str(out)]) == 0
    page = read_page(out / "index.html")
    assert page.tables["criteria"][0][2:] == labels
    assert "<b>designed</b>" not in (out / "index.html").read_text()


def test_compare_needs_two_runs_and_matching_labels(sim_pitch_report_run, tmp_path, capsys):
    assert cli.main(["compare", str(sim_pitch_report_run), "--out", str(tmp_path)]) == 2
    assert "at least two runs" in capsys.readouterr().err
    assert cli.main(["compare", str(sim_pitch_report_run), str(sim_pitch_report_run),
                     "--label", "one", "--out", str(tmp_path)]) == 2
    assert "1 --label for 2 runs" in capsys.readouterr().err
