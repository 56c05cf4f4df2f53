"""The paper's own simulation, bundled: its rig variant, gain set and bounds load; under
its assumptions the 6-DOF trajectory of eq. (54) tracks inside Fig. 4's bounds with
wires that push; ``wdpr-hil paper-simulation`` writes its runs and its page; bad
arguments exit 2 naming the option."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from wdpr_hil import defaults
from wdpr_hil.cli import app
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.loading import ConfigError
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.report.paper_simulation_page import figure_bounds
from wdpr_hil.runs.summary import pose_error_in_report_units
from html_support import ReportPage

FIGURES = ["fig03_pose", "fig04_pose_error", "fig05_pose_speed", "fig06_pose_speed_error",
           "fig07_disturbance", "fig08_disturbance_error", "fig09_motor_torques",
           "fig10_wire_tensions", "fig11_wire_lengths"]


def _bundled(kind, name):
    return defaults.resolve_input(kind, name)


@pytest.fixture(scope="module")
def paper():
    """(rig, gains, trajectory, acceptance) of the paper's simulation."""
    return (load_rig(_bundled("rig", defaults.PAPER_RIG)),
            load_gains(_bundled("gains", defaults.PAPER_GAINS)),
            load_trajectory(_bundled("trajectory", defaults.PAPER_TRAJECTORY)),
            load_acceptance(_bundled("acceptance", defaults.PAPER_ACCEPTANCE)))


def test_the_variant_is_the_shipped_rig_under_the_papers_assumptions(paper, rig):
    variant = paper[0]
    # the paper's assumptions
    assert variant.wire_model == "bilateral_rigid" and rig.wire_model == "elastic"
    assert variant.coulomb_N_m == 0.0 and rig.coulomb_N_m > 0.0
    s = variant.sensor
    assert (s.position_noise_m, s.attitude_noise_rad, s.latency_periods) == (0.0, 0.0, 0)
    assert_array_equal(variant.aero_wrench_W, np.zeros(6))
    # and otherwise the same machine (the same numbers in both files: exact)
    for field in ("p_PA", "p_WB", "home_pose", "inertia_P_kg_m2", "gravity_W"):
        assert_array_equal(getattr(variant, field), getattr(rig, field), err_msg=field)
    for field in ("mass_kg", "M0", "C0", "mu", "period_s", "plant_substeps"):
        assert getattr(variant, field) == getattr(rig, field), field


def test_the_gain_set_has_the_papers_structure(paper):
    _, gains, _, _ = paper
    assert gains.torque_map == "pseudo_inverse" and gains.observer_enabled
    # Table 2 where it runs at 1 ms
    assert_array_equal(gains.Gamma, np.full(6, 15.0))
    assert_array_equal(gains.kappa, np.full(6, 5.0))
    assert_array_equal(gains.Pi, 0.01 * np.array([5, 7, 9, 8, 10, 15]))
    # the paper has no friction model and no drive damping
    assert gains.friction_compensation_N_m == 0.0 and gains.drive_damping_N_m_s_per_rad == 0.0
    assert gains.friction_adaptation_rate_per_s == 0.0
    # the sampled design where Table 2 cannot run: not Table 2's P = 7.3361 I (diverges at
    # 1 ms) but a P whose observer bandwidth the sampling allows
    assert not np.allclose(gains.P, 7.3361 * np.eye(6))
    assert np.all(gains.K_P < 1e3 * np.array([3, 11, 12, 0.15, 0.12, 0.25]))


def test_the_bounds_are_the_papers_in_the_figures_units(paper):
    acceptance = paper[3]
    bounds = figure_bounds(acceptance)
    # Fig. 4: +-0.005 m and +-0.05 deg, drawn in mm and deg; Fig. 6: +-0.5 m/s and +-5 deg/s,
    # drawn in mm/s and rad/s; Fig. 8: +-0.05.  rtol 1e-12: unit conversions, rounding only.
    assert_allclose(bounds["fig04_pose_error"][0], [5.0] * 3 + [0.05] * 3, rtol=1e-12)
    assert_allclose(bounds["fig06_pose_speed_error"][0],
                    [500.0] * 3 + [np.radians(5.0)] * 3, rtol=1e-12)
    assert_allclose(bounds["fig08_disturbance_error"][0], [0.05] * 6, rtol=1e-12)
    # the Section 6 file states none of Figs. 6 and 8
    assert sorted(figure_bounds(load_acceptance(_bundled("acceptance", "paper_section6")))) == [
        "fig04_pose_error"]


