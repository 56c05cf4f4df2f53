"""Tests of the Foxglove layout ``reports/foxglove/wdpr_hil_pitch_test.json``.

What is tested
--------------
* The file is JSON with the top-level keys of a Foxglove layout export
  (``configById``, ``globalVariables``, ``userNodes``, ``playbackConfig``,
  ``layout``), and its panel ids are of Foxglove's ``"<PanelType>!<id>"`` form.
* The panels of the mosaic tree ``layout`` (and of the tabs of any ``Tab``
  panel) are exactly the panels that have a config in ``configById``.
* Against a real run (``wdpr-hil pitch-test --target sim --duration 2``, the
  session's shared run of the report tests): every message path of every Plot and Raw Messages panel
  names a topic of ``run.mcap`` and a field of that channel's JSON schema, the
  plotted fields are numbers, and the series' timestamp method exists in the
  messages (``receiveTime`` = MCAP log time; ``headerStamp`` would need a
  ``header.stamp`` field, which these messages do not have).
* The same paths against the messages themselves: each plotted field holds a
  finite number in every message, one message per control period over the
  whole run (the series' length); each Raw Messages topic has messages.
* The log's ``timestamp`` field equals the MCAP log time, which is why the
  layout plots against receive (log) time.
* The layout opens the panels of the paper's pitch test (Figures 13-17) plus
  the tensions, the pitch disturbance and the run metadata.
* The checker itself: broken copies of the layout (a wrong field, an unknown
  topic, a string field plotted, a header stamp that does not exist, a panel
  without config, a config without panel) are all reported.
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import read_summary

ROOT = Path(__file__).resolve().parents[1]
LAYOUT_PATH = ROOT / "reports" / "foxglove" / "wdpr_hil_pitch_test.json"

TOP_LEVEL_KEYS = {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
#: Timestamp methods of Foxglove's Plot series (foxglove-sdk ``PlotSeries``).
TIMESTAMP_METHODS = {"receiveTime", "headerStamp", "publishTime", "customField"}
#: Panel types whose configs this test knows how to read.
KNOWN_PANEL_TYPES = {"Plot", "RawMessages", "StateTransitions", "Tab"}
NUMBER_TYPES = {"number", "integer"}


# --------------------------------------------------------------------------
# layout helpers
# --------------------------------------------------------------------------

def load_layout(path=LAYOUT_PATH):
    """Read a layout file.

    Parameters
    ----------
    path : path-like
        JSON file of a Foxglove layout.

    Returns
    -------
    dict
        The parsed layout.
    """
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def panel_type(panel_id):
    """Panel type of a Foxglove panel id (``"Plot!pitch"`` -> ``"Plot"``)."""
    return panel_id.split("!", 1)[0]


def mosaic_panel_ids(node):
    """Panel ids at the leaves of a react-mosaic tree.

    Parameters
    ----------
    node : str, dict or None
        A panel id, a split ``{"first", "second", "direction", ...}`` or
        ``None`` (an empty layout or tab).

    Returns
    -------
    list of str
        Panel ids, left to right.

    Raises
    ------
    ValueError
        If a node is neither a string nor a split with ``first`` and ``second``.
    """
    if node is None:
        return []
    if isinstance(node, str):
        return [node]
    if isinstance(node, dict) and "first" in node and "second" in node:
        return mosaic_panel_ids(node["first"]) + mosaic_panel_ids(node["second"])
    raise ValueError(f"not a mosaic node: {node!r}")


def layout_panel_ids(layout):
    """Every panel id the layout shows, including those inside ``Tab`` panels.

    Parameters
    ----------
    layout : dict
        A parsed layout.

    Returns
    -------
    list of str
        Panel ids; a duplicate appears twice.
    """
    ids = []
    pending = mosaic_panel_ids(layout.get("layout"))
    while pending:
        panel_id = pending.pop(0)
        ids.append(panel_id)
        if panel_type(panel_id) == "Tab":
            for tab in layout["configById"].get(panel_id, {}).get("tabs", []):
                pending.extend(mosaic_panel_ids(tab.get("layout")))
    return ids


def structure_problems(layout):
    """Problems of the layout's structure (keys, ids, mosaic vs configs).

    Parameters
    ----------
    layout : dict
        A parsed layout.

    Returns
    -------
    list of str
        One line per problem; empty if the structure is sound.
    """
    problems = []
    if not isinstance(layout, dict):
        return ["the layout is not a JSON object"]
    missing = TOP_LEVEL_KEYS - set(layout)
    if missing:
        problems.append(f"missing top-level keys {sorted(missing)}")
    config_by_id = layout.get("configById")
    if not isinstance(config_by_id, dict):
        return problems + ["configById is not an object"]
    try:
        shown = layout_panel_ids(layout)
    except ValueError as err:
        return problems + [str(err)]
    for panel_id in sorted({i for i in shown if shown.count(i) > 1}):
        problems.append(f"{panel_id}: appears {shown.count(panel_id)} times in the layout")
    for panel_id in sorted(set(shown) - set(config_by_id)):
        problems.append(f"{panel_id}: in the layout but has no config in configById")
    for panel_id in sorted(set(config_by_id) - set(shown)):
        problems.append(f"{panel_id}: has a config but is not in the layout")
    for panel_id in sorted(set(shown) | set(config_by_id)):
        kind, sep, suffix = panel_id.partition("!")
        if not sep or not kind or not suffix:
            problems.append(f"{panel_id}: not a '<PanelType>!<id>' panel id")
        elif kind not in KNOWN_PANEL_TYPES:
            problems.append(f"{panel_id}: panel type {kind!r} not checked by this test")
    return problems


def parse_message_path(path):
    """Split a Foxglove message path into topic and field names.

    Parameters
    ----------
    path : str
        E.g. ``"/pose/actual.pitch_rad"``, ``"/run/metadata"``,
        ``"/a/b/c.field.sub[0]"`` or ``'/"odd.topic".x'``.  The topic runs to
        the first ``.`` (topics may have any number of ``/``; a topic with dots
        is quoted); ``[...]`` indexing/slices and ``{...}`` filters are dropped.

    Returns
    -------
    tuple of (str, list of str)
        The topic and the field names, outermost first (empty for a topic).

    Raises
    ------
    ValueError
        For an empty path, one not starting with ``/``, or an empty field.
    """
    if not path or not path.startswith("/"):
        raise ValueError(f"message path {path!r} does not start with '/'")
    if path.startswith('/"'):
        end = path.find('"', 2)
        if end < 0:
            raise ValueError(f"unterminated quoted topic in {path!r}")
        topic, rest = path[2:end], path[end + 1:]
    else:
        cut = min([i for i in (path.find("."), path.find("{"), path.find("["))
                   if i >= 0], default=len(path))
        topic, rest = path[:cut], path[cut:]
    rest = _drop_brackets(rest)
    if not rest:
        return topic, []
    if not rest.startswith("."):
        raise ValueError(f"cannot parse {path!r} after topic {topic!r}")
    fields = rest[1:].split(".")
    if any(not f for f in fields):
        raise ValueError(f"empty field name in {path!r}")
    return topic, fields


def _drop_brackets(text):
    out, depth = [], 0
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif depth == 0:
            out.append(ch)
    return "".join(out)


def panel_message_paths(layout):
    """Message paths of the Plot, State Transitions and Raw Messages panels.

    Parameters
    ----------
    layout : dict
        A parsed layout.

    Returns
    -------
    list of dict
        One entry per path: ``panel``, ``key`` (where in the config),
        ``path``, ``plotted`` (must be a number) and, for series,
        ``timestampMethod`` and ``timestampPath``.
    """
    out = []
    for panel_id, config in layout.get("configById", {}).items():
        kind = panel_type(panel_id)
        if kind in ("Plot", "StateTransitions"):
            for i, series in enumerate(config.get("paths", [])):
                value = series.get("value", "")
                try:
                    float(value)
                    continue  # a reference line (a constant), not a message path
                except ValueError:
                    pass
                out.append({"panel": panel_id, "key": f"paths[{i}]", "path": value,
                            "plotted": kind == "Plot",
                            "timestampMethod": series.get("timestampMethod"),
                            "timestampPath": series.get("timestampPath")})
            x_path = config.get("xAxisPath") or {}
            if config.get("xAxisVal") in ("custom", "currentCustom") and x_path.get("value"):
                out.append({"panel": panel_id, "key": "xAxisPath", "path": x_path["value"],
                            "plotted": True})
        elif kind == "RawMessages":
            out.append({"panel": panel_id, "key": "topicPath",
                        "path": config.get("topicPath", ""), "plotted": False})
            if config.get("diffEnabled") and config.get("diffTopicPath"):
                out.append({"panel": panel_id, "key": "diffTopicPath",
                            "path": config["diffTopicPath"], "plotted": False})
    return out


def resolve_schema(schema, fields):
    """The sub-schema at ``fields`` of a JSON schema, or None if absent.

    Parameters
    ----------
    schema : dict
        A JSON schema (``properties`` for objects, ``items`` for arrays).
    fields : list of str
        Field names, outermost first.

    Returns
    -------
    dict or None
        The schema of the field, None if a name is not a property.
    """
    node = schema
    for name in fields:
        while node.get("type") == "array" and isinstance(node.get("items"), dict):
            node = node["items"]
        props = node.get("properties")
        if not isinstance(props, dict) or name not in props:
            return None
        node = props[name]
    return node


def _is_time(schema):
    props = (schema or {}).get("properties", {})
    return {"sec", "nsec"} <= set(props)


def path_problems(layout, channels):
    """Message paths of the layout that the log cannot serve.

    Parameters
    ----------
    layout : dict
        A parsed layout.
    channels : dict
        ``topic -> JSON schema`` (dict) of the log's channels.

    Returns
    -------
    list of str
        One line per problem; empty if every path resolves.
    """
    problems = []
    for entry in panel_message_paths(layout):
        where = f"{entry['panel']} {entry['key']} {entry['path']!r}"
        try:
            topic, fields = parse_message_path(entry["path"])
        except ValueError as err:
            problems.append(f"{where}: {err}")
            continue
        if topic not in channels:
            problems.append(f"{where}: topic {topic!r} is not in the log")
            continue
        schema = channels[topic]
        target = resolve_schema(schema, fields)
        if target is None:
            problems.append(f"{where}: {'.'.join(fields)!r} is not a field of the "
                            f"schema of {topic}")
            continue
        if entry["plotted"] and target.get("type") not in NUMBER_TYPES:
            problems.append(f"{where}: plotted field has type {target.get('type')!r}, "
                            "not a number")
        if "timestampMethod" not in entry:
            continue
        method = entry["timestampMethod"]
        if method not in TIMESTAMP_METHODS:
            problems.append(f"{where}: unknown timestampMethod {method!r}")
        elif method == "headerStamp" and not _is_time(resolve_schema(schema, ["header", "stamp"])):
            problems.append(f"{where}: headerStamp, but {topic} has no header.stamp")
        elif method == "customField":
            stamp = entry.get("timestampPath") or ""
            try:
                stamp_topic, stamp_fields = parse_message_path(stamp)
            except ValueError:
                stamp_topic, stamp_fields = None, []
            if stamp_topic != topic or not _is_time(resolve_schema(schema, stamp_fields)):
                problems.append(f"{where}: customField timestampPath {stamp!r} is no "
                                f"time field of {topic}")
    return problems


def layout_problems(layout, channels):
    """All problems of a layout against a log (structure, then paths)."""
    problems = structure_problems(layout)
    if isinstance(layout, dict) and isinstance(layout.get("configById"), dict):
        problems += path_problems(layout, channels)
    return problems


def read_channels(mcap_path):
    """JSON schemas of the channels of an MCAP file.

    Parameters
    ----------
    mcap_path : path-like
        An MCAP file whose channels have ``jsonschema`` schemas.

    Returns
    -------
    dict
        ``topic -> parsed JSON schema``.
    """
    with open(mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
    out = {}
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == "jsonschema", (channel.topic, schema.encoding)
        assert channel.message_encoding == "json", (channel.topic, channel.message_encoding)
        out[channel.topic] = json.loads(schema.data)
    return out


# --------------------------------------------------------------------------
# fixtures
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def layout():
    """The shipped layout, parsed."""
    return load_layout()


@pytest.fixture(scope="module")
def run_mcap(sim_pitch_report_run):
    """``run.mcap`` of the 2-s simulated pitch test of the report tests (conftest)."""
    path = sim_pitch_report_run / "run.mcap"
    assert path.is_file()
    return path


@pytest.fixture(scope="module")
def channels(run_mcap):
    """``topic -> JSON schema`` of the run's log."""
    return read_channels(run_mcap)


