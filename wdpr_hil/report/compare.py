"""Several runs side by side: ``wdpr-hil compare DIR1 DIR2 ... --out DIR``.

For example ``paper_table2`` against the designed gains, ``pseudo_inverse``
against ``tension_distribution``, or a simulation against a HIL run: one page
with overlaid traces, one table of every run's criteria and one of what
differs in their identity.  Each run is judged from its own log against its
own limits.
"""

from pathlib import Path

from wdpr_hil.report import html as H
from wdpr_hil.report.drawing import (BOUND_STYLE, finish, legend_label, new_figure,
                                     note_if_empty, trace)
from wdpr_hil.report.run_page import run_title, write_page
from wdpr_hil.report.run_figures import RAD_TO_DEG
from wdpr_hil.runs.record import load_run_record

# Identity facts a comparison lines up: (label, how to read it off a record).
IDENTITY = [
    ("run kind", lambda r: r.kind),
    ("target", lambda r: r.target + (f" ({r.bus.get('interface')}, {r.bus.get('mode')})"
                                     if r.bus else "")),
    ("rig file", lambda r: r.summary["rig"]),
    ("rig SHA-256", lambda r: r.summary["rig_sha256"][:16]),
    ("gains", lambda r: r.summary["gains"]),
    ("torque map", lambda r: r.summary.get("torque_map")),
    ("trajectory", lambda r: r.summary["trajectory"]),
    ("wire model", lambda r: r.summary.get("wire_model")),
    ("control period (ms)", lambda r: f"{1e3 * r.summary['control_period_s']:g}"),
    ("run (s)", lambda r: f"{r.summary['simulated_s']:g} of {r.summary['duration_s']:g}"),
    ("stop reason", lambda r: r.summary["stop_reason"]),
    ("date (UTC)", lambda r: r.metadata.get("date_utc", "")),
]

# The overlaid errors: (slug, title, topic, field, criterion id, unit).
ERRORS = [
    ("cmp_pitch_error", "Pitch error", "/pose_error", "pitch_deg", "pitch_error", "deg"),
    ("cmp_motor1_velocity_error", "Motor #1 speed error", "/motor/velocity_error",
     "motor1_rad_s", "motor1_velocity_error", "rad/s"),
]


def run_labels(paths, labels=None):
    """One label per run.

    Parameters
    ----------
    paths : list of str
        Run folders or their ``run.mcap``.
    labels : list of str, optional
        Labels given on the command line, one per run.

    Returns
    -------
    list of str
        ``labels``, else each run folder's name, numbered where names repeat.
    """
    if labels:
        if len(labels) != len(paths):
            raise ValueError(f"{len(labels)} --label for {len(paths)} runs")
        return list(labels)
    names = []
    for p in map(Path, paths):
        names.append(p.name if p.is_dir() else p.parent.name or p.stem)
    return [f"{name} ({i + 1})" if names.count(name) > 1 else name
            for i, name in enumerate(names)]


def _limits(records, labels, ident):
    """{limit: [labels of the runs judged with it]} of criterion ``ident``."""
    out = {}
    for record, label in zip(records, labels):
        for c in record.criteria():
            if c["id"] == ident:
                out.setdefault(c["limit"], []).append(label)
    return out


def _limit_lines(ax, limits, unit, several_runs):
    """The +-limits of the runs (each distinct one, naming its runs if they differ)."""
    for limit, owners in limits.items():
        who = f" ({', '.join(owners)})" if len(limits) > 1 and several_runs else ""
        ax.axhline(limit, label=legend_label(f"+-{limit:g} {unit}{who}"), **BOUND_STYLE)
        ax.axhline(-limit, **BOUND_STYLE)


