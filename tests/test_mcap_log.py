"""Tests of the MCAP run logger ``wdpr_hil.log.mcap_log``."""

import json
import logging
import shutil

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from numpy.testing import assert_allclose

from wdpr_hil.log.mcap_log import (RUN_METADATA_NAME, RUN_METADATA_TOPIC,
                               IncrementalRunLog, SignalGroup, read_run_mcap,
                               write_run_mcap)

MAGIC = b"\x89MCAP0\r\n"
POSE_FIELDS = ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]
TENSION_FIELDS = [f"T{i}_N" for i in range(8)]


def _strict_json(data):
    """json.loads that refuses NaN / Infinity tokens (not JSON)."""
    def refuse(token):
        raise ValueError(f"non-JSON constant {token}")
    return json.loads(data, parse_constant=refuse)


def _groups(rng):
    t_pose = np.arange(500) * 1e-3
    t_tension = np.arange(250) * 2e-3 + 1e-4
    t_event = np.array([0.0105, 0.25, 0.4999])
    return [
        SignalGroup("/pose/actual", list(POSE_FIELDS),
                    "Pose of P in W (m, rad, ZYX roll-pitch-yaw)",
                    t_pose, rng.standard_normal((500, 6))),
        SignalGroup("/wires/tension", list(TENSION_FIELDS),
                    "Wire tensions T_i, N", t_tension,
                    1e3 * rng.random((250, 8))),
        SignalGroup("/events/e_stop", ["active_bool"], "E-stop input (0/1)",
                    t_event, np.array([[0.0], [1.0], [0.0]])),
    ]


def _summary(path):
    with open(path, "rb") as f:
        return make_reader(f).get_summary()


def _messages_by_topic(path):
    """(schema, channel, message) per topic, via the mcap indexed reader."""
    out = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
                log_time_order=False):
            out.setdefault(channel.topic, []).append((schema, channel, message))
    return out


def _check_foxglove_schema(schema, path="root"):
    """Rules of Foxglove's JSON-schema parser (parseJsonSchema.ts): objects
    need "properties"; field types must be single strings it supports."""
    assert schema.get("type") == "object", path
    assert isinstance(schema.get("properties"), dict), path
    for name, field in schema["properties"].items():
        kind = field.get("type")
        assert kind in ("object", "number", "integer", "string", "boolean"), \
            f"{path}.{name}: {kind!r}"
        if kind == "object":
            _check_foxglove_schema(field, f"{path}.{name}")


# ------------------------------------------------------------ write_run_mcap


def test_round_trip_of_several_groups(tmp_path):
    groups = _groups(np.random.default_rng(1))
    path = tmp_path / "run.mcap"
    write_run_mcap(path, groups, {"rig": "wdpr8"})

    read, _ = read_run_mcap(path)
    assert set(read) == {g.topic for g in groups}
    for g in groups:
        r = read[g.topic]
        assert r.field_names == g.field_names
        assert r.description == g.description
        assert r.values.shape == g.values.shape
        assert_allclose(r.times_s, g.times_s, rtol=0, atol=1e-9)
        # JSON floats are written with their shortest round-trip repr: exact.
        assert_allclose(r.values, g.values, rtol=0, atol=0)

    summary = _summary(path)
    assert summary.statistics is not None
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == {g.topic for g in groups} | {RUN_METADATA_TOPIC}
    for g in groups:
        channel = channels[g.topic]
        assert channel.message_encoding == "json"
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == "jsonschema"
        assert schema.name == "wdpr_hil." + g.topic.strip("/").replace("/", ".")
        schema_json = json.loads(schema.data)
        _check_foxglove_schema(schema_json)
        props = schema_json["properties"]
        assert list(props) == ["timestamp"] + g.field_names
        assert set(props["timestamp"]["properties"]) == {"sec", "nsec"}
        for name in g.field_names:
            assert props[name]["type"] == "number"
            assert props[name]["title"] == name
        assert summary.statistics.channel_message_counts[channel.id] == len(
            g.times_s)


