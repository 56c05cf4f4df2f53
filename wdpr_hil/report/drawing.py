"""Drawing helpers of the report figures: logged signals onto matplotlib axes, to PNG.

Figures are drawn with matplotlib's object API (no pyplot, so no global
backend state).  Every trace drawn from the log is tagged with its source,
``"/topic.field"``, and kept (thinned) in the :class:`ReportFigure`, so a
test or a reader can check exactly which logged signal a figure shows.
"""

import dataclasses
import io

import numpy as np
from matplotlib.figure import Figure

WIDTH_IN = 9.0          # figure width, in
DPI = 100               # PNG resolution, dots per inch
MAX_PLOT_POINTS = 3000  # longer traces are drawn as their min/max envelope per bin
BOUND_STYLE = dict(color="tab:red", linestyle="--", linewidth=1.0)
# No signal of the rig reaches this in SI units (N, N m, m, rad, rad/s) unless the run
# blew up; such panels are drawn saturated, on a symmetric log scale.
DIVERGED_MAGNITUDE = 1e6


@dataclasses.dataclass
class DrawnTrace:
    """One trace of a figure, as drawn.

    Attributes
    ----------
    source : str
        The logged signal, ``"/topic.field"``.
    scale : float
        Factor from the logged unit to the drawn one (e.g. 1e3 for m -> mm).
    t : numpy.ndarray
        Times drawn, s (thinned by :func:`envelope`).
    y : numpy.ndarray
        Values drawn, in the axis' unit.
    """

    source: str
    scale: float
    t: np.ndarray
    y: np.ndarray


@dataclasses.dataclass
class ReportFigure:
    """One figure of a report.

    Attributes
    ----------
    slug : str
        Identifier (HTML id and PNG file name), e.g. ``"fig13_pose_tracking"``.
    title : str
        Heading, with the paper figure it stands for.
    caption : str
        What is drawn, with units.
    png : bytes
        The image.
    traces : list of DrawnTrace
        The logged signals drawn (lines and histograms).
    """

    slug: str
    title: str
    caption: str
    png: bytes
    traces: list = dataclasses.field(default_factory=list, repr=False)

    @property
    def sources(self):
        """The logged signals drawn, ``"/topic.field"``, in drawing order, once each."""
        return list(dict.fromkeys(t.source for t in self.traces))


def new_figure(rows=1, cols=1, height_in=3.0, time_axis=True):
    """(Figure, flat array of axes): grid, fixed margins and, with ``time_axis``, one
    shared time axis labelled t (s) (else each panel its own x axis)."""
    # Fixed margins: matplotlib's constrained layout took half the drawing time.
    fig = Figure(figsize=(WIDTH_IN, height_in), dpi=DPI)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.97, bottom=0.45 / height_in + 0.05,
                        hspace=0.25, wspace=0.28)
    axes = fig.subplots(rows, cols, sharex=time_axis, squeeze=False)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    for ax in axes[-1] if time_axis else ():
        ax.set_xlabel("t (s)")
    fig.wdpr_traces = []
    return fig, axes.ravel()


