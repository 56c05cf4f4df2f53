"""The compiled codec (wdpr_hil.can.compiled_codec) against cantools, the authority.

For every message of the DBC (and a few synthetic ones for layouts the DBC
lacks: Motorola byte order, floats, offsets, negative scale) the compiled
encoder must give the bytes cantools' ``Message.encode`` gives and the
compiled decoder the values ``Message.decode`` gives.

Physical values are compared *exactly*: the compiled codec computes them
the way cantools does (``raw * scale + offset`` decoding, ``round((value -
offset) / scale)`` encoding, in IEEE double), and the protocol's numpy family
scaling uses the same two float64 operations element-wise (numpy ufuncs do
not fuse them into an FMA), so there is no rounding difference to tolerate.
"""

import math

import can
import cantools
import numpy as np
import pytest

from wdpr_hil.can.compiled_codec import ChecksumError, CompiledMessage, compile_checksum
from wdpr_hil.can.protocol import (
    CHECKSUM_SIGNAL,
    CommandAssembler,
    Control,
    FaultReason,
    FeedbackAssembler,
    ImacProtocol,
    RigFeedback,
    RigState,
    TorqueCommand,
    crc8_j1850,
    default_dbc_path,
)

DBC = default_dbc_path()
SAMPLES = 300


@pytest.fixture(scope="module")
def database():
    return cantools.database.load_file(str(DBC), strict=True)


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


# A DBC with the layouts the protocol's DBC does not use.
SYNTHETIC_DBC = '''VERSION ""
NS_ :
BS_:
BU_: A B
BO_ 100 Motorola: 8 A
 SG_ M1 : 7|12@0- (0.5,-3) [-1027|1020.5] "u" B
 SG_ M2 : 11|9@0+ (1,0) [0|511] "u" B
 SG_ M3 : 18|3@0+ (1,0) [0|7] "" B
 SG_ M4 : 31|16@0- (-0.25,10) [-8181.75|8202] "u" B
 SG_ M5 : 47|13@0+ (3,7) [7|24580] "u" B
BO_ 101 Mixed: 16 A
 SG_ L1 : 0|10@1- (1,0) [-512|511] "u" B
 SG_ B1 : 23|13@0+ (2,-100) [-100|16282] "u" B
 SG_ L2 : 10|5@1+ (1,0) [0|31] "" B
 SG_ F1 : 32|32@1- (1,0) [-1e6|1e6] "u" B
 SG_ B2 : 71|24@0- (0.001,0) [-8388.608|8388.607] "u" B
 SG_ L3 : 96|1@1+ (1,0) [0|1] "" B
 SG_ L4 : 100|20@1- (0.1,2.5) [-52426.3|52431.2] "u" B
BO_ 102 Doubles: 8 A
 SG_ D1 : 0|64@1- (1,0) [-1e9|1e9] "u" B
BO_ 103 Enumerated: 2 A
 SG_ Mode : 0|3@1+ (1,0) [0|4] "" B
 SG_ Level : 8|8@1+ (1,0) [0|200] "" B
SIG_VALTYPE_ 101 F1 : 1;
SIG_VALTYPE_ 102 D1 : 2;
VAL_ 103 Mode 0 "OFF" 1 "ON" 4 "TEST" ;
'''


@pytest.fixture(scope="module")
def synthetic():
    return cantools.database.load_string(SYNTHETIC_DBC, database_format="dbc", strict=True)


def _all_messages(database, synthetic):
    return list(database.messages) + list(synthetic.messages)


def _raw_limits(signal):
    """Raw range of ``signal``: its DBC range in raw units, within the bit field."""
    if signal.is_signed:
        lo, hi = -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    else:
        lo, hi = 0, (1 << signal.length) - 1
    if signal.minimum is not None:
        a = (signal.minimum - signal.conversion.offset) / signal.conversion.scale
        b = (signal.maximum - signal.conversion.offset) / signal.conversion.scale
        lo, hi = max(lo, math.ceil(min(a, b) - 1e-9)), min(hi, math.floor(max(a, b) + 1e-9))
    return lo, hi


def _random_raw(signal, rng, extreme=None):
    """A raw value of ``signal``: random, or its lowest / highest raw value."""
    if signal.is_float:
        lo, hi = float(signal.minimum), float(signal.maximum)
        return {"low": lo, "high": hi}.get(extreme, float(rng.uniform(lo, hi)))
    lo, hi = _raw_limits(signal)
    return {"low": lo, "high": hi}.get(extreme, int(rng.integers(lo, hi, endpoint=True)))