def test_messages_are_foxglove_json_in_log_time_order(tmp_path):
    groups = _groups(np.random.default_rng(2))
    path = tmp_path / "run.mcap"
    start_ns = 1_700_000_000_123_456_789
    write_run_mcap(path, groups, {}, start_time_ns=start_ns)

    with open(path, "rb") as f:
        log_times = [m.log_time for _, _, m in
                     make_reader(f).iter_messages(log_time_order=False)]
    assert log_times == sorted(log_times)

    by_topic = _messages_by_topic(path)
    for g in groups:
        messages = by_topic[g.topic]
        assert len(messages) == len(g.times_s)
        for i, (_, _, message) in enumerate(messages):
            expected_ns = start_ns + round(g.times_s[i] * 1e9)
            assert message.log_time == expected_ns
            assert message.publish_time == expected_ns
            payload = _strict_json(message.data)
            assert payload["timestamp"] == {"sec": expected_ns // 10**9,
                                            "nsec": expected_ns % 10**9}
            assert list(payload) == ["timestamp"] + g.field_names
            assert [payload[k] for k in g.field_names] == g.values[i].tolist()

    # read_run_mcap returns absolute log times in s.
    read, _ = read_run_mcap(path)
    for g in groups:
        assert_allclose(read[g.topic].times_s - start_ns / 1e9, g.times_s,
                        rtol=0, atol=1e-6)


def test_metadata_round_trip(tmp_path):
    metadata = {"rig": "wdpr8_lab", "controller": "computed_torque",
                "git_revision": "0123abcd", "note": "Zugkraft ≥ 10 N, \"quoted\""}
    path = tmp_path / "run.mcap"
    write_run_mcap(path, _groups(np.random.default_rng(3)), metadata)

    _, read_metadata = read_run_mcap(path)
    assert read_metadata == metadata

    with open(path, "rb") as f:
        records = list(make_reader(f).iter_metadata())
    assert [(r.name, r.metadata) for r in records] == [(RUN_METADATA_NAME,
                                                       metadata)]

    messages = _messages_by_topic(path)[RUN_METADATA_TOPIC]
    assert len(messages) == 1
    schema, channel, message = messages[0]
    assert channel.message_encoding == "json"
    assert schema.encoding == "jsonschema"
    _check_foxglove_schema(json.loads(schema.data))
    assert _strict_json(message.data)["metadata"] == metadata


def test_nan_round_trip(tmp_path):
    t = np.arange(4) * 0.01
    values = np.array([[1.0, np.nan], [np.nan, np.nan], [-0.0, 2.5e-300],
                       [np.inf, -np.inf]])
    path = tmp_path / "run.mcap"
    write_run_mcap(path, [SignalGroup("/s", ["a_m", "b_m"], "test", t, values)],
                   {})

    raw = [_strict_json(m.data) for _, _, m in _messages_by_topic(path)["/s"]]
    assert raw[0]["b_m"] is None and raw[1] == {
        "timestamp": {"sec": 0, "nsec": 10_000_000}, "a_m": None, "b_m": None}

    read, _ = read_run_mcap(path)
    got = read["/s"].values
    # NaN -> null -> NaN; +-inf are not JSON either and also come back as NaN.
    expected = np.where(np.isfinite(values), values, np.nan)
    assert_allclose(got, expected, rtol=0, atol=0, equal_nan=True)
    assert np.signbit(got[2, 0])


def test_empty_group_and_no_groups(tmp_path):
    empty = SignalGroup("/empty", ["a_m"], "no samples", np.zeros(0),
                        np.zeros((0, 1)))
    path = tmp_path / "run.mcap"
    write_run_mcap(path, [empty], {"k": "v"})
    read, metadata = read_run_mcap(path)
    assert read["/empty"].values.shape == (0, 1)
    assert read["/empty"].times_s.shape == (0,)
    assert metadata == {"k": "v"}

    write_run_mcap(path, [], {})
    assert read_run_mcap(path) == ({}, {})