# --------------------------------------------------------------------------
# the layout file on its own
# --------------------------------------------------------------------------

def test_layout_is_json_with_foxglove_top_level_keys():
    text = LAYOUT_PATH.read_text(encoding="utf-8")
    data = json.loads(text)
    assert isinstance(data, dict)
    assert TOP_LEVEL_KEYS <= set(data), sorted(TOP_LEVEL_KEYS - set(data))
    assert isinstance(data["configById"], dict) and data["configById"]
    assert isinstance(data["globalVariables"], dict)
    assert isinstance(data["userNodes"], dict)
    assert isinstance(data["playbackConfig"], dict)
    # what the mosaic shows: test_mosaic_panels_and_configs_match; what the panels
    # plot: test_every_plotted_path_gives_a_finite_number_per_control_period


def test_mosaic_panels_and_configs_match(layout):
    assert structure_problems(layout) == []
    assert sorted(layout_panel_ids(layout)) == sorted(layout["configById"])


def test_every_series_plots_against_log_time(layout):
    """The messages have no ``header``: headerStamp would plot nothing."""
    entries = [e for e in panel_message_paths(layout) if "timestampMethod" in e]
    assert entries
    assert {e["timestampMethod"] for e in entries} == {"receiveTime"}


@pytest.mark.parametrize("path, expected", [
    ("/pose/actual.pitch_rad", ("/pose/actual", ["pitch_rad"])),
    ("/pose_error.pitch_deg", ("/pose_error", ["pitch_deg"])),
    ("/motor/velocity_theoretical.motor1_rad_s",
     ("/motor/velocity_theoretical", ["motor1_rad_s"])),
    ("/a/b/c/d.e.f", ("/a/b/c/d", ["e", "f"])),
    ("/run/metadata", ("/run/metadata", [])),
    ("/run/metadata.metadata.rig", ("/run/metadata", ["metadata", "rig"])),
    ("/t.items[0].x", ("/t", ["items", "x"])),
    ("/t{id==1}.x", ("/t", ["x"])),
    ('/"odd.topic".x', ("odd.topic", ["x"])),
])
def test_parse_message_path(path, expected):
    assert parse_message_path(path) == expected


