"""The page of ``wdpr-hil paper-simulation``: the paper's Figures 3-11, reproduced, each
beside what the shipped rig does on the same trajectory, and one table against the
paper's bounds.

Built from the runs' MCAP logs alone (:func:`wdpr_hil.runs.record.load_run_record`):
``DIR/index.html`` (self-contained) and ``DIR/figures/<figure>_<run>.png``.  The bounds
are those of the acceptance file each run was judged with (``paper_section5``: Fig. 4's
+-5 mm and +-0.05 deg as the limits, Fig. 6's +-0.5 m/s and +-5 deg/s and Fig. 8's
+-0.05 as its ``paper_*`` bounds).
"""

import dataclasses
import math

import numpy as np

from wdpr_hil.report import html as H
from wdpr_hil.report.compare import identity_table
from wdpr_hil.report.run_figures import AXIS_LABELS, simulation_figures
from wdpr_hil.report.run_page import preflight_text, write_page
from wdpr_hil.runs.record import load_run_record
from wdpr_hil.runs.summary import AXES

RAD_PER_DEG = math.pi / 180.0


def _stated(value):
    """A bound of the acceptance file, or None where it states none (NaN)."""
    return None if value is None or value != value else float(value)


def figure_bounds(acceptance):
    """The paper's bounds drawn on Figures 4, 6 and 8, in the figures' units.

    Parameters
    ----------
    acceptance : wdpr_hil.config.acceptance.AcceptanceConfig

    Returns
    -------
    dict
        Slug -> (6 bounds, label) as :func:`wdpr_hil.report.run_figures.simulation_figures`
        takes them: Fig. 4 in mm and deg, Fig. 6 in mm/s and rad/s, Fig. 8 in the units
        of D; a figure whose bounds the file does not state is left out.
    """
    a = acceptance
    out = {"fig04_pose_error": (
        [1e3 * a.position_error_max_m] * 3
        + [a.attitude_error_max_deg, a.pitch_error_max_deg, a.attitude_error_max_deg],
        "Fig. 4")}
    v, w = _stated(a.paper_position_rate_error_max_m_s), _stated(a.paper_attitude_rate_error_max_deg_s)
    if v is not None and w is not None:
        out["fig06_pose_speed_error"] = ([1e3 * v] * 3 + [w * RAD_PER_DEG] * 3, "Fig. 6")
    d = _stated(a.paper_disturbance_error_max)
    if d is not None:
        out["fig08_disturbance_error"] = ([d] * 6, "Fig. 8")
    return out


def max_abs(values):
    """max |values| (NaN when there are none, infinity when one is not finite)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return float("nan")
    if not np.all(np.isfinite(values)):
        return float("inf")
    return float(np.max(np.abs(values)))


@dataclasses.dataclass
class Measured:
    """What the table shows of one run, from its log.

    Attributes
    ----------
    pose_error : dict
        Axis name of :data:`AXES` -> max |X - X_d| from the settle time on, mm for
        x, y, z and deg for the angles.
    position_rate_error_m_s, attitude_rate_error_deg_s : float
        Max |X_dot - X_d_dot| from the settle time on over x, y, z (m/s) and over the
        angles (deg/s).
    disturbance_error : float
        Max |D - D_hat| from the settle time on, over the 6 components (units of D).
    tension_min_N, tension_max_N : float
        Extremes of the wire tensions over the whole run, N (negative: a wire pushes).
    tension_min_judged_N, tension_max_judged_N : float
        The same from the settle time on, N.
    """

    pose_error: dict
    position_rate_error_m_s: float
    attitude_rate_error_deg_s: float
    disturbance_error: float
    tension_min_N: float
    tension_max_N: float
    tension_min_judged_N: float
    tension_max_judged_N: float


def measure(record):
    """The :class:`Measured` figures of a run's log (errors judged from its settle time)."""
    settle = record.summary["settle_s"]
    t = record.times("/pose_error")
    judged = t >= settle - 1e-9
    scale = {"x_m": 1e3, "y_m": 1e3, "z_m": 1e3}
    pose = {a: scale.get(a, 1.0) * max_abs(record.series("/pose_error", a)[judged])
            for a in AXES}
    _, rate = record.columns("/pose_rate_error")
    rate = rate[record.times("/pose_rate_error") >= settle - 1e-9]
    _, d_error = record.columns("/disturbance/estimation_error")
    d_error = d_error[record.times("/disturbance/estimation_error") >= settle - 1e-9]
    tension_topic = record.tension_topic()
    _, tensions = record.columns(tension_topic)
    tensions_judged = tensions[record.times(tension_topic) >= settle - 1e-9]

    def extreme(values, pick):
        values = np.asarray(values, dtype=float)
        return float(pick(values)) if values.size else float("nan")

    return Measured(
        pose_error=pose, position_rate_error_m_s=max_abs(rate[:, :3]),
        attitude_rate_error_deg_s=max_abs(rate[:, 3:]) / RAD_PER_DEG,
        disturbance_error=max_abs(d_error),
        tension_min_N=extreme(tensions, np.min), tension_max_N=extreme(tensions, np.max),
        tension_min_judged_N=extreme(tensions_judged, np.min),
        tension_max_judged_N=extreme(tensions_judged, np.max))