def test_wrong_shape_raises_naming_topic_and_leaves_no_file(tmp_path):
    rng = np.random.default_rng(4)
    groups = _groups(rng)
    groups[1].values = groups[1].values[:, :5]  # 5 columns for 8 fields
    path = tmp_path / "run.mcap"
    with pytest.raises(ValueError, match="/wires/tension"):
        write_run_mcap(path, groups, {})
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left either

    # An existing log under the final name is left untouched.
    path.write_bytes(b"previous run")
    with pytest.raises(ValueError, match="/wires/tension"):
        write_run_mcap(path, groups, {})
    assert path.read_bytes() == b"previous run"


@pytest.mark.parametrize("broken, match", [
    (lambda g: setattr(g, "times_s", g.times_s[:-1]), "values must have shape"),
    (lambda g: setattr(g, "times_s", g.times_s[:, None]), r"times_s must have"),
    (lambda g: g.times_s.__setitem__(3, np.nan), "finite"),
    (lambda g: g.times_s.__setitem__(0, -1.0), r"\[0, 2\*\*63\)"),
    (lambda g: setattr(g, "field_names", g.field_names[:-1] + ["x_m"]),
     "duplicate field"),
    (lambda g: setattr(g, "field_names", ["timestamp"] + g.field_names[1:]),
     "reserved"),
])
def test_invalid_groups_raise_naming_topic(tmp_path, broken, match):
    groups = _groups(np.random.default_rng(5))
    broken(groups[0])
    path = tmp_path / "run.mcap"
    with pytest.raises(ValueError, match=match) as info:
        write_run_mcap(path, groups, {})
    assert "/pose/actual" in str(info.value)
    assert not path.exists()


def test_invalid_file_level_arguments(tmp_path):
    groups = _groups(np.random.default_rng(6))
    path = tmp_path / "run.mcap"
    with pytest.raises(ValueError, match="duplicate topics"):
        write_run_mcap(path, groups + groups[:1], {})
    with pytest.raises(ValueError, match="reserved"):
        write_run_mcap(path, [SignalGroup(RUN_METADATA_TOPIC, ["a"], "",
                                          np.zeros(1), np.zeros((1, 1)))], {})
    with pytest.raises(TypeError, match="str to str"):
        write_run_mcap(path, groups, {"seed": 3})
    assert not path.exists()


