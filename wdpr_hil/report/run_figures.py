"""The figures of a run report: the paper's Figures 13-17 (pitch test) and 3-11 (simulation).

Each function takes a :class:`wdpr_hil.runs.record.RunRecord` and returns a
list of :class:`wdpr_hil.report.drawing.ReportFigure`; every trace is a
logged ``/topic.field`` (see ``ReportFigure.sources``).
"""

import numpy as np

from wdpr_hil.report.drawing import bounds, finish, new_figure, note_if_empty, trace
from wdpr_hil.log.channels import D_FIELDS, POSE_FIELDS, POSE_RATE_FIELDS
from wdpr_hil.runs.summary import AXES

AXIS_LABELS = {"x_m": "x", "y_m": "y", "z_m": "z", "roll_deg": "roll", "pitch_deg": "pitch",
               "yaw_deg": "yaw"}
RAD_TO_DEG = float(np.degrees(1.0))
MM = [1e3, 1e3, 1e3, 1.0, 1.0, 1.0]                          # m -> mm, angles as logged
MM_DEG = [1e3, 1e3, 1e3, RAD_TO_DEG, RAD_TO_DEG, RAD_TO_DEG]  # m -> mm, rad -> deg
ONE = [1.0] * 6


def _pose_kind(record):
    return "encoder pose by forward kinematics" if record.target == "hil" else "plant pose"


def settle_shade(ax, record, label="not judged"):
    """Grey the start of the run that the criteria do not judge (up to the run's end)."""
    settle = record.summary["settle_s"]
    end = record.summary["simulated_s"]
    if settle > 0:
        ax.axvspan(0.0, min(settle, end), color="0.9", zorder=0, label=label)


def error_against_bound(whole, judged, record, topic, field, ylabel, bound, unit):
    """An error with its +-bound: over the whole run (the unjudged start greyed) on
    ``whole``, and from the settle time on, where the bound applies, on ``judged``."""
    settle = record.summary["settle_s"]
    settle_shade(whole, record)
    trace(whole, record, topic, field, label="error")
    bounds(whole, bound, f"+-{bound:g} {unit} (limit)")
    whole.set_ylabel(ylabel)
    trace(judged, record, topic, field, t_from=settle, label=f"error from {settle:g} s")
    bounds(judged, bound)
    judged.set_ylabel(f"from {settle:g} s ({unit})")
    note_if_empty(judged, f"nothing judged: the run ended at "
                          f"{record.summary['simulated_s']:g} s, before {settle:g} s")


# --------------------------------------------------------------- pitch test (Figs 13-17)
def pitch_test_figures(record):
    """The counterparts of the paper's Figures 13-17 (list of ReportFigure)."""
    criteria = {c["id"]: c for c in record.criteria()}
    pitch_bound = criteria["pitch_error"]["limit"]
    speed_bound = criteria["motor1_velocity_error"]["limit"]
    rated = criteria["torque"]["limit"]
    settle = record.summary["settle_s"]
    figs = []

    fig, (ax,) = new_figure()
    trace(ax, record, "/pose/desired", "pitch_rad", "k--", scale=RAD_TO_DEG, label="desired")
    trace(ax, record, "/pose/actual", "pitch_rad", scale=RAD_TO_DEG,
          label=f"actual ({_pose_kind(record)})")
    ax.set_ylabel("pitch (deg)")
    figs.append(finish("fig13_pose_tracking", "Pose tracking (paper Figure 13)",
                       f"Pitch angle, desired and actual ({_pose_kind(record)}), deg.", fig))

    fig, axes = new_figure(4, 1, height_in=7.5)
    error_against_bound(axes[0], axes[1], record, "/pose_error", "pitch_deg",
                        "pitch error (deg)", pitch_bound, "deg")
    for field in ("roll_deg", "yaw_deg"):
        trace(axes[2], record, "/pose_error", field, label=AXIS_LABELS[field])
    axes[2].set_ylabel("roll, yaw (deg)")
    for field in ("x_m", "y_m", "z_m"):
        trace(axes[3], record, "/pose_error", field, scale=1e3, label=AXIS_LABELS[field])
    axes[3].set_ylabel("position (mm)")
    figs.append(finish(
        "fig14_pose_error", "Pose tracking error (paper Figure 14)",
        f"X - X_d: pitch with the +-{pitch_bound:g} deg limit, over the whole run and over "
        f"the judged part (from {settle:g} s); roll and yaw in deg, position in mm.", fig))

    fig, (ax,) = new_figure()
    trace(ax, record, "/motor/velocity_theoretical", "motor1_rad_s", "k--",
          label="theoretical -(1/mu) J G X_d_dot")
    trace(ax, record, "/motor/velocity", "motor1_rad_s", label="actual (encoder)")
    ax.set_ylabel("motor #1 speed (rad/s)")
    figs.append(finish("fig15_motor1_velocity",
                       "Actual angular velocity of motor #1 (paper Figure 15)",
                       "Motor #1 encoder speed against the speed the desired motion needs "
                       "on rigid wires, rad/s.", fig))

    fig, axes = new_figure(2, 1, height_in=4.8)
    error_against_bound(axes[0], axes[1], record, "/motor/velocity_error", "motor1_rad_s",
                        "motor #1 error (rad/s)", speed_bound, "rad/s")
    figs.append(finish("fig16_motor1_velocity_error",
                       "Error of motor #1 angular velocity (paper Figure 16)",
                       f"Encoder speed minus theoretical speed, rad/s, with the +-"
                       f"{speed_bound:g} rad/s limit, over the whole run and over the "
                       "judged part.", fig))

    fig, (ax,) = new_figure()
    trace(ax, record, "/motor/torque_command", "motor1_N_m", color="0.6", linewidth=0.8,
          label="commanded")
    trace(ax, record, "/motor/torque_applied", "motor1_N_m", label="applied")
    bounds(ax, rated, f"+-{rated:g} N m (rated)")
    ax.set_ylabel("motor #1 torque (N m)")
    figs.append(finish("fig17_motor1_torque", "Output torque of motor #1 (paper Figure 17)",
                       f"Torque commanded and applied by drive #1, N m, against the rated "
                       f"{rated:g} N m.", fig))
    return figs


