"""CAN bus load of the drive protocol: worst-case frame lengths and the verdict.

The load is the fraction of each second the bus is busy: every frame of a
control period at 1 / period, the heartbeats at 1 / heartbeat period,
each frame lasting its worst-case bit count (maximal bit stuffing, 3-bit
interframe space) at the nominal rate plus, for CAN FD with bit-rate
switching, its data-phase bits at the data rate.  The emergency stop (and a
CiA 402 drive's EMCY) is an event frame and not counted.  Each channel of a
bus file is its own bus: :func:`bus_load_for_bus` gives one report a channel.
``wdpr-hil bus-load`` prints them and refuses (exit code 3) a bus whose load on
any channel is above its ceiling.

IMAC-style profile: the frames of the DBC's variant (one channel).  CiA 402
profile, per channel and period: SYNC, then per node its RPDO1 and its TPDO1
(the mapping :data:`CIA402_RPDO_BYTES` / :data:`CIA402_TPDO_BYTES`); the
heartbeats of the host and of every node on the channel.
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


# CiA 402 over CANopen (CiA 301 predefined connection set, 11-bit ids), classic CAN only.
CIA402_SYNC_ID = 0x080             # SYNC, no counter: 0 data bytes
CIA402_RPDO1_BASE_ID = 0x200       # RPDO1 of node n: 0x200 + n
CIA402_TPDO1_BASE_ID = 0x180       # TPDO1 of node n: 0x180 + n
CIA402_HEARTBEAT_BASE_ID = 0x700   # heartbeat of node n: 0x700 + n (1 byte, the NMT state)
CIA402_SYNC_BYTES = 0
# RPDO1: controlword 0x6040 (UINT16) + target torque 0x6071 (INT16), per mille of 0x6076.
CIA402_RPDO_BYTES = 2 + 2
# TPDO1: position actual 0x6064 (INT32) + velocity actual 0x606C (INT32).
CIA402_TPDO_BYTES = 4 + 4
CIA402_HEARTBEAT_BYTES = 1


class FrameLoad(typing.NamedTuple):
    """One frame's share of the bus (``id`` None: the host's CANopen heartbeat, whose
    node id the bus file does not fix)."""
    name: str
    id: typing.Optional[int]
    payload_bytes: int
    per_second: float
    bits_nominal: int
    bits_data: int
    periodic: bool = True    # sent once a control period (False: a heartbeat)


@dataclasses.dataclass
class BusLoadReport:
    """Bus load of one channel of a protocol variant at a control period.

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
    profile: str = "imac"   # "imac" or "cia402"
    channel: str = ""       # the bus file's label of the channel

    def frame_time_s(self, frame) -> float:
        """Worst-case time of one ``frame`` on the bus, s."""
        data_time = frame.bits_data / self.data_bitrate if frame.bits_data else 0.0
        return frame.bits_nominal / self.bitrate + data_time

    @property
    def frames_per_period(self) -> int:
        """Frames sent once every control period (heartbeats not counted)."""
        return sum(1 for f in self.frames if f.periodic)

    @property
    def bits_per_period(self) -> tuple[int, int]:
        """(nominal-rate, data-rate) bits of the frames of one control period, worst-case
        stuffing, interframe spaces included."""
        periodic = [f for f in self.frames if f.periodic]
        return (sum(f.bits_nominal for f in periodic), sum(f.bits_data for f in periodic))

    def _head(self) -> str:
        if self.profile == "imac":
            head = (f"CAN bus load, {self.variant} variant, control period "
                    f"{self.period_s * 1e3:g} ms, {self.bitrate / 1e6:g} Mbit/s nominal")
            if self.variant == "fd":
                head += f", {self.data_bitrate / 1e6:g} Mbit/s data"
        else:
            head = (f"CAN bus load, {self.profile} {self.variant}, control period "
                    f"{self.period_s * 1e3:g} ms, {self.bitrate / 1e6:g} Mbit/s classic CAN")
        head += " (worst-case bit stuffing)"
        return head + (f"; channel {self.channel}" if self.channel else "")

    def format(self) -> str:
        """A table of the frames, the total, the figures of one period and the verdict."""
        lines = [self._head(),
                 f"{'frame':<28} {'id':>6} {'bytes':>5} {'per s':>7} {'bits nom':>8} "
                 f"{'bits data':>9} {'us/frame':>8} {'load %':>7}"]
        for f in self.frames:
            t = self.frame_time_s(f)
            frame_id = "-" if f.id is None else "0x%03X" % f.id
            lines.append(f"{f.name:<28} {frame_id:>6} {f.payload_bytes:>5} {f.per_second:>7g} "
                         f"{f.bits_nominal:>8} {f.bits_data:>9} {t * 1e6:>8.1f} "
                         f"{100 * f.per_second * t:>7.2f}")
        lines.append(f"{'total':<28} {'':>6} {'':>5} {'':>7} {'':>8} {'':>9} {'':>8} "
                     f"{100 * self.load:>7.2f}")
        nominal, data = self.bits_per_period
        bits = f"{nominal} bits" + (f" nominal + {data} data-phase bits" if data else "")
        lines.append(f"per control period: {self.frames_per_period} frames, {bits}; "
                     f"load {self.load:.4f} of the bus, heartbeats included")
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
    n_periodic = len(periodic["host_to_rig"]) + len(periodic["rig_to_host"])
    frames = []
    for k, (message, rate) in enumerate(scheduled):
        brs = protocol.uses_bitrate_switch(message)
        if brs:
            _require_positive("data_bitrate", data_bitrate)
        nominal, data = frame_bits_worst_case(message.length, message.is_fd, brs,
                                              message.is_extended_frame)
        frames.append(FrameLoad(message.name, message.frame_id, message.length, rate,
                                nominal, data, periodic=k < n_periodic))
    return _report(frames, "imac", protocol.variant, period_s, bitrate, data_bitrate, max_load)


