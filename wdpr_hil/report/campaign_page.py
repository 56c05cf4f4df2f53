"""The table and summary page of a robustness campaign: ``DIR/runs.csv``, ``DIR/index.html``.

Built from the campaign's records alone: the campaign dict (``DIR/campaign.json``)
and one record per finished run (``DIR/runs/run_NNNNN.json``); runs an
interrupted campaign did not finish are simply absent and reported as such.

Values that are None or not finite are shown as "n/a" and left out of every
statistic and figure; the run still counts as a failure of the criteria it failed.

Worst runs
----------
The runs are ranked, worst first, by:

1. status: crashed, diverged, stopped, any other status, then completed;
2. failing before passing (this only splits the completed runs);
3. the largest ratio value / limit over the run's upper-bound criteria (every
   criterion with a positive numeric limit, except ``completed`` and the floors of
   :data:`FLOOR_CRITERIA`); a value that is None or not finite counts as an infinite
   ratio, and a run with no such criterion (a crash) as none;
4. the run index.

The page lists the first :data:`WORST_RUNS` of them.
"""

import csv
import math
from pathlib import Path

import numpy as np

from wdpr_hil.report import html as H
from wdpr_hil.report.drawing import BOUND_STYLE, finish, histogram, legend_label, new_figure
from wdpr_hil.report.run_page import write_page

WORST_RUNS = 5                      # how many of the worst runs the page details
STATUS_RANK = {"crashed": 0, "diverged": 1, "stopped": 2, "completed": 4}
OTHER_STATUS_RANK = 3               # a status not above, between stopped and completed
FLOOR_CRITERIA = ("tension_min",)   # criteria whose value must stay above the limit
# The outcome rows of the status table: (label, status, verdict or None for either).
OUTCOMES = [("completed, pass", "completed", True), ("completed, fail", "completed", False),
            ("diverged", "diverged", None), ("stopped", "stopped", None),
            ("crashed", "crashed", None)]
# The histograms: (criterion id, figure slug, title).
HISTOGRAMS = [("pitch_error", "hist_pitch_error", "Pitch error max"),
              ("motor1_velocity_error", "hist_motor1_velocity_error",
               "Motor #1 velocity error max"),
              ("torque", "hist_torque", "|torque| max"),
              ("tension_min", "hist_tension_min", "Tension min")]
HISTOGRAM_BINS = 20
WIDE_SPREAD = 100.0   # positive values spanning more than this max/min ratio: log axis
SCATTER_COLUMNS = 3
SCATTER_ROW_IN = 2.3  # height of a row of scatter panels, in
PASS_COLOUR, FAIL_COLOUR = "tab:green", "tab:red"
# The campaign keys the identity table names first: (key, label); the files' SHA-256
# are shown beside them, every other key after them, by its name.
IDENTITY_KEYS = [("name", "campaign"), ("campaign_file", "campaign file"), ("seed", "seed"),
                 ("samples", "samples"), ("rig", "rig file"), ("gains", "gains"),
                 ("gain_sets", "gain sets"), ("observer_pairs", "observer pairs (with / without)"),
                 ("trajectory", "trajectory"), ("acceptance", "acceptance"),
                 ("duration_s", "duration of a run (s)"), ("wire_model", "wire model"),
                 ("preflight", "pre-flight check"), ("scheduler", "Dask scheduler"),
                 ("command", "command"), ("started_utc", "started (UTC)"),
                 ("compared_in", "compared with the other gain sets")]


