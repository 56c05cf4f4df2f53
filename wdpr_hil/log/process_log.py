"""A run log written by a separate writer process, so that logging costs a loop almost nothing.

:class:`ProcessRunLog` has the ``add_group`` / ``write`` / ``close`` calls of
:class:`wdpr_hil.log.mcap_log.IncrementalRunLog` and writes the same file, but the
calling process only appends each row to a per-topic numpy buffer.  Every
``batch_interval_s`` of wall time (or when a topic's buffer holds ``batch_rows`` rows)
the buffers are handed, whole, to a writer process through a shared ring
(:class:`wdpr_hil.log.shared_ring.RingChannel`; spawn context); the writer encodes the rows with ``IncrementalRunLog``, one by one, off
the caller's interpreter (no JSON encoding, MCAP chunking or compression under the
caller's GIL: a real-time loop in the caller never waits behind them).

The writer process

- drains the ring from a thread of its own, so that what the caller handed over is in
  the writer at once (what the ring holds survives the caller's death in any case);
- runs at ``os.nice(10)`` and, on Linux, under the SCHED_IDLE policy: it only uses
  CPU time the caller (and everything else) leaves, and gives the CPU back at once
  when the caller wakes;
- notices the caller's death (``os.getppid()`` changes, e.g. after a SIGKILL), then
  writes every row it received and closes the file cleanly (summary and footer);
- reports a failure (an exception while writing, or its own death) to :meth:`close`,
  which raises it.

The writer's answers come back on a pipe, not a ``multiprocessing.Queue``: a queue
needs a SemLock, a POSIX semaphore that lives in /dev/shm, and on a host without
/dev/shm (a minimal container, a guest that mounts none) creating one fails with a bare
"[Errno 2] No such file or directory".  The ring itself goes where the host has room
(:mod:`wdpr_hil.log.ring_space`).

A hard kill of the caller therefore loses only the rows not yet handed over: at most
``batch_interval_s`` (0.05 s by default).

Examples
--------
>>> with ProcessRunLog("rig.mcap", {"role": "rig"}) as log:  # doctest: +SKIP
...     log.add_group("/rig/pose", ["x_m", "y_m"], "true pose")
...     log.write("/rig/pose", 0.001, [0.1, 0.2])
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import threading
import time
import traceback
import types
from typing import Sequence

import numpy as np

from wdpr_hil.log.mcap_log import IncrementalRunLog
from wdpr_hil.log.shared_ring import RingChannel, receive

_READY = "ready"
_GROUP = "group"
_ROWS = "rows"
_CLOSE = "close"
_OK = "ok"
_ERROR = "error"

_PARENT_POLL_S = 0.1       # how often the writer looks whether its caller still lives
_RING_BYTES = 16 << 20     # the ring of requests: some 30 s of the emulator's rows
# The smallest ring a host short of room gets (it holds a few batches, each at most
# batch_rows rows of every topic: some 0.2 MiB for the emulator), bytes.
_RING_MIN_BYTES = 2 << 20
_START_TIMEOUT_S = 120.0   # the writer's start (spawn: a fresh interpreter and imports)
_CLOSE_TIMEOUT_S = 120.0   # the writer's last rows and the file's summary
_ORPHAN_GRACE_S = 2.0      # after the caller's death, the longest wait for its last rows


@contextlib.contextmanager
def spawn_without_main():
    """Hide the caller's ``__main__`` while a spawn child starts.

    A spawn child runs the parent's main module again (as ``__mp_main__``) before its
    target, so that targets defined there can be found.  The writer's target lives in
    this module; re-running the caller's main would only cost time and memory (for
    ``wdpr-hil`` it imports pydrake) or fail (a script read from stdin).  With a bare
    module as ``__main__`` during ``start()`` the child has no main to re-run.
    """
    main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


class _TopicBuffer:
    """Rows of one topic not yet handed to the writer."""

    __slots__ = ("width", "times", "values", "count")

    def __init__(self, width, capacity):
        self.width = width
        self.times = np.empty(capacity)
        self.values = np.empty((capacity, width))
        self.count = 0


class ProcessRunLog:
    """MCAP run log (:class:`~wdpr_hil.log.mcap_log.IncrementalRunLog`'s file) written by a
    writer process.

    The constructor starts the writer and returns once it has opened ``path``.  Not
    thread-safe: call ``add_group``, ``write`` and ``close`` from one thread.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file (overwritten).
    metadata : dict of str to str
        Run metadata (as for ``IncrementalRunLog``).
    batch_interval_s : float, optional
        Wall time, s, after which the buffered rows are handed to the writer (default
        0.05); a hard kill of the caller loses about this much.
    batch_rows : int, optional
        Rows of one topic after which the buffers are handed over whatever the time
        (default 256).
    **log_options
        ``start_time_ns``, ``chunk_size``, ``flush_interval_s``, ``fsync`` of
        ``IncrementalRunLog``, used by the writer.

    Raises
    ------
    OSError, ValueError
        The writer could not open the log (the writer's exception, re-raised).
    RuntimeError
        The writer did not start.
    """

    def __init__(self, path: str | os.PathLike, metadata: dict[str, str], *,
                 batch_interval_s: float = 0.05, batch_rows: int = 256, **log_options):
        if not (math.isfinite(batch_interval_s) and batch_interval_s > 0):
            raise ValueError(f"batch_interval_s must be positive, got {batch_interval_s}")
        if int(batch_rows) < 1:
            raise ValueError(f"batch_rows must be at least 1, got {batch_rows}")
        self._path = os.fspath(path)
        self._interval_s = float(batch_interval_s)
        self._capacity = int(batch_rows)
        self._buffers: dict[str, _TopicBuffer] = {}
        self._closed = False
        self._failed = False   # the writer is gone: rows are dropped until close() says so
        ctx = multiprocessing.get_context("spawn")
        # requests go through a shared ring (what was handed over survives our death;
        # a queue's feeder thread would lose what it had not yet pushed into its pipe)
        self._channel = RingChannel(ctx, _RING_BYTES, _RING_MIN_BYTES,
                                    f"the ring of the log writer of {self._path}")
        self._results, results_writer = ctx.Pipe(duplex=False)
        self._process = ctx.Process(
            target=_writer_main, name="run-log-writer", daemon=False,
            args=(self._channel.ring_path, self._channel.doorbell_reader, results_writer,
                  self._path, dict(metadata), log_options, os.getpid()))
        with spawn_without_main():
            self._process.start()
        self._channel.started()
        results_writer.close()   # the writer's end: its death is our end of file
        try:
            self._expect(_READY, _START_TIMEOUT_S)
        except BaseException:
            self._end_process()
            raise
        self._next_handover = time.monotonic() + self._interval_s

    # ---- the writer's answers --------------------------------------------------------
    def _expect(self, what, timeout_s):
        """Wait for the writer's answer ``what``; raise the writer's error instead."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                message = self._results.recv() if self._results.poll(0.1) else None
            except EOFError:     # every answer read and the writer's end closed: it ended
                self._process.join(timeout=5)
                message, ended = None, True
            else:
                ended = message is None and not self._process.is_alive()
            if ended:
                self._failed = True
                raise RuntimeError(f"{self._path}: the log writer process ended "
                                   f"(exit code {self._process.exitcode}) before it "
                                   f"answered {what!r}")
            if message is None:
                if time.monotonic() > deadline:
                    self._failed = True
                    raise RuntimeError(f"{self._path}: no answer {what!r} from the log "
                                       f"writer within {timeout_s:g} s")
                continue
            kind, payload = message
            if kind == _ERROR:
                self._failed = True
                exc, text = payload
                if exc is not None:
                    raise exc
                raise RuntimeError(f"{self._path}: the log writer failed:\n{text}")
            if kind == what:
                return payload

    def _end_process(self):
        self._process.join(timeout=5)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()

    # ---- the IncrementalRunLog calls ---------------------------------------------------
    @property
    def path(self) -> str:
        """Path of the file being written."""
        return self._path

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    def add_group(self, topic: str, field_names: Sequence[str], description: str) -> None:
        """Register a channel for a signal group (in the writer, waiting for its answer).

        Parameters
        ----------
        topic : str
            Channel topic, unique in the file, e.g. ``"/rig/pose"``.
        field_names : sequence of str
            Names (with units) of the values passed to :meth:`write`.
        description : str
            Schema description: what, which frame, which units.

        Raises
        ------
        ValueError
            The topic is already registered or a name is invalid (the writer's check).
        RuntimeError
            The log is closed or its writer failed.
        """
        self._check_open()
        if self._failed:
            raise RuntimeError(f"{self._path}: the log writer failed; close() says why")
        names = field_names if isinstance(field_names, str) else list(field_names)
        self._hand_over()   # rows of the groups before this one go first
        self._channel.send((_GROUP, (topic, names, description)))
        refused = self._expect(_GROUP, _START_TIMEOUT_S)
        if refused is not None:   # the writer's ValueError: the caller's mistake, not fatal
            exc, text = refused
            raise exc if exc is not None else ValueError(text)
        self._buffers[topic] = _TopicBuffer(len(names), self._capacity)

    def write(self, topic: str, t_s: float, values: Sequence[float]) -> None:
        """Buffer one sample of a registered group (handed to the writer in a batch).

        Parameters
        ----------
        topic : str
            Topic given to :meth:`add_group`.
        t_s : float
            Sample time, s of run time.
        values : sequence of float
            One value per field name; non-finite values are logged as null.

        Raises
        ------
        KeyError
            ``topic`` was not registered.
        ValueError
            ``values`` has the wrong length or ``t_s`` is not finite.  (A time the
            writer refuses, a negative log time, fails the writer: :meth:`close` raises.)
        RuntimeError
            The log is closed.
        """
        buf = self._buffers.get(topic)
        if buf is None:
            self._check_open()
            raise KeyError(f"{topic!r}: unknown topic; call add_group first")
        row = np.asarray(values, dtype=np.float64)
        if row.shape != (buf.width,):
            raise ValueError(f"{topic}: expected {buf.width} values, got shape {row.shape}")
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"{topic}: t_s must be finite, got {t_s!r}")
        i = buf.count
        buf.times[i] = t
        buf.values[i] = row
        buf.count = i + 1
        if buf.count == self._capacity or time.monotonic() >= self._next_handover:
            self._hand_over()

    def flush(self) -> None:
        """Hand every buffered row to the writer now."""
        self._check_open()
        self._hand_over()

    def _hand_over(self):
        """Put the buffered rows of every topic on the queue, as one batch."""
        self._next_handover = time.monotonic() + self._interval_s
        batch = []
        for topic, buf in self._buffers.items():
            if buf.count:
                batch.append((topic, buf.times[:buf.count].copy(),
                              buf.values[:buf.count].copy()))
                buf.count = 0
        if not batch or self._failed:
            return
        if not self._process.is_alive():   # the writer died: drop, close() will raise
            self._failed = True
            return
        self._channel.send((_ROWS, batch))

    def close(self) -> None:
        """Hand over the last rows, wait for the writer to finish the file, end it.

        Idempotent.

        Raises
        ------
        RuntimeError, OSError, ValueError
            The writer failed (its exception, or a RuntimeError with its traceback or
            exit code); the file then holds what was written before the failure.
        """
        if self._closed:
            return
        self._closed = True
        try:
            if self._process.is_alive():
                self._hand_over()
                self._channel.send((_CLOSE, None))
            self._buffers = {}   # write() now finds no topic and says the log is closed
            self._expect(_OK, _CLOSE_TIMEOUT_S)
        finally:
            self._channel.close()
            self._end_process()
            self._results.close()
        if self._process.exitcode != 0:
            raise RuntimeError(f"{self._path}: the log writer exited with code "
                               f"{self._process.exitcode}")

    def _check_open(self):
        if self._closed:
            raise RuntimeError(f"{self._path}: run log is closed")

    def __enter__(self) -> ProcessRunLog:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close()
        return False


# ---- the writer process ----------------------------------------------------------------
def _picklable(exc):
    """(``exc`` if it survives pickling else None, its traceback as text)."""
    text = "".join(traceback.format_exception(exc))
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return None, text
    return exc, text


def _answer(results, message):
    """Send ``message`` to the caller, if it is still there to read it."""
    with contextlib.suppress(BrokenPipeError, OSError):
        results.send(message)


def _report_error(results, exc):
    """Send ``exc`` (the exception if it pickles, its traceback always) to the caller."""
    _answer(results, (_ERROR, _picklable(exc)))


def lower_priority(idle=True):
    """Put the calling process below the control loops: ``os.nice(10)``, and with
    ``idle`` the SCHED_IDLE policy where there is one.

    Under Linux's EEVDF scheduler a nice-10 process that is running keeps its CPU until
    its time slice ends (up to about 3 ms) when a nice-0 one wakes on that CPU; a
    SCHED_IDLE process is preempted at once.  Measured on the rig emulator's CPU at 1 kHz
    with a writer at nice 10 only: every batch (about 4 ms of encoding) delayed the
    emulator's next period by 1-5 ms (and under ``taskset -c 0`` a nice-10 run-log
    writer took 25-30 % of a simulation's CPU, a SCHED_IDLE one 5-10 %).  On a machine
    busy with other work a SCHED_IDLE process starves; the writers' shared rings hold
    tens of seconds of a run for that.
    """
    os.nice(10)
    if idle:
        with contextlib.suppress(AttributeError, OSError):
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))