def test_failure_midway_leaves_no_file(tmp_path, monkeypatch):
    calls = {"n": 0}
    real_add_message = Writer.add_message

    def failing_add_message(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 300:
            raise OSError("disk full (simulated)")
        return real_add_message(self, *args, **kwargs)

    monkeypatch.setattr(Writer, "add_message", failing_add_message)
    path = tmp_path / "run.mcap"
    path.write_bytes(b"previous run")
    with pytest.raises(OSError, match="disk full"):
        write_run_mcap(path, _groups(np.random.default_rng(7)), {})
    assert calls["n"] > 300
    assert path.read_bytes() == b"previous run"
    assert [p.name for p in tmp_path.iterdir()] == ["run.mcap"]  # no temporary file left


# ------------------------------------------------------- IncrementalRunLog


def _write_incremental(log, n_per_topic, dt=1e-3, seed=8):
    """Interleaved 2-group log (like a 1 kHz HIL loop); returns the data."""
    rng = np.random.default_rng(seed)
    log.add_group("/pose/actual", POSE_FIELDS, "Pose of P in W (m, rad)")
    log.add_group("/wires/tension", TENSION_FIELDS, "Wire tensions, N")
    t = np.arange(n_per_topic) * dt
    pose = rng.standard_normal((n_per_topic, 6))
    tension = rng.random((n_per_topic, 8))
    tension[::97, 3] = np.nan
    for i in range(n_per_topic):
        log.write("/pose/actual", t[i], pose[i])
        log.write("/wires/tension", t[i], tension[i].tolist())
    return {"/pose/actual": (t, pose), "/wires/tension": (t, tension)}


def _assert_prefix_of(read, written):
    """Every recovered group holds the first samples written, exactly."""
    for topic, group in read.items():
        t, values = written[topic]
        n = len(group.times_s)
        assert n <= len(t)
        assert_allclose(group.times_s, t[:n], rtol=0, atol=1e-9)
        assert_allclose(group.values, values[:n], rtol=0, atol=0,
                        equal_nan=True)


def test_incremental_round_trip(tmp_path):
    path = tmp_path / "live.mcap"
    metadata = {"rig": "wdpr8", "mode": "hil"}
    with IncrementalRunLog(path, metadata) as log:
        written = _write_incremental(log, 1000)
    assert log.closed
    assert path.read_bytes()[-8:] == MAGIC

    read, read_metadata = read_run_mcap(path)
    assert read_metadata == metadata
    assert set(read) == set(written)
    for topic, (t, values) in written.items():
        assert len(read[topic].times_s) == len(t)
    _assert_prefix_of(read, written)
    assert read["/pose/actual"].field_names == POSE_FIELDS
    assert read["/pose/actual"].description == "Pose of P in W (m, rad)"

    summary = _summary(path)
    channels = {c.topic: c for c in summary.channels.values()}
    assert summary.schemas[channels["/pose/actual"].schema_id].encoding == \
        "jsonschema"
    assert summary.statistics.channel_message_counts[
        channels["/pose/actual"].id] == 1000


def test_incremental_hard_kill_recovers_flushed_chunks(tmp_path, caplog):
    path = tmp_path / "live.mcap"
    copy = tmp_path / "killed.mcap"
    log = IncrementalRunLog(path, {"rig": "wdpr8"})
    try:
        written = _write_incremental(log, 1000)  # 2000 messages, 1 s of run
        # Hard kill: whatever bytes reach the file before close() is all
        # there is.
        shutil.copyfile(path, copy)
    finally:
        log.close()
    data = copy.read_bytes()
    assert data[-8:] != MAGIC  # no footer: really a truncated file

    with caplog.at_level(logging.WARNING, logger="wdpr_hil.log.mcap_log"):
        read, metadata = read_run_mcap(copy)
    assert "no footer" in caplog.text
    assert metadata == {"rig": "wdpr8"}
    counts = {topic: len(g.times_s) for topic, g in read.items()}
    assert 0 < sum(counts.values()) <= 2000
    _assert_prefix_of(read, written)
    # At most ~flush_interval_s (0.2 s) of run time is lost.
    for topic, group in read.items():
        assert group.times_s[-1] >= written[topic][0][-1] - 0.2 - 1e-3


def test_incremental_full_chunks_reach_the_file_at_once(tmp_path):
    """Size-triggered chunks are not held back in a user-space buffer."""
    path = tmp_path / "live.mcap"
    copy = tmp_path / "killed.mcap"
    chunk_size = 2048
    with IncrementalRunLog(path, {}, chunk_size=chunk_size,
                           flush_interval_s=1e6) as log:
        written = _write_incremental(log, 500)
        shutil.copyfile(path, copy)
    read, _ = read_run_mcap(copy)
    _assert_prefix_of(read, written)
    lost = 1000 - sum(len(g.times_s) for g in read.values())
    # Only the chunk being built is lost; every message is > 100 bytes.
    assert 0 < lost <= chunk_size // 100


def test_incremental_low_rate_is_flushed_by_time(tmp_path):
    """A chunk far from full is still written once it spans 0.2 s."""
    path = tmp_path / "live.mcap"
    copy = tmp_path / "killed.mcap"
    with IncrementalRunLog(path, {}, chunk_size=16 * 2**20) as log:
        log.add_group("/slow", ["v_m"], "10 Hz signal")
        for i in range(50):
            log.write("/slow", 0.1 * i, [float(i)])
        shutil.copyfile(path, copy)
    read, _ = read_run_mcap(copy)
    times = read["/slow"].times_s
    assert times[-1] >= 4.9 - 0.2 - 1e-9
    assert_allclose(read["/slow"].values[:, 0], np.arange(len(times)),
                    rtol=0, atol=0)


def test_truncation_anywhere_is_recovered_without_error(tmp_path):
    path = tmp_path / "live.mcap"
    with IncrementalRunLog(path, {"rig": "wdpr8"}, chunk_size=8 * 1024) as log:
        written = _write_incremental(log, 300)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    previous = 0
    for size in [0, 3, 8, 20] + np.linspace(30, len(data) - 1, 40,
                                            dtype=int).tolist():
        cut.write_bytes(data[:size])
        read, _ = read_run_mcap(cut)
        _assert_prefix_of(read, written)
        count = sum(len(g.times_s) for g in read.values())
        assert count >= previous  # more bytes never give fewer messages
        previous = count
    assert previous > 0
    # A zero-filled tail (file system after a power cut) is ignored too.
    cut.write_bytes(data[:len(data) // 2] + bytes(4096))
    read, _ = read_run_mcap(cut)
    _assert_prefix_of(read, written)


def test_cut_inside_a_record_then_zero_tail_is_recovered(tmp_path):
    """A cut record followed by zeros (a power cut) ends the recovery with a warning:
    the framing walk takes the zero-padded record as whole, the mcap stream reader
    then fails on it, and what came before is kept."""
    path = tmp_path / "live.mcap"
    metadata = {"rig": "wind_tunnel_8w", "gains": "designed_sampled", "trajectory": "pitch_sine"}
    with IncrementalRunLog(path, metadata, chunk_size=8 * 1024) as log:
        written = _write_incremental(log, 300)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    # cuts inside the metadata record (from byte 65), on which the reader before the
    # public-API rewrite raised struct.error, and in the rest of the data section (its
    # last ~10 % is the summary section: a schema there cut and zero-filled would
    # replace the good one, which this recovery does not handle)
    for size in list(range(70, 140, 7)) + np.linspace(200, 0.8 * len(data), 25,
                                                       dtype=int).tolist():
        cut.write_bytes(data[:size] + bytes(4096))
        read, _ = read_run_mcap(cut)
        _assert_prefix_of(read, written)


def test_damaged_complete_file_raises(tmp_path):
    """Only a footer-less file is recovered quietly; damage inside a complete file
    (here a flipped byte in a chunk) is an error."""
    path = tmp_path / "run.mcap"
    write_run_mcap(path, _groups(np.random.default_rng(11)), {"rig": "wdpr8"})
    data = bytearray(path.read_bytes())
    first_chunk = _summary(path).chunk_indexes[0]
    data[first_chunk.chunk_start_offset + first_chunk.chunk_length // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(Exception):
        read_run_mcap(path)


def test_not_an_mcap_file_raises(tmp_path):
    path = tmp_path / "junk.mcap"
    path.write_bytes(b"this is not an MCAP file at all")
    with pytest.raises(ValueError, match="not an MCAP file"):
        read_run_mcap(path)


def test_incremental_exit_closes_on_exception(tmp_path):
    path = tmp_path / "live.mcap"
    with pytest.raises(RuntimeError, match="controller diverged"):
        with IncrementalRunLog(path, {"rig": "wdpr8"}) as log:
            written = {"/s": (np.arange(10) * 0.01, np.arange(10.0)[:, None])}
            log.add_group("/s", ["v_m"], "test")
            for t, v in zip(*written["/s"]):
                log.write("/s", t, v)
            raise RuntimeError("controller diverged")
    assert log.closed
    assert path.read_bytes()[-8:] == MAGIC
    assert _summary(path).statistics.message_count == 11  # + metadata message
    read, _ = read_run_mcap(path)
    assert len(read["/s"].times_s) == 10
    _assert_prefix_of(read, written)


def test_incremental_write_errors(tmp_path):
    log = IncrementalRunLog(tmp_path / "live.mcap", {})
    log.add_group("/s", ["a_m", "b_m"], "test")
    with pytest.raises(ValueError, match="already registered"):
        log.add_group("/s", ["a_m"], "again")
    with pytest.raises(KeyError, match="/unknown"):
        log.write("/unknown", 0.0, [1.0, 2.0])
    with pytest.raises(ValueError, match="/s: expected 2 values"):
        log.write("/s", 0.0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="/s: t_s must be finite"):
        log.write("/s", float("nan"), [1.0, 2.0])
    with pytest.raises(ValueError, match="/s: log time"):
        log.write("/s", -1.0, [1.0, 2.0])
    log.close()
    log.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        log.write("/s", 0.0, [1.0, 2.0])
