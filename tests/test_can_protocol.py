"""The IMAC-style drive protocol: the DBC, the codec, the checks, the assembly.

Frames are built by ``ImacProtocol`` and read back by the assemblers of the
other side; the ids used here come from the DBC (by message name or frame
kind), never from literals.  Where a test needs a frame the protocol would not
build (an enum value outside its table), it builds it independently from the
specification: cantools raw encode with checksum 0, CRC-8 over the id's low
byte and the payload, encode again.
"""

import dataclasses
import itertools
import logging
import re
import warnings

import can
import cantools
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from wdpr_hil.can.protocol import (
    DRIVE_ENABLED, DRIVE_FAULT, DRIVE_SPEED_LIMIT, DRIVE_TORQUE_LIMIT, NUM_AXES,
    CommandAssembler, Control, CounterMonitor, EmergencyStop, FaultReason, FeedbackAssembler,
    FrameError, Heartbeat, ImacProtocol, RigFeedback, RigState, TorqueCommand, crc8_j1850,
    heartbeat_identity,
    default_dbc_path)

DBC = default_dbc_path()
VARIANTS = ("fd", "classic")
FD_SIZES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
INT32 = (-2 ** 31, 2 ** 31 - 1)
ENUM_OR_PROTECTION = ("Checksum", "AliveCounter")
IDENTIFIERS = ("RigFileHash",)  # no physical quantity, so no unit


@pytest.fixture(scope="module")
def database():
    return cantools.database.load_file(str(DBC), strict=True)


@pytest.fixture(scope="module", params=VARIANTS)
def protocol(request):
    return ImacProtocol(DBC, request.param)


def _variant_of(database, message):
    definition = database.dbc.attribute_definitions["ProtocolVariant"]
    return definition.choices[message.dbc.attributes["ProtocolVariant"].value]


def _id_of(protocol, kind):
    ids = [i for i, k in protocol.frame_kinds().items() if k == kind]
    return ids


def _command(rng, counter=17, control=Control.ENABLE):
    return TorqueCommand(counter=counter, torque_N_m=rng.uniform(-6.0, 6.0, NUM_AXES),
                         control=control)


def _feedback(rng, counter=201):
    return RigFeedback(
        counter=counter,
        position_counts=np.array([INT32[0], INT32[1], 0, -1, 1, 1048576, -5_000_000, 123_456_789],
                                 dtype=np.int64),
        velocity_rad_s=rng.uniform(-320.0, 320.0, NUM_AXES),
        applied_torque_N_m=rng.uniform(-6.0, 6.0, NUM_AXES),
        drive_status=np.array([0, DRIVE_ENABLED, DRIVE_FAULT, DRIVE_SPEED_LIMIT, DRIVE_TORQUE_LIMIT,
                               DRIVE_ENABLED | DRIVE_TORQUE_LIMIT, 15, DRIVE_FAULT | DRIVE_SPEED_LIMIT]),
        state=RigState.FAULT, fault=FaultReason.DRIVE_TORQUE_LIMIT, fault_axis=6,
        commands_lost=0, checksum_errors=1, counter_errors=65535, bad_frames=300)


def _feed_all(assembler, frames):
    """Feed frames; return the list of what feed returned."""
    return [assembler.feed(f) for f in frames]


def _all_host_frames(protocol, rng):
    return (protocol.command_frames(_command(rng))
            + [protocol.heartbeat_frame(Heartbeat("host", 3, RigState.ENABLED, FaultReason.NONE)),
               protocol.emergency_stop_frame(EmergencyStop(counter=9))])


def _all_rig_frames(protocol, rng):
    return (protocol.feedback_frames(_feedback(rng))
            + [protocol.heartbeat_frame(Heartbeat("rig", 250, RigState.FAULT,
                                                  FaultReason.HOST_HEARTBEAT_LOST))])


