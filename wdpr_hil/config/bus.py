"""Bus files: schema of ``rigs/can/*.yaml`` and the validated :class:`Bus`.

A bus file describes the CAN link between the harness and the rig's drives: the
protocol profile (the IMAC-style controller's own DBC, or standard CANopen drives with
the CiA 402 profile), its variant, the channels with the drives on each (in drive
order), the bit rates, the timeouts of both ends and the load ceiling.  The rig file
names its default bus (``bus: imac_fd``) and keeps only physics; ``--bus`` picks
another.  A rig file of the older schema carries a ``can:`` section instead, which
:func:`bus_from_can_section` turns into the equivalent IMAC-style bus.
"""

import dataclasses
import hashlib
import math
import typing
from pathlib import Path

from wdpr_hil.config.loading import ConfigError, load_typed, require_positive

NUM_DRIVES = 8
# Protocol profiles and their variants: the IMAC-style protocol in CAN FD or classic
# frames; CiA 402 drives in cyclic synchronous torque mode (mode of operation 10).
PROFILE_VARIANTS = {"imac": ("fd", "classic"), "cia402": ("cst",)}
# CANopen node ids (CiA 301): 1..127 (0 addresses every node in NMT commands).
NODE_ID_MIN, NODE_ID_MAX = 1, 127
# Nominal (arbitration-phase) bit rate limit of ISO 11898-1 (classic CAN and CAN FD), bit/s.
MAX_NOMINAL_BITRATE = 1_000_000
# The IMAC-style frames address the axes 1..8, in order (signals ..Axis1.. to ..Axis8..).
IMAC_AXES = tuple(range(1, NUM_DRIVES + 1))
# Label of the single channel of a rig file's legacy ``can:`` section.
LEGACY_CHANNEL_NAME = "can0"
# The two watchdogs of a bus file -> (its field in seconds, its field in control periods).
WATCHDOG_FIELDS = {"command": ("command_timeout_s", "command_timeout_periods"),
                   "feedback": ("feedback_timeout_s", "feedback_timeout_periods")}
# Digits a watchdog's length in periods is rounded to before it is rounded up to whole
# periods: 0.003 s / 0.001 s is 2.9999999999999996 in binary floating point, 3 periods.
_PERIODS_DIGITS = 9


@dataclasses.dataclass(frozen=True)
class Watchdog:
    """One watchdog of a bus file, as the file gives it: in seconds (``seconds``), or in
    control periods (``periods``, files written before seconds); the other is None.

    In seconds it is wall time whatever the control period (a real drive's watchdog is
    set in time); in periods it lasts that many periods of the run's period.
    """

    field: str                          # the bus file's field it comes from
    seconds: typing.Optional[float]     # s
    periods: typing.Optional[int]

    def seconds_at(self, period_s):
        """Its length at a control period of ``period_s`` (s), s."""
        return float(self.seconds) if self.seconds is not None else self.periods * period_s

    def periods_at(self, period_s):
        """Its length at ``period_s`` (s) in whole control periods (rounded up, at least
        1): the count a lock-step link, whose periods take no set wall time, waits."""
        if self.periods is not None:
            return int(self.periods)
        return max(1, math.ceil(round(self.seconds / period_s, _PERIODS_DIGITS)))

    def describe(self, period_s, lockstep=False):
        """``"3 ms (3 periods of 1 ms)"``: its length at ``period_s`` (s) for messages;
        ``lockstep``: ``"3 periods (lock-step)"``, what a lock-step link counts (its
        periods take no set wall time)."""
        if lockstep:
            return f"{self.periods_at(period_s)} periods (lock-step)"
        return (f"{self.seconds_at(period_s) * 1e3:g} ms "
                f"({self.seconds_at(period_s) / period_s:.3g} periods of {period_s * 1e3:g} ms)")