def normal_scheduling():
    """Back to SCHED_OTHER (keeping the niceness), for a writer whose caller's loop is
    over: what is left is the writer's, and a busy neighbour would starve it."""
    with contextlib.suppress(AttributeError, OSError):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def run_lowered(idle, target, payload, *args):
    """Entry of a writer process: lower the priority first, then import and call.

    Calls ``function(*args, *pickle.loads(payload))`` where ``target`` is
    ``"package.module:function"``.  Importing that module and unpickling the payload
    can take a second or more (numba kernels); a spawn child would otherwise do it at
    its caller's priority, on the control loop's CPU, before its target runs.  ``args``
    are what must travel as process arguments (pipes) and import little.
    """
    lower_priority(idle=idle)
    import importlib
    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)(*args, *pickle.loads(payload))


def _writer_main(ring_path, doorbell, results, path, metadata, log_options, parent_pid):
    """The writer process: open the log, write what arrives, close at the end.

    The end is the caller's ``close`` request or the caller's death (``os.getppid()``
    is no longer ``parent_pid``); either way every row received is written and the file
    closed.  Exit code 0 on success, 1 after a failure (reported on ``results`` first).
    """
    lower_priority()
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # a Ctrl-C ends the caller, which ends us
    try:
        log = IncrementalRunLog(path, metadata, **log_options)
    except BaseException as exc:
        _report_error(results, exc)
        raise SystemExit(1) from None
    received = queue.SimpleQueue()

    ending = threading.Event()   # the caller's close request, or its death, arrived

    def take(item):
        if item is None or item[0] == _CLOSE:
            ending.set()
        received.put(item)

    def drain():
        """Move requests out of the ring as soon as they arrive; at the doorbell's end of
        file (the caller closed it, or died) whatever it handed over is here."""
        receive(ring_path, doorbell, take, _PARENT_POLL_S)

    threading.Thread(target=drain, name="run-log-drain", daemon=True).start()
    _answer(results, (_READY, None))
    error = None
    orphaned_since = None
    normal = False
    while True:
        try:
            item = received.get(timeout=_PARENT_POLL_S)
        except queue.Empty:
            # the drain thread ends by itself once the caller is gone; should it hang in
            # a message the dying caller left half-written, stop waiting for it
            if os.getppid() == parent_pid:
                continue
            orphaned_since = orphaned_since or time.monotonic()
            if time.monotonic() - orphaned_since > _ORPHAN_GRACE_S:
                break
            continue
        if ending.is_set() and not normal:
            # the caller's loop is over: leave the idle class for the rows left (a busy
            # neighbour would starve us while the caller waits for the file)
            normal = True
            normal_scheduling()
        if item is None or item[0] == _CLOSE:
            break
        kind, payload = item
        if kind == _GROUP:
            try:
                log.add_group(*payload)
            except Exception as exc:   # the caller's mistake: raised there, not fatal
                _answer(results, (_GROUP, _picklable(exc)))
            else:
                _answer(results, (_GROUP, None))
        elif kind == _ROWS and error is None:
            try:
                for topic, times, values in payload:
                    log.write_block(topic, times, values)   # encoded at once, same bytes
            except BaseException as exc:
                error = exc   # keep draining (the caller must never block), write no more
    try:
        log.close()
    except BaseException as exc:
        error = error or exc
    if error is not None:
        _report_error(results, error)
        raise SystemExit(1)
    _answer(results, (_OK, None))
