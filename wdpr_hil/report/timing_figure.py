"""The timing of a paced HIL run in its report: the host's and the harness's wake-up
latency histograms on one axis, and their figures side by side (``summary.json``'s
``timing``, :mod:`wdpr_hil.runs.loop_timing`)."""

import numpy as np

from wdpr_hil.report.drawing import finish, new_figure

SIDES = (("host", "host (cyclictest)", "tab:gray"), ("harness", "harness (control period "
                                                                 "starts)", "tab:blue"))
# The rows of the side-by-side table: (label, key of the side's figures, quantile or None).
ROWS = [("wake-ups", "wakeups", None)] + [
    (f"wake-up latency {q} (us)", "wake_up_latency_us", q)
    for q in ("p50", "p99", "p99.9", "p99.99", "max")] + [
    ("late periods (later than one period)", "late_periods", None),
    ("longest gap (ms)", "longest_gap_s", None),
    ("period jitter p99 (us)", "period_jitter_us", "p99"),
    ("period jitter max (us)", "period_jitter_us", "max")]


def timing_rows(timing):
    """(label, host, harness) rows of the table; a side not measured gives its reason."""
    rows = []
    for label, key, q in ROWS:
        cells = []
        for side, _, _ in SIDES:
            entry = timing.get(side) or {}
            if not entry.get("measured"):
                cells.append(f"not measured: {entry.get('reason', '')}" if not rows else "")
                continue
            value = entry.get(key)
            if q is not None:
                value = None if value is None else value.get(q)
            if key == "longest_gap_s" and value is not None:
                value = value * 1e3
            cells.append("n/a" if value is None else f"{value:,.4g}")
        rows.append((label, *cells))
    return rows


def timing_figure(timing):
    """Both wake-up latency histograms (log count over log latency) on one axis, with the
    period marked; None when neither side was measured.

    Parameters
    ----------
    timing : dict
        ``summary.json``'s ``timing``.

    Returns
    -------
    wdpr_hil.report.drawing.ReportFigure or None
    """
    measured = [(side, label, color) for side, label, color in SIDES
                if (timing.get(side) or {}).get("measured")]
    if not measured:
        return None
    period_us = timing["period_s"] * 1e6
    fig, (ax,) = new_figure(height_in=3.6, time_axis=False)
    for side, label, color in measured:
        entry = timing[side]
        latency = np.maximum(np.asarray(entry["histogram"]["latency_us"], float), 1.0)
        counts = np.asarray(entry["histogram"]["count"], float)
        q = entry["wake_up_latency_us"]
        ax.plot(latency, counts, ".", markersize=3, color=color,
                label=f"{label}: p99 {q['p99']:.0f} us, max {q['max']:.0f} us")
    ax.axvline(period_us, color="k", linestyle="--", linewidth=0.8,
               label=f"one period ({period_us:g} us)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wake-up latency (us)")
    ax.set_ylabel("wake-ups per 1-us bin")
    host = timing.get("host") or {}
    where = (f"the host measured {host.get('placement')} on CPU {host.get('cpu')}"
             if host.get("measured") else f"the host not measured ({host.get('reason')})")
    return finish("timing_wake_up_latency", "Wake-up latency: the host and the harness",
                  "How late each wake-up came against its schedule: cyclictest's thread "
                  "(the host) and each control period's start (the harness); "
                  f"{where}. The harness's share is the difference.", fig)
