"""CAN bus load of the drive protocol: worst-case frame lengths and the verdict.

The load is the fraction of each second the bus is busy: every frame of a
control period at 1 / period, the two heartbeats at 1 / heartbeat period,
each frame lasting its worst-case bit count (maximal bit stuffing, 3-bit
interframe space) at the nominal rate plus, for CAN FD with bit-rate
switching, its data-phase bits at the data rate.  The emergency stop is an
event frame and not counted.  ``wdpr-hil bus-load`` prints the table and
refuses (exit code 3) a protocol variant and period that overload the bus.
"""

from __future__ import annotations

import dataclasses
import typing

from wdpr_hil.can.protocol import CLASSIC_MAX_PAYLOAD, FD_PAYLOAD_SIZES, ImacProtocol
from wdpr_hil.errors import BusOverloadError


INTERFRAME_SPACE_BITS = 3
# Classic CAN: bits exposed to stuffing (SOF, id, RTR/SRR/IDE/r, DLC, CRC-15),
# and the unstuffed tail (CRC delimiter, ACK slot + delimiter, EOF 7, IFS 3).
CLASSIC_STUFFED_HEADER_BITS = {False: 34, True: 54}
CLASSIC_TAIL_BITS = 1 + 2 + 7 + INTERFRAME_SPACE_BITS
# CAN FD arbitration phase, dynamically stuffed, at the nominal rate:
# SOF, id 11 (+ SRR, IDE, id 18 when extended), RRS, IDE/FDF, res, BRS.
FD_ARBITRATION_BITS = {False: 1 + 11 + 1 + 1 + 1 + 1 + 1,
                       True: 1 + 11 + 1 + 1 + 18 + 1 + 1 + 1 + 1}
# CAN FD control bits of the data phase, dynamically stuffed: ESI, DLC.
FD_DATA_CONTROL_BITS = 1 + 4
FD_STUFF_COUNT_BITS = 4            # 3-bit Gray-coded stuff count + parity
FD_CRC_DELIMITER_BITS = 1
# Fixed stuff bits: one before the stuff count, then one after every 4 bits of
# stuff count + CRC: (4 + 17) -> 1 + 5 = 6, (4 + 21) -> 1 + 6 = 7.
FD_CRC_BITS_AND_FIXED_STUFF = {17: (17, 6), 21: (21, 7)}
FD_LONG_CRC_ABOVE_BYTES = 16       # CRC-17 up to 16 data bytes, CRC-21 above
FD_NOMINAL_TAIL_BITS = 1 + 1 + 7 + INTERFRAME_SPACE_BITS   # ACK slot, ACK delim, EOF, IFS


def _worst_case_stuff_bits(stuffed_bits):
    """Most stuff bits in ``stuffed_bits`` dynamically stuffed bits.

    The first stuff bit follows 5 equal bits and each stuff bit starts the
    next run, so at most one per 4 further bits: floor((k - 1) / 4).
    """
    return max(stuffed_bits - 1, 0) // 4