@pytest.mark.parametrize("path", ["", "pose/actual.x_m", "/pose/actual.", "/a..b", '/"open'])
def test_parse_message_path_rejects(path):
    with pytest.raises(ValueError):
        parse_message_path(path)


def test_layout_opens_the_pitch_test_figures(layout):
    """Figures 13-17 of the pitch test, tensions, D5 and the run metadata."""
    paths = {(e["panel"], e["path"]) for e in panel_message_paths(layout)}
    by_path = {}
    for panel_id, path in paths:
        by_path.setdefault(path, set()).add(panel_id)

    def same_panel(*wanted):
        panels = [by_path.get(p, set()) for p in wanted]
        return bool(set.intersection(*panels))

    assert same_panel("/pose/desired.pitch_rad", "/pose/actual.pitch_rad")
    assert "/pose_error.pitch_deg" in by_path
    assert same_panel("/motor/velocity.motor1_rad_s",
                      "/motor/velocity_theoretical.motor1_rad_s")
    assert "/motor/velocity_error.motor1_rad_s" in by_path
    assert same_panel("/motor/torque_applied.motor1_N_m", "/motor/torque_command.motor1_N_m")
    assert same_panel(*[f"/wire/tension.wire{i}_N" for i in range(1, 9)])
    assert same_panel(*[f"/wire/tension_command.wire{i}_N" for i in range(1, 9)])
    assert same_panel("/disturbance/actual.D5_N_m2", "/disturbance/estimate.D5_N_m2")
    assert any(panel_type(p) == "RawMessages" for p in by_path.get("/run/metadata", ()))