# ---------------------------------------------------------------------------- run records
def is_number(value):
    """Whether ``value`` is a finite int or float (not a bool, not None)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def sorted_runs(runs):
    """The run records in index order."""
    return sorted(runs, key=lambda r: r["index"])


def flatten(name, value):
    """[(name, value)] of one parameter, lists spread as ``name[0]``, ``name[1]``, ...
    (nested lists as ``name[0][1]``)."""
    if isinstance(value, (list, tuple)):
        return [pair for i, v in enumerate(value) for pair in flatten(f"{name}[{i}]", v)]
    return [(name, value)]


def flat_parameters(run):
    """{flattened parameter name: value} of a run record."""
    return dict(pair for name, value in (run.get("parameters") or {}).items()
                for pair in flatten(name, value))


def ordered_union(lists):
    """The items of ``lists``, each once, in order of first appearance."""
    return list(dict.fromkeys(item for items in lists for item in items))


def criteria_by_id(run):
    """{criterion id: criterion} of a run record (empty for a crash)."""
    return {c["id"]: c for c in run.get("criteria") or []}


def parameter_names(runs):
    """The flattened parameter names of ``runs``, in order of first appearance."""
    return ordered_union(flat_parameters(r) for r in sorted_runs(runs))


def criterion_ids(runs):
    """The criterion ids of ``runs``, in order of first appearance."""
    return ordered_union(criteria_by_id(r) for r in sorted_runs(runs))


# ------------------------------------------------------------------------------- CSV table
def csv_cell(value):
    """A value as the CSV holds it: empty for None, ``repr`` precision for floats."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


# The run table's columns of the drawn plant's pre-flight check: (column, entry key).
PLANT_PREFLIGHT_COLUMNS = (("plant_preflight_pass", "pass"),
                           ("plant_preflight_failed", "failed"),
                           ("plant_wrench_infeasible_fraction", "wrench_infeasible_fraction"),
                           ("plant_tension_margin_min_N", "tension_margin_min_N"))


def runs_table_header(runs):
    """The CSV columns: index, gains (the run's gain set), status, pass, stop_reason,
    the drawn plant's pre-flight
    check (:data:`PLANT_PREFLIGHT_COLUMNS`), the parameters, ``<id>`` and ``<id>_pass``
    of every criterion, simulated_s, wall_time_s, worker, reproduce."""
    criteria = [col for ident in criterion_ids(runs) for col in (ident, f"{ident}_pass")]
    header = (["index", "gains", "status", "pass", "stop_reason"]
              + [column for column, _ in PLANT_PREFLIGHT_COLUMNS] + parameter_names(runs)
              + criteria + ["simulated_s", "wall_time_s", "worker", "reproduce"])
    clashes = sorted({c for c in header if header.count(c) > 1})
    if clashes:
        raise ValueError(f"campaign table: column names used twice: {', '.join(clashes)}")
    return header


def runs_table_row(run):
    """{column: value} of one run record (see :func:`runs_table_header`)."""
    row = {key: run.get(key) for key in ("index", "gains", "status", "pass", "stop_reason",
                                         "simulated_s", "wall_time_s", "worker", "reproduce")}
    check = run.get("plant_preflight") or {}
    for column, key in PLANT_PREFLIGHT_COLUMNS:
        value = check.get(key)
        row[column] = " ".join(value) if isinstance(value, list) else value
    row.update(flat_parameters(run))
    for ident, c in criteria_by_id(run).items():
        row[ident], row[f"{ident}_pass"] = c.get("value"), c.get("pass")
    return row


def write_runs_table(runs, path):
    """Write the table of every run, one row per run in index order (runs of several
    gain sets: by index, then in the order given).

    Parameters
    ----------
    runs : list of dict
        The run records.
    path : str or pathlib.Path
        The CSV file to write.

    Returns
    -------
    pathlib.Path
        ``path``.  Columns: see :func:`runs_table_header`; a value a run does not
        have is empty; floats at full precision (times in s, parameters in the
        units their names state).
    """
    path = Path(path)
    header = runs_table_header(runs)
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=header)
        writer.writeheader()
        for run in sorted_runs(runs):
            writer.writerow({k: csv_cell(v) for k, v in runs_table_row(run).items()})
    return path


