"""The figure of ``wdpr-hil check-host``: the host's wake-up latency histogram with the
bus file's watchdogs and the recommended one (for a report; ``check-host --out``)."""

import numpy as np

from wdpr_hil.report.drawing import BOUND_STYLE, finish, new_figure

# Style of the recommended watchdog's line.
RECOMMENDED_STYLE = dict(color="tab:green", linestyle="-.", linewidth=1.0)


def host_latency_figure(histogram, check):
    """The latency histogram (log count over log latency) with each watchdog drawn at the
    latency that outlasts it (``W - P``) and the recommended watchdog's.

    Parameters
    ----------
    histogram : wdpr_hil.runs.cyclictest.LatencyHistogram
    check : wdpr_hil.runs.host_check.HostCheck

    Returns
    -------
    wdpr_hil.report.drawing.ReportFigure
    """
    fig, (ax,) = new_figure(height_in=3.6, time_axis=False)
    latencies = np.flatnonzero(histogram.counts)
    # points, not a line: most 1-us bins of the tail are empty
    ax.plot(np.maximum(latencies, 1), histogram.counts[latencies], ".", markersize=3,
            label=f"wake-ups ({check.wakeups:,})")
    if histogram.overflows:
        ax.plot([histogram.max_us], [histogram.overflows], "v", color="tab:orange",
                label=f"{histogram.overflows} beyond the histogram (at the maximum)")
    names = {}   # watchdogs of one length share a line
    for watchdog in check.watchdogs:
        names.setdefault(watchdog.seconds, []).append(watchdog.name)
    for seconds, who in names.items():
        at_us = max((seconds - check.period_s) * 1e6, 1.0)
        ax.axvline(at_us, **BOUND_STYLE)
        ax.annotate(f"{', '.join(who)} {seconds * 1e3:g} ms", (at_us, 1), rotation=90,
                    fontsize="x-small", va="bottom", ha="right")
    recommended_us = (check.recommended_s - check.period_s) * 1e6
    ax.axvline(recommended_us, **RECOMMENDED_STYLE,
               label=f"recommended watchdog {check.recommended_s * 1e3:g} ms")
    ax.axvline(check.max_us, color="k", linewidth=0.8, label=f"max {check.max_us:g} us")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wake-up latency (us); a watchdog W is drawn at W - period")
    ax.set_ylabel("wake-ups per 1-us bin")
    return finish("host_latency", "Wake-up latency of the host (cyclictest)",
                  f"cyclictest at a period of {check.period_s * 1e3:g} ms: "
                  f"p99 {check.quantiles_us['p99']:g} us, p99.9 {check.quantiles_us['p99.9']:g} "
                  f"us, max {check.max_us:g} us.", fig)
