"""The CAN bus figures of a HIL run report: period jitter and round trip, the link over time."""

import numpy as np

from wdpr_hil.report.drawing import BOUND_STYLE, finish, histogram, new_figure, plot_values, trace

LINK = "/bus/link_status"


def bus_figures(record):
    """The period-jitter and round-trip histograms and the link over time of a HIL run
    (list of ReportFigure; empty for a log without ``/bus/link_status``)."""
    if not record.has(LINK):
        return []
    period = record.summary["control_period_s"]
    mode = (record.bus or {}).get("mode", "")
    fig, axes = new_figure(1, 2, height_in=3.2, time_axis=False)
    for ax in axes:
        ax.set_yscale("log")
    jitter_ms = 1e3 * (record.series(LINK, "period_wall_s") - period)
    histogram(axes[0], jitter_ms, f"{LINK}.period_wall_s", bins=60, color="tab:blue")
    axes[0].set_xlabel("host period - nominal (ms)")
    axes[0].set_ylabel("periods")
    finite = jitter_ms[np.isfinite(jitter_ms)]
    if finite.size:
        low, high = np.percentile(finite, [1, 99])
        axes[0].axvline(low, **BOUND_STYLE,
                        label=f"1st / 99th percentile: {low:.3g} / {high:.3g} ms")
        axes[0].axvline(high, **BOUND_STYLE)
    histogram(axes[1], 1e3 * record.series(LINK, "round_trip_s"), f"{LINK}.round_trip_s",
              bins=60, color="tab:green")
    axes[1].set_xlabel("command -> feedback round trip (ms)")
    paced = ("paced to the wall clock" if mode == "paced" else
             "lock-step: the loop waits for the rig, so the period shows how fast it ran")
    figs = [finish("bus_period_jitter", "Control period jitter and round trip",
                   f"Wall-clock host period minus the nominal {period * 1e3:g} ms ({paced}), "
                   "and the command-to-feedback round trip, ms.", fig)]

    fig, axes = new_figure(2, 1, height_in=4.2)
    fresh = record.series(LINK, "fresh")
    plot_values(axes[0], record.times(LINK), np.cumsum(fresh < 0.5), f"{LINK}.fresh",
                label="periods without fresh feedback")
    trace(axes[0], record, LINK, "rig_commands_lost", label="commands the rig lost")
    axes[0].set_ylabel("count")
    residual = np.maximum(record.series(LINK, "pose_residual_m"), 1e-12)
    plot_values(axes[1], record.times(LINK), residual, f"{LINK}.pose_residual_m")
    axes[1].set_yscale("log")
    axes[1].set_ylabel("FK residual (m)")
    figs.append(finish("bus_link_over_time", "The link over time",
                       "Cumulative periods without fresh feedback and commands lost by the "
                       "rig; residual of the encoder forward kinematics, m.", fig))
    return figs