# ------------------------------------------------------------------------------ statistics
def outcome_counts(runs):
    """{outcome label: number of runs}: the rows of :data:`OUTCOMES`, then any other
    status by its name."""
    def outcome(run, status, verdict):
        return run["status"] == status and (verdict is None or bool(run["pass"]) == verdict)
    counts = {label: sum(outcome(r, status, verdict) for r in runs)
              for label, status, verdict in OUTCOMES}
    known = {status for _, status, _ in OUTCOMES}
    for status in distinct(r["status"] for r in sorted_runs(runs)):
        if status not in known:
            counts[status] = sum(r["status"] == status for r in runs)
    return counts


def missing_indices(campaign, runs):
    """The indices 0 .. samples - 1 that have no run record (sorted list)."""
    done = {r["index"] for r in runs}
    return [i for i in range(int(campaign.get("samples") or 0)) if i not in done]


def index_ranges(indices):
    """Sorted indices as text, runs of consecutive ones as ranges: ``"3, 7-9"``."""
    groups = []
    for i in indices:
        if groups and i == groups[-1][1] + 1:
            groups[-1][1] = i
        else:
            groups.append([i, i])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in groups)


def criterion_values(runs, ident):
    """(finite values, their runs) of criterion ``ident`` over ``runs``."""
    pairs = [(criteria_by_id(r)[ident]["value"], r) for r in runs
             if ident in criteria_by_id(r) and is_number(criteria_by_id(r)[ident]["value"])]
    return np.array([float(v) for v, _ in pairs]), [r for _, r in pairs]


def value_statistics(values):
    """{"min", "median", "p90", "max"} of finite ``values`` (NaN each when empty); p90 is
    numpy's linearly interpolated 90th percentile."""
    if len(values) == 0:
        return dict.fromkeys(("min", "median", "p90", "max"), float("nan"))
    return {"min": float(np.min(values)), "median": float(np.median(values)),
            "p90": float(np.percentile(values, 90)), "max": float(np.max(values))}


def distinct(items):
    """The distinct items (hashable), in order of first appearance."""
    return list(dict.fromkeys(items))


def criterion_limits(runs, ident, key="limit"):
    """The distinct ``key`` values (limit or paper_limit) of criterion ``ident``."""
    return distinct(criteria_by_id(r)[ident].get(key) for r in sorted_runs(runs)
                    if ident in criteria_by_id(r))


def limit_ratio(criterion):
    """value / limit of an upper-bound criterion (inf for a value that is None or not
    finite); None for ``completed``, the floors and criteria without a positive limit."""
    limit = criterion.get("limit")
    if criterion["id"] in FLOOR_CRITERIA or not is_number(limit) or limit <= 0:
        return None
    value = criterion.get("value")
    if isinstance(value, bool):
        return None
    return float(value) / limit if is_number(value) else math.inf


def worst_ratio(run):
    """(largest value / limit, its criterion id) of a run; (None, None) without any
    upper-bound criterion."""
    ratios = [(limit_ratio(c), ident) for ident, c in criteria_by_id(run).items()]
    ratios = [pair for pair in ratios if pair[0] is not None]
    return max(ratios, key=lambda p: p[0]) if ratios else (None, None)


def worst_run_key(run):
    """Sort key of the worst-run rule (see the module docstring): smaller is worse."""
    ratio, _ = worst_ratio(run)
    return (STATUS_RANK.get(run["status"], OTHER_STATUS_RANK), bool(run["pass"]),
            -(ratio if ratio is not None else -math.inf), run["index"])


def worst_runs(runs, count=WORST_RUNS):
    """The ``count`` worst runs, worst first (see the module docstring)."""
    return sorted(runs, key=worst_run_key)[:count]


def failures(runs, ident):
    """How many of ``runs`` fail criterion ``ident`` (runs without it not counted)."""
    return sum(not criteria_by_id(r)[ident]["pass"] for r in runs if ident in criteria_by_id(r))


