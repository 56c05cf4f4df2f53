"""The page of a campaign of several gain sets: the sets side by side on the same plants.

A campaign run with several ``--gains`` flies every drawn plant with each gain set
(run k of each set: the plant of (seed, k)).  :func:`write_campaign_pages` writes

* ``DIR/index.html`` and ``DIR/figures/``: the sets compared: pass rate and outcomes
  of each, each criterion's pass rate and value distribution side by side (quantile
  table and box plots), and paired comparisons on the plants both sets flew: whether
  the observer helps (a set against the one that differs only in
  ``observer_enabled``, ``campaign.json``'s ``observer_pairs``) and each set against
  a computed-torque baseline;
* ``DIR/runs.csv``: every run of every set, its ``gains`` column naming the set;
* ``DIR/<gain set>/index.html`` (and its ``figures/``, ``runs.csv``): each set's own
  campaign page (:func:`wdpr_hil.report.campaign_page.write_campaign_report`).

A campaign of one gain set gets its page as before.

Paired verdict
--------------
Set A against set B, over the plants (run indices) both finished: the plants each
passes; then, per criterion, the medians of both over the plants where both have a
finite value, the median of the paired difference A - B, and on how many plants each
is better (lower, or higher for the floors of
:data:`wdpr_hil.report.campaign_page.FLOOR_CRITERIA`).  Two-sided exact sign tests at
:data:`SIGNIFICANCE` (ties left out) decide: first on the plants only one of them
passes; when that split is not significant, each headline criterion (those with a limit
of the paper's, else every numeric one) is better, worse or not clearly different by
its own test, and A is better when more of them are better than worse, worse when more
are worse, else not clearly different.  (A median alone would call a 34-of-64 split an
improvement.)
"""

from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from wdpr_hil.report import html as H
from wdpr_hil.report.campaign_page import (FLOOR_CRITERIA, WIDE_SPREAD, criteria_by_id,
                                           criterion_ids, criterion_label, criterion_limits,
                                           failures, identity_section, is_number,
                                           missing_indices, numeric_criteria, outcome_counts,
                                           percent, plant_preflight_counts, spread_axis,
                                           sorted_runs, value_statistics,
                                           write_campaign_report, write_runs_table)
from wdpr_hil.report.drawing import BOUND_STYLE, DrawnTrace, finish, legend_label, new_figure
from wdpr_hil.report.run_page import write_page

BOX_COLUMNS = 3       # panels per row of the box plots
BOX_ROW_IN = 3.4      # height of a row of box-plot panels, in
STATISTICS = ("min", "median", "p90", "max")
SIGNIFICANCE = 0.05   # level of the two-sided sign tests of the paired verdicts
UNDECIDED = "no clear difference"
# The keys of campaign.json that describe all gain sets together: a set's own page
# gets its own gains, gains_sha256 and preflight instead.
SHARED_ONLY_KEYS = ("gain_sets", "observer_pairs")


# ------------------------------------------------------------------------- gain sets
def gain_set_names(campaign, runs):
    """The gain sets of a campaign, in ``--gains`` order: ``campaign.json``'s
    ``gain_sets``, else the records' ``gains`` in order of first appearance."""
    listed = [g["name"] for g in campaign.get("gain_sets") or []]
    return listed or list(dict.fromkeys(r.get("gains") for r in runs if r.get("gains")))


def gain_set_info(campaign, name):
    """``campaign.json``'s entry of gain set ``name`` (name, controller,
    observer_enabled), or one with only the name."""
    for info in campaign.get("gain_sets") or []:
        if info["name"] == name:
            return info
    return {"name": name}


def runs_by_gain_set(runs, names):
    """{gain set: its runs in index order}, for the ``names`` given."""
    return {name: sorted_runs([r for r in runs if r.get("gains") == name]) for name in names}


def gain_set_campaign(campaign, names, name):
    """The campaign dict of gain set ``name`` alone, for its own page: its gain file
    and SHA-256, its pre-flight verdict, and where the comparison is."""
    k = names.index(name)
    own = {key: value for key, value in campaign.items() if key not in SHARED_ONLY_KEYS}
    for key in ("gains", "gains_sha256"):
        if isinstance(campaign.get(key), list):
            own[key] = campaign[key][k]
    preflight = campaign.get("preflight")
    if isinstance(preflight, dict) and name in preflight:
        own["preflight"] = preflight[name]
    own["compared_in"] = "../index.html (every gain set of this campaign, side by side)"
    return own


