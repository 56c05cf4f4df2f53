"""Run reports: the log read back with the mcap reader, the report rebuilt from it, compare.

The runs are the session's shared short runs of conftest (a 2-s simulated
pitch test, a 1-s ``simulate`` of the six-DOF trajectory, a 2-s lock-step HIL
pitch test over python-can's virtual bus), each made through the CLI, which
writes ``index.html`` next to ``summary.json`` and ``run.mcap``.
"""

import json
import shutil

import numpy as np
import pytest
from mcap.reader import make_reader
from numpy.testing import assert_allclose

from conftest import REPORT_RUN_S, ROOT, read_summary
from html_support import read_page
from wdpr_hil.cli import app as cli
from wdpr_hil.defaults import (DEFAULT_ACCEPTANCE, DEFAULT_GAINS, DEFAULT_RIG, PITCH_TRAJECTORY,
                               resolve_input)
from wdpr_hil.log.mcap_log import read_run_log, write_run_mcap
from wdpr_hil.report.drawing import DIVERGED_MAGNITUDE, envelope, show_divergence
from wdpr_hil.report.run_figures import RAD_TO_DEG, pitch_test_figures
from wdpr_hil.runs.record import load_run_record

PITCH_FIGURES = ["fig13_pose_tracking", "fig14_pose_error", "fig15_motor1_velocity",
                 "fig16_motor1_velocity_error", "fig17_motor1_torque"]
SIMULATION_FIGURES = ["fig03_pose", "fig04_pose_error", "fig05_pose_speed",
                      "fig06_pose_speed_error", "fig07_disturbance", "fig08_disturbance_error",
                      "fig09_motor_torques", "fig10_wire_tensions", "fig11_wire_lengths"]
BUS_FIGURES = ["bus_period_jitter", "bus_link_over_time"]
INPUT_ROLES = {"rig", "gains", "trajectory", "acceptance"}


# ---------------------------------------------------------------------------------
# The log, read back with the mcap library's own reader
# ---------------------------------------------------------------------------------
def test_log_channels_schemas_and_counts(sim_pitch_report_run):
    """Every signal channel: JSON messages with a JSON schema whose properties are the
    message's fields, duration / period + 1 messages at log times k * period in ns."""
    summary = read_summary(sim_pitch_report_run)
    period = summary["control_period_s"]
    expected = round(REPORT_RUN_S / period) + 1
    with open(sim_pitch_report_run / "run.mcap", "rb") as f:
        reader = make_reader(f)
        info = reader.get_summary()
        signal_channels = {c.topic: c for c in info.channels.values()
                           if c.topic != "/run/metadata"}
        assert len(signal_channels) >= 25
        for channel in signal_channels.values():
            schema = info.schemas[channel.schema_id]
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            assert info.statistics.channel_message_counts[channel.id] == expected, channel.topic
            body = json.loads(schema.data)
            assert body["description"], channel.topic
            assert body["properties"]["timestamp"]["title"] == "time"
        seen = {}
        for schema, channel, message in reader.iter_messages(topics=["/pose_error",
                                                                     "/motor/velocity"]):
            k = seen.get(channel.topic, 0)
            assert message.log_time == round(k * period * 1e9)
            data = json.loads(message.data)
            stamp = data["timestamp"]
            assert stamp["sec"] * 10**9 + stamp["nsec"] == message.log_time
            assert set(data) == set(json.loads(schema.data)["properties"])
            seen[channel.topic] = k + 1
        assert seen == {"/pose_error": expected, "/motor/velocity": expected}


def test_log_carries_the_input_files(sim_pitch_report_run):
    """The rig, gains, trajectory and acceptance files ride along as attachments, byte for
    byte, named by their path from the working folder; the rig's matches the logged hash."""
    with open(sim_pitch_report_run / "run.mcap", "rb") as f:
        attached = {a.name: a.data for a in make_reader(f).iter_attachments()}
    record = load_run_record(sim_pitch_report_run)
    roles = {role: name for role, name, _, _ in record.input_files()}
    assert set(roles) == INPUT_ROLES
    for role, name in roles.items():
        assert attached[name] == (ROOT / name).read_bytes(), role
    assert record.rig_file_matches_hash() is True