def numeric_criteria(runs):
    """The criterion ids whose values are numbers (not the boolean ``completed``)."""
    return [i for i in criterion_ids(runs)
            if not any(isinstance(criteria_by_id(r).get(i, {}).get("value"), bool)
                       for r in runs)]


def most_failing_criterion(runs):
    """The numeric criterion failed by the most runs; ties (and a campaign without
    failures) go to the one with the largest value / limit, then to the first.
    None when no run has a numeric criterion."""
    def key(ident):
        ratios = [limit_ratio(criteria_by_id(r)[ident]) for r in runs
                  if ident in criteria_by_id(r)]
        ratios = [x for x in ratios if x is not None]
        return failures(runs, ident), max(ratios, default=-math.inf)
    idents = numeric_criteria(runs)
    return max(idents, key=key) if idents else None


# ------------------------------------------------------------------------------- figures
def criterion_label(runs, ident):
    """The criterion's name (the names it has over ``runs``, joined)."""
    return " / ".join(criterion_limits(runs, ident, key="name"))


def spread_axis(values):
    """(bin edges, log scale?) for ``values``: logarithmic when they are all positive and
    span more than :data:`WIDE_SPREAD` (a diverged run beside the others)."""
    if len(values) and np.all(values > 0) and values.max() > WIDE_SPREAD * values.min():
        return np.geomspace(values.min(), values.max(), HISTOGRAM_BINS + 1), True
    return np.histogram_bin_edges(values, bins=HISTOGRAM_BINS), False


def limit_lines(line, runs, ident, log_scale, labelled=True):
    """Draw each distinct limit of criterion ``ident`` with ``line`` (axvline/axhline),
    named in the legend when ``labelled``."""
    for limit in criterion_limits(runs, ident):
        if is_number(limit) and not (log_scale and limit <= 0):
            line(limit, label=legend_label(f"limit {limit:g}") if labelled else None,
                 **BOUND_STYLE)


def left_out_text(runs, ident, drawn):
    """Caption text on the runs of criterion ``ident`` not drawn (no finite value)."""
    judged = sum(ident in criteria_by_id(r) for r in runs)
    if judged <= drawn:
        return ""
    return f" {judged - drawn} run(s) with no finite value (n/a) left out."


def criterion_histogram(runs, ident, slug, title):
    """The histogram of criterion ``ident``'s values over the runs, completed runs and
    the others (diverged, stopped) apart, with the limit line (a ReportFigure)."""
    values, owners = criterion_values(runs, ident)
    fig, (ax,) = new_figure(height_in=3.0, time_axis=False)
    edges, log_scale = spread_axis(values)
    done = np.array([r["status"] == "completed" for r in owners], dtype=bool)
    for mask, label in ((done, "completed runs"), (~done, "diverged or stopped runs")):
        if mask.any():
            histogram(ax, values[mask], f"/runs.criteria.{ident}.value", bins=edges,
                      histtype="stepfilled", alpha=0.7, label=label)
    if log_scale:
        ax.set_xscale("log")
    limit_lines(ax.axvline, runs, ident, log_scale)
    if not len(values):
        ax.text(0.5, 0.5, "no finite value", transform=ax.transAxes, ha="center", color="0.4")
    ax.set_xlabel(criterion_label(runs, ident))
    ax.set_ylabel("runs")
    paper = [p for p in criterion_limits(runs, ident, "paper_limit") if p is not None]
    caption = (f"{title} of each run ({criterion_label(runs, ident)}), {len(values)} runs, "
               f"with the limit (dashed red)"
               + (f"; the paper's limit: {', '.join(f'{p:g}' for p in paper)}" if paper else "")
               + "." + (" Logarithmic axis: the values span more than a factor "
                        f"{WIDE_SPREAD:g}." if log_scale else "")
               + left_out_text(runs, ident, len(values)))
    return finish(slug, title, caption, fig)