def _raw_samples(message, rng):
    """Raw signal dicts: all lowest, all highest, zeros, then random ones."""
    yield {s.name: _random_raw(s, rng, "low") for s in message.signals}
    yield {s.name: _random_raw(s, rng, "high") for s in message.signals}
    yield {s.name: min(max(0, _raw_limits(s)[0]), _raw_limits(s)[1]) for s in message.signals}
    for _ in range(SAMPLES):
        yield {s.name: _random_raw(s, rng, rng.choice([None, None, None, "low", "high"]))
               for s in message.signals}


def _full_field_raw(signal, rng):
    """A raw value anywhere in the bit field (outside the DBC range too)."""
    if signal.is_float:
        return float(rng.normal(0, 1e3))
    if signal.is_signed:
        return int(rng.integers(-(1 << (signal.length - 1)), 1 << (signal.length - 1)))
    return int(rng.integers(0, 1 << signal.length))


def test_every_message_of_the_dbc_compiles(database, synthetic):
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        assert sorted(compiled.names) == sorted(s.name for s in message.signals)
        assert compiled.length == message.length and compiled.frame_id == message.frame_id


@pytest.mark.parametrize("strict", [False, True])
def test_raw_encode_is_byte_identical_to_cantools(database, synthetic, rng, strict):
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        for raw in _raw_samples(message, rng):
            expected = message.encode(raw, scaling=False, strict=strict)
            assert compiled.encode(raw, scaling=False, strict=strict) == expected, (
                message.name, raw)
            assert compiled.pack([raw[n] for n in compiled.names]) == expected


def test_raw_encode_of_any_bit_field_value_matches_cantools(database, synthetic, rng):
    """Outside the DBC range (strict=False) down to the bit field limits."""
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        for _ in range(SAMPLES):
            raw = {s.name: _full_field_raw(s, rng) for s in message.signals}
            assert compiled.encode(raw, scaling=False, strict=False) == message.encode(
                raw, scaling=False, strict=False), (message.name, raw)


def test_raw_decode_matches_cantools(database, synthetic, rng):
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        for raw in _raw_samples(message, rng):
            payload = message.encode(raw, scaling=False, strict=False)
            expected = message.decode(payload, scaling=False, decode_choices=False)
            assert compiled.decode(payload, scaling=False, decode_choices=False) == expected
            assert dict(zip(compiled.names, compiled.unpack(payload))) == expected
            exact = [s.name for s in message.signals if not s.is_float or s.length == 64]
            assert [expected[n] for n in exact] == [raw[n] for n in exact]   # round trip


def test_random_payload_bytes_decode_like_cantools(database, synthetic, rng):
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        for _ in range(SAMPLES):
            payload = rng.bytes(message.length)
            for scaling in (False, True):
                for choices in (False, True):
                    expected = message.decode(payload, scaling=scaling, decode_choices=choices)
                    got = compiled.decode(payload, scaling=scaling, decode_choices=choices)
                    assert _same(got, expected), (message.name, payload.hex(), scaling, choices)
            # the unused bits of a payload are exactly the ones cantools leaves 0
            # (not with float signals: NaN payload bits do not survive a round trip)
            if any(s.is_float for s in message.signals):
                continue
            raw = message.decode(payload, scaling=False, decode_choices=False)
            used = int.from_bytes(message.encode(raw, scaling=False, strict=False), "little")
            assert used == int.from_bytes(payload, "little") & compiled.used_mask


def _same(a, b):
    """Dicts equal with NaN == NaN (random payloads decode floats to NaN too)."""
    if a.keys() != b.keys():
        return False
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y or type(x) is not type(y):
            return False
    return True


def test_physical_encode_and_decode_match_cantools(database, synthetic, rng):
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        for _ in range(SAMPLES):
            physical = {}
            for s in message.signals:
                lo, hi = float(s.minimum), float(s.maximum)
                value = float(rng.uniform(lo, hi))
                if rng.random() < 0.2:              # an exact half step: round() ties
                    raw = _random_raw(s, rng)
                    value = min(max((raw + 0.5) * s.conversion.scale + s.conversion.offset,
                                    lo), hi)
                physical[s.name] = value
            for strict in (False, True):
                expected = message.encode(physical, scaling=True, strict=strict)
                assert compiled.encode(physical, scaling=True, strict=strict) == expected, (
                    message.name, physical)
            payload = message.encode(physical, scaling=True, strict=False)
            assert _same(compiled.decode(payload), message.decode(payload))