def _judged_cell(value, bound):
    """A measured value and its verdict against +-bound (n/a: nothing judged, FAIL)."""
    if value != value:
        return ("html", f"n/a {H.verdict(False)}")
    return ("html", f"{H.escape(H.format_value(value))} {H.verdict(value <= bound)}")


def bounds_rows(records):
    """Rows of the table against the paper's bounds: (quantity, bound, one cell per run).

    The bounds are those of the first run's acceptance file (every run of the command
    is judged with the same one).
    """
    a = records[0].acceptance()
    measured = [measure(r) for r in records]
    rows = []
    for axis in AXES:
        position = axis.endswith("_m")
        bound = (1e3 * a.position_error_max_m if position else
                 a.pitch_error_max_deg if axis == "pitch_deg" else a.attitude_error_max_deg)
        unit = "mm" if position else "deg"
        rows.append([f"Fig. 4: {AXIS_LABELS[axis]} error max ({unit})", f"+-{bound:g} {unit}",
                     *[_judged_cell(m.pose_error[axis], bound) for m in measured]])
    for label, bound, unit, read in [
            ("Fig. 6: position speed error max (m/s)",
             _stated(a.paper_position_rate_error_max_m_s), "m/s",
             lambda m: m.position_rate_error_m_s),
            ("Fig. 6: attitude speed error max (deg/s)",
             _stated(a.paper_attitude_rate_error_max_deg_s), "deg/s",
             lambda m: m.attitude_rate_error_deg_s),
            ("Fig. 8: disturbance observation error max (N m, N m^2)",
             _stated(a.paper_disturbance_error_max), "(no unit given)",
             lambda m: m.disturbance_error)]:
        rows.append([label, "not stated" if bound is None else f"+-{bound:g} {unit}",
                     *[(H.format_value(read(m)) if bound is None else
                        _judged_cell(read(m), bound)) for m in measured]])
    rows.append(["Fig. 10: wire tension min / max, whole run (N; negative: the wire pushes)",
                 "not stated", *[f"{H.format_value(m.tension_min_N)} / "
                                 f"{H.format_value(m.tension_max_N)}" for m in measured]])
    rows.append([f"wire tension min / max from {a.settle_s:g} s (N)", "not stated",
                 *[f"{H.format_value(m.tension_min_judged_N)} / "
                   f"{H.format_value(m.tension_max_judged_N)}" for m in measured]])
    rows.append(["samples with a wire at or below 0 N (pushing or slack), %", "",
                 *[H.format_value(100.0 * r.summary["slack_wire_fraction"])
                   if r.summary.get("slack_wire_fraction") is not None else "n/a"
                   for r in records]])
    rows.append(["run", "", *[r.summary["stop_reason"] for r in records]])
    rows.append(["pre-flight check of the trajectory", "",
                 *[preflight_text(r.summary.get("preflight")) for r in records]])
    return rows


def bounds_section(records, labels):
    """The table against the paper's bounds, with what it measures."""
    a = records[0].acceptance()
    table = H.table(["quantity", "paper's bound", *labels], bounds_rows(records),
                    table_id="paper-bounds", numeric_columns=tuple(range(2, 2 + len(labels))))
    return H.section(
        "Against the paper's bounds", table,
        f"<p>Errors are judged from {a.settle_s:g} s on (the trajectory of eq. (54) starts "
        "at 0.2 m/s and 30 deg/s on every axis from rest; the figures show the whole run), "
        "tensions over the whole run and from that time on. Values are measured from the "
        "signals in each run's log. A run that stopped before the settle time has nothing "
        "judged (n/a, FAIL).</p>", section_id="bounds-section")


