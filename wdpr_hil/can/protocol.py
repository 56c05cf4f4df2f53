"""IMAC-style torque-mode drive protocol on CAN: records, frames and their checks.

The frame layouts and CAN ids live in one CAN database,
``rigs/can/imac_torque_mode.dbc``; this module reads every id, length, scaling
and value range from it.  Each message's layout is compiled once, at load,
from cantools' ``Message`` / ``Signal`` objects into a fast raw codec
(:class:`wdpr_hil.can.compiled_codec.CompiledMessage`: bitstruct C formats
over tuples, bit masks, the checksum's affine form), tested byte for byte
against cantools' own encode / decode; the physical scaling is applied to
whole signal families (Torque1..8, ...) as numpy vectors here.  The Python
side knows the DBC only by names:

* message attributes ``ProtocolVariant`` ("fd" / "classic") and ``FrameKind``
  ("command", "feedback", "heartbeat_host", "heartbeat_rig",
  "emergency_stop") select the messages of a variant and say what they carry;
  ``VFrameFormat`` / ``CANFD_BRS`` give the frame format;
* signal names: ``Checksum`` and ``AliveCounter`` in every message;
  ``Torque<i>`` and ``Control`` in commands; ``Position<i>``, ``Velocity<i>``,
  ``AppliedTorque<i>``, ``DriveEnabled<i>``, ``DriveFault<i>``,
  ``DriveSpeedLimit<i>``, ``DriveTorqueLimit<i>``, ``RigState``,
  ``FaultReason``, ``FaultAxis``, ``CommandsLost``, ``ChecksumErrors``,
  ``CounterErrors``, ``BadFrames`` in feedback; ``RigState`` and
  ``FaultReason`` in heartbeats (``<i>`` = axis 1..8).  A record may be spread
  over several frames (the classic variant, and the FD feedback); each of its
  signals must appear in exactly one of them.

End-to-end protection of every frame (both directions):

* ``AliveCounter``: 8 bit; the host's counts control periods; the rig's is its
  period index mod 256.  All frames of one multi-frame record share it.
* ``Checksum``: CRC-8 SAE J1850 (:func:`crc8_j1850`) over the low byte of the
  frame id followed by the payload encoded with ``Checksum = 0``, so a payload
  sent on another frame's id fails.  The checksum signal's placement comes
  from the DBC like every other signal, so no byte offset appears here: the
  payload is packed with checksum 0, CRC-ed, and the checksum signal's bits
  set.  On receipt the CRC of the payload with the checksum bits cleared is
  compared with the received checksum, and a set bit outside every signal
  (unused bits, FD padding) fails the check too.

Records leave the encoder saturated to the DBC ranges (torques, velocities,
error counters); values that must not be altered (alive counters, encoder
counts, enums, the fault axis) raise ``ValueError`` when out of range.
"""

from __future__ import annotations

import dataclasses
import enum
import operator

import can
import cantools
import numpy as np
from crccheck.crc import Crc8SaeJ1850

from wdpr_hil import defaults
from wdpr_hil.can.compiled_codec import ChecksumError, CompiledMessage

NUM_AXES = 8
VARIANTS = ("fd", "classic")
FD_PAYLOAD_SIZES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
CLASSIC_MAX_PAYLOAD = 8
COUNTER_MODULUS = 256

CHECKSUM_SIGNAL = "Checksum"
COUNTER_SIGNAL = "AliveCounter"
VARIANT_ATTRIBUTE = "ProtocolVariant"
KIND_ATTRIBUTE = "FrameKind"
BRS_ATTRIBUTE = "CANFD_BRS"

KIND_COMMAND = "command"
KIND_FEEDBACK = "feedback"
KIND_HEARTBEAT_HOST = "heartbeat_host"
KIND_HEARTBEAT_RIG = "heartbeat_rig"
KIND_EMERGENCY_STOP = "emergency_stop"
FRAME_KINDS = (KIND_COMMAND, KIND_FEEDBACK, KIND_HEARTBEAT_HOST, KIND_HEARTBEAT_RIG,
               KIND_EMERGENCY_STOP)
HOST_TO_RIG_KINDS = (KIND_COMMAND, KIND_HEARTBEAT_HOST, KIND_EMERGENCY_STOP)
RIG_TO_HOST_KINDS = (KIND_FEEDBACK, KIND_HEARTBEAT_RIG)


class Control(enum.IntEnum):
    """Control request carried by every torque command."""
    DISABLE = 0
    ENABLE = 1
    FAULT_RESET = 2


class RigState(enum.IntEnum):
    """State of the rig (controller and drives)."""
    DISABLED = 0
    ENABLED = 1
    FAULT = 2


class FaultReason(enum.IntEnum):
    """Why the rig latched FAULT."""
    NONE = 0
    COMMAND_TIMEOUT = 1
    FRAME_ERRORS = 2          # too many consecutive checksum / counter errors
    EMERGENCY_STOP = 3
    DRIVE_SPEED_LIMIT = 4
    DRIVE_TORQUE_LIMIT = 5
    HOST_HEARTBEAT_LOST = 6


# Drive status bits of RigFeedback.drive_status (one int per drive).
DRIVE_ENABLED = 1
DRIVE_FAULT = 2
DRIVE_SPEED_LIMIT = 4
DRIVE_TORQUE_LIMIT = 8
_DRIVE_FLAG_SIGNALS = (("DriveEnabled", DRIVE_ENABLED), ("DriveFault", DRIVE_FAULT),
                       ("DriveSpeedLimit", DRIVE_SPEED_LIMIT),
                       ("DriveTorqueLimit", DRIVE_TORQUE_LIMIT))
_ALL_DRIVE_BITS = DRIVE_ENABLED | DRIVE_FAULT | DRIVE_SPEED_LIMIT | DRIVE_TORQUE_LIMIT

