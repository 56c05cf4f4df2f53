"""Bus files (rigs/can/*.yaml, wdpr_hil.config.bus): the bundled ones load, bad ones are
refused naming file and field, a rig file of the older schema (a ``can:`` section) loads
as the IMAC-style bus it describes, the bus load of both profiles per channel, and the
``--bus`` / ``--can-channel`` options of the commands."""

import dataclasses
import shutil
import uuid
from pathlib import Path

import pytest
import yaml
from numpy.testing import assert_allclose

from wdpr_hil import defaults
from wdpr_hil.can.bus_load import (bus_load_for_bus, bus_load_for_rig, frame_bits_worst_case,
                                   require_channels_capacity)
from wdpr_hil.cli import app as cli
from wdpr_hil.config.bus import load_bus
from wdpr_hil.config.loading import ConfigError
from wdpr_hil.config.rig import load_rig, with_bus
from wdpr_hil.errors import BusOverloadError

ROOT = Path(__file__).resolve().parents[1]
CAN = ROOT / "rigs" / "can"
RIG = ROOT / "rigs" / "wind_tunnel_8w.yaml"
EDS = "cia402_servo.eds"   # the drive's EDS that the cia402 bus files name
CIA402_BUSES = {"cia402_1x8": [8], "cia402_2x4": [4, 4], "cia402_4x2": [2, 2, 2, 2]}
WATCHDOGS = ("command_timeout", "feedback_timeout")   # the Bus fields of the watchdogs


def bus_path(name, tmp_path):
    """The bundled bus file ``name``; a cia402 one whose EDS is not (yet) bundled is
    copied into ``tmp_path`` beside an EDS stub of its own (the loader only checks that
    the file exists; the CiA 402 link reads it)."""
    bundled = CAN / f"{name}.yaml"
    if load_raw(bundled)["profile"] != "cia402" or (CAN / EDS).is_file():
        return bundled
    copied = tmp_path / f"{name}.yaml"
    shutil.copy(bundled, copied)
    (tmp_path / EDS).write_text("; EDS stub of tests/test_bus_files.py\n")
    return copied


def load_raw(path):
    return yaml.safe_load(Path(path).read_text())