def test_a_bad_wire_model_names_the_field(tmp_path, rig_path):
    bad = tmp_path / "rig.yaml"
    text = rig_path.read_text()
    bad.write_text(text.replace("  model: elastic", "  model: rubber", 1))
    (tmp_path / "can").mkdir()
    (tmp_path / "can" / "imac_torque_mode.dbc").write_bytes(
        (rig_path.parent / "can" / "imac_torque_mode.dbc").read_bytes())
    with pytest.raises(ConfigError) as info:
        load_rig(bad)
    assert info.value.field == "wires.model" and "rubber" in str(info.value)


def test_under_the_papers_assumptions_eq54_tracks_inside_fig4_with_pushing_wires(paper):
    """1.5 s of the paper's simulation: from the settle time (1 s) on, every axis inside
    Fig. 4's bounds, and the rigid wires push (negative tensions) there too: the wrench
    of eq. (54) needs them (measured over 10 s: 5 um, 0.0036 deg, tensions down to
    -28.6 N at the start and to -3.3 N after it)."""
    from wdpr_hil.runs.simulation import run_simulation
    rig, gains, trajectory, acceptance = paper
    result = run_simulation(rig, gains, trajectory, 1.5, acceptance, rig.wire_model,
                            progress=None)
    assert result.stop_reason == "completed"
    s = result.signals
    judged = result.times >= acceptance.settle_s - 1e-9
    assert np.count_nonzero(judged) >= 500   # half a second judged at 1 kHz
    error = np.abs(pose_error_in_report_units(s["pose"], s["desired_state"][:, :6]))[judged]
    assert np.all(error[:, :3] <= acceptance.position_error_max_m), error[:, :3].max(axis=0)
    assert np.all(error[:, 3:] <= acceptance.attitude_error_max_deg), error[:, 3:].max(axis=0)
    assert s["tensions"][judged].min() < 0.0
    assert s["tensions"].min() < -10.0   # the start transient pushes hardest


def test_the_command_writes_its_runs_and_its_page(tmp_path, capsys):
    """1.2 s (the bounds are judged from 1 s on, so the table has values to judge)."""
    out = tmp_path / "ps"
    assert app.main(["paper-simulation", "--out", str(out), "--duration", "1.2"]) == 0
    err = capsys.readouterr().err
    assert "run 1 of 3: paper" in err and "simulated" in err   # progress on stderr
    summaries = {k: json.loads((out / k / "summary.json").read_text())
                 for k in ("paper", "rig", "paper_gains_on_rig")}
    for key, s in summaries.items():
        assert (out / key / "run.mcap").stat().st_size > 0, key
        # eq. (54) fails its pre-flight check, and every run was simulated all the same
        assert s["preflight"]["pass"] is False and "wrench_feasible" in s["preflight"]["failed"]
        assert s["simulated_s"] > 0.0
    assert summaries["paper"]["wire_model"] == "bilateral_rigid"
    assert summaries["rig"]["wire_model"] == "elastic"
    assert summaries["paper"]["torque_map"] == "pseudo_inverse"
    assert summaries["paper"]["tension_min_N"] < 0.0   # the paper's wires push
    page = ReportPage((out / "index.html").read_text())
    assert page.figures == FIGURES
    assert len(page.images) == 2 * len(FIGURES)    # the paper's run beside the shipped rig's
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        f"{f}__{k}.png" for f in FIGURES for k in ("paper", "rig"))
    rows = {row[0]: row[1:] for row in page.tables["paper-bounds"][1:]}
    assert rows["Fig. 4: x error max (mm)"][0] == "+-5 mm"
    assert rows["Fig. 4: roll error max (deg)"][0] == "+-0.05 deg"
    for label, cells in rows.items():
        if label.startswith("Fig. 4"):
            assert cells[1].endswith("PASS"), (label, cells)       # the paper's assumptions
            assert cells[3] == "n/a FAIL", (label, cells)          # diverged before 1 s
    assert "FAIL: wrench_feasible" in rows["pre-flight check of the trajectory"][1]


@pytest.mark.parametrize("args, message", [
    (["--duration", "-1"], "argument --duration: must be a number > 0, got -1"),
    (["--duration", "x"], "argument --duration: expected a number > 0, got 'x'"),
    ([], "the following arguments are required: --out"),
])
def test_bad_arguments_exit_2_naming_the_option(tmp_path, capsys, args, message):
    out = tmp_path / "n"
    argv = ["paper-simulation", *args] + (["--out", str(out)] if args else [])
    with pytest.raises(SystemExit) as info:
        app.main(argv)
    assert info.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