# Record field -> DBC signal name (per axis: name + axis number 1..8).
_COMMAND_AXIS_SIGNALS = {"torque_N_m": "Torque"}
_FEEDBACK_AXIS_SIGNALS = {"position_counts": "Position", "velocity_rad_s": "Velocity",
                          "applied_torque_N_m": "AppliedTorque"}
_INTEGER_AXIS_FIELDS = ("position_counts",)   # exact, never saturated
_ERROR_COUNTER_SIGNALS = {"commands_lost": "CommandsLost", "checksum_errors": "ChecksumErrors",
                          "counter_errors": "CounterErrors", "bad_frames": "BadFrames"}
CONTROL_SIGNAL = "Control"
STATE_SIGNAL = "RigState"
FAULT_SIGNAL = "FaultReason"
FAULT_AXIS_SIGNAL = "FaultAxis"
PERIOD_SIGNAL = "ControlPeriod"
RIG_HASH_SIGNAL = "RigFileHash"


_ENUM_SIGNALS = {CONTROL_SIGNAL: Control, STATE_SIGNAL: RigState, FAULT_SIGNAL: FaultReason}


def _low_id_byte(frame_id):
    """Low byte of a CAN id (mixed into the checksum first)."""
    return frame_id % 256


class FrameError(Exception):
    """A received frame was rejected.

    Attributes
    ----------
    kind : str
        ``"checksum"`` (CRC mismatch, or bits set outside every signal),
        ``"unknown_id"`` (an id this receiver does not take: not in the
        variant's DBC messages, extended, or a frame of the other direction),
        ``"length"`` (malformed: payload length differs from the DBC, FD flag
        mismatch, remote frame, or an enum signal outside its value table),
        ``"incomplete"`` (a multi-frame record was dropped because a part of a
        different alive counter arrived before it was complete).
    arbitration_id : int
        Id of the frame that raised the error.
    counter : int or None
        For ``"incomplete"``: the alive counter of the dropped record.
    """

    KINDS = ("checksum", "unknown_id", "length", "incomplete")

    def __init__(self, kind, arbitration_id, detail, counter=None):
        if kind not in self.KINDS:
            raise ValueError(f"FrameError kind must be one of {self.KINDS}, got {kind!r}")
        self.kind = kind
        self.arbitration_id = int(arbitration_id)
        self.detail = detail
        self.counter = counter
        super().__init__(f"{kind} error, frame 0x{self.arbitration_id:03X}: {detail}")


@dataclasses.dataclass
class TorqueCommand:
    """Torque command of one control period (host -> rig)."""
    counter: int                 # alive counter 0..255
    torque_N_m: np.ndarray       # (8,) N m, positive reels in
    control: Control


@dataclasses.dataclass
class RigFeedback:
    """Feedback of one rig control period (rig -> host)."""
    counter: int                 # rig period index mod 256
    position_counts: np.ndarray  # (8,) int64 encoder counts
    velocity_rad_s: np.ndarray   # (8,) rad/s
    applied_torque_N_m: np.ndarray  # (8,) N m
    drive_status: np.ndarray     # (8,) int, DRIVE_* bits
    state: RigState
    fault: FaultReason
    fault_axis: int              # 0 none, 1..8
    commands_lost: int
    checksum_errors: int
    counter_errors: int
    bad_frames: int


@dataclasses.dataclass
class Heartbeat:
    """Heartbeat of the host or of the rig."""
    sender: str                  # "host" or "rig"
    counter: int
    state: RigState              # host: ENABLED if the host wants torque, else DISABLED
    fault: FaultReason
    period_us: int = 0           # the sender's control period, us (0: not said)
    rig_hash: int = 0            # first 24 bits of the sender's rig file SHA-256 (0: not said)


@dataclasses.dataclass
class EmergencyStop:
    """Emergency stop request (host -> rig, event frame)."""
    counter: int


# ---------------------------------------------------------------- CRC-8 SAE J1850

# The CRC is crccheck's CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, not reflected, xor-out
# 0xFF).  Its lookup table is built from crccheck (entry b: the CRC register after the
# byte b from a zero register); the table-driven loop below stays here because
# crccheck computes bit by bit, about 20 times slower (36 us against 1.6 us for a
# 65-byte CAN FD frame), which a 1 kHz loop would pay on every frame it sends or checks.
_J1850_TABLE = bytes(Crc8SaeJ1850.calc(bytes((byte,)), initvalue=0) ^ Crc8SaeJ1850.xor_output()
                     for byte in range(256))
_J1850_INIT = Crc8SaeJ1850.initvalue()
_J1850_XOR_OUT = Crc8SaeJ1850.xor_output()


def crc8_j1850(data: bytes, init=_J1850_INIT) -> int:
    """CRC-8 SAE J1850 of ``data`` (crccheck's ``Crc8SaeJ1850``).

    Poly 0x1D, not reflected, xor-out 0xFF; with the default ``init`` = 0xFF this
    is CRC-8/SAE-J1850 of the CRC catalogue (check value 0x4B for
    ``b"123456789"``), equal to ``Crc8SaeJ1850.calc(data)``.

    Parameters
    ----------
    data : bytes-like
        The protected bytes (here: the frame id's low byte, then the payload).
    init : int, optional
        Initial register value, 0..255.

    Returns
    -------
    int
        The CRC, 0..255.
    """
    crc = init
    table = _J1850_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ _J1850_XOR_OUT


def _check_counter(counter, what="alive counter"):
    """Return ``counter`` as an int, ValueError unless it is in 0..255."""
    value = operator.index(counter)
    if not 0 <= value < COUNTER_MODULUS:
        raise ValueError(f"{what} must be in 0..{COUNTER_MODULUS - 1}, got {value}")
    return value