def test_criteria_from_the_log_equal_the_run(sim_pitch_report_run, hil_pitch_report_run):
    """The criteria measured from the logged signals are the run's own, value for value."""
    for run in (sim_pitch_report_run, hil_pitch_report_run):
        summary = read_summary(run)
        record = load_run_record(run / "run.mcap")
        from_log = record.criteria()
        assert [c["name"] for c in from_log] == [c["name"] for c in summary["criteria"]]
        for mine, theirs in zip(from_log, summary["criteria"]):
            assert mine["pass"] == theirs["pass"], mine["name"]
            if isinstance(theirs["value"], float):
                assert_allclose(mine["value"], theirs["value"], rtol=1e-12, atol=0.0,
                                err_msg=mine["name"])
        assert record.criteria_disagreements() == []


# ---------------------------------------------------------------------------------
# The report page
# ---------------------------------------------------------------------------------
def test_pitch_report_has_figures_13_to_17_identity_and_criteria(sim_pitch_report_run):
    summary = read_summary(sim_pitch_report_run)
    page = read_page(sim_pitch_report_run / "index.html")
    assert page.figures[:5] == PITCH_FIGURES
    assert page.figures[5:] == SIMULATION_FIGURES
    assert len(page.images) == len(page.figures)
    assert all(src.startswith("data:image/png;base64,") for src in page.images)
    for slug in page.figures:
        assert (sim_pitch_report_run / "figures" / f"{slug}.png").is_file()

    identity = page.table_dict("identity")
    rig, gains, trajectory, acceptance = (  # the bundled defaults, as the run resolved them
        resolve_input(kind, name) for kind, name in (
            ("rig", DEFAULT_RIG), ("gains", DEFAULT_GAINS), ("trajectory", PITCH_TRAJECTORY),
            ("acceptance", DEFAULT_ACCEPTANCE)))
    assert identity["rig file"] == str(rig)
    assert identity["rig file SHA-256"] == (summary["rig_sha256"]
                                            + " (attached rig file: matches)")
    assert identity["gains"].startswith(str(gains))
    assert identity["trajectory"] == str(trajectory)
    assert identity["target"] == "simulation (plant model)"
    assert "drake 1.51.1" in identity["software"] and "matplotlib" in identity["software"]
    assert identity["run kind"] == "pitch-test"
    assert page.texts["command"] == ("wdpr-hil pitch-test --target sim --duration "
                                     f"{REPORT_RUN_S} --out {sim_pitch_report_run} --quiet")
    assert page.texts["reproduce"] == (
        f"wdpr-hil pitch-test --target sim --rig {rig} --gains {gains} --trajectory "
        f"{trajectory} --acceptance {acceptance} --duration {REPORT_RUN_S!r} "
        "--wire-model elastic --out NEW_DIR")

    rows = page.tables["criteria"]
    assert rows[0] == ["criterion", "paper (Section 6)", "limit used", "measured", "verdict"]
    assert [r[0] for r in rows[1:]] == [c["name"] for c in summary["criteria"]]
    assert [r[4] for r in rows[1:]] == ["PASS" if c["pass"] else "FAIL"
                                        for c in summary["criteria"]]
    assert [r[3] for r in rows[1:]] == [f"{c['value']:.6g}" if isinstance(c["value"], float)
                                        else "yes" for c in summary["criteria"]]
    paper = {r[0]: r[1] for r in rows[1:] if r[1] != "not stated"}
    assert paper == {"pitch error max (deg)": "0.05",
                     "motor #1 velocity error max (rad/s)": "0.1",
                     "|torque| max (N m), rated": "1.27"}
    assert page.texts["overall-verdict"] == ("PASS" if summary["pass"] else "FAIL")
    assert "criteria-disagree" not in page.ids


def test_simulate_report_has_figures_3_to_11(simulate_report_run):
    page = read_page(simulate_report_run / "index.html")
    assert page.figures == SIMULATION_FIGURES
    assert page.table_dict("identity")["run kind"] == "simulate"
    assert (page.table_dict("identity")["trajectory"]
            == str(resolve_input("trajectory", "six_dof_sine")))
    assert len(page.tables["criteria"]) == 1 + 7
    assert "bus-statistics" not in page.tables