def test_strict_encode_refuses_what_cantools_refuses(database, synthetic):
    for message in _all_messages(database, synthetic):
        compiled = CompiledMessage(message)
        for s in message.signals:
            if s.choices:
                continue
            for beyond in (s.minimum - 10 * abs(s.conversion.scale) - 1,
                           s.maximum + 10 * abs(s.conversion.scale) + 1):
                data = {t.name: t.minimum for t in message.signals}
                data[s.name] = beyond
                with pytest.raises(cantools.database.errors.EncodeError):
                    message.encode(data, strict=True)
                with pytest.raises(cantools.database.errors.EncodeError):
                    compiled.encode(data, strict=True)
        data = {t.name: t.minimum for t in message.signals}
        data["NotASignal"] = 0
        with pytest.raises(cantools.database.errors.EncodeError):
            compiled.encode(data, strict=True)


def test_choice_names_encode_like_cantools(synthetic):
    message = synthetic.get_message_by_name("Enumerated")
    compiled = CompiledMessage(message)
    for mode in ("OFF", "ON", "TEST"):
        data = {"Mode": mode, "Level": 17}
        assert compiled.encode(data) == message.encode(data)
    decoded = message.decode(message.encode({"Mode": "TEST", "Level": 3}))
    assert compiled.encode(decoded) == message.encode(decoded)      # NamedSignalValue in
    with pytest.raises(cantools.database.errors.EncodeError):
        compiled.encode({"Mode": "BOGUS", "Level": 3})


def test_multiplexed_messages_are_refused():
    text = SYNTHETIC_DBC.replace(
        "BO_ 102 Doubles: 8 A\n SG_ D1 : 0|64@1- (1,0) [-1e9|1e9] \"u\" B\n",
        "BO_ 102 Muxed: 8 A\n SG_ Sel M : 0|8@1+ (1,0) [0|1] \"\" B\n"
        " SG_ V0 m0 : 8|8@1+ (1,0) [0|255] \"\" B\n SG_ V1 m1 : 8|16@1+ (1,0) [0|65535] \"\" B\n"
    ).replace("SIG_VALTYPE_ 102 D1 : 2;\n", "")
    db = cantools.database.load_string(text, database_format="dbc")
    with pytest.raises(NotImplementedError):
        CompiledMessage(db.get_message_by_name("Muxed"))


# ---------------------------------------------------------------- checksum

@pytest.mark.parametrize("length", [0, 1, 2, 7, 8, 15, 16, 20, 32, 48, 64])
def test_compiled_checksum_is_crc8_j1850(rng, length):
    zero_mask = int(rng.integers(0, 256)) << 8 if length > 1 else 0
    for prefix in (b"", b"\x90", b"\x01\x02"):
        crc = compile_checksum(crc8_j1850, prefix, length, zero_mask)
        for _ in range(100):
            n = int.from_bytes(rng.bytes(length), "little")
            cleared = n & ~zero_mask
            assert crc(n) == crc8_j1850(prefix + cleared.to_bytes(length, "little"))


def test_compile_checksum_refuses_a_non_affine_function():
    with pytest.raises(ValueError, match="affine"):
        compile_checksum(lambda data: sum(data) % 251, b"\x01", 32, 0)


def _protected(database, name):
    message = database.get_message_by_name(name)
    return message, CompiledMessage(message, checksum_signal=CHECKSUM_SIGNAL, crc=crc8_j1850,
                                    crc_prefix=bytes((message.frame_id % 256,)))


def test_protected_pack_is_the_spec_construction(database, rng):
    """cantools encode with Checksum 0, CRC-8 over id byte + payload, set the checksum."""
    for message in database.messages:
        _, compiled = _protected(database, message.name)
        for raw in list(_raw_samples(message, rng))[:50]:
            raw[CHECKSUM_SIGNAL] = 0
            unprotected = message.encode(raw, scaling=False, strict=False)
            raw[CHECKSUM_SIGNAL] = crc8_j1850(bytes((message.frame_id % 256,)) + unprotected)
            expected = message.encode(raw, scaling=False, strict=False)
            raw[CHECKSUM_SIGNAL] = int(rng.integers(0, 256))        # ignored
            payload = compiled.protected_pack([raw[n] for n in compiled.names])
            assert payload == expected
            values = compiled.checked_unpack(payload)
            assert dict(zip(compiled.names, values)) == message.decode(
                expected, scaling=False, decode_choices=False)


