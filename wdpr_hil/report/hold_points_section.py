"""The hold-point section of a test program's report: the balance's table and figures.

For each hold of the program (:mod:`wdpr_hil.runs.hold_points`, measured again from the
log by :meth:`wdpr_hil.runs.record.RunRecord.hold_rows`): the commanded and the mean
achieved pose, the standard deviation over the averaging window, the settling time to
the acceptance file's attitude band, and the applied and estimated aerodynamic
coefficients with their difference; and the figures C_L(alpha) and C_m(alpha), applied
against estimated, and the angles and q against time with the windows shaded.
"""

import math

import numpy as np

from wdpr_hil.report import html as H
from wdpr_hil.report.drawing import finish, new_figure, note_if_empty, plot_values, trace
from wdpr_hil.runs.pose_error import AXES

# The coefficients the table and the figures show: (logged field, label).
SHOWN_COEFFICIENTS = (("C_L", "C_L"), ("C_D", "C_D"), ("C_pitch", "C_m"))
# The coefficients the issue asks to plot against alpha: (logged field, label).
PLOTTED_COEFFICIENTS = (("C_L", "C_L"), ("C_pitch", "C_m"))
# Report units of a pose axis: m -> mm for positions, angles stay deg.
_POSITION_MM = 1e3


def _pose_text(pose):
    """A pose dict (m, deg; :data:`AXES`) as 'x, y, z mm; roll, pitch, yaw deg'."""
    if pose is None:
        return "n/a"
    position = ", ".join(f"{_POSITION_MM * pose[a]:.2f}" for a in AXES[:3])
    attitude = ", ".join(f"{pose[a]:.3f}" for a in AXES[3:])
    return f"{position} mm; {attitude} deg"


def _std_text(std):
    """Largest position and attitude standard deviations over the window."""
    if std is None:
        return "n/a"
    position = max(std[a] for a in AXES[:3]) * _POSITION_MM
    attitude = max(std[a] for a in AXES[3:])
    return f"{position:.3f} mm; {attitude:.4f} deg"


def pose_rows(rows):
    """Table rows of the holds' poses."""
    out = []
    for r in rows:
        out.append((r["index"], r["segment"], f"{r['window_s'][0]:.2f}-{r['window_s'][1]:.2f}",
                    H.format_value(r["q_Pa"]), _pose_text(r["commanded_pose"]),
                    _pose_text(r["mean_pose"]), _std_text(r["pose_std"]),
                    H.format_value(r["settling_time_s"]),
                    H.format_value(r["attitude_error_max_deg"]),
                    H.format_value(_POSITION_MM * r["position_error_max_m"]),
                    "yes" if r["reached"] else "no"))
    return out


def _value(row, kind, name):
    values = row.get(f"{kind}_coefficients") or {}
    return values.get(name, float("nan"))


def coefficient_rows(rows):
    """Table rows of the holds' coefficients: alpha, beta (deg, window means of the
    estimate's flow angles) and, for each shown coefficient, applied, estimated and
    their difference."""
    out = []
    for r in rows:
        cells = [r["index"], H.format_value(math.degrees(_value(r, "estimated", "alpha_rad"))),
                 H.format_value(math.degrees(_value(r, "estimated", "beta_rad")))]
        for name, _ in SHOWN_COEFFICIENTS:
            applied, estimated = _value(r, "applied", name), _value(r, "estimated", name)
            cells += [H.format_value(applied), H.format_value(estimated),
                      H.format_value(estimated - applied)]
        out.append(tuple(cells))
    return out


def coefficient_accuracy(rows):
    """{label: (largest |estimated - applied| over the holds, the applied values' range
    over the holds, their ratio)} of the shown coefficients; NaN where the run has no
    applied or no estimated loads (HIL: the emulated rig keeps the applied ones)."""
    out = {}
    for name, label in SHOWN_COEFFICIENTS:
        applied = np.array([_value(r, "applied", name) for r in rows], dtype=float)
        estimated = np.array([_value(r, "estimated", name) for r in rows], dtype=float)
        both = np.isfinite(applied) & np.isfinite(estimated)
        if not both.any():
            out[label] = (float("nan"),) * 3
            continue
        worst = float(np.max(np.abs(estimated[both] - applied[both])))
        span = float(np.ptp(applied[both]))
        out[label] = (worst, span, worst / span if span > 0 else float("nan"))
    return out


def _accuracy_text(rows):
    parts = []
    for label, (worst, span, ratio) in coefficient_accuracy(rows).items():
        if not math.isfinite(worst):
            parts.append(f"{label}: no applied values in this log")
        else:
            parts.append(f"{label}: largest |difference| {worst:.4g} over an applied range "
                         f"of {span:.4g} ({100 * ratio:.2f} % of it)")
    return "; ".join(parts)