def _report(frames, profile, variant, period_s, bitrate, data_bitrate, max_load, channel=""):
    """The :class:`BusLoadReport` of ``frames`` with its load and verdict."""
    report = BusLoadReport(variant=variant, period_s=float(period_s),
                           bitrate=int(bitrate), data_bitrate=int(data_bitrate), frames=frames,
                           load=0.0, max_load=float(max_load), ok=False, profile=profile,
                           channel=channel)
    report.load = sum(f.per_second * report.frame_time_s(f) for f in frames)
    report.ok = report.load <= report.max_load
    return report


def cia402_channel_load(node_ids, period_s, bitrate, heartbeat_period_s, max_load,
                        channel="") -> BusLoadReport:
    """Worst-case load of one classic CAN channel of CiA 402 drives in cyclic synchronous
    torque mode.

    Parameters
    ----------
    node_ids : sequence of int
        The drives' node ids on this channel.
    period_s : float
        Control period = SYNC period, s: SYNC, each node's RPDO1 and TPDO1 once a period.
    bitrate : int
        Bit rate of the channel, bit/s (classic CAN: no data phase).
    heartbeat_period_s : float
        Period of the host's heartbeat and of each node's, s.
    max_load : float
        Highest acceptable load, fraction of the bus.
    channel : str
        The channel's label in the report.

    Returns
    -------
    BusLoadReport
        SYNC (55 bits), per node RPDO1 (4 bytes, 95 bits) and TPDO1 (8 bytes, 135 bits),
        at 1 / period; one heartbeat (1 byte, 65 bits) of the host and of each node at
        1 / heartbeat period.
    """
    _require_positive("period_s", period_s)
    _require_positive("bitrate", bitrate)
    _require_positive("heartbeat_period_s", heartbeat_period_s)
    per_period, per_heartbeat = 1.0 / period_s, 1.0 / heartbeat_period_s
    scheduled = [("SYNC", CIA402_SYNC_ID, CIA402_SYNC_BYTES, per_period, True)]
    scheduled += [(f"RPDO1 node {n}", CIA402_RPDO1_BASE_ID + n, CIA402_RPDO_BYTES,
                   per_period, True) for n in node_ids]
    scheduled += [(f"TPDO1 node {n}", CIA402_TPDO1_BASE_ID + n, CIA402_TPDO_BYTES,
                   per_period, True) for n in node_ids]
    scheduled += [("heartbeat host", None, CIA402_HEARTBEAT_BYTES, per_heartbeat, False)]
    scheduled += [(f"heartbeat node {n}", CIA402_HEARTBEAT_BASE_ID + n,
                   CIA402_HEARTBEAT_BYTES, per_heartbeat, False) for n in node_ids]
    frames = [FrameLoad(name, frame_id, size, rate,
                        frame_bits_worst_case(size, is_fd=False, bitrate_switch=False)[0], 0,
                        periodic=periodic)
              for name, frame_id, size, rate, periodic in scheduled]
    return _report(frames, "cia402", "cst", period_s, bitrate, 0, max_load, channel)


def bus_load_for_bus(bus, period_s, variant=None) -> list:
    """Worst-case load of every channel of a bus at a control period.

    Parameters
    ----------
    bus : wdpr_hil.config.bus.Bus
    period_s : float
        Control period, s.
    variant : str or None
        imac only: "fd" or "classic" instead of the bus file's variant.

    Returns
    -------
    list of BusLoadReport
        One a channel, in the bus file's order.

    Raises
    ------
    ValueError
        A variant the bus's profile does not have, or the fd variant on a bus without a
        data bit rate.
    """
    if bus.profile == "imac":
        variant = variant or bus.variant
        if variant == "fd" and not bus.data_bitrate > 0:
            raise ValueError(f"{bus.path}: the fd variant needs a CAN FD data bit rate; the "
                             f"bus {bus.name!r} has data_bitrate {bus.data_bitrate} "
                             "(a CAN FD bus file: --bus imac_fd)")
        report = bus_load(ImacProtocol(bus.dbc_path, variant), period_s, bus.bitrate,
                          bus.data_bitrate, bus.heartbeat_period_s, bus.max_bus_load)
        report.channel = bus.channels[0].name
        return [report]
    if variant not in (None, bus.variant):
        raise ValueError(f"{bus.path}: the {bus.profile} bus {bus.name!r} has the variant "
                         f"{bus.variant!r} only, not {variant!r}")
    return [cia402_channel_load(channel.node_ids, period_s, bus.bitrate,
                                bus.heartbeat_period_s, bus.max_bus_load, channel.name)
            for channel in bus.channels]


def bus_load_for_rig(rig, variant=None, period_s=None) -> BusLoadReport:
    """Bus load of a loaded rig's IMAC-style CAN link (``rig.can``, ``rig.period_s``,
    ``rig.dbc_path``); ``variant`` and ``period_s`` override the rig's.  The one
    channel's report; ValueError for a bus of another profile (:func:`bus_load_for_bus`)."""
    (report,) = bus_load_for_bus(rig.can, rig.period_s if period_s is None else period_s,
                                 variant)
    return report


def require_bus_capacity(report) -> None:
    """Raise BusOverloadError unless ``report.ok``."""
    if not report.ok:
        raise BusOverloadError(report)


def require_channels_capacity(reports) -> None:
    """Raise BusOverloadError for the most loaded channel above its ceiling, if any."""
    over = [r for r in reports if not r.ok]
    if over:
        raise BusOverloadError(max(over, key=lambda r: r.load))
