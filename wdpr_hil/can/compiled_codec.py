"""Per-message CAN codecs compiled once from cantools ``Message`` objects.

Why this module exists
----------------------
cantools does have a compiled core: at load time it builds, per message, two
``bitstruct.c`` formats (the ``bitstruct`` C extension; one for the
big-endian signals over the payload, one for the little-endian signals over
the byte-reversed payload).  But its public ``Message.encode`` /
``Message.decode`` / ``decode_simple`` wrap that core in pure-Python work on
every call: the strict range checks, one ``conversion`` call per signal, and
name-keyed dicts in and out (``bitstruct.c`` formats compiled *with names*).
For the 49-signal FD status frame that is about 6 us to decode and 11 us to
encode, against 0.6 us and 0.5 us for the bare C pack / unpack.  cantools
offers no option that skips the wrappers (``decode_simple`` only skips the
multiplexer / container branches; ``strict=False`` and ``scaling=False``
still build the dicts), and its compiled formats are private
(``Message._codecs``) and name-keyed.

So this module reads every layout fact from the cantools ``Signal`` objects
once (start bit, length, byte order, signedness, float-ness, scale, offset,
minimum / maximum, value table) and compiles, per message:

* the same two ``bitstruct.c`` formats cantools builds, but *without names*,
  so pack takes and unpack returns plain tuples in a fixed signal order
  (:attr:`CompiledMessage.names`);
* bit masks of the payload as a little-endian integer (bit ``i`` is bit
  ``i % 8`` of byte ``i // 8``): the union of all signals (to reject set
  bits outside every signal) and each signal's own bits;
* optionally a checksum: the payload's protection by a CRC over a fixed
  prefix (e.g. the id byte) and the payload with the checksum signal zero.

The physical scaling of whole signal families (e.g. Torque1..Torque8) is
vectorised by the caller with the per-signal ``scale`` / ``offset`` read
here; :meth:`CompiledMessage.encode` / :meth:`CompiledMessage.decode` are
cantools-compatible dict interfaces (same arguments, same results), used to
test the compiled layouts against cantools.

Multiplexed and container messages are refused (``NotImplementedError``):
the protocol's DBC has none, and their layout depends on a selector value.
"""

from __future__ import annotations

import dataclasses
import random

from cantools.database.conversion import (BaseConversion, IdentityConversion,
                                         LinearConversion, LinearIntegerConversion)
from cantools.database.errors import EncodeError
from cantools.database.namedsignalvalue import NamedSignalValue

try:                                  # the C extension cantools itself prefers
    import bitstruct.c as _bitstruct
except ImportError:                   # pragma: no cover - pure-Python fallback
    import bitstruct as _bitstruct

__all__ = ["ChecksumError", "CompiledMessage", "SignalLayout", "compile_checksum"]

# A CRC over at most this many bytes (prefix + payload) is run through the CRC
# function itself (crc8_j1850: a byte-table loop); longer ones through the
# affine form of compile_checksum, whose cost hardly grows with the length
# (measured, table loop against affine form: 0.41 / 0.47 us at 9 bytes,
# 0.56 / 0.52 us at 16, 1.66 / 0.73 us at 65).
_TABLE_CRC_MAX_BYTES = 12


class ChecksumError(ValueError):
    """A payload failed its protection: CRC mismatch or bits set outside every
    signal (attribute ``detail``: what failed)."""

    def __init__(self, detail):
        self.detail = detail
        super().__init__(detail)