def _with_data(msg, data, arbitration_id=None, is_fd=None):
    """A copy of ``msg`` with other data (and optionally id or FD flag)."""
    is_fd = msg.is_fd if is_fd is None else is_fd
    return can.Message(arbitration_id=msg.arbitration_id if arbitration_id is None else arbitration_id,
                       data=bytes(data), is_extended_id=False, is_fd=is_fd, bitrate_switch=is_fd)


def _spec_frame(message, raw):
    """A frame of the cantools ``message`` built from the written specification
    (independent of the protocol's code): CRC-8/J1850 over the id's low byte and
    the payload encoded with Checksum = 0."""
    raw = dict(raw, Checksum=0)
    payload = message.encode(raw, scaling=False, strict=False)
    raw["Checksum"] = crc8_j1850(bytes([message.frame_id % 256]) + payload)
    return can.Message(arbitration_id=message.frame_id,
                       data=message.encode(raw, scaling=False, strict=False),
                       is_extended_id=False, is_fd=message.is_fd, bitrate_switch=message.is_fd)


# ---------------------------------------------------------------- the DBC

def test_dbc_parses_without_warnings(caplog):
    caplog.set_level(logging.DEBUG)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        db = cantools.database.load_file(str(DBC), strict=True)
    assert caught == []
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []
    assert len(db.messages) > 0


def test_rig_points_at_the_dbc(rig):
    assert rig.dbc_path == str(DBC)


def test_every_message_and_signal_commented_and_signals_have_units(database):
    for message in database.messages:
        assert message.comment, message.name
        for s in message.signals:
            assert s.comment, f"{message.name}.{s.name}"
            is_enum = bool(s.choices)
            assert s.unit or is_enum or s.name in ENUM_OR_PROTECTION + IDENTIFIERS, \
                f"{message.name}.{s.name} has no unit and is no enum/counter/checksum"
            if s.name in ENUM_OR_PROTECTION:
                assert (s.start % 8, s.length, s.is_signed) == (0, 8, False)


def test_frame_formats_per_variant(database):
    for message in database.messages:
        variant = _variant_of(database, message)
        assert not message.is_extended_frame
        assert message.frame_id < 2 ** 11
        if variant == "fd":
            assert message.is_fd, message.name
            assert message.length in FD_SIZES
        else:
            assert not message.is_fd, message.name
            assert message.length <= 8


def test_low_id_bytes_unique_across_the_whole_database(database):
    low = [m.frame_id % 256 for m in database.messages]
    assert len(low) == len(set(low))


def test_scaling_and_ranges_meet_the_requirements(database):
    for message in database.messages:
        for s in message.signals:
            if s.name.startswith(("Torque", "AppliedTorque")):
                assert s.unit == "N.m"
                assert s.conversion.scale <= 0.0002
                assert s.minimum <= -6.0 and s.maximum >= 6.0
            elif s.name.startswith("Velocity"):
                assert s.unit == "rad/s"
                assert s.conversion.scale <= 0.01
                assert s.minimum <= -320.0 and s.maximum >= 320.0
            elif s.name.startswith("Position"):
                assert (s.length, s.is_signed, s.conversion.scale) == (32, True, 1)
            elif s.name in ("CommandsLost", "ChecksumErrors", "CounterErrors", "BadFrames"):
                assert (s.length, s.is_signed, s.maximum) == (16, False, 65535)


def test_protocol_frame_counts_and_priorities(protocol):
    kinds = protocol.frame_kinds()
    estop = _id_of(protocol, "emergency_stop")
    assert len(estop) == 1 and estop[0] == min(kinds)
    period = protocol.period_frames()
    if protocol.variant == "fd":
        assert len(period["host_to_rig"]) == 1
        assert len(period["rig_to_host"]) <= 2
    else:
        assert all(m.length <= 8 for m in period["host_to_rig"] + period["rig_to_host"])
    assert [m.name for m in protocol.heartbeat_messages()] == [
        protocol.frame_name(_id_of(protocol, "heartbeat_host")[0]),
        protocol.frame_name(_id_of(protocol, "heartbeat_rig")[0])]