# --------------------------------------------------------------------------
# the layout against a real log
# --------------------------------------------------------------------------

def test_every_message_path_names_a_logged_field(layout, channels):
    assert layout_problems(layout, channels) == []
    # the test saw the panels it should have checked
    checked = {e["panel"] for e in panel_message_paths(layout)}
    assert checked == {p for p in layout["configById"]
                       if panel_type(p) in ("Plot", "RawMessages")}


def read_messages(mcap_path, topics):
    """The messages of ``topics`` in an MCAP file, in log order.

    Returns
    -------
    dict
        ``topic -> (log times in ns (list of int), decoded JSON messages (list))``.
    """
    out = {topic: ([], []) for topic in topics}
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(topics)):
            out[channel.topic][0].append(message.log_time)
            out[channel.topic][1].append(json.loads(message.data))
    return out


def field_value(message, fields):
    """The value at ``fields`` (outermost first) of a decoded message (KeyError if absent)."""
    for name in fields:
        message = message[name]
    return message


def test_every_plotted_path_gives_a_finite_number_per_control_period(layout, run_mcap,
                                                                     sim_pitch_report_run):
    """What each panel would show, read from the messages themselves (the schema check
    above trusts the schemas): every plotted path has, in every message of its topic,
    a finite JSON number (not null, a string or a boolean), one message per control
    period at log times k h from 0 to the run's end, so a series is as long as the run;
    the Raw Messages topics have at least one message, a JSON object."""
    summary = read_summary(sim_pitch_report_run)
    period_ns = summary["control_period_s"] * 1e9
    n = int(round(summary["duration_s"] / summary["control_period_s"])) + 1
    entries = panel_message_paths(layout)
    parsed = [(e, *parse_message_path(e["path"])) for e in entries]
    messages = read_messages(run_mcap, {topic for _, topic, _ in parsed})
    plotted = 0
    for entry, topic, fields in parsed:
        times, decoded = messages[topic]
        where = f"{entry['panel']} {entry['path']}"
        if not entry["plotted"]:
            assert decoded and all(isinstance(m, dict) for m in decoded), where
            continue
        plotted += 1
        assert times == [round(k * period_ns) for k in range(n)], where
        values = [field_value(m, fields) for m in decoded]
        bad = [v for v in values if type(v) not in (int, float)]
        assert not bad, f"{where}: not numbers: {bad[:3]}"
        assert np.all(np.isfinite(values)), f"{where}: {np.count_nonzero(~np.isfinite(values))}"
    assert plotted == sum(e["plotted"] for e in entries) > 0