# ---------------------------------------------------------------- one DBC message

class _FrameCodec:
    """One DBC message: id, format, raw encode/decode with checksum protection.

    The bytes are produced by the message's :class:`CompiledMessage` (layout
    compiled once from the cantools message, checksum signal placement
    included), which works on raw value tuples in its own signal order
    (:attr:`names`); the protocol maps record fields to tuple positions once.
    """

    def __init__(self, message, kind, bitrate_switch):
        self.message = message
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        self.is_fd = bool(message.is_fd)
        self.bitrate_switch = bool(bitrate_switch) and self.is_fd
        self.kind = kind
        self.signal_names = frozenset(s.name for s in message.signals)
        self.compiled = None
        if (CHECKSUM_SIGNAL in self.signal_names
                and message.get_signal_by_name(CHECKSUM_SIGNAL).length == 8):
            # (otherwise refused by ImacProtocol's checks)
            self.compiled = CompiledMessage(message, checksum_signal=CHECKSUM_SIGNAL,
                                            crc=crc8_j1850,
                                            crc_prefix=bytes((_low_id_byte(message.frame_id),)))
            self.names = self.compiled.names
            self.index = self.compiled.index
            self.counter_index = self.index.get(COUNTER_SIGNAL)
            self._pack = self.compiled.protected_pack
            self._unpack = self.compiled.checked_unpack
            # enum signals whose bit field can hold values outside the value table
            self._enum_checks = tuple((self.index[s.name], s.name, frozenset(s.choices))
                                      for s in message.signals
                                      if s.choices and len(s.choices) < 2 ** s.length)

    def frame(self, values):
        """A python-can message of this DBC message carrying the raw ``values``."""
        return can.Message(arbitration_id=self.frame_id, data=self._pack(values),
                           is_extended_id=False, is_fd=self.is_fd,
                           bitrate_switch=self.bitrate_switch)

    def check_format(self, msg):
        """Raise FrameError("length") unless ``msg`` has this message's format."""
        if msg.is_remote_frame:
            raise FrameError("length", msg.arbitration_id, f"remote frame on {self.name}")
        if bool(msg.is_fd) != self.is_fd:
            got, want = ("CAN FD", "classic CAN") if msg.is_fd else ("classic CAN", "CAN FD")
            raise FrameError("length", msg.arbitration_id,
                             f"{got} frame, but {self.name} is a {want} message")
        if len(msg.data) != self.length:
            raise FrameError("length", msg.arbitration_id,
                             f"{len(msg.data)} data bytes, {self.name} has {self.length}")

    def decode(self, data, arbitration_id):
        """Raw signal values (tuple in :attr:`names` order) of ``data`` after
        the checksum and value checks."""
        try:
            values = self._unpack(data)
        except ChecksumError as error:
            raise FrameError("checksum", arbitration_id, error.detail) from None
        for i, name, allowed in self._enum_checks:
            if values[i] not in allowed:
                raise FrameError("length", arbitration_id,
                                 f"{self.name}: {name} = {values[i]} is not in its value table")
        return values

    def raw_dict(self, values):
        """``values`` as a dict signal name -> raw value."""
        return dict(zip(self.names, values))


# ---------------------------------------------------------------- signal families

class _AxisSignals:
    """The 8 per-axis signals of one record field (e.g. Torque1..Torque8).

    Built from the compiled layouts (:class:`SignalLayout`) of the signals;
    they must share scaling and range, so the family converts as one vector.
    """

    def __init__(self, field, layouts, saturate):
        first = layouts[0]
        for s in layouts[1:]:
            if (s.scale, s.offset, s.raw_min, s.raw_max) != (
                    first.scale, first.offset, first.raw_min, first.raw_max):
                raise ValueError(f"DBC signals of {field} differ in scaling or range: "
                                 f"{first.name} and {s.name}")
        self.field = field
        self.names = tuple(s.name for s in layouts)
        self.scale = float(first.scale)
        self.offset = float(first.offset)
        self.raw_min, self.raw_max = first.raw_min, first.raw_max
        self.saturate = saturate
        self.resolution = abs(self.scale)
        # raw * scale + 0.0 is raw * scale except -0.0 (raw 0, negative scale)
        self.adds_offset = self.offset != 0 or self.scale < 0
        self.integer = not saturate
        self.int_scale, self.int_offset = int(first.scale), int(first.offset)
        self.identity = self.integer and (first.scale, first.offset) == (1, 0)

    def raw_values(self, values):
        """Raw ints of the 8 physical ``values`` (saturated or range-checked).

        Plain Python on the 8 numbers: several times faster than numpy
        ufuncs on arrays this short.  Rounds half to even like ``np.rint``
        (and like cantools' ``round((value - offset) / scale)``).  An integer
        array of an identity-scaled field is taken as is (the same ints).
        """
        if type(values) is np.ndarray and values.shape == (NUM_AXES,):
            items = values.tolist()
            kind = values.dtype.kind
        else:
            items = values.tolist() if isinstance(values, np.ndarray) else list(values)
            if (not isinstance(items, list) or len(items) != NUM_AXES
                    or any(isinstance(v, list) for v in items)):
                raise ValueError(f"{self.field} must have shape ({NUM_AXES},), "
                                 f"got {np.shape(values)}")
            kind = None
        offset, scale, lo, hi = self.offset, self.scale, self.raw_min, self.raw_max
        if kind in ("i", "u") and self.integer and self.identity:
            raw = items
        else:
            # (conditional expressions, not min / max: no call per value, ~2x faster)
            try:
                if self.saturate and not offset:   # v - 0.0 is v: the same ints, faster
                    return [lo if (r := round(v / scale)) < lo else hi if r > hi else r  # noqa: FURB136
                            for v in items]
                if self.saturate:
                    return [lo if (r := round((v - offset) / scale)) < lo else hi if r > hi else r  # noqa: FURB136
                            for v in items]
                raw = [round((v - offset) / scale) for v in items]
            except (ValueError, OverflowError):
                raise ValueError(f"{self.field} contains NaN or infinity: {items}") from None
        if min(raw) < lo or max(raw) > hi:
            raise ValueError(f"{self.field} outside the DBC range [{lo}, {hi}] raw: {items}")
        return raw