@dataclasses.dataclass
class BusChannelConfig:
    # Label of the channel (the real interface channel is given at run time, --can-channel).
    name: str = ""
    # Node ids of the drives on this channel, in drive order (imac: the axis numbers 1..8).
    node_ids: list[int] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class BusConfig:
    # Name of the bus description.
    name: str = ""
    # Protocol profile: "imac" (the IMAC-style controller's DBC) or "cia402" (CANopen drives).
    profile: str = ""
    # Variant of the profile: imac "fd" or "classic"; cia402 "cst" (cyclic synchronous torque).
    variant: str = ""
    # The CAN channels, each with its drives; the 8 drives in order over all channels.
    channels: list[BusChannelConfig] = dataclasses.field(default_factory=list)
    # Nominal (arbitration-phase) bit rate of every channel, bit/s.
    bitrate: int = 0
    # CAN FD data-phase bit rate with bit-rate switching, bit/s (imac fd; ignored by imac
    # classic, so that one field switches the variant; 0 for cia402, classic CAN only).
    data_bitrate: int = 0
    # Highest load the harness accepts on any channel, fraction of the bus capacity (0-1].
    max_bus_load: float = 0.0
    # Period of the heartbeats each way, s.
    heartbeat_period_s: float = 0.0
    # Wall time without a valid command after which the drives turn torque off (paced), s.
    command_timeout_s: float = 0.0
    # Wall time without fresh feedback after which the harness stops the run (paced), s.
    feedback_timeout_s: float = 0.0
    # Older files: the command watchdog in control periods instead (one or the other).
    command_timeout_periods: int = 0
    # Older files: the feedback watchdog in control periods instead (one or the other).
    feedback_timeout_periods: int = 0
    # Consecutive bad frames after which the drives turn torque off.
    max_consecutive_frame_errors: int = 0
    # Lock-step only: wall time a peer waits for the other's frame before counting it lost, s.
    lockstep_timeout_s: float = 0.0
    # Lock-step only: wall time without a valid command before the drives turn torque off, s.
    lockstep_command_timeout_s: float = 0.0
    # imac: the CAN database (DBC) of the protocol, relative to the bus file.
    dbc: str = ""
    # cia402: the drive's electronic data sheet (EDS, CiA 306), relative to the bus file.
    eds: str = ""

    # Each profile names only its own description file: dbc for imac, eds for cia402.  Each
    # watchdog is given in seconds or, as files written before seconds did, in periods.
    OPTIONAL_FIELDS: typing.ClassVar = ("dbc", "eds", *WATCHDOG_FIELDS["command"],
                                        *WATCHDOG_FIELDS["feedback"])


@dataclasses.dataclass(frozen=True)
class BusChannel:
    """One validated channel: its label and the node ids on it, in drive order."""

    name: str
    node_ids: tuple


@dataclasses.dataclass(frozen=True)
class Bus:
    """A validated bus description (see :class:`BusConfig` for the fields' meaning).

    ``path`` and ``sha256`` name the file it came from (for a rig file's legacy ``can:``
    section: the rig file); ``dbc_path`` / ``eds_path`` are absolute (None for the
    other profile).
    """

    path: str
    sha256: str
    name: str
    profile: str
    variant: str
    channels: tuple                 # of BusChannel
    bitrate: int                    # bit/s
    data_bitrate: int               # bit/s (imac fd; ignored by imac classic; cia402: 0)
    max_bus_load: float             # fraction of the bus
    heartbeat_period_s: float       # s
    command_timeout: Watchdog       # the drives' command (cia402: SYNC and RPDO) watchdog
    feedback_timeout: Watchdog      # the harness's feedback watchdog
    max_consecutive_frame_errors: int
    lockstep_timeout_s: float       # s
    lockstep_command_timeout_s: float  # s
    dbc_path: typing.Optional[str]  # imac: absolute path of the DBC
    eds_path: typing.Optional[str]  # cia402: absolute path of the EDS

    @property
    def num_drives(self):
        """Drives on the bus, all channels (8)."""
        return sum(len(c.node_ids) for c in self.channels)

    def _drive(self, i):
        """(channel index, node id) of drive ``i`` (0-based, channels in order)."""
        k = int(i)
        if not 0 <= k < self.num_drives:
            raise IndexError(f"drive {i} out of range 0..{self.num_drives - 1}")
        for index, channel in enumerate(self.channels):
            if k < len(channel.node_ids):
                return index, channel.node_ids[k]
            k -= len(channel.node_ids)
        raise AssertionError("unreachable: the drive count was checked")

    def drive_channel(self, i):
        """Index into :attr:`channels` of the channel drive ``i`` (0..7) is on."""
        return self._drive(i)[0]

    def node_id(self, i):
        """Node id of drive ``i`` (0..7)."""
        return self._drive(i)[1]

    def check_watchdogs(self, period_s):
        """Refuse a paced run at ``period_s`` (s) whose watchdogs would fire on a healthy
        link: each must be longer than one control period (frames come once a period).

        Raises
        ------
        ConfigError
            Naming the bus file, the watchdog's field, its length and the period.
        """
        for watchdog in (self.command_timeout, self.feedback_timeout):
            if watchdog.seconds_at(period_s) <= period_s:
                raise ConfigError(
                    self.path, watchdog.field,
                    f"the watchdog of {watchdog.seconds_at(period_s) * 1e3:g} ms is not "
                    f"longer than the control period of {period_s * 1e3:g} ms, so it would "
                    "fire on a healthy link; give a longer one in seconds (`wdpr-hil "
                    f"check-host --period {period_s:g} --write-bus {self.name} OUT` "
                    "recommends one for this host)")