@dataclasses.dataclass(frozen=True)
class SignalLayout:
    """Everything the codec uses of one cantools ``Signal``.

    Attributes
    ----------
    name : str
        Signal name.
    start, length : int
        DBC start bit (cantools numbering) and length, bits.
    byte_order : str
        ``"little_endian"`` or ``"big_endian"``.
    is_signed, is_float : bool
        Two's complement / IEEE float raw value.
    scale, offset : int or float
        ``physical = raw * scale + offset`` (physical unit of the signal;
        ints when cantools keeps them ints: identity and integer conversions).
    conversion : str
        ``"identity"``, ``"linear_integer"`` or ``"linear"`` (cantools'
        conversion class, below a value table if any).
    minimum, maximum : int, float or None
        DBC physical range (None: not given).
    raw_min, raw_max : int or float
        Raw range: the DBC range converted to raw, clipped to the bit field's
        range; the bit field's range where the DBC gives none.
    field_min, field_max : int or float
        Range the bit field can hold (raw).
    choices : dict or None
        cantools value table, raw int -> ``NamedSignalValue``.
    bits : tuple of int
        Positions, in the little-endian payload integer, of the raw value's
        bits, least significant first.
    mask : int
        OR of ``1 << b`` over ``bits``.
    """

    name: str
    start: int
    length: int
    byte_order: str
    is_signed: bool
    is_float: bool
    scale: int | float
    offset: int | float
    conversion: str
    minimum: int | float | None
    maximum: int | float | None
    raw_min: int | float
    raw_max: int | float
    field_min: int | float
    field_max: int | float
    choices: dict | None
    bits: tuple
    mask: int

    @classmethod
    def from_signal(cls, signal, message_length):
        """Layout of the cantools ``signal`` in a payload of ``message_length`` bytes."""
        conv = signal.conversion
        # the numeric conversion cantools itself applies (below a value table too): its
        # public factory, given the signal's scale, offset and float flag
        inner = BaseConversion.factory(scale=conv.scale, offset=conv.offset, choices=None,
                                       is_float=conv.is_float)
        kind = {IdentityConversion: "identity", LinearIntegerConversion: "linear_integer",
                LinearConversion: "linear"}.get(type(inner))
        if kind is None:
            raise NotImplementedError(f"{signal.name}: conversion {type(inner).__name__}")
        if signal.conversion.is_float:
            field_min, field_max = -float("inf"), float("inf")
        elif signal.is_signed:
            field_min, field_max = -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
        else:
            field_min, field_max = 0, (1 << signal.length) - 1
        raw_min, raw_max = field_min, field_max
        if signal.minimum is not None and signal.maximum is not None:
            lo = (signal.minimum - conv.offset) / conv.scale
            hi = (signal.maximum - conv.offset) / conv.scale
            if not signal.conversion.is_float:
                lo, hi = round(lo), round(hi)
            raw_min, raw_max = max(min(lo, hi), field_min), min(max(lo, hi), field_max)
        bits = _signal_bits(signal)
        if max(bits) >= 8 * message_length:
            raise ValueError(f"{signal.name} does not fit {message_length} bytes")
        mask = 0
        for b in bits:
            mask |= 1 << b
        return cls(name=signal.name, start=signal.start, length=signal.length,
                   byte_order=signal.byte_order, is_signed=bool(signal.is_signed),
                   is_float=bool(signal.conversion.is_float), scale=conv.scale,
                   offset=conv.offset, conversion=kind, minimum=signal.minimum,
                   maximum=signal.maximum, raw_min=raw_min, raw_max=raw_max,
                   field_min=field_min, field_max=field_max,
                   choices=dict(conv.choices) if conv.choices else None,
                   bits=bits, mask=mask)

    def bitstruct_item(self):
        """This signal's bitstruct format item (``u12``, ``s16``, ``f32``)."""
        kind = "f" if self.is_float else "s" if self.is_signed else "u"
        return f"{kind}{self.length}"

    def scaled_to_raw(self, value):
        """Raw value of the physical ``value`` the way cantools computes it
        (``numeric_scaled_to_raw`` of the signal's conversion)."""
        if self.conversion == "identity":
            return value if self.is_float else round(value)
        if self.conversion == "linear_integer":
            raw = value - self.offset
            quotient, remainder = divmod(raw, self.scale)
            return round(quotient if remainder == 0 else raw / self.scale)
        raw = (value - self.offset) / self.scale
        return raw if self.is_float else round(raw)

    def raw_to_scaled(self, raw):
        """Physical value of ``raw`` (``raw * scale + offset``; the raw value
        itself for an identity conversion), as cantools computes it."""
        if self.conversion == "identity":
            return raw
        return raw * self.scale + self.offset