def _expected_signal_names(kind):
    """DBC signal names a record of ``kind`` consists of (besides Checksum and
    AliveCounter), over all of its messages."""
    axes = range(1, NUM_AXES + 1)
    if kind == KIND_COMMAND:
        return {f"{base}{i}" for base in _COMMAND_AXIS_SIGNALS.values() for i in axes} | {
            CONTROL_SIGNAL}
    if kind == KIND_FEEDBACK:
        return ({f"{base}{i}" for base in _FEEDBACK_AXIS_SIGNALS.values() for i in axes}
                | {f"{base}{i}" for base, _ in _DRIVE_FLAG_SIGNALS for i in axes}
                | {STATE_SIGNAL, FAULT_SIGNAL, FAULT_AXIS_SIGNAL}
                | set(_ERROR_COUNTER_SIGNALS.values()))
    if kind in (KIND_HEARTBEAT_HOST, KIND_HEARTBEAT_RIG):
        return {STATE_SIGNAL, FAULT_SIGNAL, PERIOD_SIGNAL, RIG_HASH_SIGNAL}
    return set()


class _RecordLayout:
    """Where the signals of a (multi-frame) record sit, compiled once.

    Encoding: the record is first written as one flat list of raw values in
    ``encode_names`` order followed by a 0 (the checksum slot of every
    frame); each frame takes its values from it with one ``itemgetter``.
    Decoding: the frames' raw tuples are concatenated in ``frame_ids`` order;
    :meth:`getter` gives the ``itemgetter`` of signals in that tuple.
    """

    def __init__(self, codecs, encode_names):
        self.frame_ids = tuple(c.frame_id for c in codecs)
        self.encode_names = tuple(encode_names)
        where = {name: i for i, name in enumerate(self.encode_names)}
        zero = len(self.encode_names)                  # the checksum slot
        self.takers = []
        for c in codecs:
            slots = [zero if n == CHECKSUM_SIGNAL else where[n] for n in c.names]
            self.takers.append((c, operator.itemgetter(*slots)))
        self.position = {}
        offset = 0
        for c in codecs:
            for name, i in c.index.items():
                if name not in (CHECKSUM_SIGNAL, COUNTER_SIGNAL):
                    self.position[name] = offset + i
            offset += len(c.names)
        first = codecs[0]
        self.position[COUNTER_SIGNAL] = first.counter_index

    def getter(self, names):
        """``itemgetter`` of the signals ``names`` (a tuple even for one name)."""
        slots = [self.position[n] for n in names]
        if len(slots) == 1:
            return lambda flat, _i=slots[0]: (flat[_i],)
        return operator.itemgetter(*slots)

    def frames(self, flat):
        """The frames of the record whose raw values (``encode_names`` order)
        are ``flat`` (a list, extended here by the checksum slot)."""
        flat.append(0)
        return [c.frame(take(flat)) for c, take in self.takers]

    def concatenated(self, parts):
        """The raw tuples of ``parts`` (frame id -> tuple), in ``frame_ids`` order, as one."""
        ids = self.frame_ids
        if len(ids) == 1:
            return parts[ids[0]]
        flat = parts[ids[0]]
        for i in ids[1:]:
            flat = flat + parts[i]
        return flat


# ---------------------------------------------------------------- the protocol

def _message_enum_attribute(database, message, name):
    """Value (choice string) of the enum attribute ``name`` of ``message``."""
    definition = database.dbc.attribute_definitions[name]
    attribute = message.dbc.attributes.get(name) if message.dbc else None
    value = attribute.value if attribute is not None else definition.default_value
    if isinstance(value, int):
        return definition.choices[value]
    return str(value)


# Enum member of each value (a dict lookup instead of the Enum call, ~10x faster).
_CONTROL_VALUES = {int(e): int(e) for e in Control}
_STATE_VALUES = {int(e): int(e) for e in RigState}
_FAULT_VALUES = {int(e): int(e) for e in FaultReason}
_STATES = {int(e): e for e in RigState}
_FAULTS = {int(e): e for e in FaultReason}
_CONTROLS = {int(e): e for e in Control}
# DRIVE_* status bits -> the 4 flag values (order of _DRIVE_FLAG_SIGNALS)
_FLAGS_OF_STATUS = {bits: tuple(1 if bits & bit else 0 for _, bit in _DRIVE_FLAG_SIGNALS)
                    for bits in range(_ALL_DRIVE_BITS + 1)}
_FLAG_WEIGHTS = np.array([bit for _, bit in _DRIVE_FLAG_SIGNALS], dtype=np.int64)