def test_both_variants_carry_the_same_information():
    def names(p, direction):
        return {s.name for m in p.period_frames()[direction] for s in m.signals} - set(ENUM_OR_PROTECTION)
    fd, classic = ImacProtocol(DBC, "fd"), ImacProtocol(DBC, "classic")
    for direction in ("host_to_rig", "rig_to_host"):
        assert names(fd, direction) == names(classic, direction)


def test_unknown_variant_is_refused():
    with pytest.raises(ValueError, match="'can20'"):
        ImacProtocol(DBC, "can20")


def _renumber(text, old_id, new_id):
    """DBC text with every reference to message ``old_id`` moved to ``new_id``."""
    return re.sub(rf"(BO_ |SG_ |VAL_ ){old_id} ", rf"\g<1>{new_id} ", text)


def _extra_signal(text):
    control = ' SG_ Control : 16|2@1+ (1,0) [0|2] "" Rig\n'
    assert control in text
    return text.replace(control, control + ' SG_ Extra : 18|2@1+ (1,0) [0|3] "x" Rig\n', 1)


def _renamed_choice(text):
    assert '2 "FAULT_RESET"' in text
    return text.replace('2 "FAULT_RESET"', '2 "RESET"', 1)


def _command_before_estop(text):
    fd = ImacProtocol(DBC, "fd")
    command = fd.period_frames()["host_to_rig"][0].frame_id
    assert fd.emergency_stop_message().frame_id > 0
    return _renumber(text, command, 0)


@pytest.mark.parametrize("change,match", [
    (_extra_signal, r"unexpected \['Extra'\]"),
    (_renamed_choice, "value table of Control"),
    (_command_before_estop, "lowest id"),
])
def test_protocol_refuses_a_dbc_that_does_not_match(tmp_path, change, match):
    path = tmp_path / "changed.dbc"
    path.write_text(change(DBC.read_text()))
    with pytest.raises(ValueError, match=match):
        ImacProtocol(path, "fd")


# ---------------------------------------------------------------- round trips

def test_frames_have_the_variant_flags(protocol, rng):
    for frame in _all_host_frames(protocol, rng) + _all_rig_frames(protocol, rng):
        assert frame.is_extended_id is False
        assert frame.is_fd is protocol.is_fd
        assert frame.bitrate_switch is protocol.is_fd
        assert frame.arbitration_id in protocol.frame_kinds()


@pytest.mark.parametrize("control", list(Control))
@pytest.mark.parametrize("counter", [0, 1, 128, 255])
def test_command_round_trip(protocol, rng, control, counter):
    cmd = _command(rng, counter, control)
    frames = protocol.command_frames(cmd)
    results = _feed_all(CommandAssembler(protocol), frames)
    assert results[:-1] == [None] * (len(frames) - 1)
    got = results[-1]
    assert isinstance(got, TorqueCommand)
    assert got.counter == counter
    assert got.control is control
    assert_allclose(got.torque_N_m, cmd.torque_N_m, rtol=0, atol=0.0001 + 1e-12)


def test_command_torques_saturate_at_the_dbc_range_and_reject_nan(protocol):
    cmd = TorqueCommand(3, np.array([10.0, -10.0, 6.5534, -6.5536, 0.0, 1e-5, -1.1e-4, 0.00031]),
                        Control.ENABLE)
    got = _feed_all(CommandAssembler(protocol), protocol.command_frames(cmd))[-1]
    assert_allclose(got.torque_N_m, [6.5534, -6.5536, 6.5534, -6.5536, 0.0, 0.0, -0.0002, 0.0004],
                    rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="NaN"):
        protocol.command_frames(TorqueCommand(3, np.full(8, np.nan), Control.ENABLE))
    with pytest.raises(ValueError, match="shape"):
        protocol.command_frames(TorqueCommand(3, np.zeros(6), Control.ENABLE))
    with pytest.raises(ValueError, match="0..255"):
        protocol.command_frames(TorqueCommand(256, np.zeros(8), Control.ENABLE))