def varying_parameters(runs):
    """(names of the numeric parameters that vary over the runs, names of the rest);
    seeds (``*_seed``) are not physical parameters and are left out of both."""
    varying, fixed = [], []
    for name in parameter_names(runs):
        if name.endswith("_seed"):
            continue
        values = {v for r in runs if is_number(v := flat_parameters(r).get(name))}
        (varying if len(values) > 1 else fixed).append(name)
    return varying, fixed


def scatter_panel(ax, runs, ident, name):
    """One panel: criterion ``ident``'s value against parameter ``name``, passing runs
    green, failing red, with the limit line."""
    values, owners = criterion_values(runs, ident)
    x = np.array([flat_parameters(r).get(name) for r in owners], dtype=object)
    keep = np.array([is_number(v) for v in x], dtype=bool)
    passed = np.array([criteria_by_id(r)[ident]["pass"] for r in owners], dtype=bool)
    for mask, colour in ((passed, PASS_COLOUR), (~passed, FAIL_COLOUR)):
        mask = mask & keep
        ax.scatter(x[mask].astype(float), values[mask], s=12, color=colour)
    _, log_scale = spread_axis(values)
    if log_scale:
        ax.set_yscale("log")
    limit_lines(ax.axhline, runs, ident, log_scale, labelled=False)
    ax.set_xlabel(name, fontsize="small")