def write_bus(tmp_path, base, change, name="bad_bus.yaml"):
    """A copy of bus file ``base`` (its DBC / EDS paths made absolute) changed by
    ``change(dict)``."""
    data = load_raw(base)
    for key in ("dbc", "eds"):
        if key in data:
            data[key] = str((Path(base).parent / data[key]).resolve())
    change(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def expect_bus_error(path, field):
    with pytest.raises(ConfigError) as info:
        load_bus(path)
    assert str(path) in str(info.value) and info.value.field == field, str(info.value)
    return info.value


# ------------------------------------------------------------------ the bundled files

def test_the_bundled_buses_are_there():
    names = defaults.bundled_names("bus")
    assert {"imac_fd", "imac_classic", *CIA402_BUSES} <= set(names), names


@pytest.mark.parametrize("name", defaults.bundled_names("bus"))
def test_every_bundled_bus_loads(name, tmp_path):
    path = bus_path(name, tmp_path)
    bus = load_bus(path)
    raw = load_raw(path)
    assert bus.name == name == raw["name"] and bus.path == str(path) and len(bus.sha256) == 64
    assert bus.num_drives == 8
    # drive i is the i-th node id over the channels in order
    ids = [n for c in raw["channels"] for n in c["node_ids"]]
    assert [bus.node_id(i) for i in range(8)] == ids
    assert [c.name for c in bus.channels] == [c["name"] for c in raw["channels"]]
    assert isinstance(bus.channels, tuple) and isinstance(bus.channels[0].node_ids, tuple)
    if bus.profile == "imac":
        assert Path(bus.dbc_path) == (CAN / "imac_torque_mode.dbc").resolve()
        assert bus.eds_path is None
    else:
        assert Path(bus.eds_path) == (path.parent / EDS).resolve() and bus.dbc_path is None


def test_cia402_buses_spread_node_ids_1_to_8_over_their_channels(tmp_path):
    for name, sizes in CIA402_BUSES.items():
        bus = load_bus(bus_path(name, tmp_path))
        assert (bus.profile, bus.variant) == ("cia402", "cst")
        assert [len(c.node_ids) for c in bus.channels] == sizes
        assert [bus.node_id(i) for i in range(8)] == list(range(1, 9))
        assert [bus.drive_channel(i) for i in range(8)] == [
            k for k, size in enumerate(sizes) for _ in range(size)]
        assert (bus.bitrate, bus.data_bitrate) == (1_000_000, 0)
    with pytest.raises(IndexError):
        bus.node_id(8)


def test_imac_fd_holds_the_values_of_the_rig_files_can_section():
    """imac_fd is today's default: the values every rig file's can section carried
    (tests/rigs/*.yaml are rig files of that schema)."""
    bus = load_bus(CAN / "imac_fd.yaml")
    legacy_rig = load_rig(ROOT / "tests" / "rigs" / "moved_pulleys.yaml")
    legacy = legacy_rig.bus
    assert legacy.path.endswith("moved_pulleys.yaml")
    assert_same_bus(legacy, bus, legacy_rig.period_s)


def assert_same_bus(a, b, period_s):
    """Buses ``a`` and ``b`` are the same but for their names and files; their watchdogs
    (one in periods, the other in seconds, maybe) last as long at ``period_s`` (s)."""
    for field in dataclasses.fields(a):
        if field.name in WATCHDOGS:
            wa, wb = getattr(a, field.name), getattr(b, field.name)
            assert_allclose(wa.seconds_at(period_s), wb.seconds_at(period_s), rtol=1e-12)
            assert wa.periods_at(period_s) == wb.periods_at(period_s), field.name
        elif field.name not in ("path", "sha256", "name"):
            assert getattr(a, field.name) == getattr(b, field.name), field.name


# ------------------------------------------------------------------ bad files

def _set(key, value):
    return lambda d: d.update({key: value})


def _duplicate_node(d):
    d["channels"][1]["node_ids"][0] = d["channels"][0]["node_ids"][1]


def _seven_drives(d):
    d["channels"][-1]["node_ids"].pop()


def _node(k, j, value):
    def change(d):
        d["channels"][k]["node_ids"][j] = value
    return change


BAD_CIA402 = [
    ("duplicate_node_id", _duplicate_node, "channels[1].node_ids[0]"),
    ("seven_drives", _seven_drives, "channels"),
    ("node_id_zero", _node(0, 0, 0), "channels[0].node_ids[0]"),
    ("node_id_128", _node(3, 1, 128), "channels[3].node_ids[1]"),
    ("unknown_profile", _set("profile", "ethercat"), "profile"),
    ("variant_of_the_other_profile", _set("variant", "fd"), "variant"),
    ("eds_missing", _set("eds", "no_such_drive.eds"), "eds"),
    ("no_eds", lambda d: d.pop("eds"), "eds"),
    ("a_dbc_too", _set("dbc", str(CAN / "imac_torque_mode.dbc")), "dbc"),
    ("data_bitrate", _set("data_bitrate", 5_000_000), "data_bitrate"),
    ("no_channels", _set("channels", []), "channels"),
    ("duplicate_channel_name", lambda d: d["channels"][2].update(name="can0"),
     "channels[2].name"),
    ("bitrate_above_1_mbit", _set("bitrate", 2_000_000), "bitrate"),
    ("ceiling_above_one", _set("max_bus_load", 1.2), "max_bus_load"),
    ("heartbeat_zero", _set("heartbeat_period_s", 0.0), "heartbeat_period_s"),
    ("unknown_field", _set("sync_period_s", 0.001), "sync_period_s"),
    ("missing_field", lambda d: d.pop("bitrate"), "bitrate"),
]


@pytest.mark.parametrize("change, field", [b[1:] for b in BAD_CIA402],
                         ids=[b[0] for b in BAD_CIA402])
def test_bad_cia402_bus_file_is_refused_naming_file_and_field(tmp_path, change, field):
    path = write_bus(tmp_path, bus_path("cia402_4x2", tmp_path), change)
    expect_bus_error(path, field)


def _two_channels(d):
    d["channels"] = [{"name": "can0", "node_ids": [1, 2, 3, 4]},
                     {"name": "can1", "node_ids": [5, 6, 7, 8]}]


BAD_IMAC = [
    ("two_channels", _two_channels, "channels"),
    ("axes_out_of_order", _node(0, 0, 9), "channels[0].node_ids"),
    ("unknown_variant", _set("variant", "cst"), "variant"),
    ("dbc_missing", _set("dbc", "no_such.dbc"), "dbc"),
    ("an_eds_too", _set("eds", str(CAN / "imac_torque_mode.dbc")), "eds"),
    ("fd_data_bitrate_below_nominal", _set("data_bitrate", 500_000), "data_bitrate"),
]


@pytest.mark.parametrize("change, field", [b[1:] for b in BAD_IMAC],
                         ids=[b[0] for b in BAD_IMAC])
def test_bad_imac_bus_file_is_refused_naming_file_and_field(tmp_path, change, field):
    expect_bus_error(write_bus(tmp_path, CAN / "imac_fd.yaml", change), field)


# ------------------------------------------------------------------ rig files and buses

def _legacy_rig(tmp_path):
    """The shipped rig as a file of the older schema: imac_fd's values as a can section."""
    rig = load_raw(RIG)
    bus = load_raw(CAN / "imac_fd.yaml")
    del rig["bus"]
    rig["can"] = {k: v for k, v in bus.items() if k not in ("name", "profile", "channels")}
    for kind in ("command", "feedback"):   # the can section gives them in periods
        seconds = rig["can"].pop(f"{kind}_timeout_s")
        rig["can"][f"{kind}_timeout_periods"] = round(seconds / rig["control"]["period_s"])
    rig["can"]["dbc"] = str((CAN / bus["dbc"]).resolve())
    path = tmp_path / "legacy_rig.yaml"
    path.write_text(yaml.safe_dump(rig, sort_keys=False))
    return path


def test_the_shipped_rig_names_its_bus(rig):
    assert load_raw(RIG)["bus"] == "imac_fd" and "can" not in load_raw(RIG)
    assert rig.bus == load_bus(CAN / "imac_fd.yaml")
    # the IMAC-style code paths read rig.can and rig.dbc_path, as before
    assert rig.can is rig.bus and rig.can.variant == "fd"
    assert rig.dbc_path == str((CAN / "imac_torque_mode.dbc").resolve())


def test_a_rig_file_with_a_can_section_loads_as_imac_fd(tmp_path, rig):
    legacy = load_rig(_legacy_rig(tmp_path))
    assert legacy.bus.path == legacy.path and legacy.bus.sha256 == legacy.sha256
    assert_same_bus(legacy.bus, rig.bus, rig.period_s)
    assert legacy.dbc_path == rig.dbc_path
    assert legacy.can.lockstep_command_timeout_s == rig.can.lockstep_command_timeout_s
    # and the same bus load, figure for figure
    assert bus_load_for_rig(legacy).load == bus_load_for_rig(rig).load
    # the can section's fields are still checked as before, named can.*
    text = _legacy_rig(tmp_path).read_text().replace("variant: fd", "variant: fdx")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(ConfigError) as info:
        load_rig(tmp_path / "bad.yaml")
    assert info.value.field == "can.variant"


def test_a_rig_files_bus_may_be_a_path_beside_it_or_absent(tmp_path, rig):
    raw = load_raw(RIG)
    (tmp_path / "buses").mkdir()
    shutil.copy(bus_path("cia402_4x2", tmp_path / "buses"), tmp_path / "buses" / "b.yaml")
    if not (tmp_path / "buses" / EDS).exists():
        shutil.copy(CAN / EDS, tmp_path / "buses" / EDS)
    raw["bus"] = "buses/b.yaml"
    (tmp_path / "beside.yaml").write_text(yaml.safe_dump(raw))
    beside = load_rig(tmp_path / "beside.yaml")
    assert beside.bus.path == str(tmp_path / "buses" / "b.yaml")
    assert beside.bus.profile == "cia402"
    with pytest.raises(ValueError, match="not an IMAC-style bus"):
        beside.can  # noqa: B018 - the imac view refuses a CiA 402 bus
    del raw["bus"]   # neither bus nor can: the default bus
    (tmp_path / "physics_only.yaml").write_text(yaml.safe_dump(raw))
    assert load_rig(tmp_path / "physics_only.yaml").bus == load_bus(
        CAN / f"{defaults.DEFAULT_BUS}.yaml")


def test_with_bus_replaces_the_bus_and_keeps_the_rig(rig, tmp_path):
    other = with_bus(rig, CAN / "imac_classic.yaml")
    assert other.bus.variant == "classic" and rig.bus.variant == "fd"
    assert other.sha256 == rig.sha256 and with_bus(rig, None) is rig


# ------------------------------------------------------------------ bus load

def _cia402_bits_per_period(n):
    """SYNC + n (RPDO of 4 bytes + TPDO of 8 bytes), classic CAN, 11-bit ids, worst-case
    stuffing 8 s + 47 + floor((34 + 8 s - 1) / 4): 55 + n (95 + 135) bits."""
    def bits(s):
        return 8 * s + 47 + (34 + 8 * s - 1) // 4
    assert (bits(0), bits(4), bits(8)) == (55, 95, 135)
    assert all(frame_bits_worst_case(s, False, False) == (bits(s), 0) for s in (0, 1, 4, 8))
    return bits(0) + n * (bits(4) + bits(8))


# (bus, period s, the issue's figure %, channels): 8 drives at 1 kHz on one channel
# ~190 %, 2 channels of 4 ~98 %, 4 of 2 ~52 %, 2 of 4 at 500 Hz ~49 %
ISSUE_FIGURES = [("cia402_1x8", 0.001, 190, 1), ("cia402_2x4", 0.001, 98, 2),
                 ("cia402_4x2", 0.001, 52, 4), ("cia402_2x4", 0.002, 49, 2)]


@pytest.mark.parametrize("name, period, percent, channels", ISSUE_FIGURES)
def test_cia402_bus_load_reproduces_the_issues_figures(tmp_path, name, period, percent,
                                                       channels):
    bus = load_bus(bus_path(name, tmp_path))
    reports = bus_load_for_bus(bus, period)
    assert [r.channel for r in reports] == [c.name for c in bus.channels]
    assert len(reports) == channels
    for report, channel in zip(reports, bus.channels):
        n = len(channel.node_ids)
        assert report.frames_per_period == 1 + 2 * n
        assert report.bits_per_period == (_cia402_bits_per_period(n), 0)
        # heartbeats: the host's and each node's, 1 byte (65 bits), at 20 Hz
        heartbeats = (n + 1) * 65 / bus.heartbeat_period_s
        # only float sums of a few exact terms: rtol 1e-12
        assert_allclose(report.load, (_cia402_bits_per_period(n) / period + heartbeats)
                        / bus.bitrate, rtol=1e-12)
        # the issue's rounded figures (without heartbeats, which add at most 1.2 points)
        assert abs(100 * report.load - percent) < 1.5, report.load
        ids = [f.id for f in report.frames if f.periodic]
        assert ids == [0x080] + [0x200 + i for i in channel.node_ids] + [
            0x180 + i for i in channel.node_ids]
        assert report.ok == (report.load <= 0.8)


def test_overloaded_cia402_channels_are_refused_with_advice(tmp_path):
    reports = bus_load_for_bus(load_bus(bus_path("cia402_2x4", tmp_path)), 0.001)
    with pytest.raises(BusOverloadError) as err:
        require_channels_capacity(reports)
    message = str(err.value)
    for fragment in ("channel can0", "1 ms", "98.1 %", "80 %", "more channels", "--period"):
        assert fragment in message, message
    require_channels_capacity(bus_load_for_bus(load_bus(bus_path("cia402_4x2", tmp_path)),
                                               0.001))


def test_cia402_has_no_other_variant(tmp_path):
    with pytest.raises(ValueError, match="variant"):
        bus_load_for_bus(load_bus(bus_path("cia402_4x2", tmp_path)), 0.001, "fd")


@pytest.mark.parametrize("name, period, code, percent", [
    ("cia402_1x8", None, 3, ["190.7"]),
    ("cia402_2x4", None, 3, ["98.1", "98.1"]),
    ("cia402_4x2", None, 0, ["51.9"] * 4),
    ("cia402_2x4", "0.002", 0, ["49.4", "49.4"]),
    ("imac_fd", None, 0, ["35.7"]),
    ("imac_classic", None, 3, ["223.0"]),
    ("imac_classic", "0.003", 0, ["74.7"]),
])
def test_bus_load_command_prints_each_channel_and_exits_3_above_the_ceiling(
        tmp_path, capsys, name, period, code, percent):
    argv = ["bus-load", "--bus", str(bus_path(name, tmp_path))]
    assert cli.main(argv + (["--period", period] if period else [])) == code
    captured = capsys.readouterr()
    verdicts = [line for line in captured.out.splitlines() if line.startswith("verdict:")]
    assert [v.split("(")[1].split(" %")[0] for v in verdicts] == percent
    assert captured.out.count("per control period:") == len(percent)
    assert ("OVERLOADED" in captured.out) == (code == 3)
    assert ("wdpr-hil bus-load: CAN bus overloaded" in captured.err) == (code == 3)


def test_bus_load_of_a_bundled_bus_name(capsys):
    """--bus takes a bundled name; without --bus the rig file's bus is used."""
    assert cli.main(["bus-load", "--bus", "imac_classic", "--period", "0.005"]) == 0
    assert "imac_classic" in capsys.readouterr().out
    assert cli.main(["bus-load"]) == 0
    assert "bus imac_fd" in capsys.readouterr().out


# ------------------------------------------------------------------ --bus, --can-channel

def test_can_channel_count_mismatch_exits_2_naming_the_option(tmp_path, capsys):
    argv = ["emulate-rig", "--can-interface", "virtual", "--can-channel",
            f"{uuid.uuid4().hex},{uuid.uuid4().hex}", "--bus", "imac_fd",
            "--log", str(tmp_path / "e.mcap"), "--idle-exit", "0.1"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "argument --can-channel: 2 channel(s) given" in err and "imac_fd" in err
    out = tmp_path / "out"
    assert cli.main(["pitch-test", "--target", "hil", "--can-interface", "virtual",
                     "--can-channel", "a,b", "--out", str(out), "--quiet"]) == 2
    assert "argument --can-channel" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "e.mcap").exists()


def test_options_of_one_profile_are_refused_on_the_other(tmp_path, capsys):
    """A cia402 bus runs over CAN (tests/test_hil.py); what only one profile has is
    refused with exit 2 naming the option, before anything is built, opened or sent."""
    bus = str(bus_path("cia402_4x2", tmp_path))
    channels = ",".join(uuid.uuid4().hex for _ in range(4))
    log = tmp_path / "e.mcap"
    emulate = ["emulate-rig", "--can-interface", "virtual", "--log", str(log)]
    cases = [
        (emulate + ["--bus", bus, "--can-channel", channels, "--serve-remote", "127.0.0.1:0"],
         "--serve-remote: one python-can-remote server serves one channel"),
        (emulate + ["--bus", bus, "--can-channel", channels, "--inject-fault", "over-speed=9@1"],
         "--inject-fault 'over-speed=9@1': expected drive-fault=NODE or over-speed=NODE@T"),
        (emulate + ["--can-channel", "x", "--inject-fault", "drive-fault=1"],
         "--inject-fault: the emulator's own faults are of a cia402 bus"),
    ]
    out = tmp_path / "out"
    pitch = ["pitch-test", "--target", "hil", "--can-interface", "virtual", "--out", str(out),
             "--quiet"]
    cases += [
        (pitch + ["--bus", bus, "--can-channel", channels, "--inject-fault", "drop=0.1"],
         "--inject-fault 'drop=0.1' on a CiA 402 bus: expected one of stop-heartbeat@T"),
        (pitch + ["--bus", bus, "--can-channel", channels, "--inject-fault", "nmt-stop=12@1"],
         "nmt-stop=NODE@T (NODE one of [1, 2, 3, 4, 5, 6, 7, 8])"),
        (pitch + ["--can-channel", "x", "--no-fault-reset"],
         "--no-fault-reset: a cia402 bus only"),
        (pitch + ["--can-channel", "x", "--inject-fault", "stop-sync@1"],
         "--inject-fault 'stop-sync@1': expected drop=F or one of"),
    ]
    for argv, message in cases:
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err, (argv, err)
    assert not out.exists() and not log.exists()


def test_a_bad_bus_option_exits_2_naming_the_bundled_buses(capsys):
    with pytest.raises(SystemExit) as code:
        cli.main(["bus-load", "--bus", "no_such_bus"])
    assert code.value.code == 2
    assert "argument --bus" in capsys.readouterr().err


def test_campaign_takes_a_bus_to_record():
    args = cli.build_parser().parse_args(["campaign", "--samples", "1", "--out", "x",
                                          "--trajectory", "pitch_sine", "--bus",
                                          "imac_classic"])
    assert Path(args.bus) == CAN / "imac_classic.yaml"


def test_a_bad_bus_file_given_to_a_command_exits_2_naming_file_and_field(tmp_path, capsys):
    bad = write_bus(tmp_path, CAN / "imac_fd.yaml", _set("variant", "fdx"))
    assert cli.main(["bus-load", "--bus", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "field 'variant'" in err


def test_legacy_and_bus_rig_files_give_the_same_bus_load_table(tmp_path, capsys):
    assert cli.main(["bus-load", "--rig", str(_legacy_rig(tmp_path))]) == 0
    legacy = capsys.readouterr().out.splitlines()
    assert cli.main(["bus-load", "--rig", str(RIG)]) == 0
    shipped = capsys.readouterr().out.splitlines()
    assert legacy[1:] == shipped[1:]   # the first line names the bus file
    assert legacy[0] != shipped[0]


# ------------------------------------------------------------------ watchdogs in seconds

def _in_periods(data, period_s):
    """A bus file's fields with its watchdogs in control periods of ``period_s`` (s), as
    bus files were written before seconds."""
    for kind in ("command", "feedback"):
        data[f"{kind}_timeout_periods"] = round(data.pop(f"{kind}_timeout_s") / period_s)


@pytest.mark.parametrize("name", defaults.bundled_names("bus"))
def test_watchdogs_in_seconds_last_as_long_as_the_old_files_periods(name, tmp_path, rig):
    """Every shipped bus gives its watchdogs in seconds; the same file in periods (3, as
    they were shipped) gives the same timeouts at the rig's period, in wall time (paced)
    and in periods (lock-step)."""
    path = bus_path(name, tmp_path)
    assert {"command_timeout_s", "feedback_timeout_s"} <= set(load_raw(path))
    new = load_bus(path)
    old = load_bus(write_bus(tmp_path, path, lambda d: _in_periods(d, rig.period_s),
                             name="in_periods.yaml"))
    assert old.command_timeout.periods == old.feedback_timeout.periods == 3
    assert new.command_timeout.periods is None and new.command_timeout.seconds > 0
    assert_same_bus(old, new, rig.period_s)
    for watchdog in (new.command_timeout, new.feedback_timeout):
        assert watchdog.seconds_at(rig.period_s) == 0.003   # the file's value, in wall time
        assert watchdog.periods_at(rig.period_s) == 3       # 0.003 / 0.001 rounded up
    # at another period an old file's watchdog scales with it, one in seconds does not
    assert_allclose(old.feedback_timeout.seconds_at(0.002), 0.006, rtol=1e-12)
    assert new.feedback_timeout.seconds_at(0.002) == 0.003
    assert new.feedback_timeout.periods_at(0.002) == 2


@pytest.mark.parametrize("kind", ["command", "feedback"])
def test_a_watchdog_given_both_ways_is_refused_naming_both_fields(tmp_path, kind):
    path = write_bus(tmp_path, CAN / "imac_fd.yaml",
                     _set(f"{kind}_timeout_periods", 3))
    err = expect_bus_error(path, f"{kind}_timeout_s")
    assert f"{kind}_timeout_periods" in str(err) and "both given" in str(err)


def test_a_watchdog_given_neither_way_is_refused(tmp_path):
    path = write_bus(tmp_path, CAN / "imac_fd.yaml", lambda d: d.pop("feedback_timeout_s"))
    err = expect_bus_error(path, "feedback_timeout_s")
    assert "feedback_timeout_periods" in str(err)
    path = write_bus(tmp_path, CAN / "imac_fd.yaml", _set("command_timeout_s", -0.001))
    expect_bus_error(path, "command_timeout_s")


def test_a_paced_run_with_a_watchdog_not_longer_than_a_period_is_refused(tmp_path, capsys):
    bus = load_bus(CAN / "imac_fd.yaml")
    bus.check_watchdogs(0.001)     # 3 ms at 1 ms: fine
    bus.check_watchdogs(0.0029)
    with pytest.raises(ConfigError) as info:
        bus.check_watchdogs(0.005)
    assert info.value.field == "command_timeout_s" and str(bus.path) in str(info.value)
    assert "check-host --period 0.005 --write-bus imac_fd" in str(info.value)
    # emulate-rig refuses before it opens a bus (exit 2, file and field named)
    assert cli.main(["emulate-rig", "--can-interface", "virtual", "--can-channel",
                     f"refused-{uuid.uuid4().hex}", "--mode", "paced", "--period", "0.005",
                     "--log", str(tmp_path / "rig.mcap")]) == 2
    err = capsys.readouterr().err
    assert "command_timeout_s" in err and "imac_fd.yaml" in err
    assert not (tmp_path / "rig.mcap").exists()