# ------------------------------------------------------------------------- pairing
def better(ident, a, b):
    """Whether value ``a`` is better than ``b`` for criterion ``ident`` (lower; higher
    for a floor)."""
    return a > b if ident in FLOOR_CRITERIA else a < b


def paired_values(runs_a, runs_b, ident):
    """(values of A, values of B) of criterion ``ident`` on the plants where both have a
    finite value, in index order."""
    a = {r["index"]: criteria_by_id(r).get(ident, {}).get("value") for r in runs_a}
    b = {r["index"]: criteria_by_id(r).get(ident, {}).get("value") for r in runs_b}
    both = sorted(k for k in a.keys() & b.keys() if is_number(a[k]) and is_number(b[k]))
    return (np.array([float(a[k]) for k in both]), np.array([float(b[k]) for k in both]))


def headline_criteria(runs):
    """The numeric criteria with a limit of the paper's (a number: an acceptance file
    may state none, or NaN), else every numeric criterion."""
    numeric = numeric_criteria(runs)
    paper = [i for i in numeric
             if any(is_number(p) for p in criterion_limits(runs, i, "paper_limit"))]
    return paper or numeric


def sign_test(wins, losses):
    """Two-sided exact sign test of ``wins`` against ``losses`` (ties left out): the
    probability of a split at least this uneven if either side were as likely to win;
    1.0 with no plant that differs."""
    n = wins + losses
    return float(binomtest(wins, n, 0.5).pvalue) if n else 1.0


def verdict(wins, losses):
    """``better``, ``worse`` or ``no clear difference`` by :func:`sign_test` at
    :data:`SIGNIFICANCE`."""
    if sign_test(wins, losses) >= SIGNIFICANCE:
        return UNDECIDED
    return "better" if wins > losses else "worse"


def paired_comparison(runs_a, runs_b):
    """Set A against set B on the plants both finished (see the module docstring).

    Returns
    -------
    dict
        ``plants`` (indices both finished), ``pass_a``, ``pass_b``, ``both``,
        ``only_a``, ``only_b`` (plant counts), ``pass_p`` (sign test of only_a against
        only_b), ``criteria``: {id: {"n", "median_a", "median_b", "median_difference",
        "a_better", "b_better", "p", "verdict"}} of the numeric criteria, ``headline``
        (the criteria the verdict weighs) and ``verdict`` (``better``, ``worse`` or
        ``no clear difference``: A against B).
    """
    common = {r["index"] for r in runs_a} & {r["index"] for r in runs_b}
    a = [r for r in runs_a if r["index"] in common]
    b = [r for r in runs_b if r["index"] in common]
    passed_a = {r["index"] for r in a if r["pass"]}
    passed_b = {r["index"] for r in b if r["pass"]}
    per = {}
    for ident in numeric_criteria(a + b):
        va, vb = paired_values(a, b, ident)
        wins = int(sum(better(ident, x, y) for x, y in zip(va, vb)))
        losses = int(sum(better(ident, y, x) for x, y in zip(va, vb)))
        per[ident] = {
            "n": len(va),
            "median_a": float(np.median(va)) if len(va) else float("nan"),
            "median_b": float(np.median(vb)) if len(vb) else float("nan"),
            "median_difference": float(np.median(va - vb)) if len(va) else float("nan"),
            "a_better": wins, "b_better": losses, "p": sign_test(wins, losses),
            "verdict": verdict(wins, losses)}
    headline = [i for i in headline_criteria(a + b) if per.get(i, {}).get("n")]
    only_a, only_b = len(passed_a - passed_b), len(passed_b - passed_a)
    overall = verdict(only_a, only_b)
    if overall == UNDECIDED:
        ups = sum(per[i]["verdict"] == "better" for i in headline)
        downs = sum(per[i]["verdict"] == "worse" for i in headline)
        overall = UNDECIDED if ups == downs else ("better" if ups > downs else "worse")
    return {"plants": sorted(common), "pass_a": len(passed_a), "pass_b": len(passed_b),
            "both": len(passed_a & passed_b), "only_a": only_a, "only_b": only_b,
            "pass_p": sign_test(only_a, only_b), "criteria": per, "headline": headline,
            "verdict": overall}


def criteria_text(runs, comparison, with_a, with_b):
    """Per headline criterion: ``<name>: median x <with_a> against y <with_b>, lower
    <with_a> on k of n plants (better, sign test p = ...)``, joined with ``; ``."""
    parts = []
    for ident in comparison["headline"]:
        c = comparison["criteria"][ident]
        word = "higher" if ident in FLOOR_CRITERIA else "lower"
        parts.append(f"{criterion_label(runs, ident)}: median {H.format_value(c['median_a'])} "
                     f"{with_a} against {H.format_value(c['median_b'])} {with_b}, {word} "
                     f"{with_a} on {c['a_better']} of {c['n']} plants ({c['verdict']}, "
                     f"p = {c['p']:.2g})")
    return "; ".join(parts)