def test_feedback_round_trip(protocol, rng):
    fb = _feedback(rng)
    frames = protocol.feedback_frames(fb)
    results = _feed_all(FeedbackAssembler(protocol), frames)
    assert results[:-1] == [None] * (len(frames) - 1)
    got = results[-1]
    assert isinstance(got, RigFeedback)
    assert got.counter == fb.counter
    assert got.position_counts.dtype == np.int64
    assert_array_equal(got.position_counts, fb.position_counts)
    assert_allclose(got.velocity_rad_s, fb.velocity_rad_s, rtol=0, atol=0.005 + 1e-9)
    assert_allclose(got.applied_torque_N_m, fb.applied_torque_N_m, rtol=0, atol=0.0001 + 1e-12)
    assert_array_equal(got.drive_status, fb.drive_status)
    assert (got.state, got.fault, got.fault_axis) == (fb.state, fb.fault, fb.fault_axis)
    assert (got.commands_lost, got.checksum_errors, got.counter_errors, got.bad_frames) == (
        fb.commands_lost, fb.checksum_errors, fb.counter_errors, fb.bad_frames)


@pytest.mark.parametrize("state,fault", [(s, f) for s in RigState for f in FaultReason])
def test_feedback_enums_round_trip(protocol, rng, state, fault):
    fb = _feedback(rng)
    fb.state, fb.fault = state, fault
    got = _feed_all(FeedbackAssembler(protocol), protocol.feedback_frames(fb))[-1]
    assert (got.state, got.fault) == (state, fault)


def test_feedback_saturates_error_counters_and_velocities(protocol, rng):
    fb = _feedback(rng)
    fb.bad_frames, fb.commands_lost = 70_000, 65_536
    fb.velocity_rad_s = np.array([400.0, -400.0, 0, 0, 0, 0, 0, 0])
    got = _feed_all(FeedbackAssembler(protocol), protocol.feedback_frames(fb))[-1]
    assert (got.bad_frames, got.commands_lost) == (65535, 65535)
    assert_allclose(got.velocity_rad_s[:2], [327.67, -327.68], rtol=0, atol=1e-9)
    fb.position_counts = fb.position_counts.copy()
    fb.position_counts[0] = 2 ** 31
    with pytest.raises(ValueError, match="position_counts"):
        protocol.feedback_frames(fb)


@pytest.mark.parametrize("fault_axis", range(0, 9))
def test_fault_axis_round_trip_and_range(protocol, rng, fault_axis):
    fb = _feedback(rng)
    fb.fault_axis = fault_axis
    assert _feed_all(FeedbackAssembler(protocol), protocol.feedback_frames(fb))[-1].fault_axis \
        == fault_axis
    fb.fault_axis = 9
    with pytest.raises(ValueError, match="fault_axis"):
        protocol.feedback_frames(fb)


def test_heartbeat_carries_period_and_rig_hash(protocol, rig):
    period_us, rig_hash = heartbeat_identity(rig)
    assert period_us == round(rig.period_s * 1e6) and 0 < rig_hash < 2**24
    hb = Heartbeat("rig", 7, RigState.DISABLED, FaultReason.NONE, period_us, rig_hash)
    assert FeedbackAssembler(protocol).feed(protocol.heartbeat_frame(hb)) == hb
    with pytest.raises(ValueError, match="period_us"):
        protocol.heartbeat_frame(dataclasses.replace(hb, period_us=70000))


def test_heartbeats_and_emergency_stop_round_trip(protocol):
    commands, feedback = CommandAssembler(protocol), FeedbackAssembler(protocol)
    for counter in (0, 77, 255):
        for state, fault in itertools.product(RigState, FaultReason):
            host = Heartbeat("host", counter, state, fault)
            assert commands.feed(protocol.heartbeat_frame(host)) == host
            rig = Heartbeat("rig", counter, state, fault)
            assert feedback.feed(protocol.heartbeat_frame(rig)) == rig
        assert commands.feed(protocol.emergency_stop_frame(EmergencyStop(counter))) \
            == EmergencyStop(counter)
    with pytest.raises(ValueError, match="sender"):
        protocol.heartbeat_frame(Heartbeat("plc", 0, RigState.ENABLED, FaultReason.NONE))