def test_hil_report_has_bus_statistics_and_jitter_histogram(hil_pitch_report_run):
    summary = read_summary(hil_pitch_report_run)
    bus = summary["bus"]
    page = read_page(hil_pitch_report_run / "index.html")
    # No wire-length figure: the rig measures no lengths; tensions are the commanded ones.
    assert page.figures == PITCH_FIGURES + SIMULATION_FIGURES[:-1] + BUS_FIGURES
    identity = page.table_dict("identity")
    assert identity["target"].startswith(f"HIL over CAN: virtual:{bus['channel']}, lockstep")
    stats = page.table_dict("bus-statistics")
    assert stats["frames sent"] == str(bus["frames_sent"])
    assert stats["frames received"] == str(bus["frames_received"])
    assert stats["periods without fresh feedback"] == "0"
    assert float(stats["period jitter, p99"].split()[0]) == pytest.approx(
        1e3 * bus["period_jitter_p99_s"], rel=1e-5)
    assert stats["mode"] == "lockstep"
    roles = {role for role, *_ in load_run_record(hil_pitch_report_run).input_files()}
    assert roles == INPUT_ROLES | {"can_database", "bus_file"}


def test_report_from_the_log_alone_is_the_same_page(sim_pitch_report_run, hil_pitch_report_run,
                                                    tmp_path, monkeypatch):
    """``wdpr-hil report`` on a copy of run.mcap, in a folder without the repository's
    rigs/, writes the very page (and figures) the run wrote."""
    elsewhere = tmp_path / "another_machine"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    for run in (sim_pitch_report_run, hil_pitch_report_run):
        log = elsewhere / f"{run.name}.mcap"
        shutil.copy(run / "run.mcap", log)
        out = elsewhere / f"{run.name}_report"
        assert cli.main(["report", str(log), "--out", str(out)]) == 0
        assert (out / "index.html").read_bytes() == (run / "index.html").read_bytes()
        for png in (run / "figures").glob("*.png"):
            assert (out / "figures" / png.name).read_bytes() == png.read_bytes(), png.name


def test_report_flags_a_log_whose_signals_disagree_with_its_summary(sim_pitch_report_run,
                                                                    tmp_path):
    """A log whose summary claims another pitch error than its signals show is reported
    with the figure from the signals and a warning naming the criterion."""
    log = read_run_log(sim_pitch_report_run / "run.mcap")
    summary = json.loads(log.metadata["summary"])
    for c in summary["criteria"]:
        if c["name"] == "pitch error max (deg)":
            c["value"] *= 2.0
    metadata = dict(log.metadata, summary=json.dumps(summary))
    tampered = tmp_path / "tampered.mcap"
    write_run_mcap(tampered, list(log.groups.values()), metadata, attachments=log.attachments)
    assert cli.main(["report", str(tampered), "--out", str(tmp_path / "r")]) == 0
    page = read_page(tmp_path / "r" / "index.html")
    assert page.texts["criteria-disagree"].endswith("pitch error max (deg)")
    measured = {r[0]: r[3] for r in page.tables["criteria"][1:]}
    original = next(c for c in read_summary(sim_pitch_report_run)["criteria"]
                    if c["name"] == "pitch error max (deg)")
    assert measured["pitch error max (deg)"] == f"{original['value']:.6g}"


