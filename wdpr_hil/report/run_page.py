"""The report of one run: ``DIR/index.html`` (self-contained) and ``DIR/figures/*.png``.

Built from the content of the run's MCAP log only
(:func:`wdpr_hil.runs.record.load_run_record`; not even its file name), so
``pitch-test``/``simulate`` and ``wdpr-hil report RUN.mcap`` make the same
page, byte for byte, on any machine with the same software (matplotlib and
its fonts draw the figures; the page lists the versions the run used).
"""

import shutil
from pathlib import Path

from wdpr_hil.files import atomic_write_text
from wdpr_hil.report import html as H
from wdpr_hil.report.bus_figures import bus_figures
from wdpr_hil.report.hold_points_section import hold_points_section
from wdpr_hil.report.run_figures import pitch_test_figures, simulation_figures
from wdpr_hil.report.timing_figure import timing_figure, timing_rows
from wdpr_hil.runs.record import load_run_record

# The bus statistics a HIL report lists: (key of summary["bus"], label, unit scale, unit).
BUS_ROWS = [
    ("interface", "python-can interface", None, ""), ("channel", "channel", None, ""),
    ("mode", "mode", None, ""), ("variant", "frame variant", None, ""),
    ("bitrate", "bit rate", None, "bit/s"), ("data_bitrate", "data bit rate", None, "bit/s"),
    ("bus_load", "bus load (worst-case stuffing)", 100.0, "%"),
    ("fault_plan", "faults injected", None, ""),
    ("periods", "control periods", None, ""),
    ("enable_to_first_period_s", "drives enabled to first period", 1e3, "ms"),
    ("frames_sent", "frames sent", None, ""), ("frames_received", "frames received", None, ""),
    ("feedback_received", "feedback sets received", None, ""),
    ("periods_without_feedback", "periods without fresh feedback", None, ""),
    ("feedback_lost", "feedback lost (never came)", None, ""),
    ("feedback_late", "feedback late", None, ""), ("bad_checksum", "bad checksums", None, ""),
    ("bad_frames", "bad frames", None, ""), ("deadline_misses", "deadline misses", None, ""),
    ("frames_dropped_injected", "frames dropped (injected)", None, ""),
    ("commands_dropped_injected", "commands dropped (injected)", None, ""),
    ("period_jitter_median_s", "period jitter, median", 1e3, "ms"),
    ("period_jitter_p99_s", "period jitter, p99", 1e3, "ms"),
    ("period_jitter_max_s", "period jitter, max", 1e3, "ms"),
    ("round_trip_median_s", "round trip, median", 1e3, "ms"),
    ("round_trip_p99_s", "round trip, p99", 1e3, "ms"),
    ("round_trip_max_s", "round trip, max", 1e3, "ms"),
    ("loop_cpu_s", "harness CPU time while the loop ran", None, "s"),
    ("gc_collections", "garbage collections in the loop", None, ""),
    ("gc_pause_max_s", "longest garbage collection", 1e3, "ms"),
    ("rig_fault", "rig fault at the end", None, ""),
    ("rig_commands_lost", "commands the rig lost", None, ""),
    ("rig_checksum_errors", "checksum errors at the rig", None, ""),
    ("rig_counter_errors", "counter errors at the rig", None, ""),
    ("rig_bad_frames", "bad frames at the rig", None, ""),
    # CiA 402 buses
    ("bus_load_per_channel", "bus load per channel (worst-case stuffing)", None, ""),
    ("drives_disabled", "drives at the end (statusword by SDO)", None, ""),
    ("emcy", "EMCY received", None, ""),
]


def run_title(record):
    """The page title: what ran (pitch test or simulation), trajectory, gains, target."""
    s = record.summary
    what = "Pitch test (paper Section 6)" if record.kind == "pitch-test" else "Simulation"
    target = "HIL" if record.target == "hil" else "simulation"
    return f"{what}: {Path(s['trajectory']).stem}, {Path(s['gains']).stem}, {target}"


def _target_text(record):
    if record.target != "hil":
        return "simulation (plant model)"
    bus = record.bus or {}
    rates = f"{bus.get('bitrate')} bit/s"
    if bus.get("data_bitrate"):
        rates += f", data {bus['data_bitrate']} bit/s"
    variant = bus.get("variant")
    if bus.get("profile") == "cia402":
        variant = f"CiA 402 {variant} (bus {bus.get('bus_name')})"
    return (f"HIL over CAN: {bus.get('interface')}:{bus.get('channel')}, {bus.get('mode')}, "
            f"{variant} at {rates}")