def test_checked_unpack_rejects_bit_flips_and_unused_bits(database, rng):
    for message in database.messages:
        _, compiled = _protected(database, message.name)
        raw = {s.name: _random_raw(s, rng) for s in message.signals}
        payload = compiled.protected_pack([raw[n] for n in compiled.names])
        for bit in range(8 * message.length):
            flipped = bytearray(payload)
            flipped[bit // 8] ^= 1 << (bit % 8)
            with pytest.raises(ChecksumError) as err:
                compiled.checked_unpack(bytes(flipped))
            unused = not (compiled.used_mask >> bit & 1)
            assert ("outside the DBC signals" in err.value.detail) == unused


# ---------------------------------------------------------------- the protocol's families

@pytest.mark.parametrize("variant", ["fd", "classic"])
def test_protocol_frames_decode_to_cantools_physical_values(variant, rng):
    """Torques, velocities, applied torques: the protocol's vector scaling gives
    cantools' physical values exactly; the raw values are cantools' rounding
    of the inputs, saturated at the DBC range."""
    protocol = ImacProtocol(DBC, variant)
    db = protocol.database
    messages = {m.frame_id: m for m in db.messages}
    for k in range(50):
        torque = rng.uniform(-8, 8, 8)
        torque[:2] = [np.float64(3.0001), -0.0003]       # exact ties of the 0.0002 step
        frames = protocol.command_frames(TorqueCommand(k, torque, Control.ENABLE))
        physical, raw = {}, {}
        for frame in frames:
            message = messages[frame.arbitration_id]
            physical.update(message.decode(bytes(frame.data)))
            raw.update(message.decode(bytes(frame.data), scaling=False, decode_choices=False))
        assembler = CommandAssembler(protocol)
        records = [assembler.feed(f) for f in frames]
        command = records[-1]
        assert command.torque_N_m.tolist() == [physical[f"Torque{i}"] for i in range(1, 9)]
        signal = db.get_message_by_name(messages[frames[0].arbitration_id].name) \
            .get_signal_by_name("Torque1")
        lo, hi = _raw_limits(signal)
        assert [raw[f"Torque{i}"] for i in range(1, 9)] == [
            min(max(signal.conversion.numeric_scaled_to_raw(float(v)), lo), hi)
            for v in torque]

        fb = RigFeedback(counter=k, position_counts=rng.integers(-2 ** 31, 2 ** 31, 8),
                         velocity_rad_s=rng.uniform(-400, 400, 8),
                         applied_torque_N_m=rng.uniform(-8, 8, 8),
                         drive_status=rng.integers(0, 16, 8), state=RigState.FAULT,
                         fault=FaultReason.FRAME_ERRORS, fault_axis=int(rng.integers(0, 9)),
                         commands_lost=int(rng.integers(0, 70000)), checksum_errors=3,
                         counter_errors=65535, bad_frames=0)
        frames = protocol.feedback_frames(fb)
        physical = {}
        for frame in frames:
            physical.update(messages[frame.arbitration_id].decode(bytes(frame.data)))
        assembler = FeedbackAssembler(protocol)
        got = [assembler.feed(f) for f in frames][-1]
        for field, base in (("position_counts", "Position"), ("velocity_rad_s", "Velocity"),
                            ("applied_torque_N_m", "AppliedTorque")):
            assert getattr(got, field).tolist() == [physical[f"{base}{i}"] for i in range(1, 9)]
        assert got.position_counts.dtype == np.int64
        assert got.drive_status.tolist() == fb.drive_status.tolist()
        assert (got.fault_axis, got.commands_lost) == (fb.fault_axis, min(fb.commands_lost, 65535))


def test_frames_are_python_can_messages_of_the_dbc(rng):
    protocol = ImacProtocol(DBC, "fd")
    frames = protocol.command_frames(TorqueCommand(5, rng.uniform(-3, 3, 8), Control.ENABLE))
    assert all(isinstance(f, can.Message) and f.is_fd and f.bitrate_switch for f in frames)