def pass_text(comparison, with_a, with_b, name_a=None, name_b=None):
    """``k pass <with_a> (<name_a>) and m <with_b> (<name_b>); i pass only <with_a>, j only
    <with_b> (sign test p = ...)``."""
    c = comparison
    a = f" ({name_a})" if name_a else ""
    b = f" ({name_b})" if name_b else ""
    return (f"{c['pass_a']} pass {with_a}{a} and {c['pass_b']} {with_b}{b}; {c['only_a']} "
            f"pass only {with_a}, {c['only_b']} only {with_b} (sign test p = "
            f"{c['pass_p']:.2g})")


OBSERVER_HEADS = {"better": "Yes", "worse": "No, it makes things worse",
                  UNDECIDED: "No clear difference"}


def observer_answer(runs, comparison, with_observer, without):
    """The sentence saying whether the observer helps (plain text)."""
    c = comparison
    n = len(c["plants"])
    if not n:
        return (f"Does the observer help? Not known yet: no plant has been flown both with "
                f"{with_observer} and with {without}.")
    return (f"Does the observer help? {OBSERVER_HEADS[c['verdict']]}: on the same {n} "
            f"plants, " + pass_text(c, "with it", "without it", with_observer, without)
            + "; " + criteria_text(runs, c, "with the observer", "without it") + ".")


def baseline_answer(runs, comparison, name, baseline):
    """The sentence comparing gain set ``name`` with the computed-torque ``baseline``."""
    c = comparison
    n = len(c["plants"])
    if not n:
        return f"{name} against the baseline {baseline}: no plant flown by both yet."
    word = {"better": "better than", "worse": "worse than",
            UNDECIDED: "not clearly different from"}[c["verdict"]]
    return (f"{name} is {word} the computed-torque baseline {baseline}: on the same {n} "
            f"plants " + pass_text(c, f"with {name}", f"with {baseline}") + "; "
            + criteria_text(runs, c, f"with {name}", f"with {baseline}") + ".")


def comparison_pairs(campaign, names):
    """[(kind, A, B)]: ("observer", with, without) for ``observer_pairs`` and
    ("baseline", set, baseline) of every set against each computed-torque set."""
    pairs = [("observer", a, b) for a, b in campaign.get("observer_pairs") or []
             if a in names and b in names]
    baselines = [n for n in names if gain_set_info(campaign, n).get("controller")
                 == "computed_torque"]
    pairs += [("baseline", n, b) for b in baselines for n in names if n not in baselines]
    return pairs


# ------------------------------------------------------------------------- figures
def box_panel(ax, by_set, ident, runs):
    """One criterion's values, one box per gain set, with its limit (dashed red)."""
    names = list(by_set)
    data = [criterion_values_of(by_set[n], ident) for n in names]
    everything = np.concatenate([d for d in data if len(d)] or [np.zeros(0)])
    _, log_scale = spread_axis(everything)
    drawn = [k for k, d in enumerate(data) if len(d)]
    if drawn:
        ax.boxplot([data[k] for k in drawn], positions=[k + 1 for k in drawn], widths=0.6)
    for k in drawn:
        ax.figure.wdpr_traces.append(DrawnTrace(
            f"/runs.criteria.{ident}.value[gains={names[k]}]", 1.0, np.zeros(0), data[k]))
    ax.set_xticks(range(1, len(names) + 1))
    ax.set_xticklabels(names, rotation=30, ha="right", fontsize="x-small")
    ax.set_xlim(0.4, len(names) + 0.6)
    if log_scale:
        ax.set_yscale("log")
    for limit in criterion_limits(runs, ident):
        if is_number(limit) and not (log_scale and limit <= 0):
            ax.axhline(limit, label=legend_label(f"limit {limit:g}"), **BOUND_STYLE)
    ax.set_title(criterion_label(runs, ident), fontsize="small")


def criterion_values_of(runs, ident):
    """The finite values of criterion ``ident`` over ``runs``."""
    return np.array([float(criteria_by_id(r)[ident]["value"]) for r in runs
                     if ident in criteria_by_id(r)
                     and is_number(criteria_by_id(r)[ident]["value"])])