def preflight_text(entry):
    """The summary's ``preflight`` entry in words (older logs have none)."""
    if not entry:
        return "not recorded"
    if entry["pass"]:
        return "PASS"
    text = "FAIL: " + ", ".join(entry.get("failed", []))
    fraction = entry.get("wrench_infeasible_fraction")
    if fraction:
        text += f" (wrench infeasible over {100 * fraction:.1f} % of the samples)"
    return text + (" - started anyway (--force)" if entry.get("forced") else "")


def plant_text(campaign_run):
    """Which plant ran: the rig file's, or a campaign run's draw."""
    if not campaign_run:
        return "the rig file's parameters"
    return (f"run {campaign_run['index']} of campaign {campaign_run['campaign']} (seed "
            f"{campaign_run['seed']}): " + ", ".join(
                f"{k} = {v}" for k, v in campaign_run["parameters"].items()))


def identity_rows(record):
    """(label, value) rows: what ran, where and with which software."""
    s, m = record.summary, record.metadata
    matches = record.rig_file_matches_hash()
    rig_hash = s["rig_sha256"]
    if matches is not None:
        rig_hash += " (attached rig file: " + ("matches" if matches else "DIFFERS") + ")"
    return [("run kind", record.kind), ("target", _target_text(record)),
            ("rig file", s["rig"]), ("rig file SHA-256", rig_hash),
            ("gains", f"{s['gains']} (controller: {s.get('controller', 'backstepping_smc')}, "
                      f"torque map: {s.get('torque_map')})"),
            ("trajectory", s["trajectory"]), ("acceptance", m.get("acceptance", "")),
            ("wire model", s.get("wire_model")),
            ("control period", f"{1e3 * s['control_period_s']:g} ms"),
            ("duration", f"{s['duration_s']:g} s asked, {s['simulated_s']:g} s run"),
            ("stop reason", s["stop_reason"]),
            ("pre-flight check", preflight_text(s.get("preflight"))),
            ("plant", plant_text(s.get("campaign_run"))),
            ("Jacobian table", s.get("jacobian_table") or "none (computed online)"),
            ("date (UTC)", m.get("date_utc", "")),
            ("wall time", "unknown: the run did not end" if s["wall_time_s"] is None
             else f"{s['wall_time_s']:.1f} s (realtime factor "
                  f"{H.format_value(s['realtime_factor'])})"),
            ("software", ", ".join(f"{k} {v}" for k, v in record.software().items()))]


def identity_section(record):
    m = record.metadata
    parts = [H.table(None, identity_rows(record), table_id="identity"),
             "<p>Run it again with (every option spelled out):</p>",
             f'<pre id="reproduce">{H.escape(m.get("reproduce", m.get("command", "")))}</pre>']
    if record.target == "hil":
        parts.append("<p>with the rig, or <code>wdpr-hil emulate-rig</code>, on that bus.</p>")
    parts.append(f'<p>As typed: <code id="command">{H.escape(m.get("command", ""))}</code></p>')
    return H.section("Run", *parts, section_id="identity-section")


def criteria_section(record):
    """The pass/fail table, measured from the logged signals, with the verdict."""
    criteria = record.criteria()
    rows = [(c["name"], "not stated" if c.get("paper_limit") is None
             else H.format_value(c["paper_limit"]), H.format_value(c["limit"]),
             H.format_value(c["value"]), ("html", H.verdict(c["pass"]))) for c in criteria]
    passed = all(c["pass"] for c in criteria)
    parts = [f'<p class="verdict {"pass" if passed else "fail"}" id="overall-verdict">'
             f'{"PASS" if passed else "FAIL"}</p>',
             H.table(["criterion", "paper (Section 6)", "limit used", "measured", "verdict"],
                     rows, table_id="criteria", numeric_columns=(1, 2, 3)),
             f"<p>Errors are judged from {record.acceptance().settle_s:g} s on; the torque "
             "and tensions over the whole run. Values are measured from the signals in the "
             "log; a judged sample that is not finite makes the value infinite.</p>"]
    disagree = record.criteria_disagreements()
    if disagree:
        parts.append('<p class="warning" id="criteria-disagree">The log and the run\'s own '
                     "summary disagree on: " + H.escape(", ".join(disagree)) + "</p>")
    return H.section("Pass/fail criteria", *parts, section_id="criteria-section")


def bus_section(record):
    """(HTML section, figures) of a HIL run's bus statistics and bus figures."""
    bus = record.bus or {}
    rows = []
    for key, label, scale, unit in BUS_ROWS:
        if bus.get(key) is None:
            continue
        value = bus[key]
        if scale is not None and isinstance(value, (int, float)):
            value = value * scale
        if key == "bus_load_per_channel":
            value = " / ".join(f"{100 * v:.1f}" for v in value) + " %"
        elif key == "emcy":
            value = "; ".join(f"node {e['node']}: {e['code']}" for e in value) or "none"
        rows.append((label, f"{H.format_value(value)} {unit}".strip()))
    figs = bus_figures(record)
    section = H.section("CAN bus", H.table(["statistic", "value"], rows,
                                           table_id="bus-statistics", numeric_columns=(1,)),
                        *[H.figure(f) for f in figs], section_id="bus-section")
    return section, figs