def _signal_bits(signal):
    """Positions of ``signal``'s bits in the little-endian payload integer,
    least significant bit of the value first.

    Little endian (Intel): bit ``k`` of the value is payload bit ``start + k``.
    Big endian (Motorola): cantools' ``start`` is the value's most significant
    bit in sawtooth numbering; the value runs on in network order (most
    significant bit of byte 0 first).
    """
    if signal.byte_order == "little_endian":
        return tuple(range(signal.start, signal.start + signal.length))
    msb = 8 * (signal.start // 8) + 7 - signal.start % 8     # network bit number
    network = [msb + signal.length - 1 - k for k in range(signal.length)]
    return tuple(8 * (p // 8) + 7 - p % 8 for p in network)


def _bitstruct_format(layouts, length, big_endian):
    """bitstruct format of ``layouts`` (all of one byte order) in cantools'
    arrangement: big-endian signals over the payload in network order,
    little-endian signals over the byte-reversed payload from the highest
    start bit down.  Returns (format, layouts in format order)."""
    total = 8 * length
    items = []
    if big_endian:
        ordered = sorted(layouts, key=lambda s: 8 * (s.start // 8) + 7 - s.start % 8)
        position = 0
        for s in ordered:
            first = 8 * (s.start // 8) + 7 - s.start % 8
            if first > position:
                items.append(f"p{first - position}")
            items.append(s.bitstruct_item())
            position = first + s.length
        if position < total:
            items.append(f"p{total - position}")
    else:
        ordered = sorted(layouts, key=lambda s: -s.start)
        end = total
        for s in ordered:
            if end > s.start + s.length:
                items.append(f"p{end - s.start - s.length}")
            items.append(s.bitstruct_item())
            end = s.start
        if end > 0:
            items.append(f"p{end}")
    return "".join(items), ordered


def compile_checksum(crc, prefix, length, zero_mask):
    """Fast form of ``crc(prefix + payload)`` with the bits ``zero_mask`` of
    the payload cleared, as a function of the little-endian payload integer.

    Every CRC (any polynomial, init and xor-out) is affine over GF(2) for a
    fixed input length: ``crc(a ^ b) = crc(a) ^ crc(b) ^ crc(0)``.  So bit
    ``k`` of the CRC is ``c0_k`` xor the parity of ``n & M_k``, where ``c0``
    is the CRC of the all-zero payload and ``M_k`` holds the payload bits
    whose single-bit payload flips CRC bit ``k``.  Both are measured here
    from ``crc`` itself (one call per payload bit, at compile time), then
    checked on random payloads; the per-period cost is then ``width``
    AND + ``int.bit_count`` on one integer instead of a loop over the bytes.
    Short inputs (at most ``_TABLE_CRC_MAX_BYTES`` bytes) call ``crc``
    directly, faster there.

    Parameters
    ----------
    crc : callable
        ``crc(data: bytes) -> int``, the checksum (e.g. CRC-8 SAE J1850).
    prefix : bytes
        Bytes protected before the payload (e.g. the CAN id's low byte).
    length : int
        Payload length, bytes.
    zero_mask : int
        Payload bits (little-endian integer) taken as 0, e.g. the checksum
        signal's own bits.

    Returns
    -------
    callable
        ``f(n: int) -> int``: the CRC of ``prefix`` + the payload whose
        little-endian integer is ``n`` (bits of ``zero_mask`` ignored).

    Raises
    ------
    ValueError
        If ``crc`` is not affine in the payload bits (not a CRC).
    """
    keep = ((1 << (8 * length)) - 1) & ~zero_mask
    prefix = bytes(prefix)

    def reference(n):
        return crc(prefix + (n & keep).to_bytes(length, "little"))

    if len(prefix) + length <= _TABLE_CRC_MAX_BYTES:
        return reference
    c0 = reference(0)
    width = 0
    flips = []
    for i in range(8 * length):
        if keep >> i & 1:
            flip = reference(1 << i) ^ c0
            flips.append((i, flip))
            width = max(width, flip.bit_length())
    masks = [0] * max(width, 1)
    for i, flip in flips:
        for k in range(width):
            if flip >> k & 1:
                masks[k] |= 1 << i
    # One expression, unrolled over the CRC bits: a generated function because
    # a Python loop over 8 masks costs about 40 % more per call.
    terms = " ^ ".join(f"(((n & {m}).bit_count() & 1) << {k})" for k, m in enumerate(masks))
    namespace = {}
    exec(f"def affine_crc(n):\n    return {c0} ^ {terms}\n", namespace)   # noqa: S102
    affine_crc = namespace["affine_crc"]
    rng = random.Random(length)  # a fixed seed: loading the protocol is deterministic
    for _ in range(16):
        n = rng.getrandbits(8 * length)
        if affine_crc(n) != reference(n):
            raise ValueError("the checksum function is not affine in the payload bits")
    return affine_crc


class CompiledMessage:
    """Fast raw pack / unpack (and optional checksum) of one cantools message.

    Parameters
    ----------
    message : cantools.database.can.Message
        The DBC message; its layout is read once here.
    checksum_signal : str, optional
        Name of the checksum signal, if the payload is protected.
    crc : callable, optional
        ``crc(data: bytes) -> int`` (required with ``checksum_signal``).
    crc_prefix : bytes, optional
        Bytes protected before the payload (e.g. the id's low byte).

    Attributes
    ----------
    names : tuple of str
        Signal names in the order of :meth:`pack` / :meth:`unpack` values
        (cantools' bitstruct order: little-endian signals from the highest
        start bit down, then big-endian signals in network order).
    index : dict
        Signal name -> position in ``names``.
    layouts : tuple of SignalLayout
        The signals, in ``names`` order.
    used_mask : int
        Payload bits (little-endian integer) covered by some signal.

    Raises
    ------
    NotImplementedError
        For multiplexed or container messages.
    ValueError
        For signals that overlap or do not fit the message.
    """

    def __init__(self, message, checksum_signal=None, crc=None, crc_prefix=b""):
        if message.is_container or message.is_multiplexed():
            raise NotImplementedError(f"{message.name}: multiplexed and container messages "
                                      "are not compiled")
        self.message = message
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        layouts = [SignalLayout.from_signal(s, message.length) for s in message.signals]
        used = 0
        for s in layouts:
            if used & s.mask:
                raise ValueError(f"{message.name}: signal {s.name} overlaps another signal")
            used |= s.mask
        self.used_mask = used
        le_fmt, le = _bitstruct_format([s for s in layouts if s.byte_order == "little_endian"],
                                       message.length, big_endian=False)
        be_fmt, be = _bitstruct_format([s for s in layouts if s.byte_order == "big_endian"],
                                       message.length, big_endian=True)
        self.layouts = tuple(le) + tuple(be)
        self.names = tuple(s.name for s in self.layouts)
        self.index = {name: i for i, name in enumerate(self.names)}
        self._n_le = len(le)
        self._le = _bitstruct.compile(le_fmt) if le else None
        self._be = _bitstruct.compile(be_fmt) if be else None
        self.checksum_index = None
        if checksum_signal is not None:
            if crc is None:
                raise ValueError("a checksum signal needs a crc function")
            self._setup_checksum(checksum_signal, crc, crc_prefix)

    # ---- raw tuples

    def pack(self, values) -> bytes:
        """Payload of the raw ``values`` (sequence in :attr:`names` order).

        Raw values must fit their bit fields (``OverflowError`` from
        bitstruct otherwise) and be Python ints (floats for float signals).
        """
        n_le = self._n_le
        if self._be is None:
            return self._le.pack(*values)[::-1]
        packed = int.from_bytes(self._be.pack(*values[n_le:]), "big")
        if n_le:   # the little-endian format packs the byte-reversed payload
            packed |= int.from_bytes(self._le.pack(*values[:n_le])[::-1], "big")
        return packed.to_bytes(self.length, "big")

    def _pack_int(self, values) -> int:
        """:meth:`pack` as the little-endian payload integer."""
        if self._be is None:       # reversed bytes read big-endian: no copy
            return int.from_bytes(self._le.pack(*values), "big")
        return int.from_bytes(self.pack(values), "little")

    def unpack(self, data) -> tuple:
        """Raw values of the payload ``data`` (bytes-like of :attr:`length`
        bytes), in :attr:`names` order."""
        if self._be is None:
            return self._le.unpack(data[::-1])
        if self._le is None:
            return self._be.unpack(data)
        return self._le.unpack(data[::-1]) + self._be.unpack(data)

    # ---- checksum protection

    def _setup_checksum(self, name, crc, prefix):
        layout = self.layouts[self.index[name]]
        if layout.is_float or layout.is_signed:
            raise ValueError(f"{self.name}: checksum signal {name} must be unsigned")
        self.checksum_index = self.index[name]
        self._checksum_mask = layout.mask
        self._crc = compile_checksum(crc, prefix, self.length, layout.mask)
        # the payload integer of each checksum value alone (every other signal 0)
        patterns = []
        for value in range(1 << layout.length):
            pattern = 0
            for k, bit in enumerate(layout.bits):
                if value >> k & 1:
                    pattern |= 1 << bit
            patterns.append(pattern)
        self._checksum_patterns = patterns
        self._unused_mask = ((1 << (8 * self.length)) - 1) & ~self.used_mask

    def checksum_of(self, n) -> int:
        """The CRC of the payload whose little-endian integer is ``n`` (its
        checksum bits taken as 0)."""
        return self._crc(n)

    def protected_pack(self, values) -> bytes:
        """Payload of the raw ``values`` (as :meth:`pack`; the checksum slot
        is ignored) with the checksum signal set to the CRC of the rest."""
        if self._be is None:       # reversed bytes read big-endian: no copy
            n = int.from_bytes(self._le.pack(*values), "big") & ~self._checksum_mask
        else:
            n = self._pack_int(values) & ~self._checksum_mask
        return (n | self._checksum_patterns[self._crc(n)]).to_bytes(self.length, "little")

    def checked_unpack(self, data) -> tuple:
        """Raw values of ``data`` after its protection check.

        Raises
        ------
        ChecksumError
            If a bit outside every signal is set (unused bits, padding), or
            the checksum signal differs from the CRC of the rest.
        """
        n = int.from_bytes(data, "little")
        if n & self._unused_mask:
            raise ChecksumError(f"{self.name}: bits set outside the DBC signals")
        values = self._le.unpack(data[::-1]) if self._be is None else self.unpack(data)
        received = values[self.checksum_index]
        expected = self._crc(n)
        if received != expected:
            raise ChecksumError(f"{self.name}: checksum 0x{received:02X}, "
                                f"expected 0x{expected:02X}")
        return values

    # ---- cantools-compatible dict interface

    def encode(self, data, scaling=True, strict=True) -> bytes:
        """Payload of the signal dict ``data``, as cantools'
        ``Message.encode(data, scaling, padding=False, strict)``.

        Physical (``scaling=True``) values are converted to raw exactly as
        cantools does; value-table names (str or ``NamedSignalValue``) are
        accepted.  With ``strict`` an ``EncodeError`` is raised for signals
        not in the message and values outside the DBC range (cantools'
        tolerance: ``abs(scale) * 1e-6``, values in the value table exempt).
        A missing signal raises ``KeyError``.
        """
        if strict and not set(data) <= set(self.index):
            raise EncodeError(f"The following signals were specified but are not required "
                              f"to encode the message:{set(data) - set(self.index)}")
        values = []
        for s in self.layouts:
            value = data[s.name]
            if isinstance(value, (str, NamedSignalValue)):
                raw = self._choice_number(s, value)
            else:
                raw = s.scaled_to_raw(value) if scaling else (
                    value if s.is_float else round(value))
                if strict:
                    self._check_range(s, value if scaling else s.raw_to_scaled(value), raw)
            values.append(raw)
        return self.pack(values)

    def _choice_number(self, s, value):
        for raw, named in (s.choices or {}).items():
            if str(named) == str(value):
                if isinstance(value, NamedSignalValue) and value.value != raw:
                    break
                return raw
        raise EncodeError(f'Invalid value specified for signal "{s.name}": "{value}"')

    @staticmethod
    def _check_range(s, scaled, raw):
        if s.choices and raw in s.choices:
            return
        tolerance = abs(s.scale) * 1e-6
        if s.minimum is not None and scaled < s.minimum - tolerance:
            raise EncodeError(f'Expected signal "{s.name}" value greater than or equal to '
                              f'{s.minimum}, but got {scaled}.')
        if s.maximum is not None and scaled > s.maximum + tolerance:
            raise EncodeError(f'Expected signal "{s.name}" value smaller than or equal to '
                              f'{s.maximum}, but got {scaled}.')

    def decode(self, data, scaling=True, decode_choices=True) -> dict:
        """Signal dict of the payload ``data``, as cantools'
        ``Message.decode(data, decode_choices, scaling)`` (in message order)."""
        if len(data) != self.length:
            raise ValueError(f"{self.name}: {len(data)} bytes, expected {self.length}")
        raw = dict(zip(self.names, self.unpack(data)))
        decoded = {}
        for signal in self.message.signals:
            s = self.layouts[self.index[signal.name]]
            value = raw[s.name]
            if decode_choices and s.choices and value in s.choices:
                decoded[s.name] = s.choices[value]
            elif scaling:
                decoded[s.name] = s.raw_to_scaled(value)
            else:
                decoded[s.name] = value
        return decoded