def test_spec_built_frame_is_accepted(protocol):
    """The checksum scheme as specified, built here without the protocol's
    code, gives the protocol's bytes and is accepted."""
    message = protocol.period_frames()["host_to_rig"][0]
    raw = {s.name: 0 for s in message.signals}
    raw.update(AliveCounter=42, Control=int(Control.ENABLE))
    spec = _spec_frame(message, raw)
    ours = protocol.command_frames(TorqueCommand(42, np.zeros(8), Control.ENABLE))[0]
    assert bytes(spec.data) == bytes(ours.data)
    hb = protocol.heartbeat_messages()[0]
    raw = {"AliveCounter": 7, "RigState": int(RigState.ENABLED),
           "FaultReason": int(FaultReason.COMMAND_TIMEOUT), "ControlPeriod": 1000,
           "RigFileHash": 0xABCDEF}
    assert CommandAssembler(protocol).feed(_spec_frame(hb, raw)) == Heartbeat(
        "host", 7, RigState.ENABLED, FaultReason.COMMAND_TIMEOUT, 1000, 0xABCDEF)


def test_every_frame_is_the_spec_construction(protocol, database, rng):
    """Each frame the protocol builds equals the specified construction (full
    re-encode after setting the checksum) of its own decoded raw values."""
    for frame in _all_host_frames(protocol, rng) + _all_rig_frames(protocol, rng):
        message = database.get_message_by_frame_id(frame.arbitration_id)
        raw = message.decode(bytes(frame.data), decode_choices=False, scaling=False)
        assert bytes(_spec_frame(message, raw).data) == bytes(frame.data), message.name


# ---------------------------------------------------------------- checks

def _host_side_assembler(protocol, frame):
    kind = protocol.frame_kinds()[frame.arbitration_id]
    if kind in ("feedback", "heartbeat_rig"):
        return FeedbackAssembler(protocol)
    return CommandAssembler(protocol)