def frame_bits_worst_case(payload_bytes: int, is_fd: bool, bitrate_switch: bool,
                          extended_id=False) -> tuple[int, int]:
    """Bits of one data frame with worst-case bit stuffing, 3-bit IFS included.

    Classic CAN (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN)
    schedulability analysis: refuted, revisited and revised", Real-Time
    Systems 35, 2007, eq. 1 with g = 34 or 54):
    ``8 n + g + 13 + floor((g + 8 n - 1) / 4)``, i.e. ``8 n + 47 +
    floor((34 + 8 n - 1) / 4)`` for an 11-bit id (135 bits for 8 bytes).

    CAN FD (ISO 11898-1:2015 frame format, ISO CRC field).  At the nominal
    rate: SOF..BRS (17 bits, 36 with a 29-bit id), their worst-case stuff
    bits floor((17 - 1) / 4) = 4, ACK slot, ACK delimiter, EOF, IFS (12).
    At the data rate: ESI + DLC (5), the data (8 n), the remaining dynamic
    stuff bits, the stuff count (4), CRC-17 (n <= 16) or CRC-21, its fixed
    stuff bits (6 or 7: one before the stuff count and one after every 4
    bits of stuff count + CRC) and the CRC delimiter.  Dynamic stuffing
    covers SOF to the end of the data, k = 17 + 5 + 8 n bits: at most
    floor((k - 1) / 4) stuff bits in all, of which the arbitration fields
    can hold at most floor((17 - 1) / 4); charging that many to the slow
    nominal phase bounds the frame time from above.  Without bit-rate
    switching every bit is at the nominal rate.

    Parameters
    ----------
    payload_bytes : int
        Data bytes n: 0..8 for classic CAN, a CAN FD DLC size
        (0..8, 12, 16, 20, 24, 32, 48, 64) for CAN FD.
    is_fd : bool
        CAN FD frame format.
    bitrate_switch : bool
        CAN FD with bit-rate switching (BRS); must be False for classic CAN.
    extended_id : bool
        29-bit identifier.

    Returns
    -------
    (bits_nominal, bits_data) : tuple of int
        Bits sent at the nominal rate and at the data rate (0 unless BRS).
    """
    n = int(payload_bytes)
    if not is_fd:
        if bitrate_switch:
            raise ValueError("bit-rate switching needs a CAN FD frame")
        if not 0 <= n <= CLASSIC_MAX_PAYLOAD:
            raise ValueError(f"a classic CAN frame carries 0..8 bytes, not {n}")
        g = CLASSIC_STUFFED_HEADER_BITS[bool(extended_id)]
        return (8 * n + g + CLASSIC_TAIL_BITS + _worst_case_stuff_bits(g + 8 * n), 0)
    if n not in FD_PAYLOAD_SIZES:
        raise ValueError(f"{n} bytes is not a CAN FD DLC size {FD_PAYLOAD_SIZES}")
    arbitration = FD_ARBITRATION_BITS[bool(extended_id)]
    stuff_total = _worst_case_stuff_bits(arbitration + FD_DATA_CONTROL_BITS + 8 * n)
    stuff_arbitration = _worst_case_stuff_bits(arbitration)
    crc, fixed_stuff = FD_CRC_BITS_AND_FIXED_STUFF[21 if n > FD_LONG_CRC_ABOVE_BYTES else 17]
    nominal = arbitration + stuff_arbitration + FD_NOMINAL_TAIL_BITS
    data = (FD_DATA_CONTROL_BITS + 8 * n + (stuff_total - stuff_arbitration)
            + FD_STUFF_COUNT_BITS + crc + fixed_stuff + FD_CRC_DELIMITER_BITS)
    if bitrate_switch:
        return (nominal, data)
    return (nominal + data, 0)


class FrameLoad(typing.NamedTuple):
    """One frame's share of the bus."""
    name: str
    id: int
    payload_bytes: int
    per_second: float
    bits_nominal: int
    bits_data: int


@dataclasses.dataclass
class BusLoadReport:
    """Bus load of a protocol variant at a control period.

    ``load`` is the busy fraction of the bus (may exceed 1); ``ok`` is
    ``load <= max_load``.
    """
    variant: str
    period_s: float
    bitrate: int
    data_bitrate: int
    frames: list            # of FrameLoad (name, id, payload_bytes, per_second, bits_nominal, bits_data)
    load: float
    max_load: float
    ok: bool

    def frame_time_s(self, frame) -> float:
        """Worst-case time of one ``frame`` on the bus, s."""
        data_time = frame.bits_data / self.data_bitrate if frame.bits_data else 0.0
        return frame.bits_nominal / self.bitrate + data_time

    def format(self) -> str:
        """A table of the frames, the total and the verdict."""
        head = (f"CAN bus load, {self.variant} variant, control period "
                f"{self.period_s * 1e3:g} ms, {self.bitrate / 1e6:g} Mbit/s nominal")
        if self.variant == "fd":
            head += f", {self.data_bitrate / 1e6:g} Mbit/s data"
        lines = [head + " (worst-case bit stuffing)",
                 f"{'frame':<28} {'id':>6} {'bytes':>5} {'per s':>7} {'bits nom':>8} "
                 f"{'bits data':>9} {'us/frame':>8} {'load %':>7}"]
        for f in self.frames:
            t = self.frame_time_s(f)
            lines.append(f"{f.name:<28} {'0x%03X' % f.id:>6} {f.payload_bytes:>5} {f.per_second:>7g} "
                         f"{f.bits_nominal:>8} {f.bits_data:>9} {t * 1e6:>8.1f} "
                         f"{100 * f.per_second * t:>7.2f}")
        lines.append(f"{'total':<28} {'':>6} {'':>5} {'':>7} {'':>8} {'':>9} {'':>8} "
                     f"{100 * self.load:>7.2f}")
        verdict = "OK" if self.ok else "OVERLOADED"
        relation = "<=" if self.ok else ">"
        lines.append(f"verdict: {verdict} ({100 * self.load:.1f} % {relation} "
                     f"{100 * self.max_load:.0f} % allowed)")
        return "\n".join(lines)


