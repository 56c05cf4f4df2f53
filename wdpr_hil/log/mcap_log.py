"""Run logger: MCAP files with JSON-schema channels for Foxglove's plot panel.

Every logged signal group (one topic, several named float fields sampled at
the same instants) becomes one MCAP channel with message encoding ``"json"``
and a schema of encoding ``"jsonschema"``.  Each message is a flat JSON object::

    {"timestamp": {"sec": 12, "nsec": 500000000}, "x_m": 0.1, "y_m": null, ...}

so that Foxglove's plot panel can plot ``/pose/actual.x_m`` directly.
``timestamp`` (Foxglove's ``time`` type) is the same instant as the message's
log time, so plotting against receive time or the message's own stamp agree.

File layout and conventions
---------------------------
* ``log_time == publish_time == start_time_ns + round(t_s * 1e9)`` where
  ``t_s`` is the sample time in seconds of simulated / run time and
  ``start_time_ns`` an integer offset (0 by default; pass e.g. the wall-clock
  start of a HIL run in ns since the Unix epoch to get absolute times in
  Foxglove).  The ``timestamp`` field holds the same instant.
* Numbers are written as JSON numbers.  Non-finite values (NaN, +-inf) are
  written as ``null`` (JSON has no NaN/Infinity) and read back as NaN.  The
  schema still declares each field as ``"type": "number"`` because Foxglove's
  JSON-schema parser rejects type unions such as ``["number", "null"]``.
* The run metadata (``str -> str``) is stored twice: as an MCAP metadata
  record named ``"run"`` (what ``mcap info`` and the MCAP readers show) and as
  one message on the JSON channel ``/run/metadata`` (what Foxglove's raw
  message panel shows), at ``log_time == start_time_ns``.
* The input files of the run (rig, gains, trajectory, acceptance, CAN
  database) can ride along as MCAP attachments, so a log alone says exactly
  what ran (their names are the caller's: see wdpr_hil.runs.outputs).
* Chunks are compressed with zstd when ``zstandard`` is installed, otherwise
  with lz4 when ``lz4`` is installed, otherwise not at all.

Two writers:

* :func:`write_run_mcap` writes a finished run in one go, to a temporary file
  beside ``path`` renamed to ``path`` at the end (:func:`wdpr_hil.files.atomic_writer`),
  so a crash never leaves a truncated file under the final name.
* :class:`IncrementalRunLog` writes while the run goes on (HIL runs, long
  simulations) directly to ``path``, flushing small chunks to the operating
  system so that a hard kill loses at most about ``flush_interval_s`` (0.2 s)
  of run time.  :func:`read_run_mcap` recovers such a footer-less file.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import re
import struct
import threading
from typing import IO, Any, Mapping, Sequence

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from wdpr_hil.files import atomic_writer

__all__ = [
    "RUN_METADATA_NAME",
    "RUN_METADATA_TOPIC",
    "IncrementalRunLog",
    "RunLog",
    "SignalGroup",
    "read_run_log",
    "read_run_mcap",
    "write_run_mcap",
]

_LOG = logging.getLogger(__name__)

#: Name of the MCAP metadata record holding the run metadata.
RUN_METADATA_NAME = "run"
#: JSON channel carrying the run metadata as one message.
RUN_METADATA_TOPIC = "/run/metadata"

_TIMESTAMP = "timestamp"
_MESSAGE_ENCODING = "json"
_SCHEMA_ENCODING = "jsonschema"
_LIBRARY = f"wdpr_hil.log.mcap_log; {LIBRARY_IDENTIFIER}"
_MAGIC = struct.pack("<8B", 137, 77, 67, 65, 80, 48, 13, 10)
_RECORD_PREFIX = struct.Struct("<BQ")  # opcode, record length
_NS_PER_S = 1_000_000_000
_MAX_LOG_TIME_NS = 2**63 - 1  # int64 nanoseconds; MCAP allows uint64
_MAX_CHANNELS = 2**16 - 1  # MCAP channel ids are uint16
_WRITE_RUN_CHUNK_SIZE = 1024 * 1024
_INCREMENTAL_CHUNK_SIZE = 64 * 1024

# Compact strict encoder for the few dict-shaped messages (run metadata).
_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False,
                            check_circular=False)

_TIME_SCHEMA = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": _NS_PER_S - 1},
    },
}


@dataclasses.dataclass
class SignalGroup:
    """Signals sampled together, logged as one MCAP channel.

    Attributes
    ----------
    topic : str
        Channel topic, e.g. ``"/pose/actual"``.
    field_names : list of str
        One name per column of `values`, units in the names, e.g.
        ``["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]``.
    description : str
        Schema description: what the signals are, in which frame and units.
    times_s : numpy.ndarray
        ``(n,)`` sample times in seconds of simulated / run time.
    values : numpy.ndarray
        ``(n, len(field_names))`` float samples; NaN for missing values.
    """

    topic: str
    field_names: list[str]
    description: str
    times_s: np.ndarray
    values: np.ndarray


@dataclasses.dataclass
class RunLog:
    """Everything a run log holds (see :func:`read_run_log`).

    Attributes
    ----------
    groups : dict of str to SignalGroup
        Topic -> signal group.
    metadata : dict of str to str
        The ``"run"`` metadata.
    attachments : dict of str to bytes
        Attachment name -> content (the run's input files).
    """

    groups: dict[str, SignalGroup]
    metadata: dict[str, str]
    attachments: dict[str, bytes]


# ---------------------------------------------------------------- helpers


def _compression() -> CompressionType:
    """Best chunk compression available: zstd, else lz4, else none."""
    try:
        import zstandard  # noqa: F401
        return CompressionType.ZSTD
    except ImportError:
        pass
    try:
        import lz4.frame  # noqa: F401
        return CompressionType.LZ4
    except ImportError:
        return CompressionType.NONE


def _schema_name(topic: str) -> str:
    """Schema name derived from a topic: ``"/pose/actual"`` -> ``"wdpr_hil.pose.actual"``."""
    parts = [re.sub(r"[^0-9A-Za-z_]", "_", p) for p in topic.split("/") if p]
    return "wdpr_hil." + ".".join(parts)


def _check_topic(topic: Any) -> str:
    if not isinstance(topic, str) or not topic.strip("/ "):
        raise ValueError(f"topic must be a non-empty string, got {topic!r}")
    if topic == RUN_METADATA_TOPIC:
        raise ValueError(f"topic {topic!r} is reserved for the run metadata")
    return topic


def _check_field_names(topic: str, field_names: Sequence[str]) -> list[str]:
    if isinstance(field_names, str):
        raise ValueError(f"{topic}: field_names must be a list of strings, "
                         f"got the string {field_names!r}")
    names = list(field_names)
    for name in names:
        if not isinstance(name, str) or not name:
            raise ValueError(
                f"{topic}: field names must be non-empty strings, got {name!r}")
    if _TIMESTAMP in names:
        raise ValueError(f"{topic}: field name {_TIMESTAMP!r} is reserved")
    if len(set(names)) != len(names):
        raise ValueError(f"{topic}: duplicate field names in {names}")
    return names


def _check_metadata(metadata: Mapping[str, str]) -> dict[str, str]:
    meta = dict(metadata)
    for key, value in meta.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise TypeError(
                f"metadata must map str to str, got {key!r}: {value!r}")
    return meta


def _check_attachments(attachments: Mapping[str, bytes]) -> dict[str, bytes]:
    if not all(isinstance(k, str) and k and isinstance(v, (bytes, bytearray))
               for k, v in attachments.items()):
        raise TypeError("attachments must map non-empty str names to bytes")
    return {k: bytes(v) for k, v in attachments.items()}


def _media_type(name: str) -> str:
    """Media type of an attachment, from its name's ending."""
    ending = name.rsplit(".", 1)[-1].lower()
    return {"yaml": "application/yaml", "yml": "application/yaml",
            "json": "application/json"}.get(ending, "text/plain")


def _check_start_time(start_time_ns: Any) -> int:
    if isinstance(start_time_ns, bool) or not isinstance(
            start_time_ns, (int, np.integer)):
        raise TypeError(f"start_time_ns must be an int, got {start_time_ns!r}")
    start = int(start_time_ns)
    if not 0 <= start <= _MAX_LOG_TIME_NS:
        raise ValueError(f"start_time_ns out of range: {start}")
    return start


def _signal_schema(topic: str, field_names: Sequence[str],
                   description: str) -> bytes:
    """JSON Schema of one signal group, as Foxglove's parser accepts it."""
    properties: dict[str, Any] = {
        _TIMESTAMP: dict(_TIME_SCHEMA,
                         description="Sample time (same instant as log_time)"),
    }
    for name in field_names:
        properties[name] = {"type": "number", "title": name,
                            "description": f"{name} (null: NaN / missing)"}
    schema = {
        "title": _schema_name(topic),
        "description": description,
        "type": "object",
        "properties": properties,
    }
    return json.dumps(schema, indent=1).encode()


def _metadata_schema(metadata: Mapping[str, str]) -> bytes:
    """JSON Schema of the ``/run/metadata`` message (every key a string)."""
    schema = {
        "title": "wdpr_hil.run_metadata",
        "description": "Run metadata (same content as the MCAP metadata "
                       f"record {RUN_METADATA_NAME!r})",
        "type": "object",
        "properties": {
            _TIMESTAMP: dict(_TIME_SCHEMA, description="Start of the run"),
            "metadata": {
                "type": "object",
                "properties": {k: {"type": "string"} for k in metadata},
            },
        },
    }
    return json.dumps(schema, indent=1).encode()


def _write_header_and_metadata(writer: Writer, metadata: dict[str, str],
                               start_time_ns: int) -> None:
    """Start the file, write the ``run`` metadata record and ``/run/metadata``."""
    writer.start(profile="", library=_LIBRARY)
    writer.add_metadata(RUN_METADATA_NAME, metadata)
    schema_id = writer.register_schema(
        name="wdpr_hil.run_metadata", encoding=_SCHEMA_ENCODING,
        data=_metadata_schema(metadata))
    channel_id = writer.register_channel(
        topic=RUN_METADATA_TOPIC, message_encoding=_MESSAGE_ENCODING,
        schema_id=schema_id)
    sec, nsec = divmod(start_time_ns, _NS_PER_S)
    payload = {_TIMESTAMP: {"sec": sec, "nsec": nsec}, "metadata": metadata}
    writer.add_message(channel_id=channel_id, log_time=start_time_ns,
                       data=_ENCODER.encode(payload).encode(),
                       publish_time=start_time_ns, sequence=0)


def _register_group(writer: Writer, topic: str, field_names: Sequence[str],
                    description: str) -> int:
    schema_id = writer.register_schema(
        name=_schema_name(topic), encoding=_SCHEMA_ENCODING,
        data=_signal_schema(topic, field_names, description))
    return writer.register_channel(
        topic=topic, message_encoding=_MESSAGE_ENCODING, schema_id=schema_id)


def _log_times_ns(topic: str, times_s: np.ndarray, start_time_ns: int) -> np.ndarray:
    """``start_time_ns + round(t * 1e9)`` as int64, range-checked."""
    if not np.all(np.isfinite(times_s)):
        raise ValueError(f"{topic}: times_s must be finite")
    rel = np.round(times_s * 1e9)
    if rel.size == 0:
        return rel.astype(np.int64)
    if np.max(np.abs(rel)) > _MAX_LOG_TIME_NS / 2:
        raise ValueError(f"{topic}: times_s out of range")
    rel_ns = rel.astype(np.int64)
    lo = start_time_ns + int(rel_ns.min())
    hi = start_time_ns + int(rel_ns.max())
    if lo < 0 or hi > _MAX_LOG_TIME_NS:
        raise ValueError(
            f"{topic}: log times start_time_ns + round(t*1e9) must lie in "
            f"[0, 2**63); got [{lo}, {hi}] (negative sample times need a "
            "start_time_ns offset)")
    return rel_ns + np.int64(start_time_ns)


def _message_template(field_names: Sequence[str]) -> str:
    """%-format template of one message: ``template % (sec, nsec, *row)``.

    Each row cell is either a finite Python float (``%s`` gives its shortest
    round-trip repr, which is valid JSON) or the string ``"null"``.  Keys are
    JSON-escaped.  Filling a template is faster than ``json.dumps`` of a dict
    (float formatting dominates either way).
    """
    keys = "".join("," + json.dumps(name).replace("%", "%%") + ":%s"
                   for name in field_names)
    return '{"' + _TIMESTAMP + '":{"sec":%d,"nsec":%d}' + keys + "}"


def _null_for_nonfinite(row: list[float]) -> list[float | str]:
    return [v if math.isfinite(v) else "null" for v in row]


def _encode_messages(field_names: list[str], log_ns: np.ndarray,
                     values: np.ndarray) -> list[bytes]:
    """JSON payload of every row of `values` (non-finite cells -> null)."""
    template = _message_template(field_names)
    sec = (log_ns // _NS_PER_S).tolist()
    nsec = (log_ns % _NS_PER_S).tolist()
    rows = values.tolist()
    for i in np.flatnonzero(~np.isfinite(values).all(axis=1)).tolist():
        rows[i] = _null_for_nonfinite(rows[i])
    return [(template % (s, ns, *row)).encode()
            for s, ns, row in zip(sec, nsec, rows)]


@dataclasses.dataclass
class _PreparedGroup:
    topic: str
    field_names: list[str]
    description: str
    log_ns: np.ndarray
    values: np.ndarray


def _prepare_group(group: SignalGroup, start_time_ns: int) -> _PreparedGroup:
    """Validate one group; every error names the group's topic."""
    topic = _check_topic(group.topic)
    names = _check_field_names(topic, group.field_names)
    try:
        times = np.asarray(group.times_s, dtype=np.float64)
        values = np.asarray(group.values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{topic}: times_s / values are not float arrays: "
                         f"{exc}") from exc
    if times.ndim != 1:
        raise ValueError(f"{topic}: times_s must have shape (n,), "
                         f"got {times.shape}")
    expected = (times.shape[0], len(names))
    if values.shape != expected:
        raise ValueError(
            f"{topic}: values must have shape (n, len(field_names)) = "
            f"{expected}, got {values.shape}")
    if not isinstance(group.description, str):
        raise ValueError(f"{topic}: description must be a string")
    log_ns = _log_times_ns(topic, times, start_time_ns)
    return _PreparedGroup(topic, names, group.description, log_ns, values)


# ---------------------------------------------------------------- writers


def write_run_mcap(path: str | os.PathLike, groups: list[SignalGroup],
                   metadata: dict[str, str], start_time_ns: int = 0,
                   attachments: Mapping[str, bytes] | None = None) -> None:
    """Write one finished run to an MCAP file.

    One channel per group (message encoding ``"json"``, schema encoding
    ``"jsonschema"``, schema named after the topic, e.g.
    ``"wdpr_hil.pose.actual"``); each sample is one message
    ``{"timestamp": {"sec", "nsec"}, field: value, ...}``.  Messages of all
    groups are interleaved in log-time order (stable: ties keep the order of
    `groups`).  The file also holds the MCAP metadata record ``"run"`` and the
    ``/run/metadata`` channel with one message holding `metadata`.

    The file is written to a temporary file beside `path`, fsynced and renamed
    to `path` at the end (:func:`wdpr_hil.files.atomic_writer`); on any error the
    temporary file is removed and an existing file at `path` is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file, conventionally ``*.mcap``.
    groups : list of SignalGroup
        Signal groups; topics must be unique and not ``/run/metadata``.
    metadata : dict of str to str
        Run metadata (rig, controller, git revision, ...).
    start_time_ns : int, optional
        Offset added to every sample time: ``log_time = publish_time =
        start_time_ns + round(t_s * 1e9)``.  Default 0 (log time = run time).
    attachments : mapping of str to bytes, optional
        Files to attach (name -> content), e.g. the run's rig file; written
        after the messages with log time `start_time_ns`.

    Raises
    ------
    ValueError
        If a group is malformed (shape, names, non-finite or out-of-range
        times); the message names the group's topic.  Raised before anything
        is written.
    TypeError
        If `metadata` is not ``str -> str``.
    """
    start_ns = _check_start_time(start_time_ns)
    meta = _check_metadata(metadata)
    attached = _check_attachments(attachments or {})
    prepared = [_prepare_group(g, start_ns) for g in groups]
    topics = [g.topic for g in prepared]
    duplicates = sorted({t for t in topics if topics.count(t) > 1})
    if duplicates:
        raise ValueError(f"duplicate topics: {duplicates}")
    if len(prepared) + 1 > _MAX_CHANNELS:
        raise ValueError(f"at most {_MAX_CHANNELS - 1} groups per file")

    # atomic_writer: written beside `path`, fsynced and renamed; removed on any error
    with atomic_writer(path) as stream:
        writer = Writer(stream, chunk_size=_WRITE_RUN_CHUNK_SIZE,
                        compression=_compression())
        _write_header_and_metadata(writer, meta, start_ns)
        channel_ids = [_register_group(writer, g.topic, g.field_names,
                                       g.description) for g in prepared]
        payloads = [_encode_messages(g.field_names, g.log_ns, g.values)
                    for g in prepared]
        # Merge all groups in log-time order.
        counts = [g.log_ns.shape[0] for g in prepared]
        all_ns = (np.concatenate([g.log_ns for g in prepared])
                  if prepared else np.zeros(0, np.int64))
        group_of = np.repeat(np.arange(len(prepared)), counts)
        row_of = (np.concatenate([np.arange(n) for n in counts])
                  if prepared else np.zeros(0, np.int64))
        order = np.argsort(all_ns, kind="stable")
        add_message = writer.add_message
        for log_time, g, i in zip(all_ns[order].tolist(),
                                  group_of[order].tolist(),
                                  row_of[order].tolist()):
            add_message(channel_ids[g], log_time, payloads[g][i], log_time,
                        i & 0xFFFFFFFF)
        for name, data in attached.items():
            writer.add_attachment(start_ns, start_ns, name,
                                  _media_type(name), data)
        writer.finish()


class _FlushOnWrite:
    """File wrapper handed to the mcap Writer by :class:`IncrementalRunLog`.

    The Writer writes to its stream only when a chunk (or a metadata record,
    the header, the summary) is complete; passing every such write straight
    on to the operating system means a killed process loses only the chunk
    still being built.  `flush` (called by ``Writer.flush``) optionally fsyncs,
    which also protects against power loss at the cost of disk latency.
    """

    def __init__(self, file: IO[bytes], fsync: bool):
        self._file = file
        self._fsync = fsync

    def write(self, data: bytes) -> int:
        n = self._file.write(data)
        self._file.flush()
        return n

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())


@dataclasses.dataclass
class _LiveChannel:
    channel_id: int
    field_names: list[str]
    template: str
    sequence: int = 0


class IncrementalRunLog:
    """MCAP run log written while the run goes on, robust to hard kills.

    Same file format as :func:`write_run_mcap`, but written directly to
    `path` (not via a temporary file: the point is that the data written so far
    survives a crash).  The Writer uses a small `chunk_size`; every completed
    chunk goes straight to the operating system, and the open chunk is also
    completed as soon as it spans `flush_interval_s` of run time, so a hard
    kill (SIGKILL, segfault, power cut with ``fsync=True``) loses at most about
    `flush_interval_s` of data.  The file is then footer-less;
    :func:`read_run_mcap` recovers every complete chunk.

    Use as a context manager; ``__exit__`` closes the file (writes the
    summary and footer) even when the body raised.  Methods are thread-safe.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file (overwritten).
    metadata : dict of str to str
        Run metadata, written at once (MCAP metadata record ``"run"`` and the
        ``/run/metadata`` message), so it survives a crash too.
    start_time_ns : int, optional
        Offset of log times: ``log_time = start_time_ns + round(t_s * 1e9)``.
    chunk_size : int, optional
        Uncompressed bytes after which a chunk is completed and written
        (default 64 KiB: about 25 ms of a 15-group, 1 kHz run).
    flush_interval_s : float, optional
        Longest run-time span of buffered, unwritten messages (default 0.2).
    fsync : bool, optional
        If True, fsync after each time-triggered flush (default False: data
        reaches the OS page cache, which survives a process kill).

    Examples
    --------
    >>> with IncrementalRunLog("run.mcap", {"rig": "wdpr8"}) as log:  # doctest: +SKIP
    ...     log.add_group("/pose/actual", ["x_m", "y_m"], "Pose of P in W")
    ...     log.write("/pose/actual", 0.001, [0.1, 0.2])
    """

    def __init__(self, path: str | os.PathLike, metadata: dict[str, str], *,
                 start_time_ns: int = 0,
                 chunk_size: int = _INCREMENTAL_CHUNK_SIZE,
                 flush_interval_s: float = 0.2, fsync: bool = False):
        self._start_ns = _check_start_time(start_time_ns)
        meta = _check_metadata(metadata)
        if not chunk_size > 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        if not (math.isfinite(flush_interval_s) and flush_interval_s > 0):
            raise ValueError(
                f"flush_interval_s must be positive, got {flush_interval_s}")
        if not hasattr(Writer, "flush"):  # public only in recent mcap releases
            raise RuntimeError(
                "IncrementalRunLog needs mcap.writer.Writer.flush(), which this "
                "mcap version lacks (mcap 1.6.0 has it); upgrade mcap")
        self._flush_interval_ns = int(round(flush_interval_s * 1e9))
        self._path = os.fspath(path)
        self._lock = threading.Lock()
        self._channels: dict[str, _LiveChannel] = {}
        self._pending_since_ns: int | None = None
        self._closed = False
        self._file = open(self._path, "wb")
        try:
            self._writer = Writer(_FlushOnWrite(self._file, fsync),
                                  chunk_size=chunk_size,
                                  compression=_compression())
            _write_header_and_metadata(self._writer, meta, self._start_ns)
            self._writer.flush()
        except BaseException:
            self._file.close()
            raise

    @property
    def path(self) -> str:
        """Path of the file being written."""
        return self._path

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    def add_group(self, topic: str, field_names: list[str],
                  description: str) -> None:
        """Register a channel for a signal group.

        Parameters
        ----------
        topic : str
            Channel topic, unique in the file, e.g. ``"/pose/actual"``.
        field_names : list of str
            Names (with units) of the values passed to :meth:`write`.
        description : str
            Schema description: what, which frame, which units.

        Raises
        ------
        ValueError
            If the topic is already registered or a name is invalid.
        RuntimeError
            If the log is closed.
        """
        topic = _check_topic(topic)
        names = _check_field_names(topic, field_names)
        if not isinstance(description, str):
            raise ValueError(f"{topic}: description must be a string")
        with self._lock:
            self._check_open()
            if topic in self._channels:
                raise ValueError(f"{topic}: topic already registered")
            if len(self._channels) + 2 > _MAX_CHANNELS:
                raise ValueError(f"at most {_MAX_CHANNELS - 1} groups per file")
            channel_id = _register_group(self._writer, topic, names,
                                         description)
            self._channels[topic] = _LiveChannel(channel_id, names,
                                                 _message_template(names))

    def write(self, topic: str, t_s: float, values: Sequence[float]) -> None:
        """Write one sample of a registered group.

        Parameters
        ----------
        topic : str
            Topic given to :meth:`add_group`.
        t_s : float
            Sample time in seconds of run time (log time
            ``start_time_ns + round(t_s * 1e9)``).
        values : sequence of float
            One value per field name; non-finite values are logged as null.

        Raises
        ------
        KeyError
            If `topic` was not registered.
        ValueError
            If `values` has the wrong length or `t_s` is not finite or gives
            a negative log time; the message names the topic.
        RuntimeError
            If the log is closed.
        """
        channel = self._channels.get(topic)
        if channel is None:
            raise KeyError(f"{topic!r}: unknown topic; call add_group first")
        row = np.asarray(values, dtype=np.float64)
        if row.shape != (len(channel.field_names),):
            raise ValueError(
                f"{topic}: expected {len(channel.field_names)} values "
                f"{channel.field_names}, got shape {row.shape}")
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"{topic}: t_s must be finite, got {t_s!r}")
        log_ns = self._start_ns + round(t * 1e9)
        if not 0 <= log_ns <= _MAX_LOG_TIME_NS:
            raise ValueError(f"{topic}: log time {log_ns} ns out of [0, 2**63)")
        data = (channel.template % (*divmod(log_ns, _NS_PER_S),
                                    *_null_for_nonfinite(row.tolist()))).encode()
        with self._lock:
            self._check_open()
            self._writer.add_message(channel.channel_id, log_ns, data, log_ns,
                                     channel.sequence)
            channel.sequence = (channel.sequence + 1) & 0xFFFFFFFF
            if self._pending_since_ns is None:
                self._pending_since_ns = log_ns
            elif log_ns - self._pending_since_ns >= self._flush_interval_ns:
                self._writer.flush()
                self._pending_since_ns = None

    def write_block(self, topic: str, times_s: np.ndarray, values: np.ndarray) -> None:
        """Write many samples of a registered group at once (vectorised encoding).

        Parameters
        ----------
        topic : str
            Topic given to :meth:`add_group`.
        times_s : numpy.ndarray
            (n,) sample times, s of run time, non-decreasing.
        values : numpy.ndarray
            (n, len(field_names)) values; non-finite values are logged as null.

        The open chunk is written to the file once the messages buffered span
        ``flush_interval_s`` of run time, as with :meth:`write`.

        Raises
        ------
        KeyError, ValueError, RuntimeError
            As :meth:`write`; the messages name the topic.
        """
        channel = self._channels.get(topic)
        if channel is None:
            raise KeyError(f"{topic!r}: unknown topic; call add_group first")
        group = _prepare_group(SignalGroup(topic, channel.field_names, "", times_s, values),
                               self._start_ns)
        payloads = _encode_messages(channel.field_names, group.log_ns, group.values)
        with self._lock:
            self._check_open()
            add_message, sequence = self._writer.add_message, channel.sequence
            for log_ns, data in zip(group.log_ns.tolist(), payloads):
                add_message(channel.channel_id, log_ns, data, log_ns, sequence)
                sequence = (sequence + 1) & 0xFFFFFFFF
            channel.sequence = sequence
            if payloads:
                last = int(group.log_ns[-1])
                if self._pending_since_ns is None:
                    self._pending_since_ns = int(group.log_ns[0])
                if last - self._pending_since_ns >= self._flush_interval_ns:
                    self._writer.flush()
                    self._pending_since_ns = None

    def add_metadata(self, metadata: dict[str, str]) -> None:
        """Write the run metadata again, e.g. with the final summary: a later
        ``"run"`` record replaces an earlier one for :func:`read_run_log`."""
        meta = _check_metadata(metadata)
        with self._lock:
            self._check_open()
            self._writer.add_metadata(RUN_METADATA_NAME, meta)
            self._writer.flush()

    def add_attachment(self, name: str, data: bytes) -> None:
        """Attach a file (an input of the run) now, at log time ``start_time_ns``."""
        attached = _check_attachments({name: data})
        with self._lock:
            self._check_open()
            for key, value in attached.items():
                self._writer.add_attachment(self._start_ns, self._start_ns, key,
                                            _media_type(key), value)
            self._writer.flush()

    def flush(self) -> None:
        """Write the chunk in progress to the file now."""
        with self._lock:
            self._check_open()
            self._writer.flush()
            self._pending_since_ns = None

    def close(self) -> None:
        """Finish the file (last chunk, summary, footer) and close it.

        Idempotent.  The file is closed even if finishing fails.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
                self._writer.flush()
            finally:
                self._file.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{self._path}: run log is closed")

    def __enter__(self) -> IncrementalRunLog:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close()
        return False


# ---------------------------------------------------------------- reader


class _BoundedReader:
    """Read-only view of the first `end` bytes of a file (for StreamReader).

    Written here because the mcap readers have no way to stop at an offset: a cut
    file is handed to :class:`mcap.stream_reader.StreamReader` through this view, so
    that the reader meets a clean end of data after the last complete record.
    """

    def __init__(self, file: IO[bytes], end: int):
        self._file = file
        self._remaining = end - file.tell()

    def read(self, n: int = -1) -> bytes:
        if n is None or n < 0 or n > self._remaining:
            n = self._remaining
        data = self._file.read(n)
        self._remaining -= len(data)
        return data


def _complete_prefix_end(file: IO[bytes], size: int) -> int:
    """Offset just past the last complete record of a footer-less file.

    Walks the record framing (opcode, length) from the end of the leading
    magic and stops at the first record that runs past the end of the file,
    at the footer, or at opcode 0 (not an MCAP opcode; e.g. the zero-filled
    tail a file system may leave after a power cut).

    Written here (the MCAP framing is one byte and one uint64 per record) because
    the mcap package has no recovery mode: its readers would parse a record cut
    short as if it were whole (a short read is not an error for them).
    """
    pos = len(_MAGIC)
    while pos + _RECORD_PREFIX.size <= size:
        file.seek(pos)
        opcode, length = _RECORD_PREFIX.unpack(file.read(_RECORD_PREFIX.size))
        end = pos + _RECORD_PREFIX.size + length
        if opcode == 0 or end > size:
            break
        pos = end
        if opcode == Opcode.FOOTER:
            break
    return pos


# Messages of one channel decoded into a float array at a time (see _Collector).
_DECODE_BLOCK = 4096


class _ChannelMessages:
    """The messages of one channel: log times, and the JSON payloads decoded into float
    blocks of :data:`_DECODE_BLOCK` rows as they arrive.

    Decoding while reading keeps 8 bytes a value instead of the payloads' text (about
    25 bytes a value, in one bytes object a message): a 10-s run at 1 kHz holds 280,000
    messages.  The user-mode-linux guest of the CI has a low ceiling on the memory
    mappings of a process, which the undecoded payloads exceeded (measured).
    """

    def __init__(self, field_names: list[str] | None):
        self.field_names = field_names  # None: not a JSON signal channel (kept raw)
        self.log_times: list[int] = []
        self.pending: list[bytes] = []
        self.blocks: list[np.ndarray] = []

    def add(self, log_time: int, data: bytes) -> None:
        self.log_times.append(log_time)
        self.pending.append(bytes(data))
        if self.field_names is not None and len(self.pending) >= _DECODE_BLOCK:
            self._decode_pending()

    def _decode_pending(self) -> None:
        names = self.field_names
        decode = json.JSONDecoder().decode
        rows = [[msg.get(name) for name in names]
                for msg in map(decode, map(bytes.decode, self.pending))]
        self.blocks.append(np.array(rows, dtype=np.float64).reshape(len(rows), len(names)))
        self.pending.clear()

    def values(self) -> np.ndarray:
        """(n, fields) float64, nulls as NaN."""
        if self.pending:
            self._decode_pending()
        if not self.blocks:
            return np.zeros((0, len(self.field_names)))
        return np.concatenate(self.blocks)


def _signal_field_names(schema: Schema | None) -> list[str] | None:
    """The number properties of a JSON schema, in schema order (None: not JSON)."""
    if schema is None or schema.encoding != _SCHEMA_ENCODING:
        return None
    properties = json.loads(schema.data).get("properties", {})
    return [name for name, prop in properties.items()
            if name != _TIMESTAMP and isinstance(prop, dict)
            and prop.get("type") in ("number", "integer")]


class _Collector:
    """Schemas, channels, messages, metadata and attachments of a file."""

    def __init__(self) -> None:
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.messages: dict[int, _ChannelMessages] = {}
        self.run_metadata: dict[str, str] | None = None
        self.attachments: dict[str, bytes] = {}
        self.message_count = 0

    def add_message(self, message: Message) -> None:
        entry = self.messages.get(message.channel_id)
        if entry is None:
            channel = self.channels.get(message.channel_id)
            names = None
            if (channel is not None and channel.message_encoding == _MESSAGE_ENCODING
                    and channel.topic != RUN_METADATA_TOPIC):
                names = _signal_field_names(self.schemas.get(channel.schema_id))
            entry = self.messages[message.channel_id] = _ChannelMessages(names)
        entry.add(message.log_time, message.data)
        self.message_count += 1

    def add(self, record: Any) -> None:
        """Take one record of any kind (others than those listed are ignored)."""
        if isinstance(record, Message):
            self.add_message(record)
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Metadata) and record.name == RUN_METADATA_NAME:
            self.run_metadata = dict(record.metadata)
        elif isinstance(record, Attachment):
            self.attachments[record.name] = bytes(record.data)


def _read_complete(file: IO[bytes], collector: _Collector) -> None:
    """Read a footer-terminated file in one pass of :class:`mcap.stream_reader.StreamReader`.

    Every record goes to `collector`: the data section's schemas, channels, messages,
    metadata and attachments, and the summary section's schemas and channels (so a
    channel without messages is seen too).  Chunk CRCs are checked; every error
    propagates.  The streaming reader holds one chunk at a time: the indexed reader of
    ``mcap.reader`` (``make_reader(...).iter_messages``) peaks at about 200 MB on a
    10-s run log where this one needs about 20 MB (measured with mcap 1.6).
    """
    for record in StreamReader(file, validate_crcs=True).records:
        collector.add(record)


def _recover_prefix(source: Any, collector: _Collector, path: str) -> None:
    """Feed every record of the complete prefix ``source`` of a cut file to `collector`.

    One pass of :class:`mcap.stream_reader.StreamReader` (chunks broken up and their
    CRCs checked by the library): the indexed reader of ``mcap.reader`` needs the
    summary that a cut file lacks.  The end of the data ends the recovery quietly; a
    record that fails to decode or to match its CRC (the file was damaged there) ends
    it with a warning.
    """
    records = StreamReader(source, validate_crcs=True).records
    while True:
        try:
            record = next(records)
        except (StopIteration, EndOfFile):
            return
        except Exception as exc:  # noqa: BLE001 - any damage ends the recovery
            _LOG.warning("%s: damaged record at the end of a footer-less file "
                         "ignored (%s)", path, exc)
            return
        collector.add(record)


def _group_from_channel(channel: Channel, schema: Schema,
                        messages: _ChannelMessages) -> SignalGroup:
    """The messages of one JSON channel as a SignalGroup."""
    if messages.field_names is None:  # seen before its schema (not so in valid MCAP)
        messages.field_names = _signal_field_names(schema)
    times = np.asarray(messages.log_times, dtype=np.int64) / 1e9
    return SignalGroup(topic=channel.topic, field_names=messages.field_names,
                       description=json.loads(schema.data).get("description", ""),
                       times_s=times, values=messages.values())


def read_run_mcap(path: str | os.PathLike
                  ) -> tuple[dict[str, SignalGroup], dict[str, str]]:
    """The signal groups and metadata of a run log: :func:`read_run_log`
    without the attachments."""
    log = read_run_log(path)
    return log.groups, log.metadata


def read_run_log(path: str | os.PathLike) -> RunLog:
    """Read a run log written by :func:`write_run_mcap` or :class:`IncrementalRunLog`.

    A complete (footer-terminated) file is read in one pass of
    ``mcap.stream_reader.StreamReader``, CRCs checked, errors raised; a footer-less
    file (a run killed mid-way) is read the same way up to its last complete record: every
    complete chunk before the truncation point is recovered and nothing is
    raised for the truncation (a warning is logged).  Only the public API of the
    ``mcap`` package is used.  An empty or header-only file gives no groups and
    no metadata.

    Parameters
    ----------
    path : str or os.PathLike
        MCAP file.

    Returns
    -------
    RunLog
        ``groups``, ``metadata`` and ``attachments``, as follows.
    groups : dict of str to SignalGroup
        Topic -> group, for every JSON / JSON-schema channel except
        ``/run/metadata``.  ``times_s`` is the *absolute* log time in seconds,
        ``log_time / 1e9``; subtract ``start_time_ns / 1e9`` to get run time
        back (exact for ``start_time_ns = 0``; with a Unix-epoch offset
        float64 resolves about 0.2 us).  Messages are in file order (log-time
        order for files written by this module).  Fields are the schema's
        number properties in schema order; null values are NaN.
    metadata : dict of str to str
        The ``"run"`` metadata record (or, if that is missing, the
        ``/run/metadata`` message); empty if neither is present.
    attachments : dict of str to bytes
        Attachment name -> content (empty if none, or cut off).

    Raises
    ------
    ValueError
        If the file is not an MCAP file.
    mcap.exceptions.McapError
        If a complete (footer-terminated) file is corrupt.
    """
    file_path = os.fspath(path)
    collector = _Collector()
    with open(file_path, "rb") as file:
        size = os.fstat(file.fileno()).st_size
        head = file.read(len(_MAGIC))
        if size < len(_MAGIC) and head == _MAGIC[:size]:
            _LOG.warning("%s: only %d bytes, no MCAP data", file_path, size)
            return RunLog({}, {}, {})
        if head != _MAGIC:
            raise ValueError(f"{file_path}: not an MCAP file (bad magic)")
        file.seek(size - len(_MAGIC))
        complete = size >= 2 * len(_MAGIC) and file.read() == _MAGIC
        file.seek(0)
        if complete:
            _read_complete(file, collector)
        else:
            end = _complete_prefix_end(file, size)
            file.seek(0)
            _recover_prefix(_BoundedReader(file, end), collector, file_path)
            _LOG.warning("%s: no footer (run interrupted?); recovered %d "
                         "messages from the first %d of %d bytes", file_path,
                         collector.message_count, end, size)

    groups: dict[str, SignalGroup] = {}
    fallback_metadata: dict[str, str] | None = None
    for channel_id, channel in collector.channels.items():
        schema = collector.schemas.get(channel.schema_id)
        if (channel.message_encoding != _MESSAGE_ENCODING or schema is None
                or schema.encoding != _SCHEMA_ENCODING):
            continue
        messages = collector.messages.get(channel_id, _ChannelMessages(None))
        if channel.topic == RUN_METADATA_TOPIC:
            if messages.pending:
                fallback_metadata = {
                    str(k): str(v)
                    for k, v in json.loads(messages.pending[-1]).get("metadata", {}).items()}
            continue
        if channel.topic in groups:
            raise ValueError(f"{file_path}: topic {channel.topic!r} is on "
                             "more than one channel")
        groups[channel.topic] = _group_from_channel(channel, schema, messages)

    if collector.run_metadata is not None:
        metadata = collector.run_metadata
    else:
        metadata = fallback_metadata or {}
    return RunLog(groups, metadata, collector.attachments)