def test_any_single_bit_flip_fails_the_checksum(protocol, rng):
    frames = _all_host_frames(protocol, rng) + _all_rig_frames(protocol, rng)
    flips = 0
    for frame in frames:
        data = bytes(frame.data)
        for bit in range(8 * len(data)):
            corrupted = bytearray(data)
            corrupted[bit // 8] ^= 1 << (bit % 8)
            with pytest.raises(FrameError) as err:
                _host_side_assembler(protocol, frame).feed(_with_data(frame, corrupted))
            assert err.value.kind == "checksum", (protocol.frame_name(frame.arbitration_id), bit)
            assert err.value.arbitration_id == frame.arbitration_id
            flips += 1
    assert flips == 8 * sum(len(f.data) for f in frames)


def test_valid_payload_on_another_id_fails(protocol, rng):
    frames = _all_host_frames(protocol, rng) + _all_rig_frames(protocol, rng)
    pairs = 0
    for a, b in itertools.permutations(frames, 2):
        if len(a.data) != len(b.data) or a.arbitration_id == b.arbitration_id:
            continue
        moved = _with_data(b, a.data)
        with pytest.raises(FrameError) as err:
            _host_side_assembler(protocol, b).feed(moved)
        assert err.value.kind == "checksum"
        pairs += 1
    assert pairs > 0


def test_crc8_j1850_check_value():
    # CRC catalogue, CRC-8/SAE-J1850: check = 0x4B, residue 0xC4.
    assert crc8_j1850(b"123456789") == 0x4B
    assert crc8_j1850(b"") == 0x00


def test_crc8_table_matches_bitwise_definition(rng):
    def bitwise(data):
        crc = 0xFF
        for byte in data:
            crc ^= byte
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        return crc ^ 0xFF
    for n in (1, 2, 7, 64, 65):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert crc8_j1850(data) == bitwise(data)


def test_unknown_ids_raise_unknown_id(protocol, rng):
    unused = next(i for i in range(1, 2 ** 11) if i not in protocol.frame_kinds())
    frame = protocol.command_frames(_command(rng))[0]
    with pytest.raises(FrameError) as err:
        CommandAssembler(protocol).feed(_with_data(frame, frame.data, arbitration_id=unused))
    assert (err.value.kind, err.value.arbitration_id) == ("unknown_id", unused)
    extended = can.Message(arbitration_id=frame.arbitration_id, data=frame.data,
                           is_extended_id=True, is_fd=frame.is_fd)
    with pytest.raises(FrameError) as err:
        CommandAssembler(protocol).feed(extended)
    assert err.value.kind == "unknown_id"
    # a rig->host frame is not taken by the rig, and the reverse
    with pytest.raises(FrameError) as err:
        CommandAssembler(protocol).feed(protocol.feedback_frames(_feedback(rng))[0])
    assert err.value.kind == "unknown_id"
    with pytest.raises(FrameError) as err:
        FeedbackAssembler(protocol).feed(frame)
    assert err.value.kind == "unknown_id"


def test_wrong_length_and_format_raise_length(protocol, rng):
    frame = protocol.command_frames(_command(rng))[0]
    data = bytes(frame.data)
    wrong = [data[:16], data + bytes(4), b""] if protocol.is_fd else [data[:-1], data + bytes(1), b""]
    for bad in wrong:
        assert len(bad) != len(data)
        with pytest.raises(FrameError) as err:
            CommandAssembler(protocol).feed(_with_data(frame, bad))
        assert err.value.kind == "length"
    with pytest.raises(FrameError) as err:
        CommandAssembler(protocol).feed(_with_data(frame, data, is_fd=not frame.is_fd))
    assert err.value.kind == "length"
    remote = can.Message(arbitration_id=frame.arbitration_id, is_remote_frame=True,
                         is_extended_id=False, dlc=len(data))
    with pytest.raises(FrameError) as err:
        CommandAssembler(protocol).feed(remote)
    assert err.value.kind == "length"


def test_fd_frame_is_rejected_by_the_classic_protocol(rng):
    fd, classic = ImacProtocol(DBC, "fd"), ImacProtocol(DBC, "classic")
    for frame in _all_host_frames(fd, rng):
        with pytest.raises(FrameError) as err:
            CommandAssembler(classic).feed(frame)
        assert err.value.kind == "unknown_id"
    # a classic frame's payload sent as CAN FD on the classic id
    part = classic.command_frames(_command(rng))[1]
    with pytest.raises(FrameError) as err:
        CommandAssembler(classic).feed(_with_data(part, part.data, is_fd=True))
    assert err.value.kind == "length"


def test_enum_value_outside_its_table_is_rejected(protocol):
    message = protocol.heartbeat_messages()[0]
    raw = {s.name: 0 for s in message.signals}
    raw.update(AliveCounter=1, RigState=3)   # 2-bit field, no state 3
    with pytest.raises(FrameError) as err:
        CommandAssembler(protocol).feed(_spec_frame(message, raw))
    assert err.value.kind == "length"
    assert "RigState" in str(err.value)


# ---------------------------------------------------------------- multi-frame assembly

@pytest.fixture
def classic():
    return ImacProtocol(DBC, "classic")


def test_classic_command_completes_only_with_all_parts(classic, rng):
    cmd = _command(rng, counter=10)
    frames = classic.command_frames(cmd)
    assert len(frames) == 4
    assembler = CommandAssembler(classic)
    for frame in frames[:-1]:
        assert assembler.feed(frame) is None
    assert assembler.feed(frames[-1]).counter == 10
    # the assembler starts afresh: three parts again give nothing
    for frame in frames[:-1]:
        assert assembler.feed(frame) is None


def test_classic_command_parts_out_of_order(classic, rng):
    cmd = _command(rng, counter=33)
    frames = classic.command_frames(cmd)
    for order in itertools.permutations(range(4)):
        assembler = CommandAssembler(classic)
        results = [assembler.feed(frames[i]) for i in order]
        assert results[:3] == [None] * 3
        assert_allclose(results[3].torque_N_m, cmd.torque_N_m, rtol=0, atol=0.0001 + 1e-12)


def test_classic_lost_part_then_next_counter(classic, rng):
    old = classic.command_frames(_command(rng, counter=10))
    new_cmd = _command(rng, counter=11, control=Control.DISABLE)
    new = classic.command_frames(new_cmd)
    assembler = CommandAssembler(classic)
    for i in (0, 1, 3):               # part 3 of counter 10 is lost
        assert assembler.feed(old[i]) is None
    with pytest.raises(FrameError) as err:
        assembler.feed(new[2])
    assert (err.value.kind, err.value.counter) == ("incomplete", 10)
    assert classic.frame_name(old[2].arbitration_id) in str(err.value)
    # the frame that dropped the old partial starts the new one; no second error
    assert [assembler.feed(new[i]) for i in (0, 1)] == [None, None]
    got = assembler.feed(new[3])
    assert got.counter == 11 and got.control is Control.DISABLE
    assert_allclose(got.torque_N_m, new_cmd.torque_N_m, rtol=0, atol=0.0001 + 1e-12)


def test_other_frames_and_bad_frames_leave_the_partial_alone(classic, rng):
    frames = classic.command_frames(_command(rng, counter=200))
    assembler = CommandAssembler(classic)
    assert assembler.feed(frames[0]) is None
    hb = Heartbeat("host", 5, RigState.ENABLED, FaultReason.NONE)
    assert assembler.feed(classic.heartbeat_frame(hb)) == hb
    corrupted = bytearray(frames[1].data)
    corrupted[-1] ^= 0x01
    with pytest.raises(FrameError, match="checksum"):
        assembler.feed(_with_data(frames[1], corrupted))
    assert [assembler.feed(f) for f in frames[1:3]] == [None, None]
    assert assembler.feed(frames[3]).counter == 200


def test_fd_feedback_needs_both_frames_of_one_counter(rng):
    fd = ImacProtocol(DBC, "fd")
    a, b = fd.feedback_frames(_feedback(rng, counter=5)), fd.feedback_frames(_feedback(rng, counter=6))
    assembler = FeedbackAssembler(fd)
    assert assembler.feed(a[0]) is None
    with pytest.raises(FrameError) as err:
        assembler.feed(b[1])
    assert (err.value.kind, err.value.counter) == ("incomplete", 5)
    assert assembler.feed(b[0]).counter == 6


# ---------------------------------------------------------------- counters

def test_counter_monitor_cases():
    m = CounterMonitor(max_gap=8)
    assert m.check(10) == ("first", 0)
    assert m.check(11) == ("ok", 0)
    assert m.check(11) == ("repeated", 0)
    assert m.check(14) == ("lost", 2)
    assert m.check(13) == ("stale", 0)          # older: gap 255, back half
    assert m.check(15) == ("ok", 0)             # stale did not move the reference
    assert m.check(15 + 8) == ("lost", 7)       # gap = max_gap
    assert m.check(23 + 9) == ("stale", 0)      # jump > max_gap
    assert m.check(24) == ("ok", 0)
    m.reset()
    assert m.check(200) == ("first", 0)


def test_counter_monitor_wraps_around():
    m = CounterMonitor()
    assert m.check(255) == ("first", 0)
    assert m.check(0) == ("ok", 0)
    m = CounterMonitor()
    m.check(254)
    assert m.check(1) == ("lost", 2)
    assert m.check(255) == ("stale", 0)
    with pytest.raises(ValueError):
        m.check(256)