def coefficient_figure(record, rows):
    """C_L(alpha) and C_m(alpha) at the holds: applied against estimated (window
    means; alpha from the estimate's window mean)."""
    fig, axes = new_figure(rows=1, cols=len(PLOTTED_COEFFICIENTS), height_in=3.2,
                           time_axis=False)
    alpha = np.degrees([_value(r, "estimated", "alpha_rad") for r in rows])
    for ax, (name, label) in zip(axes, PLOTTED_COEFFICIENTS):
        for kind, style in (("applied", "o-"), ("estimated", "x--")):
            values = [_value(r, kind, name) for r in rows]
            if np.isfinite(values).any():
                plot_values(ax, alpha, values, f"/aero/{kind}.{name}", style, label=kind)
        ax.set_xlabel("alpha (deg)")
        ax.set_ylabel(label)
        note_if_empty(ax, "no loads in this log")
    return finish("hold_coefficients", "Coefficients at the holds: applied and estimated",
                  "Window means at each hold of " + ", ".join(l for _, l in
                                                            PLOTTED_COEFFICIENTS)
                  + " against the angle of attack (deg): applied by the plant (o) and read "
                  "from the observer as a balance (x).", fig)


def angle_and_pressure_figure(record, rows):
    """The attitude (commanded and achieved, deg) and q (Pa) against time, the holds'
    averaging windows shaded."""
    fig, axes = new_figure(rows=2, height_in=5.0)
    deg = float(np.degrees(1.0))
    for field in ("roll_rad", "pitch_rad", "yaw_rad"):
        if np.ptp(record.series("/pose/desired", field)) > 0 or field == "pitch_rad":
            trace(axes[0], record, "/pose/desired", field, "--", scale=deg,
                  label=f"{field[:-4]} commanded")
            trace(axes[0], record, "/pose/actual", field, scale=deg,
                  label=f"{field[:-4]} achieved")
    axes[0].set_ylabel("angle (deg)")
    topic = "/aero/estimated" if record.has("/aero/estimated") else None
    if topic is not None:
        trace(axes[1], record, topic, "q_Pa", label="q (program)")
    if record.has("/aero/applied"):
        trace(axes[1], record, "/aero/applied", "q_Pa", ":", label="q (applied)")
    axes[1].set_ylabel("q (Pa)")
    note_if_empty(axes[1], "no dynamic pressure in this log")
    for ax in axes:
        for r in rows:
            ax.axvspan(*r["window_s"], color="tab:green", alpha=0.15, zorder=0)
    return finish("hold_angle_and_pressure", "Angles and dynamic pressure of the program",
                  "Commanded (dashed) and achieved attitude, deg, and the tunnel's dynamic "
                  "pressure q, Pa, against run time, s; the holds' averaging windows shaded.",
                  fig)


def hold_points_section(record):
    """(HTML section, figures) of a test program's holds; (None, []) for a run without
    holds (a sine trajectory)."""
    rows = record.hold_rows()
    if not rows:
        return None, []
    acceptance = record.acceptance()
    pose_table = H.table(
        ["hold", "segment", "window (s)", "q (Pa)", "commanded", "mean achieved",
         "std over the window (largest)", "settling (s)", "attitude error max (deg)",
         "position error max (mm)", "reached"], pose_rows(rows), table_id="hold-poses",
        numeric_columns=(3, 7, 8, 9))
    headers = ["hold", "alpha (deg)", "beta (deg)"]
    for _, label in SHOWN_COEFFICIENTS:
        headers += [f"{label} applied", f"{label} estimated", f"{label} difference"]
    coefficients = H.table(headers, coefficient_rows(rows), table_id="hold-coefficients",
                           numeric_columns=tuple(range(1, len(headers))))
    figures = [coefficient_figure(record, rows), angle_and_pressure_figure(record, rows)]
    parts = [f"<p>Each hold of the program, measured from the log over its averaging "
             f"window. Settling: from the hold's start until the attitude error stays within "
             f"{acceptance.hold_attitude_error_max_deg:g} deg (n/a: it never does).</p>",
             pose_table,
             "<p>The observer read as a balance (<code>/aero/estimated</code>) against the "
             "load the plant got (<code>/aero/applied</code>; a HIL log has none: the "
             "emulated rig keeps it), window means. "
             f'<span id="coefficient-accuracy">{H.escape(_accuracy_text(rows))}</span>.</p>',
             coefficients, *[H.figure(f) for f in figures]]
    return H.section("Hold points", *parts, section_id="hold-points-section"), figures