def timing_section(record):
    """(HTML section, figures) of a paced run's ``timing``: host and harness side by side,
    the pre-flight's warnings and the hygiene steps; (None, []) for a run without it."""
    timing = record.summary.get("timing")
    if not timing or "harness" not in timing:
        return None, []
    parts = [H.table(["", "host", "harness"], timing_rows(timing), table_id="timing",
                     numeric_columns=(1, 2))]
    for warning in (timing.get("preflight") or {}).get("warnings", []):
        parts.append(f'<p class="warning">pre-flight: {H.escape(warning)}</p>')
    hygiene = [(s["step"], "yes" if s["took_effect"] else "no",
                s["detail"] if s["took_effect"] else s["why_not"])
               for s in timing.get("hygiene", [])]
    if hygiene:
        parts.append(H.table(["hygiene step", "took effect", "detail"], hygiene,
                             table_id="hygiene"))
    fig = timing_figure(timing)
    figs = [] if fig is None else [fig]
    parts += [H.figure(f) for f in figs]
    return H.section("Timing: the host and the harness", *parts,
                     section_id="timing-section"), figs


def inputs_section(record):
    """The run's input files, attached to the log, each in a collapsed block."""
    files = record.input_files()
    if not files:
        return H.section("Input files", "<p>The log holds no input files.</p>",
                         section_id="inputs-section")
    return H.section("Input files", "<p>Attached to the log, as the run read them.</p>",
                     *[H.details(f"{role}: {name} (SHA-256 {sha[:16]}...)", text)
                       for role, name, sha, text in files], section_id="inputs-section")


def build_report(record):
    """The report page of one run.

    Parameters
    ----------
    record : wdpr_hil.runs.record.RunRecord
        The run, as its log holds it.

    Returns
    -------
    text : str
        The HTML page, figures embedded.
    figures : list of wdpr_hil.report.drawing.ReportFigure
        The figures, in page order.
    """
    parts = [f"<h1>{H.escape(run_title(record))}</h1>", identity_section(record),
             criteria_section(record)]
    figures = []
    if record.kind == "pitch-test":
        main = pitch_test_figures(record)
        parts.append(H.section("Figures 13-17: the pitch test", *[H.figure(f) for f in main],
                               section_id="main-figures"))
        more = simulation_figures(record)
        parts.append(H.section("Every signal (counterparts of Figures 3-11)",
                               *[H.figure(f) for f in more], section_id="all-figures"))
        figures += main + more
    else:
        main = simulation_figures(record)
        parts.append(H.section("Figures 3-11", *[H.figure(f) for f in main],
                               section_id="main-figures"))
        figures += main
    holds, hold_figures = hold_points_section(record)
    if holds is not None:
        parts.append(holds)
        figures += hold_figures
    if record.target == "hil":
        section, bus_figs = bus_section(record)
        parts.append(section)
        figures += bus_figs
        section, timing_figs = timing_section(record)
        if section is not None:
            parts.append(section)
            figures += timing_figs
    parts.append(inputs_section(record))
    return H.page(run_title(record), "\n".join(parts)), figures


def write_page(out_dir, text, figures):
    """Write ``out_dir/index.html`` and ``out_dir/figures/<slug>.png``.

    The figures are written into a fresh folder; then the earlier report goes
    (:func:`discard_report`), the fresh folder takes its place and the page is
    renamed into place last, so no file of an earlier report survives next to
    the new one.  Returns the path of ``index.html``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fresh = out / "figures.part"
    shutil.rmtree(fresh, ignore_errors=True)
    fresh.mkdir()
    for fig in figures:
        (fresh / f"{fig.slug}.png").write_bytes(fig.png)
    discard_report(out)
    # a folder, not a file: swapped in by a rename of its own (atomic_write_* is for files)
    fresh.rename(out / "figures")
    atomic_write_text(out / "index.html", text)
    return out / "index.html"


def discard_report(out_dir):
    """Remove ``out_dir``'s report (page and figures), e.g. an earlier run's when this
    run's report could not be made."""
    out = Path(out_dir)
    (out / "index.html").unlink(missing_ok=True)
    shutil.rmtree(out / "figures", ignore_errors=True)


def write_report(log_path, out_dir):
    """Write the report of the run log ``log_path`` (run.mcap or its folder) into
    ``out_dir`` (see :func:`write_page`); returns the path of ``index.html``."""
    text, figures = build_report(load_run_record(log_path))
    return write_page(out_dir, text, figures)