def preflight_section(records, labels):
    """Each run's pre-flight check, as its log recorded it, collapsed."""
    blocks = [H.details(f"{label}: pre-flight check, "
                        f"{preflight_text(r.summary.get('preflight'))}",
                        r.metadata.get("preflight_text", "not recorded"))
              for r, label in zip(records, labels)]
    return H.section(
        "Pre-flight check", "<p>The trajectory of eq. (54) needs pushing wires for part of "
        "its period: no tensions in [T_min, T_max] hold those poses, so the check fails on "
        "every rig of this geometry. The simulations run anyway; the rigid wires of the "
        "paper's assumptions push, the shipped rig's elastic wires go slack.</p>", *blocks,
        section_id="preflight-section")


def figure_pair(figures, labels):
    """One paper figure, reproduced for each run side by side (None: the run lacks it)."""
    first = next(f for f in figures if f is not None)
    cells = []
    for fig, label in zip(figures, labels):
        body = ("<p>not in this run's log</p>" if fig is None else
                f'<img alt="{H.escape(fig.title)}: {H.escape(label)}" '
                f'src="data:image/png;base64,{H.png_base64(fig.png)}">')
        cells.append(f'<div><p class="run-label">{H.escape(label)}</p>{body}</div>')
    slug = first.slug.rsplit("__", 1)[0]
    return (f'<figure id="{H.escape(slug)}" data-report-figure="{H.escape(slug)}">\n'
            f"<h3>{H.escape(first.title)}</h3>\n"
            f'<div class="pair">{"".join(cells)}</div>\n'
            f"<figcaption>{H.escape(first.caption)}</figcaption>\n</figure>")


def paired_figures(records, keys, labels):
    """(HTML of Figures 3-11, each with one image per run, and the figures to write):
    each run's figures get their slug suffixed with ``__<key>``."""
    bounds = figure_bounds(records[0].acceptance())
    per_run = []
    for record, key in zip(records, keys):
        figs = simulation_figures(record, panel_bounds=bounds)
        per_run.append({f.slug: dataclasses.replace(f, slug=f"{f.slug}__{key}") for f in figs})
    order = list(dict.fromkeys(slug for figs in per_run for slug in figs))
    parts = [figure_pair([figs.get(slug) for figs in per_run], labels) for slug in order]
    return parts, [f for figs in per_run for f in figs.values()]


def build_paper_simulation_page(records, keys, labels, figure_runs=2):
    """(html text, list of ReportFigure) of the page.

    Parameters
    ----------
    records : list of wdpr_hil.runs.record.RunRecord
        The runs, the paper's first.
    keys, labels : list of str
        Each run's key (figure file suffix) and label.
    figure_runs : int
        How many of the runs (the first ones) the figures show side by side; the
        table shows every run.
    """
    n = min(figure_runs, len(records))
    parts_fig, figures = paired_figures(records[:n], keys[:n], labels[:n])
    runs_table = H.table(["run", "folder", "log"],
                         [(label, key, r.path) for r, key, label in zip(records, keys, labels)],
                         table_id="runs")
    reproduce = "\n".join(f"{label}: {r.metadata.get('reproduce', '')}"
                          for r, label in zip(records, labels))
    body = "\n".join([
        "<h1>The paper's simulation (Section 5, Figures 3-11) beside the shipped rig</h1>",
        H.section("Runs", runs_table, identity_table(records, labels),
                  "<p>Each run again by itself (<code>wdpr-hil report FOLDER/run.mcap --out "
                  "DIR</code> makes its own report):</p>",
                  f'<pre id="reproduce">{H.escape(reproduce)}</pre>',
                  section_id="identity-section"),
        bounds_section(records, labels),
        H.section("Figures 3-11", f"<p>Left to right: {H.escape(', '.join(labels[:n]))}. "
                  "Dashed red: the paper's bounds where it gives them (Figs. 4, 6, 8).</p>",
                  *parts_fig, section_id="main-figures"),
        preflight_section(records, labels),
    ])
    return H.page("Paper simulation: " + ", ".join(labels), body,
                  origin="from the runs' logs (<code>wdpr-hil paper-simulation</code>)."), figures


def write_paper_simulation_page(out_dir, run_dirs, keys, labels, figure_runs=2):
    """Write ``out_dir/index.html`` and ``out_dir/figures/*.png`` from the runs' logs
    (``run_dirs``: run folders or their ``run.mcap``); returns the path of the page."""
    records = [load_run_record(p) for p in run_dirs]
    text, figures = build_paper_simulation_page(records, keys, labels, figure_runs)
    return write_page(out_dir, text, figures)
