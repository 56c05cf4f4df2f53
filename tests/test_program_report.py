"""A test program's run end to end: the hold criteria in the summary, /aero/applied and
/aero/estimated in the log, the hold-point table and figures on the report page, and the
same table and criteria again from the log alone."""

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.cli import app
from wdpr_hil.runs.record import load_run_record

ROOT = Path(__file__).resolve().parents[1]
# Every kind of segment once, wind on (100 Pa) for its second hold (about 4.6 s).
SHORT = ROOT / "tests" / "programs" / "short_program.yaml"
HOLD_IDS = ("holds_reached", "hold_attitude_error", "hold_position_error",
            "hold_settling_time")


@pytest.fixture(scope="module")
def program_run(tmp_path_factory):
    """The whole short program simulated, with its report."""
    out = tmp_path_factory.mktemp("short_program_run")
    assert app.main(["simulate", "--trajectory", str(SHORT), "--out", str(out),
                     "--quiet"]) == 0
    return out


def test_the_summary_judges_every_hold(program_run):
    summary = json.loads((program_run / "summary.json").read_text())
    rows = summary["holds"]
    assert [r["index"] for r in rows] == [0, 1]
    assert all(r["reached"] for r in rows)
    assert [r["q_Pa"] for r in rows] == [0.0, 100.0]
    criteria = {c["id"]: c for c in summary["criteria"]}
    assert set(HOLD_IDS) <= set(criteria)
    assert criteria["holds_reached"]["value"] == 2
    # the largest window attitude error is the rows' own largest
    assert criteria["hold_attitude_error"]["value"] == max(r["attitude_error_max_deg"]
                                                           for r in rows)


def test_the_wind_on_hold_has_applied_and_estimated_coefficients(program_run):
    summary = json.loads((program_run / "summary.json").read_text())
    wind_off, wind_on = summary["holds"]
    applied, estimated = wind_on["applied_coefficients"], wind_on["estimated_coefficients"]
    for name in ("C_L", "C_D", "C_pitch", "alpha_rad", "beta_rad"):
        assert np.isfinite(applied[name]) and np.isfinite(estimated[name]), name
        assert wind_on["coefficient_difference"][name] == pytest.approx(
            estimated[name] - applied[name], rel=1e-12, abs=1e-15)
    # the flow angle of the estimate is the measured pitch (6 deg, air along -x_W: alpha
    # = pitch), the applied one the plant's: both within the hold's attitude error and
    # the model's own speed (a hold: at rest) of each other
    assert_allclose(estimated["alpha_rad"], np.radians(6.0), atol=np.radians(0.05))
    assert_allclose(estimated["alpha_rad"], applied["alpha_rad"], atol=np.radians(0.05))
    # wind off: nothing applied, the coefficients undefined (q = 0)
    assert wind_off["applied_wrench"] == [0.0] * 6
    assert wind_off["estimated_coefficients"]["C_L"] is None   # NaN: null in summary.json


def test_the_log_has_both_loads_and_agrees_with_the_summary(program_run):
    record = load_run_record(program_run)
    for topic in ("/aero/applied", "/aero/estimated"):
        assert record.has(topic)
        assert len(record.times(topic)) == len(record.times("/pose/actual"))
    assert record.criteria_disagreements() == []
    again = record.hold_rows()
    for a, b in zip(again, record.summary["holds"]):
        assert a["settling_time_s"] == b["settling_time_s"] and a["samples"] == b["samples"]
        assert_allclose(a["estimated_wrench"], b["estimated_wrench"], rtol=1e-12, atol=1e-12)


def test_the_report_page_has_the_hold_table_and_figures(program_run):
    page = (program_run / "index.html").read_text()
    for ident in ('id="hold-points-section"', 'id="hold-poses"', 'id="hold-coefficients"',
                  'id="hold_coefficients"', 'id="hold_angle_and_pressure"',
                  'id="coefficient-accuracy"'):
        assert ident in page, ident
    table = page.split('id="hold-poses"')[1].split("</table>")[0]
    assert table.count("<tr>") == 1 + 2          # header and the two holds
    assert (program_run / "figures" / "hold_coefficients.png").stat().st_size > 0