class ImacProtocol:
    """The frames of one protocol variant, read from the DBC.

    Parameters
    ----------
    dbc_path : str or Path
        The CAN database (``rigs/can/imac_torque_mode.dbc``).
    variant : str
        ``"fd"`` (CAN FD with bit-rate switching: one command frame and two
        feedback frames a period) or ``"classic"`` (frames of at most 8 bytes).

    Raises
    ------
    ValueError
        For an unknown variant, or a DBC whose messages of the variant do not
        describe the protocol (missing signals or frames, a frame format that
        is not the variant's, ids whose low bytes repeat, ...).
    """

    def __init__(self, dbc_path, variant: str):
        if variant not in VARIANTS:
            raise ValueError(f"unknown CAN protocol variant {variant!r}: "
                             f"expected one of {VARIANTS}")
        self.variant = variant
        self.is_fd = variant == "fd"
        self.dbc_path = str(dbc_path)
        self.database = cantools.database.load_file(str(dbc_path), strict=True)
        self._codecs = self._variant_codecs()
        self._by_id = {c.frame_id: c for c in self._codecs}
        self._by_kind = {k: [c for c in self._codecs if c.kind == k] for k in FRAME_KINDS}
        self._check_frames()
        self._check_record_signals()
        self._command_axes = self._axis_families(KIND_COMMAND, _COMMAND_AXIS_SIGNALS)
        self._feedback_axes = self._axis_families(KIND_FEEDBACK, _FEEDBACK_AXIS_SIGNALS)
        self._drive_flags = tuple(tuple((f"{base}{axis}", bit) for base, bit in _DRIVE_FLAG_SIGNALS)
                                  for axis in range(1, NUM_AXES + 1))
        feedback = self._record_layouts(KIND_FEEDBACK)
        axis = feedback[FAULT_AXIS_SIGNAL]
        self._fault_axis_limits = (axis.raw_min, axis.raw_max)
        self._error_counter_limits = {field: (feedback[name].raw_min, feedback[name].raw_max)
                                      for field, name in _ERROR_COUNTER_SIGNALS.items()}
        self._get_error_counters = operator.attrgetter(*_ERROR_COUNTER_SIGNALS)
        self._error_counter_max = tuple(self._error_counter_limits[f][1]
                                        for f in _ERROR_COUNTER_SIGNALS)
        self._frame_kinds = {c.frame_id: c.kind for c in self._codecs}
        self._compile_records()

    # ---- DBC reading and checks

    def _variant_codecs(self):
        codecs = []
        for message in self.database.messages:
            if _message_enum_attribute(self.database, message, VARIANT_ATTRIBUTE) != self.variant:
                continue
            kind = _message_enum_attribute(self.database, message, KIND_ATTRIBUTE)
            brs = _message_enum_attribute(self.database, message, BRS_ATTRIBUTE) == "1"
            codecs.append(_FrameCodec(message, kind, brs))
        return sorted(codecs, key=lambda c: c.frame_id)

    def _check_frames(self):
        where = f"{self.dbc_path}: {self.variant} variant"
        for c in self._codecs:
            if c.kind not in FRAME_KINDS:
                raise ValueError(f"{where}: {c.name} has an unknown {KIND_ATTRIBUTE} {c.kind!r}")
        for kind in FRAME_KINDS:
            count = len(self._by_kind[kind])
            multi_frame = kind in (KIND_COMMAND, KIND_FEEDBACK)
            if count == 0 or (count > 1 and not multi_frame):
                expected = "one or more" if multi_frame else "exactly one"
                raise ValueError(f"{where}: expected {expected} {kind} message, found {count}")
        id_bytes = set()
        for c in self._codecs:
            if c.message.is_extended_frame:
                raise ValueError(f"{where}: {c.name} has an extended id")
            if c.is_fd != self.is_fd:
                raise ValueError(f"{where}: {c.name} is {'CAN FD' if c.is_fd else 'classic'}")
            sizes = FD_PAYLOAD_SIZES if self.is_fd else range(CLASSIC_MAX_PAYLOAD + 1)
            if c.length not in sizes:
                raise ValueError(f"{where}: {c.name} has {c.length} bytes, not a valid DLC size")
            for name in (CHECKSUM_SIGNAL, COUNTER_SIGNAL):
                if name not in c.signal_names:
                    raise ValueError(f"{where}: {c.name} has no {name} signal")
                if c.message.get_signal_by_name(name).length != 8:
                    raise ValueError(f"{where}: {c.name}.{name} must be 8 bits")
            id_byte = _low_id_byte(c.frame_id)
            if id_byte in id_bytes:
                raise ValueError(f"{where}: the low id byte 0x{id_byte:02X} of {c.name} repeats; "
                                 "the checksum would not tell the frames apart")
            id_bytes.add(id_byte)
        estop = self._by_kind[KIND_EMERGENCY_STOP][0]
        if estop.frame_id != self._codecs[0].frame_id:
            raise ValueError(f"{where}: {estop.name} must have the lowest id (highest priority)")

    def _record_signals(self, kind):
        """Signals of all messages of ``kind``, by name; each name exactly once
        (besides the checksum and counter)."""
        signals = {}
        for c in self._by_kind[kind]:
            for s in c.message.signals:
                if s.name in (CHECKSUM_SIGNAL, COUNTER_SIGNAL):
                    continue
                if s.name in signals:
                    raise ValueError(f"{self.dbc_path}: signal {s.name} appears in more than "
                                     f"one {self.variant} {kind} message")
                signals[s.name] = s
        return signals

    def _record_layouts(self, kind):
        """Compiled layouts (:class:`SignalLayout`) of the signals of ``kind``, by name."""
        return {s.name: s for c in self._by_kind[kind] for s in c.compiled.layouts
                if s.name not in (CHECKSUM_SIGNAL, COUNTER_SIGNAL)}

    def _check_record_signals(self):
        """Each record's messages hold exactly the signals the records map,
        and the DBC value tables are the Python enums."""
        for kind in FRAME_KINDS:
            signals = self._record_signals(kind)
            expected = _expected_signal_names(kind)
            missing, unexpected = expected - set(signals), set(signals) - expected
            if missing or unexpected:
                raise ValueError(f"{self.dbc_path}: {self.variant} {kind} messages: missing "
                                 f"signals {sorted(missing)}, unexpected {sorted(unexpected)}")
            for name, enum_type in _ENUM_SIGNALS.items():
                if name in signals:
                    table = {int(v): str(n) for v, n in (signals[name].choices or {}).items()}
                    if table != {e.value: e.name for e in enum_type}:
                        raise ValueError(f"{self.dbc_path}: value table of {name} in the "
                                         f"{self.variant} {kind} messages is {table}, "
                                         f"not {enum_type.__name__}")

    def _axis_families(self, kind, fields):
        layouts = self._record_layouts(kind)
        return {field: _AxisSignals(field, [layouts[f"{base}{axis}"]
                                            for axis in range(1, NUM_AXES + 1)],
                                    saturate=field not in _INTEGER_AXIS_FIELDS)
                for field, base in fields.items()}

    def _compile_records(self):
        """Record layouts of the command and the feedback, and their getters."""
        torque = self._command_axes["torque_N_m"]
        self._command_layout = _RecordLayout(
            self._by_kind[KIND_COMMAND], torque.names + (CONTROL_SIGNAL, COUNTER_SIGNAL))
        layout = self._command_layout
        self._get_command = (layout.getter((COUNTER_SIGNAL, CONTROL_SIGNAL)),
                             layout.getter(torque.names))
        axes = self._feedback_axes
        flag_names = tuple(name for flags in self._drive_flags for name, _ in flags)
        names = (sum((family.names for family in axes.values()), ()) + flag_names
                 + (STATE_SIGNAL, FAULT_SIGNAL, FAULT_AXIS_SIGNAL)
                 + tuple(_ERROR_COUNTER_SIGNALS.values()) + (COUNTER_SIGNAL,))
        self._feedback_layout = layout = _RecordLayout(self._by_kind[KIND_FEEDBACK], names)
        # decoding: integer families one by one, the float families as one vector
        self._feedback_integer = tuple((field, layout.getter(f.names), f)
                                       for field, f in axes.items() if f.integer)
        floats = [(field, f) for field, f in axes.items() if not f.integer]
        self._feedback_floats = tuple(
            (field, slice(k * NUM_AXES, (k + 1) * NUM_AXES)) for k, (field, _) in enumerate(floats))
        self._feedback_float_get = layout.getter(sum((f.names for _, f in floats), ()))
        self._feedback_float_scale = np.repeat([f.scale for _, f in floats], NUM_AXES)
        self._feedback_float_offset = np.repeat([f.offset for _, f in floats], NUM_AXES)
        self._feedback_float_add = any(f.adds_offset for _, f in floats)
        self._feedback_flag_get = layout.getter(flag_names)
        self._feedback_scalar_get = layout.getter(
            (COUNTER_SIGNAL, STATE_SIGNAL, FAULT_SIGNAL, FAULT_AXIS_SIGNAL)
            + tuple(_ERROR_COUNTER_SIGNALS.values()))

    # ---- introspection

    def frame_kinds(self) -> dict[int, str]:
        """Arbitration id -> frame kind ("command", "feedback", "heartbeat_host",
        "heartbeat_rig", "emergency_stop") of the variant's frames."""
        return dict(self._frame_kinds)

    def frame_name(self, arbitration_id) -> str:
        """DBC message name of ``arbitration_id`` (KeyError if not in the variant)."""
        return self._by_id[arbitration_id].name

    def period_frames(self) -> dict[str, list]:
        """cantools messages sent every control period, per direction."""
        return {"host_to_rig": [c.message for c in self._by_kind[KIND_COMMAND]],
                "rig_to_host": [c.message for c in self._by_kind[KIND_FEEDBACK]]}

    def heartbeat_messages(self) -> list:
        """cantools messages of the host and the rig heartbeat."""
        return [self._by_kind[KIND_HEARTBEAT_HOST][0].message,
                self._by_kind[KIND_HEARTBEAT_RIG][0].message]

    def emergency_stop_message(self):
        """cantools message of the emergency stop."""
        return self._by_kind[KIND_EMERGENCY_STOP][0].message

    def uses_bitrate_switch(self, message) -> bool:
        """Whether frames of the cantools ``message`` are sent with bit-rate switching."""
        return self._by_id[message.frame_id].bitrate_switch

    def resolution(self, field) -> float:
        """Resolution of a per-axis record field (e.g. "torque_N_m"), its unit."""
        families = {**self._command_axes, **self._feedback_axes}
        return families[field].resolution

    # ---- encoding

    def command_frames(self, cmd: TorqueCommand) -> list[can.Message]:
        """The frames of one torque command (torques saturated to the DBC range).

        Raises
        ------
        ValueError
            On a counter outside 0..255, an unknown control value, a torque
            array not of shape (8,) or containing NaN / infinity.
        """
        flat = self._command_axes["torque_N_m"].raw_values(cmd.torque_N_m)
        control = _CONTROL_VALUES.get(cmd.control)
        flat.append(int(Control(cmd.control)) if control is None else control)
        flat.append(_check_counter(cmd.counter))
        return self._command_layout.frames(flat)

    def feedback_frames(self, fb: RigFeedback) -> list[can.Message]:
        """The frames of one period's feedback.

        Velocities, applied torques and error counters saturate to the DBC
        range; positions must fit signed 32 bits.

        Raises
        ------
        ValueError
            On out-of-range counters, positions, fault axis, unknown enums or
            drive status bits, wrong array shapes, NaN / infinity.
        """
        flat = []
        for field, family in self._feedback_axes.items():
            flat += family.raw_values(getattr(fb, field))
        flat += self._drive_flag_values(fb.drive_status)
        state, fault = _STATE_VALUES.get(fb.state), _FAULT_VALUES.get(fb.fault)
        flat.append(int(RigState(fb.state)) if state is None else state)
        flat.append(int(FaultReason(fb.fault)) if fault is None else fault)
        lo, hi = self._fault_axis_limits
        axis = operator.index(fb.fault_axis)
        if not lo <= axis <= hi:
            raise ValueError(f"fault_axis must be in {lo}..{hi}, got {axis}")
        flat.append(axis)
        counters = list(map(operator.index, self._get_error_counters(fb)))
        if min(counters) < 0:
            field, value = next((f, v) for f, v in zip(_ERROR_COUNTER_SIGNALS, counters) if v < 0)
            raise ValueError(f"{field} must be >= 0, got {value}")
        flat += [v if v < limit else limit  # noqa: FURB136 (no call per value)
                 for v, limit in zip(counters, self._error_counter_max)]
        flat.append(_check_counter(fb.counter))
        return self._feedback_layout.frames(flat)

    def _drive_flag_values(self, drive_status):
        """The flag signal values (axis by axis, flags in _DRIVE_FLAG_SIGNALS
        order) of the 8 DRIVE_* status ints."""
        status = np.asarray(drive_status)
        if status.shape != (NUM_AXES,):
            raise ValueError(f"drive_status must have shape ({NUM_AXES},), got {status.shape}")
        values = []
        if status.dtype.kind in "iub":      # fast path: ints, looked up as a whole
            try:
                for bits in status.tolist():
                    values += _FLAGS_OF_STATUS[bits]
                return values
            except KeyError:
                values = []
        for bits in status.tolist():
            bits = operator.index(bits)
            if bits < 0 or bits & ~_ALL_DRIVE_BITS:
                raise ValueError(f"drive status {bits} has bits other than the DRIVE_* flags")
            values += _FLAGS_OF_STATUS[bits]
        return values

    def heartbeat_frame(self, hb: Heartbeat) -> can.Message:
        """The heartbeat frame of ``hb.sender`` ("host" or "rig")."""
        kinds = {"host": KIND_HEARTBEAT_HOST, "rig": KIND_HEARTBEAT_RIG}
        if hb.sender not in kinds:
            raise ValueError(f"heartbeat sender must be 'host' or 'rig', got {hb.sender!r}")
        raw = {STATE_SIGNAL: int(RigState(hb.state)), FAULT_SIGNAL: int(FaultReason(hb.fault)),
               COUNTER_SIGNAL: _check_counter(hb.counter),
               PERIOD_SIGNAL: _check_unsigned(hb.period_us, 16, "period_us"),
               RIG_HASH_SIGNAL: _check_unsigned(hb.rig_hash, 24, "rig_hash"),
               CHECKSUM_SIGNAL: 0}
        codec = self._by_kind[kinds[hb.sender]][0]
        return codec.frame([raw[name] for name in codec.names])

    def emergency_stop_frame(self, es: EmergencyStop) -> can.Message:
        """The emergency stop frame."""
        raw = {COUNTER_SIGNAL: _check_counter(es.counter), CHECKSUM_SIGNAL: 0}
        codec = self._by_kind[KIND_EMERGENCY_STOP][0]
        return codec.frame([raw[name] for name in codec.names])

    # ---- decoding (used by the assemblers)

    def _received(self, msg, accepted_kinds):
        """Codec and checked raw values (tuple) of a received frame of ``accepted_kinds``."""
        codec = None if msg.is_extended_id else self._by_id.get(msg.arbitration_id)
        if codec is None:
            what = "extended id" if msg.is_extended_id else f"not a {self.variant} frame of the DBC"
            raise FrameError("unknown_id", msg.arbitration_id, what)
        if codec.kind not in accepted_kinds:
            raise FrameError("unknown_id", msg.arbitration_id,
                             f"{codec.name} ({codec.kind}) is not for this receiver")
        codec.check_format(msg)
        return codec, codec.decode(msg.data, msg.arbitration_id)

    def _command_from_parts(self, parts):
        flat = self._command_layout.concatenated(parts)
        get_scalars, get_torques = self._get_command
        counter, control = get_scalars(flat)
        family = self._command_axes["torque_N_m"]
        torque = np.array(get_torques(flat), dtype=float) * family.scale
        if family.adds_offset:
            torque += family.offset
        return TorqueCommand(counter=counter, torque_N_m=torque, control=_CONTROLS[control])

    def _feedback_from_parts(self, parts):
        flat = self._feedback_layout.concatenated(parts)
        axes = {}
        for field, get, family in self._feedback_integer:
            values = np.array(get(flat), dtype=np.int64)
            axes[field] = values if family.identity else (
                values * family.int_scale + family.int_offset)
        # all float families in one vector: raw * scale + offset, as cantools computes
        floats = np.array(self._feedback_float_get(flat), dtype=float) * self._feedback_float_scale
        if self._feedback_float_add:
            floats += self._feedback_float_offset
        for field, where in self._feedback_floats:
            axes[field] = floats[where]
        status = np.array(self._feedback_flag_get(flat), dtype=np.int64).reshape(
            NUM_AXES, len(_DRIVE_FLAG_SIGNALS)) @ _FLAG_WEIGHTS
        (counter, state, fault, fault_axis, commands_lost, checksum_errors, counter_errors,
         bad_frames) = self._feedback_scalar_get(flat)
        return RigFeedback(counter=counter, drive_status=status, state=_STATES[state],
                           fault=_FAULTS[fault], fault_axis=fault_axis,
                           commands_lost=commands_lost, checksum_errors=checksum_errors,
                           counter_errors=counter_errors, bad_frames=bad_frames, **axes)

    def _single_frame_record(self, codec, values):
        raw = codec.raw_dict(values)
        counter = raw[COUNTER_SIGNAL]
        if codec.kind == KIND_EMERGENCY_STOP:
            return EmergencyStop(counter=counter)
        sender = "host" if codec.kind == KIND_HEARTBEAT_HOST else "rig"
        return Heartbeat(sender=sender, counter=counter, state=RigState(raw[STATE_SIGNAL]),
                         fault=FaultReason(raw[FAULT_SIGNAL]), period_us=raw[PERIOD_SIGNAL],
                         rig_hash=raw[RIG_HASH_SIGNAL])