def envelope(t, y, max_points=MAX_PLOT_POINTS):
    """(t, y) thinned for drawing.

    Parameters
    ----------
    t, y : array_like
        (n,) times, s, and values.
    max_points : int
        Above this many samples, each of ``max_points / 2`` equal bins is drawn as
        its min and its max, in time order, so every peak survives.

    Returns
    -------
    t, y : numpy.ndarray
        At most ``max_points`` samples; bins holding no finite value are left out.
    """
    t, y = np.asarray(t), np.asarray(y, dtype=float)
    n = t.size
    if n <= max_points:
        return t, y
    bins = max_points // 2
    width = -(-n // bins)
    padded = np.full(bins * width, np.nan)
    padded[:n] = y
    rows = padded.reshape(bins, width)
    finite = np.isfinite(rows)
    keep = finite.any(axis=1)
    lo = np.argmin(np.where(finite, rows, np.inf), axis=1)
    hi = np.argmax(np.where(finite, rows, -np.inf), axis=1)
    start = np.arange(bins) * width
    picks = np.sort(np.stack([start + lo, start + hi], axis=1)[keep], axis=1).ravel()
    return t[picks], y[picks]


def legend_label(text):
    """``text`` as matplotlib shows it literally: no mathtext, not hidden by a leading _."""
    text = str(text).replace("$", r"\$")
    return " " + text if text.startswith("_") else text


def plot_values(ax, t, y, source, *style, scale=1.0, label=None, **kwargs):
    """Draw (t, scale * y) on ``ax``, thinned, and remember it as ``source``."""
    t_d, y_d = envelope(t, scale * np.asarray(y, dtype=float))
    ax.plot(t_d, y_d, *style, label=None if label is None else legend_label(label), **kwargs)
    ax.figure.wdpr_traces.append(DrawnTrace(source, scale, t_d, y_d))


def trace(ax, record, topic, field, *style, scale=1.0, t_from=None, **kwargs):
    """Draw the logged ``topic.field`` of ``record`` (times >= ``t_from`` when given)."""
    t = record.times(topic)
    y = record.series(topic, field)
    if t_from is not None:
        keep = t >= t_from - 1e-9
        t, y = t[keep], y[keep]
    plot_values(ax, t, y, f"{topic}.{field}", *style, scale=scale, **kwargs)


def histogram(ax, values, source, **kwargs):
    """A histogram of ``values`` (NaN left out), remembered as ``source``."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    ax.hist(values, **kwargs)
    ax.figure.wdpr_traces.append(DrawnTrace(source, 1.0, np.zeros(0), values))


def bounds(ax, limit, label=None):
    """Dashed +-limit lines."""
    ax.axhline(limit, label=None if label is None else legend_label(label), **BOUND_STYLE)
    ax.axhline(-limit, **BOUND_STYLE)


def show_divergence(ax):
    """Keep a diverging trace from flattening the rest of a panel.

    When a panel's traces exceed ``DIVERGED_MAGNITUDE``, they are drawn
    saturated at +-``DIVERGED_MAGNITUDE`` on a symmetric-log y axis (linear
    up to the 99th percentile of the values below that magnitude), and the
    panel says how far the values really went.
    """
    lines = [line for line in ax.get_lines() if len(line.get_ydata()) > 2]
    peak = 0.0
    for line in lines:
        y = np.abs(np.asarray(line.get_ydata(), dtype=float))
        y = y[np.isfinite(y)]
        peak = max(peak, y.max() if y.size else 0.0)
    if peak <= DIVERGED_MAGNITUDE:
        return
    sane = []
    for line in lines:
        y = np.asarray(line.get_ydata(), dtype=float)
        sane.append(np.abs(y[np.isfinite(y) & (np.abs(y) <= DIVERGED_MAGNITUDE)]))
        line.set_ydata(np.clip(y, -DIVERGED_MAGNITUDE, DIVERGED_MAGNITUDE))
    sane = np.concatenate(sane)
    linthresh = max(np.percentile(sane, 99) if sane.size else 1.0, 1e-9)
    with np.errstate(over="ignore", invalid="ignore"):  # autoscale of the old limits
        ax.set_yscale("symlog", linthresh=linthresh)
        ax.set_ylim(-2 * DIVERGED_MAGNITUDE, 2 * DIVERGED_MAGNITUDE)
    ax.text(0.01, 0.03, f"diverged: |values| reach {peak:.3g}, drawn saturated at "
            f"{DIVERGED_MAGNITUDE:.0e}", transform=ax.transAxes, fontsize="small",
            color="tab:red")


def note_if_empty(ax, text):
    """Write ``text`` across a panel that has no trace with data."""
    if not any(len(line.get_ydata()) > 2 for line in ax.get_lines()):
        ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
                color="0.4")


def finish(slug, title, caption, fig):
    """The :class:`ReportFigure` of ``fig``: divergence shown, legends drawn, PNG."""
    for ax in fig.axes:
        show_divergence(ax)
        handles, _ = ax.get_legend_handles_labels()
        if handles and ax.get_legend() is None:
            ax.legend(loc="best", fontsize="small")
    buffer = io.BytesIO()
    # No software/date metadata: the same log gives the same bytes.
    with np.errstate(over="ignore", invalid="ignore"):  # symlog ticks of a diverged run
        fig.savefig(buffer, format="png", metadata={"Software": None})
    return ReportFigure(slug=slug, title=title, caption=caption, png=buffer.getvalue(),
                        traces=fig.wdpr_traces)