def _require_positive(name, value):
    if not value > 0:
        raise ValueError(f"{name} must be > 0, got {value}")


def bus_load(protocol: ImacProtocol, period_s: float, bitrate: int, data_bitrate: int,
             heartbeat_period_s: float, max_load: float) -> BusLoadReport:
    """Worst-case bus load of ``protocol`` at a control period.

    Parameters
    ----------
    protocol : ImacProtocol
        The variant whose frames are counted.
    period_s : float
        Control period, s: every frame of ``protocol.period_frames()`` is sent
        once per period.
    bitrate, data_bitrate : int
        Nominal and CAN FD data-phase bit rates, bit/s (``data_bitrate`` is
        only used by frames with bit-rate switching).
    heartbeat_period_s : float
        Period of each of the two heartbeats, s.
    max_load : float
        Highest acceptable load, fraction of the bus.

    Returns
    -------
    BusLoadReport
        load = sum over frames of rate * (bits_nominal / bitrate +
        bits_data / data_bitrate).
    """
    _require_positive("period_s", period_s)
    _require_positive("bitrate", bitrate)
    _require_positive("heartbeat_period_s", heartbeat_period_s)
    periodic = protocol.period_frames()
    scheduled = [(m, 1.0 / period_s) for m in periodic["host_to_rig"] + periodic["rig_to_host"]]
    scheduled += [(m, 1.0 / heartbeat_period_s) for m in protocol.heartbeat_messages()]
    frames = []
    for message, rate in scheduled:
        brs = protocol.uses_bitrate_switch(message)
        if brs:
            _require_positive("data_bitrate", data_bitrate)
        nominal, data = frame_bits_worst_case(message.length, message.is_fd, brs,
                                              message.is_extended_frame)
        frames.append(FrameLoad(message.name, message.frame_id, message.length, rate,
                                nominal, data))
    report = BusLoadReport(variant=protocol.variant, period_s=float(period_s),
                           bitrate=int(bitrate), data_bitrate=int(data_bitrate), frames=frames,
                           load=0.0, max_load=float(max_load), ok=False)
    report.load = sum(f.per_second * report.frame_time_s(f) for f in frames)
    report.ok = report.load <= report.max_load
    return report


def bus_load_for_rig(rig, variant=None, period_s=None) -> BusLoadReport:
    """Bus load of a loaded rig's CAN link (``rig.can``, ``rig.period_s``,
    ``rig.dbc_path``); ``variant`` and ``period_s`` override the rig's."""
    protocol = ImacProtocol(rig.dbc_path, variant or rig.can.variant)
    return bus_load(protocol, rig.period_s if period_s is None else period_s,
                    rig.can.bitrate, rig.can.data_bitrate, rig.can.heartbeat_period_s,
                    rig.can.max_bus_load)


def require_bus_capacity(report) -> None:
    """Raise BusOverloadError unless ``report.ok``."""
    if not report.ok:
        raise BusOverloadError(report)