def test_report_errors_name_the_file(tmp_path, capsys):
    missing = tmp_path / "nothing.mcap"
    with pytest.raises(SystemExit) as refused:  # argparse refuses it, with its exit code 2
        cli.main(["report", str(missing), "--out", str(tmp_path / "r")])
    assert refused.value.code == 2
    assert f"argument log: {missing}: no such file or folder" in capsys.readouterr().err
    foreign = tmp_path / "foreign.mcap"
    write_run_mcap(foreign, [], {"role": "rig emulator"})
    assert cli.main(["report", str(foreign), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert str(foreign) in err and "not a wdpr-hil run log" in err
    assert not (tmp_path / "r" / "index.html").exists()


def test_no_report_writes_the_run_only(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["pitch-test", "--duration", "0.05", "--out", str(out), "--quiet",
                     "--no-report"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["run.mcap", "summary.json"]


def test_a_failing_report_keeps_the_run(tmp_path, monkeypatch, capsys):
    """When drawing the report fails, the run's summary and log are complete, the exit
    code is 5 and the message says how to make the report again."""
    import wdpr_hil.report.run_page

    def broken(*_):
        raise RuntimeError("no figures today")
    monkeypatch.setattr(wdpr_hil.report.run_page, "write_report", broken)
    out = tmp_path / "run"
    assert cli.main(["pitch-test", "--duration", "0.05", "--out", str(out), "--quiet"]) == 5
    err = capsys.readouterr().err
    assert "no figures today" in err and f"wdpr-hil report {out / 'run.mcap'}" in err
    assert read_summary(out)["simulated_s"] == pytest.approx(0.05)
    assert load_run_record(out).summary == read_summary(out)
    assert not (out / "index.html").exists()


# ---------------------------------------------------------------------------------
# drawing
# ---------------------------------------------------------------------------------
def test_envelope_keeps_every_extreme(rng):
    """Long traces are thinned to min/max per bin: at most max_points samples, and the
    extremes of every bin (so every peak of the trace) survive."""
    t = np.linspace(0.0, 10.0, 10001)
    y = np.sin(7.0 * t) + 0.1 * rng.standard_normal(t.size)
    y[4321] = 5.0
    t_e, y_e = envelope(t, y, max_points=1000)
    assert len(t_e) <= 1000
    assert np.all(np.diff(t_e) >= 0)
    assert y_e.max() == 5.0 and y_e.min() == y.min()
    short_t, short_y = envelope(t[:50], y[:50], max_points=1000)
    assert_allclose(short_y, y[:50], rtol=0, atol=0)


def test_diverging_run_is_reported_as_such(tmp_path):
    """The paper's Table 2 gains diverge after 0.3 s: the report says FAIL, names the stop
    reason, and draws the blown-up signals saturated on a log scale."""
    out = tmp_path / "table2"
    assert cli.main(["pitch-test", "--gains", "rigs/gains/paper_table2.yaml", "--duration", "0.5",
                     "--out", str(out), "--quiet"]) == 0
    page = read_page(out / "index.html")
    assert page.texts["overall-verdict"] == "FAIL"
    assert page.table_dict("identity")["stop reason"].startswith("diverged")
    assert page.tables["criteria"][1][4] == "FAIL"  # run completed without divergence
    assert page.figures[:5] == PITCH_FIGURES
    # The observer blows up before the pose leaves the bounds: its panels are saturated.
    record = load_run_record(out)
    assert np.nanmax(np.abs(record.columns("/disturbance/estimate")[1])) > DIVERGED_MAGNITUDE


def test_a_blown_up_trace_is_drawn_saturated_on_a_log_scale():
    from matplotlib.figure import Figure
    t = np.linspace(0.0, 1.0, 100)
    fig = Figure()
    ax = fig.subplots()
    ax.plot(t, np.where(t < 0.8, np.sin(t), 1e300))
    show_divergence(ax)
    assert ax.get_yscale() == "symlog"
    assert np.max(np.abs(ax.get_lines()[0].get_ydata())) == DIVERGED_MAGNITUDE
    calm = fig.subplots()
    calm.plot(t, 1e5 * np.sin(t))  # large, but a physical value
    show_divergence(calm)
    assert calm.get_yscale() == "linear"


# ---------------------------------------------------------------------------------
# What each figure draws
# ---------------------------------------------------------------------------------
PITCH_FIGURE_SOURCES = {
    "fig13_pose_tracking": ["/pose/desired.pitch_rad", "/pose/actual.pitch_rad"],
    "fig14_pose_error": ["/pose_error.pitch_deg", "/pose_error.roll_deg", "/pose_error.yaw_deg",
                         "/pose_error.x_m", "/pose_error.y_m", "/pose_error.z_m"],
    "fig15_motor1_velocity": ["/motor/velocity_theoretical.motor1_rad_s",
                              "/motor/velocity.motor1_rad_s"],
    "fig16_motor1_velocity_error": ["/motor/velocity_error.motor1_rad_s"],
    "fig17_motor1_torque": ["/motor/torque_command.motor1_N_m",
                            "/motor/torque_applied.motor1_N_m"],
}
# The unit each figure draws a logged signal in: (source, scale from the log's unit).
PITCH_FIGURE_SCALES = {"/pose/actual.pitch_rad": RAD_TO_DEG, "/pose_error.pitch_deg": 1.0,
                       "/pose_error.z_m": 1e3, "/motor/velocity_error.motor1_rad_s": 1.0,
                       "/motor/torque_applied.motor1_N_m": 1.0}


def test_figures_13_to_17_draw_the_logged_signals(sim_pitch_report_run):
    """Each figure draws the topics and fields it names, in the units its axes say, and
    what it draws is the logged signal (thinned by the envelope only)."""
    record = load_run_record(sim_pitch_report_run)
    figures = {f.slug: f for f in pitch_test_figures(record)}
    assert {slug: f.sources for slug, f in figures.items()} == PITCH_FIGURE_SOURCES
    for fig in figures.values():
        for drawn in fig.traces:
            topic, field = drawn.source.rsplit(".", 1)
            t, y = envelope(record.times(topic), drawn.scale * record.series(topic, field))
            if drawn.source in PITCH_FIGURE_SCALES:
                assert drawn.scale == PITCH_FIGURE_SCALES[drawn.source], drawn.source
            if len(drawn.t) == len(t):  # the whole run (not the judged part)
                assert_allclose(drawn.y, y, rtol=0, atol=0, err_msg=drawn.source)
            else:
                settle = record.summary["settle_s"]
                assert drawn.t[0] >= settle - 1e-9 and drawn.t[-1] == t[-1], drawn.source
    # Figure 16's lower panel is the judged part: from the settle time on, to the end.
    judged = figures["fig16_motor1_velocity_error"].traces[1]
    assert judged.t[0] == pytest.approx(record.summary["settle_s"])


def test_simulation_figures_draw_every_pose_axis(simulate_report_run):
    from wdpr_hil.report.run_figures import simulation_figures
    figures = {f.slug: f for f in simulation_figures(load_run_record(simulate_report_run))}
    assert figures["fig03_pose"].sources == [
        f"/pose/{kind}.{axis}" for axis in ("x_m", "roll_rad", "y_m", "pitch_rad", "z_m",
                                            "yaw_rad") for kind in ("desired", "actual")]
    assert figures["fig07_disturbance"].sources[:2] == ["/disturbance/actual.D1_N_m",
                                                        "/disturbance/estimate.D1_N_m"]
    assert figures["fig10_wire_tensions"].sources == [f"/wire/tension.wire{i}_N"
                                                      for i in range(1, 9)]
    assert figures["fig11_wire_lengths"].sources == [f"/wire/length.wire{i}_m"
                                                     for i in range(1, 9)]


# ---------------------------------------------------------------------------------
# Logs that went wrong, and folders used twice
# ---------------------------------------------------------------------------------
def _rewritten(run, tmp_path, change_groups=None, change_summary=None):
    """A copy of ``run``'s log with its groups and/or summary changed."""
    log = read_run_log(run / "run.mcap")
    summary = json.loads(log.metadata["summary"])
    if change_summary:
        change_summary(summary)
    if change_groups:
        change_groups(log.groups)
    path = tmp_path / "rewritten.mcap"
    write_run_mcap(path, list(log.groups.values()), dict(log.metadata,
                                                          summary=json.dumps(summary)),
                   attachments=log.attachments)
    return path


def test_a_blown_up_torque_fails_even_with_finite_samples_before(sim_pitch_report_run,
                                                                  tmp_path):
    """Torques that became infinite half-way fail the torque criterion (their finite
    samples alone would pass), and the report says the log disagrees with the run."""
    def blow_up(groups):
        values = groups["/motor/torque_applied"].values
        values[len(values) // 2:] = np.inf
    log = _rewritten(sim_pitch_report_run, tmp_path, change_groups=blow_up)
    torque = next(c for c in load_run_record(log).criteria() if c["id"] == "torque")
    assert torque["value"] == np.inf and not torque["pass"]
    assert cli.main(["report", str(log), "--out", str(tmp_path / "r")]) == 0
    page = read_page(tmp_path / "r" / "index.html")
    assert page.texts["overall-verdict"] == "FAIL"
    assert "|torque| max" in page.texts["criteria-disagree"]


def test_a_log_without_a_summary_field_is_refused_by_name(sim_pitch_report_run, tmp_path,
                                                          capsys):
    log = _rewritten(sim_pitch_report_run, tmp_path,
                     change_summary=lambda s: s.pop("rated_torque_N_m"))
    assert cli.main(["report", str(log), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert str(log) in err and "rated_torque_N_m" in err


def test_a_log_without_a_topic_is_refused_by_name(sim_pitch_report_run, tmp_path, capsys):
    log = _rewritten(sim_pitch_report_run, tmp_path,
                     change_groups=lambda g: g.pop("/motor/velocity_error"))
    assert cli.main(["report", str(log), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert str(log) in err and "/motor/velocity_error" in err


def test_a_report_replaces_every_file_of_the_one_before(sim_pitch_report_run,
                                                        simulate_report_run, tmp_path):
    out = tmp_path / "shared"
    assert cli.main(["report", str(sim_pitch_report_run), "--out", str(out)]) == 0
    assert cli.main(["report", str(simulate_report_run), "--out", str(out)]) == 0
    assert sorted(p.stem for p in (out / "figures").glob("*.png")) == sorted(SIMULATION_FIGURES)
    assert sorted(p.name for p in out.iterdir()) == ["figures", "index.html"]


def test_the_reproducing_command_gives_the_same_run(sim_pitch_report_run, tmp_path,
                                                    monkeypatch):
    """The report's command, run again (into a new folder), gives the same figures of
    merit: the simulation is deterministic and every option is spelled out."""
    page = read_page(sim_pitch_report_run / "index.html")
    words = page.texts["reproduce"].split()
    assert words[:2] == ["wdpr-hil", "pitch-test"] and words[-2:] == ["--out", "NEW_DIR"]
    again = tmp_path / "again"
    assert cli.main(words[1:-1] + [str(again), "--quiet"]) == 0
    first, second = read_summary(sim_pitch_report_run), read_summary(again)
    assert [c["value"] for c in second["criteria"]] == [c["value"] for c in first["criteria"]]


def test_hil_report_counts_the_periods_without_feedback(tmp_path):
    """With 2 % of the frames dropped (seeded), the table's periods without fresh
    feedback are the link's, and the link figure ends at the same count."""
    from hil_support import virtual_rig
    from conftest import RIG_PATH
    out = tmp_path
    with virtual_rig(RIG_PATH, out, "lockstep") as rig_handle:
        assert cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep", "--duration",
                         "1", "--inject-fault", "drop=0.02", "--fault-seed", "3",
                         "--can-interface", rig_handle.interface, "--can-channel",
                         rig_handle.channel, "--out", str(out), "--quiet"]) == 0
    bus = read_summary(out)["bus"]
    assert bus["periods_without_feedback"] > 0
    stats = read_page(out / "index.html").table_dict("bus-statistics")
    assert stats["periods without fresh feedback"] == str(bus["periods_without_feedback"])
    assert stats["frames dropped (injected)"] == str(bus["frames_dropped_injected"])
    from wdpr_hil.report.bus_figures import bus_figures
    link = {f.slug: f for f in bus_figures(load_run_record(out))}["bus_link_over_time"]
    misses = next(t for t in link.traces if t.source == "/bus/link_status.fresh")
    assert misses.y[-1] == bus["periods_without_feedback"]


def test_the_paper_column_comes_from_the_acceptance_file(tmp_path):
    """An acceptance file with its own limits and no paper bounds (``.nan``): the table
    shows the limits used and says the paper bounds are not stated (none is made up in
    code)."""
    text = (ROOT / "rigs" / "acceptance" / "paper_section6.yaml").read_text()
    lines = [line.split(":")[0] + ": .nan" if line.startswith("paper_") else line
             for line in text.splitlines()]
    lines = [("pitch_error_max_deg: 0.5" if line.startswith("pitch_error_max_deg") else line)
             for line in lines]
    acceptance = tmp_path / "lab_limits.yaml"
    acceptance.write_text("\n".join(lines) + "\n")
    out = tmp_path / "run"
    assert cli.main(["pitch-test", "--duration", "0.05", "--acceptance", str(acceptance),
                     "--out", str(out), "--quiet"]) == 0
    rows = {r[0]: r for r in read_page(out / "index.html").tables["criteria"][1:]}
    assert rows["pitch error max (deg)"][1:3] == ["not stated", "0.5"]
    assert rows["motor #1 velocity error max (rad/s)"][1] == "not stated"
    assert rows["|torque| max (N m), rated"][1] == "1.27"  # the rig's rated torque