def parameter_scatter(runs, ident):
    """The value of criterion ``ident`` against each varying parameter, one panel each
    (a ReportFigure), or None without any varying parameter."""
    varying, fixed = varying_parameters(runs)
    if not varying:
        return None
    rows = -(-len(varying) // SCATTER_COLUMNS)
    fig, axes = new_figure(rows, SCATTER_COLUMNS, height_in=SCATTER_ROW_IN * rows + 0.5,
                           time_axis=False)
    fig.subplots_adjust(hspace=0.55, wspace=0.3, left=0.08)
    for ax, name in zip(axes, varying):
        scatter_panel(ax, runs, ident, name)
    for ax in axes[len(varying):]:
        fig.delaxes(ax)
    for ax in axes[:len(varying):SCATTER_COLUMNS]:
        ax.set_ylabel(ident, fontsize="small")
    values, _ = criterion_values(runs, ident)
    judged = sum(ident in criteria_by_id(r) for r in runs)
    caption = (f"{criterion_label(runs, ident)}, the criterion failed by the most runs "
               f"({failures(runs, ident)} of {judged}), against each parameter drawn: passing "
               f"runs green, failing red, the limit dashed red."
               + left_out_text(runs, ident, len(values))
               + (f" Not drawn (the same in every run): {', '.join(fixed)}." if fixed else ""))
    return finish(f"scatter_{ident}", f"What drives {ident}: value against each parameter",
                  caption, fig)


def campaign_figures(runs):
    """The histograms of :data:`HISTOGRAMS` (criteria the runs have) and the scatter of
    the most failing criterion against the parameters (list of ReportFigure)."""
    present = criterion_ids(runs)
    figs = [criterion_histogram(runs, ident, slug, title)
            for ident, slug, title in HISTOGRAMS if ident in present]
    ident = most_failing_criterion(runs)
    scatter = parameter_scatter(runs, ident) if ident is not None else None
    return figs + ([scatter] if scatter is not None else [])


# ------------------------------------------------------------------------------ sections
def file_sha(campaign, key):
    """The SHA-256 recorded beside file ``key`` (``key_sha256`` or, for ``x_file``,
    ``x_sha256``), and that key; (None, None) when there is none."""
    for sha_key in (f"{key}_sha256", f"{key.removesuffix('_file')}_sha256"):
        if sha_key in campaign:
            return campaign[sha_key], sha_key
    return None, None


def identity_value(campaign, key, finished):
    """The identity-table cell of campaign ``key`` (``finished``: how many runs finished)."""
    value = campaign[key]
    sha, _ = file_sha(campaign, key)
    sets = len(campaign.get("gain_sets") or [])
    if key == "samples" and sets > 1:
        return f"{value} plants asked, each flown by the {sets} gain sets; {finished} runs finished"
    if key == "samples":
        return f"{value} asked, {finished} finished"
    if key == "command":
        return ("html", f'<code id="campaign-command">{H.escape(value)}</code>')
    if isinstance(value, list) and isinstance(sha, list):   # several gain sets
        return "; ".join(f"{H.format_value(v)} (SHA-256 {h})" for v, h in zip(value, sha))
    if sha is not None:
        return f"{H.format_value(value)} (SHA-256 {sha})"
    if isinstance(value, dict):
        return "; ".join(f"{k}: {mapping_text(v)}" for k, v in value.items())
    if isinstance(value, list):
        return "; ".join(mapping_text(v) for v in value)
    return H.format_value(value)


def mapping_text(value):
    """``k: v, k: v`` of a dict (one level), ``a / b`` of a list, else the value as a
    table shows it."""
    if isinstance(value, dict):
        return ", ".join(f"{k}: {H.format_value(v)}" for k, v in value.items())
    if isinstance(value, list):
        return " / ".join(H.format_value(v) for v in value)
    return H.format_value(value)


def identity_rows(campaign, finished):
    """(label, value) rows of every campaign key but the distributions: those of
    :data:`IDENTITY_KEYS` first, each file with its SHA-256, then the others by name."""
    labels = dict(IDENTITY_KEYS)
    keys = [k for k in labels if k in campaign] + [k for k in campaign if k not in labels]
    beside = {file_sha(campaign, k)[1] for k in keys} | {"distributions"}
    return [(labels.get(k, k), identity_value(campaign, k, finished))
            for k in keys if k not in beside]


def identity_section(campaign, runs):
    """What the campaign was: its keys, and the declared distributions."""
    distributions = campaign.get("distributions") or {}
    return H.section(
        "Campaign", H.table(None, identity_rows(campaign, len(runs)), table_id="identity"),
        "<h3>Distributions drawn</h3>",
        H.table(["parameter", "distribution"], list(distributions.items()),
                table_id="distributions"),
        "<p>Every run's parameters and criteria: <a href=\"runs.csv\">runs.csv</a>. "
        "This page is made from the campaign's records alone (<code>campaign.json</code>, "
        "<code>runs/run_*.json</code>).</p>", section_id="identity-section")


def percent(part, whole):
    """``part / whole`` as a percentage text (n/a for no runs)."""
    return f"{100.0 * part / whole:.1f} %" if whole else "n/a"


def plant_preflight_counts(runs):
    """(checked, feasible, failed, explained): the runs whose drawn plant was checked
    before flight, those whose plant passes, the checked runs that fail their criteria,
    and those of them whose plant fails the check."""
    checked = [r for r in runs if (r.get("plant_preflight") or {}).get("pass") is not None]
    failed = [r for r in checked if not r["pass"]]
    return (len(checked), sum(bool(r["plant_preflight"]["pass"]) for r in checked),
            len(failed), sum(not r["plant_preflight"]["pass"] for r in failed))


def plant_preflight_text(runs):
    """How many drawn plants pass their pre-flight check, and how many of the failed
    runs had a plant that fails it (a paragraph)."""
    checked, feasible, failed, explained = plant_preflight_counts(runs)
    unchecked = len(runs) - checked
    return (f'<p id="plant-preflight">{feasible} of {checked} drawn plants pass the '
            "pre-flight check (their masses, friction and aerodynamic load against the "
            f"wire tension bounds and the drives' limits); {explained} of the "
            f"{failed} failed runs among them had a plant that fails it"
            + (f"; not checked: {unchecked} (crashed or lost before the check, the check "
               "itself failed, or recorded by an older version)" if unchecked else "")
            + ".</p>")


def outcome_section(campaign, runs):
    """The pass rate, the runs per outcome and, when runs are missing, which."""
    passed = sum(bool(r["pass"]) for r in runs)
    rows = [(label, count, percent(count, len(runs)))
            for label, count in outcome_counts(runs).items()]
    parts = [f'<p class="verdict {"pass" if runs and passed == len(runs) else "fail"}" '
             f'id="pass-rate">{passed} of {len(runs)} finished runs pass '
             f'({percent(passed, len(runs))})</p>',
             H.table(["outcome", "runs", "share"], rows, table_id="outcomes",
                     numeric_columns=(1, 2))]
    parts.append(plant_preflight_text(runs))
    missing = missing_indices(campaign, runs)
    if missing:
        parts.append(f'<p class="warning" id="missing-runs">{len(missing)} of '
                     f'{H.escape(campaign.get("samples"))} runs not finished (interrupted: '
                     f'continue with --resume): {H.escape(index_ranges(missing))}</p>')
    return H.section("Pass rate", *parts, section_id="outcome-section")


def criterion_row(runs, ident):
    """One row of the criteria table: name, limits, pass rate, statistics, n/a count."""
    judged = [r for r in runs if ident in criteria_by_id(r)]
    passed = len(judged) - failures(judged, ident)
    values, _ = criterion_values(judged, ident)
    stats = value_statistics(values) if ident in numeric_criteria(runs) else {}
    paper = criterion_limits(runs, ident, "paper_limit")
    return ([criterion_label(runs, ident), ident,
             " / ".join(H.format_value(v) for v in criterion_limits(runs, ident)),
             " / ".join("not stated" if p is None else H.format_value(p) for p in paper),
             f"{passed} / {len(judged)}", percent(passed, len(judged))]
            + [H.format_value(stats.get(k)) for k in ("min", "median", "p90", "max")]
            + [len(judged) - len(values) if stats else ""])


def criteria_section(runs):
    """Per criterion: its pass rate and the distribution of its value."""
    rows = [criterion_row(runs, ident) for ident in criterion_ids(runs)]
    unjudged = sum(not criteria_by_id(r) for r in runs)
    return H.section(
        "Criteria over the runs",
        H.table(["criterion", "id", "limit", "paper (Section 6)", "passed", "pass rate",
                 "min", "median", "p90", "max", "n/a"], rows, table_id="criteria",
                numeric_columns=tuple(range(4, 11))),
        f"<p>Statistics over the finite values (p90: the 90th percentile, linearly "
        f"interpolated); n/a: runs whose value is not finite, counted in the pass rate. "
        f"{unjudged} run(s) have no criteria (crashed) and are not counted here.</p>",
        section_id="criteria-section")


def failing_text(run):
    """The failing criteria of a run: ``name = value (limit L)``, joined."""
    return "; ".join(f"{c['name']} = {H.format_value(c.get('value'))} "
                     f"(limit {H.format_value(c.get('limit'))})"
                     for c in criteria_by_id(run).values() if not c["pass"]) or "none"


def ratio_text(run):
    """The worst ratio value / limit of a run, with its criterion id."""
    ratio, ident = worst_ratio(run)
    if ratio is None:
        return "n/a"
    return f"{'not finite' if math.isinf(ratio) else f'{ratio:.3g}'} ({ident})"


def parameter_range(runs, name):
    """``min .. max`` of parameter ``name`` over the runs (n/a without numbers)."""
    values = [v for r in runs if is_number(v := flat_parameters(r).get(name))]
    return f"{min(values):.6g} .. {max(values):.6g}" if values else "n/a"


def worst_section(runs):
    """The worst runs: outcome, failing criteria, reproduce command, parameters."""
    worst = worst_runs(runs)
    rows = [(rank, r["index"], r["status"], r.get("stop_reason", ""), failing_text(r),
             ratio_text(r), ("html", f"<code>{H.escape(r.get('reproduce', ''))}</code>"))
            for rank, r in enumerate(worst, 1)]
    names = parameter_names(runs)
    params = [[name, parameter_range(runs, name)]
              + [H.format_value(flat_parameters(r).get(name)) for r in worst] for name in names]
    return H.section(
        "Worst runs",
        "<p>Ranked by: status (crashed, diverged, stopped, then completed), failing before "
        "passing, then the largest ratio value / limit over the upper-bound criteria (a "
        "value that is not finite ranks as infinite), then the run index.</p>",
        H.table(["rank", "run", "status", "stop reason", "failing criteria",
                 "largest value / limit", "reproduce"], rows, table_id="worst-runs"),
        "<h3>Their parameters</h3>",
        H.table(["parameter", "over the campaign"] + [f"run {r['index']}" for r in worst],
                params, table_id="worst-parameters",
                numeric_columns=tuple(range(1, 2 + len(worst)))),
        section_id="worst-section")


def crashed_section(runs):
    """Each crashed run's error text (collapsed), with its reproduce command; None
    when no run crashed."""
    crashed = [r for r in sorted_runs(runs) if r["status"] == "crashed"]
    if not crashed:
        return None
    return H.section("Crashed runs", *[
        H.details(f"run {r['index']} on {r.get('worker') or 'unknown worker'}: "
                  f"{r.get('stop_reason', '')}",
                  f"{r.get('error') or '(no error text recorded)'}\n\n"
                  f"Reproduce: {r.get('reproduce', '')}")
        for r in crashed], section_id="crashed-section")


# ---------------------------------------------------------------------------------- page
def campaign_title(campaign, runs):
    """The page title: campaign name and pass count."""
    passed = sum(bool(r["pass"]) for r in runs)
    return f"Campaign {campaign.get('name', '')}: {passed} of {len(runs)} runs pass"


def build_campaign_report(campaign, runs):
    """The summary page of a campaign and its figures.

    Parameters
    ----------
    campaign : dict
        The campaign (``campaign.json``).
    runs : list of dict
        The records of the finished runs (``runs/run_*.json``), in any order.

    Returns
    -------
    text : str
        The HTML page, figures embedded as PNG.
    figures : list of wdpr_hil.report.drawing.ReportFigure
        The figures, in page order.
    """
    runs = sorted_runs(runs)
    figures = campaign_figures(runs)
    parts = [f"<h1>{H.escape(campaign_title(campaign, runs))}</h1>",
             identity_section(campaign, runs), outcome_section(campaign, runs),
             criteria_section(runs),
             H.section("Distributions", *[H.figure(f) for f in figures],
                       section_id="figures-section"),
             worst_section(runs), crashed_section(runs)]
    body = "\n".join(p for p in parts if p is not None)
    return H.page(campaign_title(campaign, runs), body,
                  origin="from <code>campaign.json</code> and <code>runs/run_*.json</code> "
                         "(<code>wdpr-hil campaign</code>)."), figures


def build_campaign_page(campaign, runs):
    """The summary page of a campaign (str, self-contained HTML); see
    :func:`build_campaign_report`."""
    return build_campaign_report(campaign, runs)[0]


def write_campaign_report(campaign, runs, out_dir):
    """Write ``out_dir/index.html``, ``out_dir/figures/*.png`` and ``out_dir/runs.csv``.

    Parameters
    ----------
    campaign : dict
        The campaign (``campaign.json``).
    runs : list of dict
        The records of the finished runs.
    out_dir : str or pathlib.Path
        The campaign's folder.

    Returns
    -------
    pathlib.Path
        The path of ``index.html``.
    """
    text, figures = build_campaign_report(campaign, runs)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    write_runs_table(runs, Path(out_dir) / "runs.csv")
    return write_page(out_dir, text, figures)