def load_bus(path) -> Bus:
    """Load and validate a bus file.

    Raises
    ------
    ConfigError
        Naming the file and the field: a missing or unknown field, an unknown profile
        or a variant it does not have, not 8 drives in all, a node id outside 1..127 or
        used twice, an IMAC-style bus on more than one channel or with other axes than
        1..8, a bit rate, timeout or load ceiling out of range, a missing DBC (imac)
        or EDS (cia402) file.
    """
    path = Path(path)
    cfg = load_typed(path, BusConfig)
    if not cfg.name:
        raise ConfigError(path, "name", "must not be empty")
    return _validated(path, cfg, prefix="", legacy=False, sha256=hashlib.sha256(path.read_bytes()).hexdigest())


def bus_from_can_section(rig_path, can, sha256) -> Bus:
    """The IMAC-style bus a rig file's legacy ``can:`` section describes.

    Parameters
    ----------
    rig_path : str or Path
        The rig file (its DBC path is relative to it; errors name it and ``can.*``).
    can : wdpr_hil.config.rig.CanConfig
        The section: dbc, variant, bit rates, load ceiling, heartbeat and timeouts.
    sha256 : str
        The rig file's SHA-256 (the bus is part of that file).

    Returns
    -------
    Bus
        Profile imac, one channel of the axes 1..8, the section's values, validated as
        the rig files of that schema were (a classic variant may keep a data bit rate).
    """
    cfg = BusConfig(
        name=f"can section of {Path(rig_path).name}", profile="imac", variant=can.variant,
        channels=[BusChannelConfig(name=LEGACY_CHANNEL_NAME, node_ids=list(IMAC_AXES))],
        bitrate=can.bitrate, data_bitrate=can.data_bitrate, max_bus_load=can.max_bus_load,
        heartbeat_period_s=can.heartbeat_period_s,
        command_timeout_periods=can.command_timeout_periods,
        feedback_timeout_periods=can.feedback_timeout_periods,
        max_consecutive_frame_errors=can.max_consecutive_frame_errors,
        lockstep_timeout_s=can.lockstep_timeout_s,
        lockstep_command_timeout_s=can.lockstep_command_timeout_s, dbc=can.dbc, eds="")
    return _validated(Path(rig_path), cfg, prefix="can.", legacy=True, sha256=sha256)


def _validated(path, cfg, prefix, legacy, sha256):
    """Check a :class:`BusConfig` (fields named ``prefix + field``); the :class:`Bus`."""
    if cfg.profile not in PROFILE_VARIANTS:
        raise ConfigError(path, prefix + "profile",
                          f"must be one of {tuple(PROFILE_VARIANTS)}, got {cfg.profile!r}")
    variants = PROFILE_VARIANTS[cfg.profile]
    if cfg.variant not in variants:
        raise ConfigError(path, prefix + "variant",
                          f"the {cfg.profile} profile's variants are {variants}, "
                          f"got {cfg.variant!r}")
    channels = _validated_channels(path, cfg, prefix)
    watchdogs = {kind: _watchdog(path, cfg, prefix, legacy, *fields)
                 for kind, fields in WATCHDOG_FIELDS.items()}
    for field in ("bitrate", "heartbeat_period_s", "max_consecutive_frame_errors",
                  "lockstep_timeout_s", "lockstep_command_timeout_s", "max_bus_load"):
        require_positive(path, prefix + field, getattr(cfg, field))
    if cfg.max_bus_load > 1.0:
        raise ConfigError(path, prefix + "max_bus_load",
                          "is a fraction of the bus: must be <= 1")
    is_fd = cfg.profile == "imac" and cfg.variant == "fd"
    if is_fd and cfg.data_bitrate < cfg.bitrate:
        raise ConfigError(path, prefix + "data_bitrate", "must be >= the bitrate for CAN FD")
    if not legacy:  # rules of the bus files (the legacy section kept its own)
        if cfg.bitrate > MAX_NOMINAL_BITRATE:
            raise ConfigError(path, prefix + "bitrate",
                              f"{cfg.bitrate} bit/s: the nominal (arbitration) rate of CAN "
                              f"is at most {MAX_NOMINAL_BITRATE} bit/s")
        if cfg.profile == "cia402" and cfg.data_bitrate != 0:
            raise ConfigError(path, prefix + "data_bitrate",
                              "must be 0: CANopen drives run on classic CAN (no data phase)")
        if cfg.data_bitrate < 0:
            raise ConfigError(path, prefix + "data_bitrate", "must be >= 0")
    dbc_path = eds_path = None
    if cfg.profile == "imac":
        dbc_path = _description_file(path, prefix + "dbc", cfg.dbc, "the CAN database (DBC)")
        if cfg.eds:
            raise ConfigError(path, prefix + "eds", "only a cia402 bus names an EDS file")
    else:
        eds_path = _description_file(path, prefix + "eds", cfg.eds,
                                     "the drive's EDS file")
        if cfg.dbc:
            raise ConfigError(path, prefix + "dbc", "only an imac bus names a DBC file")
    return Bus(path=str(path), sha256=sha256, name=cfg.name, profile=cfg.profile,
               variant=cfg.variant, channels=channels, bitrate=int(cfg.bitrate),
               data_bitrate=int(cfg.data_bitrate), max_bus_load=float(cfg.max_bus_load),
               heartbeat_period_s=float(cfg.heartbeat_period_s),
               command_timeout=watchdogs["command"], feedback_timeout=watchdogs["feedback"],
               max_consecutive_frame_errors=int(cfg.max_consecutive_frame_errors),
               lockstep_timeout_s=float(cfg.lockstep_timeout_s),
               lockstep_command_timeout_s=float(cfg.lockstep_command_timeout_s),
               dbc_path=dbc_path, eds_path=eds_path)