# --------------------------------------------------------------- simulation (Figs 3-11)
def six_panels(record, series, units, slug, title, caption, panel_bounds=None):
    """Six panels, position left and attitude right.

    ``series``: (label, topic, 6 fields, 6 scales, line style) per trace set;
    ``units``: the 6 drawn units; ``panel_bounds`` (optional): (6 bounds in the drawn
    units, label), drawn as dashed +-lines on each panel (labelled on the x and roll
    panels), with the start the criteria do not judge greyed.
    """
    fig, axes = new_figure(3, 2, height_in=6.5)
    order = [0, 3, 1, 4, 2, 5]  # left column position, right column attitude
    for panel, axis in zip(axes, order):
        for label, topic, fields, scales, style in series:
            trace(panel, record, topic, fields[axis], style, scale=scales[axis],
                  label=label if len(series) > 1 and axis == 0 else None)
        if panel_bounds is not None:
            values, label = panel_bounds
            settle_shade(panel, record, "not judged" if axis == 0 else None)
            bounds(panel, values[axis],
                   f"{label}: +-{values[axis]:.3g} {units[axis]}" if axis in (0, 3) else None)
        panel.set_ylabel(f"{AXIS_LABELS[AXES[axis]]} ({units[axis]})")
    return finish(slug, title, caption, fig)


def eight_lines(record, topic, unit, slug, title, caption, levels=()):
    """One panel with the 8 motors' or wires' fields of ``topic`` and labelled levels."""
    fig, (ax,) = new_figure(height_in=3.6)
    names, _ = record.columns(topic)
    for i, name in enumerate(names):
        trace(ax, record, topic, name, linewidth=0.9, label=f"#{i + 1}")
    for level, label in levels:
        ax.axhline(level, label=label, color="tab:red", linestyle="--", linewidth=1.0)
    ax.set_ylabel(f"({unit})")
    ax.legend(loc="best", ncol=5, fontsize="small")
    return finish(slug, title, caption, fig)


POSE_UNITS = ["mm", "mm", "mm", "deg", "deg", "deg"]           # Figures 3 and 4
RATE_UNITS = ["mm/s", "mm/s", "mm/s", "rad/s", "rad/s", "rad/s"]  # Figures 5 and 6
D_UNITS = ["N m"] * 3 + ["N m^2"] * 3                           # Figures 7 and 8