def test_log_timestamp_field_is_the_log_time(run_mcap):
    """Why receiveTime: the ``timestamp`` field is the MCAP log time itself."""
    seen = 0
    with open(run_mcap, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            stamp = json.loads(message.data)["timestamp"]
            assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == message.log_time, \
                channel.topic
            seen += 1
    assert seen > 0


# --------------------------------------------------------------------------
# the checker catches broken layouts
# --------------------------------------------------------------------------

def _series(layout, panel_id, value):
    for series in layout["configById"][panel_id]["paths"]:
        if series["value"] == value:
            return series
    raise KeyError((panel_id, value))


def test_checker_reports_a_wrong_field(layout, channels):
    broken = copy.deepcopy(layout)
    # pitch_deg exists on /pose_error, not on /pose/actual (rad there)
    _series(broken, "Plot!pitch", "/pose/actual.pitch_rad")["value"] = "/pose/actual.pitch_deg"
    problems = layout_problems(broken, channels)
    assert len(problems) == 1
    assert "Plot!pitch" in problems[0] and "'pitch_deg' is not a field" in problems[0]


def test_checker_reports_broken_copies(layout, channels):
    broken = copy.deepcopy(layout)
    _series(broken, "Plot!pitch_error", "/pose_error.pitch_deg")["value"] = "/pose/error.pitch_deg"
    _series(broken, "Plot!motor1_velocity",
            "/motor/velocity.motor1_rad_s")["timestampMethod"] = "headerStamp"
    broken["configById"]["RawMessages!run_metadata"]["topicPath"] = "/run/meta"
    broken["configById"]["Plot!wire_tension"]["paths"].append(
        {"value": "/run/metadata.metadata.rig", "enabled": True,
         "timestampMethod": "receiveTime"})
    broken["configById"]["Plot!orphan"] = {"paths": []}
    del broken["configById"]["Plot!disturbance_pitch"]
    problems = "\n".join(layout_problems(broken, channels))
    assert "topic '/pose/error' is not in the log" in problems
    assert "headerStamp, but /motor/velocity has no header.stamp" in problems
    assert "topic '/run/meta' is not in the log" in problems
    assert "type 'string', not a number" in problems
    assert "Plot!orphan: has a config but is not in the layout" in problems
    assert "Plot!disturbance_pitch: in the layout but has no config" in problems
    assert len(problems.splitlines()) == 6


#: A stand-in for the log's channels where the real run adds nothing.
POSE_CHANNELS = {"/pose/actual": {"type": "object", "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                   "nsec": {"type": "integer"}}},
    "pitch_rad": {"type": "number"}}}}