def _watchdog(path, cfg, prefix, legacy, seconds_field, periods_field):
    """The :class:`Watchdog` of a :class:`BusConfig` given in seconds or in periods (a rig
    file's legacy ``can:`` section: in periods only).

    Raises
    ------
    ConfigError
        Both fields given, neither, or the one given not > 0 (naming the file and field).
    """
    seconds, periods = getattr(cfg, seconds_field), getattr(cfg, periods_field)
    if seconds and periods:
        raise ConfigError(path, f"{prefix}{seconds_field}",
                          f"and {prefix}{periods_field} both given: give the watchdog once, "
                          f"in seconds ({seconds_field}) or, as older files do, in control "
                          f"periods ({periods_field})")
    if seconds:
        require_positive(path, prefix + seconds_field, seconds)
        return Watchdog(field=prefix + seconds_field, seconds=float(seconds), periods=None)
    if periods:
        require_positive(path, prefix + periods_field, periods)
        return Watchdog(field=prefix + periods_field, seconds=None, periods=int(periods))
    if legacy:
        raise ConfigError(path, prefix + periods_field, f"must be > 0, got {periods}")
    raise ConfigError(path, prefix + seconds_field,
                      f"missing or 0: give the watchdog in seconds (or {prefix}{periods_field} "
                      "in control periods), > 0")


def _validated_channels(path, cfg, prefix):
    """The channels as a tuple of :class:`BusChannel`, after checking the drive count,
    the node ids and (imac) today's single channel of the axes 1..8."""
    field = prefix + "channels"
    if not cfg.channels:
        raise ConfigError(path, field, "at least one channel is needed")
    seen_names, seen_ids = {}, {}
    for k, channel in enumerate(cfg.channels):
        where = f"{field}[{k}]"
        if not channel.name:
            raise ConfigError(path, f"{where}.name", "must not be empty")
        if channel.name in seen_names:
            raise ConfigError(path, f"{where}.name", f"{channel.name!r} is also the name of "
                                                    f"{field}[{seen_names[channel.name]}]")
        seen_names[channel.name] = k
        if not channel.node_ids:
            raise ConfigError(path, f"{where}.node_ids", "a channel needs at least one drive")
        for j, node in enumerate(channel.node_ids):
            at = f"{where}.node_ids[{j}]"
            if not NODE_ID_MIN <= node <= NODE_ID_MAX:
                raise ConfigError(path, at, f"node id {node} outside "
                                            f"{NODE_ID_MIN}..{NODE_ID_MAX}")
            if node in seen_ids:
                raise ConfigError(path, at, f"node id {node} is used twice (also at "
                                            f"{seen_ids[node]})")
            seen_ids[node] = at
    drives = len(seen_ids)
    if drives != NUM_DRIVES:
        raise ConfigError(path, field, f"{drives} drives in all; the rig has {NUM_DRIVES}")
    if cfg.profile == "imac":
        if len(cfg.channels) != 1:
            raise ConfigError(path, field, f"the imac protocol runs on one channel, "
                                           f"got {len(cfg.channels)}")
        if tuple(cfg.channels[0].node_ids) != IMAC_AXES:
            raise ConfigError(path, f"{field}[0].node_ids",
                              f"the imac frames address the axes {list(IMAC_AXES)} in order, "
                              f"got {cfg.channels[0].node_ids}")
    return tuple(BusChannel(name=c.name, node_ids=tuple(int(n) for n in c.node_ids))
                 for c in cfg.channels)


def _description_file(path, field, relative, what):
    """Absolute path of a file named relative to ``path``; ConfigError when missing."""
    if not relative:
        raise ConfigError(path, field, f"missing: name {what}")
    resolved = (Path(path).parent / relative).resolve()
    if not resolved.is_file():
        raise ConfigError(path, field, f"file not found: {resolved}")
    return str(resolved)