def simulation_figures(record, panel_bounds=None):
    """The counterparts of the paper's Figures 3-11 (list of ReportFigure); a
    figure whose signals the log lacks (a rig measures no wire lengths) is left out.

    ``panel_bounds`` (optional) maps the slug of a six-panel figure
    (``fig04_pose_error``, ``fig06_pose_speed_error``, ``fig08_disturbance_error``) to
    the bounds :func:`six_panels` draws on it, in the figure's units
    (:data:`POSE_UNITS`, :data:`RATE_UNITS`, :data:`D_UNITS`).
    """
    pose_units, rate_units, d_units = POSE_UNITS, RATE_UNITS, D_UNITS
    drawn = panel_bounds or {}
    kind = _pose_kind(record)
    figs = [
        six_panels(record, [("desired", "/pose/desired", POSE_FIELDS, MM_DEG, "k--"),
                            ("actual", "/pose/actual", POSE_FIELDS, MM_DEG, "-")],
                   pose_units, "fig03_pose", "Pose (paper Figure 3)",
                   f"Desired and actual ({kind}) pose: position in mm, ZYX angles in deg."),
        six_panels(record, [("error", "/pose_error", list(AXES), MM, "-")], pose_units,
                   "fig04_pose_error", "Pose error (paper Figure 4)",
                   "X - X_d: position in mm, angles in deg.",
                   drawn.get("fig04_pose_error")),
        six_panels(record, [("desired", "/pose_rate/desired", POSE_RATE_FIELDS, MM, "k--"),
                            ("actual", "/pose_rate/actual", POSE_RATE_FIELDS, MM, "-")],
                   rate_units, "fig05_pose_speed", "Pose speed (paper Figure 5)",
                   "Desired and actual X_dot: mm/s and rad/s (ZYX angle rates)."),
        six_panels(record, [("error", "/pose_rate_error", POSE_RATE_FIELDS, MM, "-")],
                   rate_units, "fig06_pose_speed_error", "Pose speed error (paper Figure 6)",
                   "X_dot - X_d_dot: mm/s and rad/s.", drawn.get("fig06_pose_speed_error")),
        six_panels(record, [("D (eq. 17, from the pose)", "/disturbance/actual", D_FIELDS, ONE,
                             "k-"),
                            ("D_hat (observer)", "/disturbance/estimate", D_FIELDS, ONE, "-")],
                   d_units, "fig07_disturbance",
                   "Disturbance and its estimate (paper Figure 7)",
                   "Lumped disturbance of eq. (17), one component per pose coordinate (the "
                   "pose equation is scaled by the drum radius mu: N m for x, y, z, N m^2 "
                   "for the angles), as the logged pose realised it (accelerations by "
                   "differences, so noisy), and the observer's estimate."),
        six_panels(record, [("D - D_hat", "/disturbance/estimation_error", D_FIELDS, ONE,
                             "-")],
                   d_units, "fig08_disturbance_error",
                   "Disturbance estimation error (paper Figure 8)", "D - D_hat.",
                   drawn.get("fig08_disturbance_error")),
    ]
    rated = next(c["limit"] for c in record.criteria() if c["id"] == "torque")
    figs.append(eight_lines(record, "/motor/torque_applied", "N m", "fig09_motor_torques",
                            "Control input of the motors (paper Figure 9)",
                            f"Torques the 8 drives apply, N m; rated +-{rated:g} N m.",
                            levels=[(rated, "rated"), (-rated, None)]))
    tension_topic = record.tension_topic()
    t_min, t_max = record.summary["tension_min_limit_N"], record.summary["tension_max_limit_N"]
    levels = [(t_min, "T_min"), (t_max, "T_max")]
    tensions = record.columns(tension_topic)[1]
    tensions = tensions[np.isfinite(tensions)]
    pushing = tensions.size > 0 and tensions.min() < 0.0   # rigid bilateral wires push
    if pushing:
        levels.append((0.0, "0 N"))
    figs.append(eight_lines(
        record, tension_topic, "N", "fig10_wire_tensions", "Wire tension (paper Figure 10)",
        ("Plant wire tensions" if tension_topic == "/wire/tension" else
         "Commanded wire tensions (the rig has no tension sensors)")
        + f", N; T_min {t_min:g} N and T_max {t_max:g} N"
        + ("; below 0 N a wire pushes." if pushing else "."),
        levels=levels))
    if record.has("/wire/length"):
        figs.append(eight_lines(record, "/wire/length", "m", "fig11_wire_lengths",
                                "Wire length (paper Figure 11)",
                                "Geometric wire lengths |A_i B_i|, m."))
    return figs