def box_plots(by_set, runs):
    """Every numeric criterion's distribution per gain set (a ReportFigure), or None."""
    idents = numeric_criteria(runs)
    if not idents:
        return None
    rows = -(-len(idents) // BOX_COLUMNS)
    fig, axes = new_figure(rows, BOX_COLUMNS, height_in=BOX_ROW_IN * rows + 0.6,
                           time_axis=False)
    fig.subplots_adjust(hspace=0.95, wspace=0.35, left=0.08, bottom=0.15, top=0.95)
    for ax, ident in zip(axes, idents):
        box_panel(ax, by_set, ident, runs)
    for ax in axes[len(idents):]:
        fig.delaxes(ax)
    caption = ("Each criterion's value per gain set over the plants it flew: the box spans "
               "the quartiles with the median, the whiskers reach the furthest values "
               "within 1.5 times the box, circles beyond; the limit dashed red; a panel "
               f"whose values span more than a factor {WIDE_SPREAD:g} is logarithmic. "
               "Runs without a finite value (n/a) are left out; the tables above count them.")
    return finish("box_criteria", "Criteria per gain set", caption, fig)


# ------------------------------------------------------------------------- sections
def gain_sets_section(campaign, by_set):
    """Each gain set's pass rate and outcomes, with a link to its own page."""
    headers = ["gain set", "controller", "observer", "finished", "passed", "pass rate",
               "completed, pass", "completed, fail", "diverged", "stopped", "crashed",
               "plants passing pre-flight"]
    rows = []
    for name, runs in by_set.items():
        info = gain_set_info(campaign, name)
        counts = outcome_counts(runs)
        passed = sum(bool(r["pass"]) for r in runs)
        checked, feasible, _, _ = plant_preflight_counts(runs)
        observer = info.get("observer_enabled")
        rows.append([("html", f'<a href="{H.escape(name)}/index.html">{H.escape(name)}</a>'),
                     info.get("controller", "n/a"),
                     "n/a" if observer is None else ("on" if observer else "off"),
                     f"{len(runs)} of {campaign.get('samples')}", passed,
                     percent(passed, len(runs)),
                     *[counts[k] for k in ("completed, pass", "completed, fail", "diverged",
                                           "stopped", "crashed")],
                     f"{feasible} of {checked}"])
    missing = {n: missing_indices(campaign, r) for n, r in by_set.items()}
    notes = [f'<p class="warning" id="missing-runs">Not finished (interrupted: continue with '
             f'--resume): {H.escape("; ".join(f"{n}: {len(m)}" for n, m in missing.items() if m))}'
             "</p>"] if any(missing.values()) else []
    return H.section(
        "Gain sets", "<p>Every gain set flew the same drawn plants: run k of each is the "
        "plant drawn for (seed, k).  Each set's own page (its histograms, worst runs, "
        "crashes) is linked from its name.</p>",
        H.table(headers, rows, table_id="gain-sets", numeric_columns=tuple(range(3, 12))),
        *notes, section_id="gain-sets-section")


def criteria_pass_section(by_set, runs):
    """Each criterion's pass rate, one column per gain set."""
    rows = []
    for ident in criterion_ids(runs):
        row = [criterion_label(runs, ident), ident]
        for set_runs in by_set.values():
            judged = [r for r in set_runs if ident in criteria_by_id(r)]
            passed = len(judged) - failures(judged, ident)
            row.append(f"{passed} / {len(judged)} ({percent(passed, len(judged))})")
        rows.append(row)
    return H.section(
        "Pass rate per criterion",
        H.table(["criterion", "id", *by_set], rows, table_id="criteria-pass-rates",
                numeric_columns=tuple(range(2, 2 + len(by_set)))),
        "<p>Runs passing / runs judged (crashed runs have no criteria and are not "
        "counted).</p>", section_id="criteria-pass-section")


def distributions_section(by_set, runs, figure):
    """Each numeric criterion's statistics, the gain sets in consecutive rows, and the
    box plots."""
    rows = []
    for ident in numeric_criteria(runs):
        for name, set_runs in by_set.items():
            values = criterion_values_of(set_runs, ident)
            judged = sum(ident in criteria_by_id(r) for r in set_runs)
            stats = value_statistics(values)
            rows.append([criterion_label(runs, ident), name]
                        + [H.format_value(stats[k]) for k in STATISTICS]
                        + [judged - len(values)])
    parts = [H.table(["criterion", "gain set", *STATISTICS, "n/a"], rows,
                     table_id="criteria-distributions", numeric_columns=tuple(range(2, 7))),
             "<p>Over the finite values (p90: the 90th percentile, linearly interpolated); "
             "n/a: runs judged whose value is not finite.</p>"]
    if figure is not None:
        parts.append(H.figure(figure))
    return H.section("Criteria side by side", *parts, section_id="distributions-section")


def paired_table(runs, comparison, a, b, table_id):
    """The paired figures of A against B, one row per numeric criterion."""
    rows = [[criterion_label(runs, ident), c["n"], H.format_value(c["median_a"]),
             H.format_value(c["median_b"]), H.format_value(c["median_difference"]),
             f"{c['a_better']} of {c['n']}", f"{c['b_better']} of {c['n']}",
             f"{c['p']:.2g}", c["verdict"]]
            for ident, c in comparison["criteria"].items()]
    return H.table(["criterion", "plants", f"median, {a}", f"median, {b}",
                    f"median of {a} - {b}", f"{a} better", f"{b} better", "sign test p",
                    f"{a} against {b}"], rows, table_id=table_id,
                   numeric_columns=(1, 2, 3, 4, 5, 6, 7))


def paired_section(campaign, by_set, runs):
    """The observer's answer and the baseline comparisons, each with its paired table;
    None without any pair to compare."""
    pairs = comparison_pairs(campaign, list(by_set))
    if not pairs:
        return None
    parts = ["<p>On the plants both gain sets flew, run by run (see the rule below).</p>"]
    for k, (kind, a, b) in enumerate(pairs):
        comparison = paired_comparison(by_set[a], by_set[b])
        text = (observer_answer(runs, comparison, a, b) if kind == "observer"
                else baseline_answer(runs, comparison, a, b))
        ident = f"{kind}-answer-{k}"
        parts += [f'<p class="verdict {"pass" if comparison["verdict"] == "better" else "fail"}" '
                  f'id="{ident}">{H.escape(text)}</p>',
                  paired_table(runs, comparison, a, b, f"paired-{k}")]
    parts.append("<p>Rule: on the plants only one of the two passes, a two-sided sign "
                 f"test at {SIGNIFICANCE:g} decides the pass rate; when it does not, each of "
                 "the paper's criteria (pitch error, motor #1 speed error, torque) is better, "
                 "worse or not clearly different by the same test over the plants where one "
                 "set's value is lower (higher for the tension floor), and the set is better "
                 "when more of them are better than worse.</p>")
    return H.section("Paired comparisons", *parts, section_id="paired-section")


# ------------------------------------------------------------------------- page
def comparison_title(campaign, by_set):
    """The page title: campaign name and each set's pass count."""
    counts = ", ".join(f"{n} {sum(bool(r['pass']) for r in rs)}/{len(rs)}"
                       for n, rs in by_set.items())
    return f"Campaign {campaign.get('name', '')}: gain sets compared ({counts} pass)"


def build_comparison_report(campaign, runs):
    """(HTML text, figures) of the comparison page of a campaign of several gain sets."""
    names = gain_set_names(campaign, runs)
    by_set = runs_by_gain_set(runs, names)
    compared = [r for rs in by_set.values() for r in rs]
    figure = box_plots(by_set, compared)
    parts = [f"<h1>{H.escape(comparison_title(campaign, by_set))}</h1>",
             identity_section(campaign, compared), gain_sets_section(campaign, by_set),
             paired_section(campaign, by_set, compared),
             criteria_pass_section(by_set, compared),
             distributions_section(by_set, compared, figure)]
    body = "\n".join(p for p in parts if p is not None)
    return H.page(comparison_title(campaign, by_set), body,
                  origin="from <code>campaign.json</code> and <code>*/runs/run_*.json</code> "
                         "(<code>wdpr-hil campaign --gains A --gains B ...</code>)."), (
        [figure] if figure is not None else [])


def write_campaign_pages(campaign, runs, out_dir):
    """Write a campaign's table and pages: as before for one gain set, else the
    comparison page, the table of every run and each set's own page (module docstring).

    Returns
    -------
    pathlib.Path
        The path of ``out_dir/index.html``.
    """
    names = gain_set_names(campaign, runs)
    if len(names) <= 1:
        return write_campaign_report(campaign, runs, out_dir)
    out = Path(out_dir)
    by_set = runs_by_gain_set(runs, names)
    for name, set_runs in by_set.items():
        write_campaign_report(gain_set_campaign(campaign, names, name), set_runs, out / name)
    text, figures = build_comparison_report(campaign, runs)
    write_runs_table([r for rs in by_set.values() for r in rs], out / "runs.csv")
    return write_page(out, text, figures)