def test_checker_reports_a_bad_structure():
    channels = POSE_CHANNELS
    assert layout_problems([], channels) == ["the layout is not a JSON object"]
    no_keys = layout_problems({"configById": {}, "layout": None}, channels)
    assert no_keys == ["missing top-level keys ['globalVariables', 'playbackConfig', "
                       "'userNodes']"]
    bad_tree = {k: {} for k in TOP_LEVEL_KEYS} | {"layout": {"first": "Plot!a"}}
    assert "not a mosaic node" in layout_problems(bad_tree, channels)[0]
    twice = {k: {} for k in TOP_LEVEL_KEYS} | {
        "configById": {"Plot!a": {"paths": []}, "Mystery": {}},
        "layout": {"first": "Plot!a", "second": "Plot!a", "direction": "row"}}
    problems = "\n".join(layout_problems(twice, channels))
    assert "Plot!a: appears 2 times" in problems
    assert "Mystery: not a '<PanelType>!<id>' panel id" in problems


def test_tab_panels_are_walked():
    channels = POSE_CHANNELS
    tabbed = {"configById": {
        "Tab!t": {"activeTabIdx": 0, "tabs": [
            {"title": "pitch", "layout": {"first": "Plot!a", "second": "Plot!b",
                                          "direction": "column"}}]},
        "Plot!a": {"paths": [{"value": "/pose/actual.pitch_rad", "enabled": True,
                              "timestampMethod": "receiveTime"}]},
        "Plot!b": {"paths": [{"value": "/pose/actual.nope", "enabled": True,
                              "timestampMethod": "receiveTime"}]}},
        "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
        "layout": "Tab!t"}
    assert sorted(layout_panel_ids(tabbed)) == ["Plot!a", "Plot!b", "Tab!t"]
    problems = layout_problems(tabbed, channels)
    assert len(problems) == 1 and "Plot!b" in problems[0] and "'nope'" in problems[0]