def _check_unsigned(value, bits, name):
    """``value`` as an int if it fits ``bits`` unsigned bits, else ValueError."""
    value = operator.index(value)
    if not 0 <= value < (1 << bits):
        raise ValueError(f"{name} must be in 0..{(1 << bits) - 1}, got {value}")
    return value


def heartbeat_identity(rig):
    """(period_us, rig_hash) a heartbeat carries for ``rig``: the control period in us
    and the first 24 bits of the rig file's SHA-256."""
    return int(round(rig.period_s * 1e6)), int(rig.sha256[:6], 16)


# ---------------------------------------------------------------- assembly

class _RecordAssembler:
    """Collects the frames of a multi-frame record by their alive counter.

    One partial record is kept.  A part whose counter differs from the
    partial's drops the partial (FrameError "incomplete", raised once for it)
    and starts a new partial; parts of one counter may arrive in any order, a
    repeated part of the partial replaces the earlier copy.  Frames of other
    kinds (heartbeats, emergency stop) are single-frame records returned at
    once and leave the partial alone, as do rejected frames.  A part arriving
    after its record completed starts a new partial (later reported
    "incomplete"): CAN does not reorder one sender's frames across periods,
    so this only happens when the sender repeats frames.
    """

    def __init__(self, protocol, record_kind, accepted_kinds, build):
        self._protocol = protocol
        self._record_kind = record_kind
        self._accepted = frozenset(accepted_kinds)
        self._build = build
        self._part_ids = frozenset(c.frame_id for c in protocol._by_kind[record_kind])
        self._part_count = len(self._part_ids)
        self.reset()

    def reset(self):
        """Forget the partial record."""
        self._partial_counter = None
        self._partial_parts = {}     # frame id -> raw tuple

    def feed(self, msg: can.Message):
        """Take one received frame; return a complete record or None.

        Raises
        ------
        FrameError
            For a rejected frame ("checksum", "unknown_id", "length"; the
            partial record is kept), or "incomplete" when this frame's counter
            dropped an unfinished record (this frame starts the next one).
        """
        codec, values = self._protocol._received(msg, self._accepted)
        if codec.kind != self._record_kind:
            return self._protocol._single_frame_record(codec, values)
        counter = values[codec.counter_index]
        dropped = None
        if self._partial_counter is not None and counter != self._partial_counter:
            dropped = (self._partial_counter, sorted(self._part_ids - set(self._partial_parts)))
            self.reset()
        self._partial_counter = counter
        parts = self._partial_parts
        parts[codec.frame_id] = values
        if dropped is not None:
            old, missing = dropped
            names = ", ".join(self._protocol.frame_name(i) for i in missing)
            raise FrameError("incomplete", msg.arbitration_id,
                             f"{self._record_kind} of counter {old} dropped by a frame of counter "
                             f"{counter}; missing {names}", counter=old)
        if len(parts) == self._part_count:
            record = self._build(parts)
            self.reset()
            return record
        return None