def comparison_figures(records, labels):
    """Overlaid traces of several runs (list of ReportFigure): pitch, the pitch and
    motor #1 speed errors (whole runs, and from each run's settle time on, with each
    run's limits), and motor #1 torque against the rated torques."""
    figs = []
    fig, (ax,) = new_figure(height_in=3.4)
    for record, label in zip(records, labels):
        trace(ax, record, "/pose/desired", "pitch_rad", "--", scale=RAD_TO_DEG, linewidth=0.8,
              label=f"{label} desired")
        trace(ax, record, "/pose/actual", "pitch_rad", scale=RAD_TO_DEG, linewidth=1.0,
              label=label)
    ax.set_ylabel("pitch (deg)")
    figs.append(finish("cmp_pitch", "Pitch tracking",
                       "Pitch of each run, desired (dashed) and actual, deg.", fig))
    for slug, title, topic, field, ident, unit in ERRORS:
        fig, (whole, judged) = new_figure(2, 1, height_in=5.0)
        for record, label in zip(records, labels):
            trace(whole, record, topic, field, linewidth=1.0, label=label)
            trace(judged, record, topic, field, linewidth=1.0,
                  t_from=record.summary["settle_s"])
        limits = _limits(records, labels, ident)
        _limit_lines(whole, limits, unit, len(records) > 1)
        _limit_lines(judged, limits, unit, False)
        whole.set_ylabel(f"error ({unit})")
        judged.set_ylabel(f"judged part ({unit})")
        note_if_empty(judged, "nothing judged: every run ended before its settle time")
        figs.append(finish(slug, title, f"{title} of each run, {unit}: whole runs, then "
                                        "from each run's settle time on, with the limits.",
                           fig))
    fig, (ax,) = new_figure(height_in=3.4)
    for record, label in zip(records, labels):
        trace(ax, record, "/motor/torque_applied", "motor1_N_m", linewidth=1.0, label=label)
    _limit_lines(ax, _limits(records, labels, "torque"), "N m (rated)", len(records) > 1)
    ax.set_ylabel("torque (N m)")
    figs.append(finish("cmp_motor1_torque", "Motor #1 torque",
                       "Torque applied by drive #1, N m, against the rated torque.", fig))
    return figs


def criteria_table(records, labels):
    """One row per criterion (by id, in the first run's order, then any others), one
    column per run: the measured value and its verdict, then the overall verdicts."""
    per_run = [{c["id"]: c for c in r.criteria()} for r in records]
    order = []
    for crit in per_run:
        order += [i for i in crit if i not in order]
    rows = []
    for ident in order:
        present = [c[ident] for c in per_run if ident in c]
        names = sorted({c["name"] for c in present}, key=len)
        limits = sorted({H.format_value(c["limit"]) for c in present})
        row = [" / ".join(names), " / ".join(limits)]
        for crit in per_run:
            c = crit.get(ident)
            row.append(("html", "n/a" if c is None else
                        f"{H.escape(H.format_value(c['value']))} {H.verdict(c['pass'])}"))
        rows.append(row)
    rows.append(["overall", ""] + [("html", H.verdict(all(c["pass"] for c in crit.values())))
                                   for crit in per_run])
    return H.table(["criterion", "limit"] + labels, rows, table_id="criteria",
                   numeric_columns=tuple(range(2, 2 + len(labels))))


def identity_table(records, labels):
    """What each run was; rows whose values differ are marked."""
    rows = []
    for label, read in IDENTITY:
        values = [H.format_value(read(r)) for r in records]
        marker = "" if len(set(values)) == 1 else " (differs)"
        rows.append([label + marker] + values)
    return H.table([""] + labels, rows, table_id="identity")


def build_comparison(records, labels):
    """(html text, list of ReportFigure) of the comparison page."""
    figures = comparison_figures(records, labels)
    runs = H.table(["run", "what", "log"],
                   [(label, run_title(r), r.path) for r, label in zip(records, labels)],
                   table_id="runs")
    body = "\n".join([
        f"<h1>Comparison of {len(records)} runs</h1>",
        H.section("Runs", runs, identity_table(records, labels), section_id="identity-section"),
        H.section("Pass/fail criteria", criteria_table(records, labels),
                  "<p>Each run measured from its own log, against its own limits.</p>",
                  section_id="criteria-section"),
        H.section("Overlaid traces", *[H.figure(f) for f in figures],
                  section_id="main-figures"),
    ])
    return H.page("Comparison: " + ", ".join(labels), body,
                  origin="from the runs' logs (<code>wdpr-hil compare</code>)."), figures


def write_comparison(paths, out_dir, labels=None):
    """Write ``out_dir/index.html`` (and ``figures/*.png``) comparing the runs at
    ``paths`` (run folders or ``run.mcap`` files).  Returns the index path."""
    if len(paths) < 2:
        raise ValueError("compare needs at least two runs")
    labels = run_labels(paths, labels)
    records = [load_run_record(p) for p in paths]
    text, figures = build_comparison(records, labels)
    return write_page(out_dir, text, figures)