class CommandAssembler(_RecordAssembler):
    """Rig side: turns host frames into TorqueCommand, EmergencyStop, Heartbeat."""

    def __init__(self, protocol):
        super().__init__(protocol, KIND_COMMAND, HOST_TO_RIG_KINDS, protocol._command_from_parts)


class FeedbackAssembler(_RecordAssembler):
    """Host side: turns rig frames into RigFeedback and Heartbeat."""

    def __init__(self, protocol):
        super().__init__(protocol, KIND_FEEDBACK, RIG_TO_HOST_KINDS,
                         protocol._feedback_from_parts)


# ---------------------------------------------------------------- counters

class CounterMonitor:
    """Classify an alive counter against the last accepted one (mod 256).

    Parameters
    ----------
    max_gap : int
        Largest forward step still read as lost frames (gap - 1 of them);
        larger forward jumps are "stale".
    """

    def __init__(self, max_gap: int = 8):
        if not 1 <= max_gap < COUNTER_MODULUS // 2:
            raise ValueError(f"max_gap must be in 1..{COUNTER_MODULUS // 2 - 1}, got {max_gap}")
        self.max_gap = max_gap
        self.reset()

    def reset(self):
        """Forget the reference: the next counter is "first"."""
        self._last = None

    def check(self, counter: int) -> tuple[str, int]:
        """Return (verdict, frames lost) for ``counter``.

        ("first", 0) for the first counter, ("ok", 0) for last + 1,
        ("lost", gap - 1) for a gap of 2..max_gap, ("repeated", 0) for the same
        counter, ("stale", 0) for an older counter (gap in the back half) or a
        jump beyond max_gap.  Only "first", "ok" and "lost" advance the
        reference.
        """
        counter = _check_counter(counter)
        if self._last is None:
            self._last = counter
            return ("first", 0)
        gap = (counter - self._last) % COUNTER_MODULUS
        if gap == 0:
            return ("repeated", 0)
        if gap > self.max_gap:
            return ("stale", 0)
        self._last = counter
        return ("ok", 0) if gap == 1 else ("lost", gap - 1)


def default_dbc_path():
    """Path of the bundled CAN database, ``rigs/can/imac_torque_mode.dbc``
    (:func:`wdpr_hil.defaults.bundled_dir`)."""
    return defaults.bundled_dir() / "can" / "imac_torque_mode.dbc"
