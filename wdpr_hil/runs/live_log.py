"""A run's MCAP log, written while the run goes on, by a process of its own.

Encoding a 1-kHz run as JSON costs about three times what the control loop itself costs
(some 28 channels, one message a sample each: ~6 us of float formatting and ~3 us of
``mcap`` per message).  So the run hands blocks of raw samples (every
:data:`BLOCK_S` of run time) to a writer process, which derives the logged topics, writes
them with :class:`wdpr_hil.log.mcap_log.IncrementalRunLog` (complete chunks reach the
file within 0.2 s of run time) and judges the run as the blocks come
(:class:`wdpr_hil.runs.summary.SummaryAccumulator`).  The control loop's process keeps
only the block in progress: its memory stays flat however long the run.

Parent side: :class:`LiveRunLog`.  The writer:

- starts the file with the run's metadata, a provisional summary and the input files,
  so a log cut anywhere is still a run log (:func:`wdpr_hil.runs.record.load_run_record`
  rebuilds the summary from its signals);
- drains the queue from a thread of its own, so that what the run handed over is in the
  writer even when the writing lags;
- when the run's process ends without finishing the log (SIGKILL, a crash), writes
  everything it received, judges it, records how the run ended and closes the file;
- runs below the loop, at ``SCHED_IDLE`` (only where the CPUs are otherwise idle; a
  waking loop preempts it at once): a run that goes faster than the writer fills the
  ring and waits for it only after about a minute of run time.

The derived topics of a block need the samples on both sides of it (the disturbance of
eq. 17 takes X_ddot by central differences), so the writer holds the last sample of each
block back until the next block (or the end) arrives; the written values are those of
:func:`wdpr_hil.runs.outputs.signal_groups` over the whole run.
"""

import atexit
import contextlib
import multiprocessing
import os
import pickle
import queue
import sys
import threading
import time

import numpy as np

from wdpr_hil.log.process_log import normal_scheduling, run_lowered, spawn_without_main
from wdpr_hil.log.shared_ring import RingChannel, receive
from wdpr_hil.runs.outputs import signal_groups
from wdpr_hil.runs.balance_reading import with_balance_reading
from wdpr_hil.runs.summary import (SummaryAccumulator, lumped_disturbance,
                                   theoretical_motor_velocity)

# Run time between two blocks handed to the writer, s.
BLOCK_S = 0.1
# Thread switch interval of the writer process, s.
DRAIN_SWITCH_INTERVAL_S = 0.0001
# Size of the shared ring that carries the blocks, bytes: some 60 s of a 1-kHz run, so a
# fast simulation waits for its writer only past that.
RING_BYTES = 64 << 20
# The smallest ring a host short of room gets, bytes: some 8 s of a 1-kHz run, many
# blocks (a block of 0.1 s is about 0.1 MiB at 1 kHz); the run then waits for its
# writer whenever the ring is full (wdpr_hil.log.ring_space).
RING_MIN_BYTES = 8 << 20
# Longest wait of the writer for the ring between two wake-ups, s.
_RING_POLL_S = 0.05
# Rows of context kept for the central differences (two written, one held back).
_CONTEXT_ROWS = 3


class _Result:
    """What :func:`wdpr_hil.runs.outputs.signal_groups` reads of a run."""

    def __init__(self, times, signals):
        self.times, self.signals = times, signals


class BlockDeriver:
    """The logged topics of a run, block by block, as the whole run would give them.

    :meth:`add` takes a block of raw signals and returns the signal groups of the rows
    that can be derived now (all but the last, which waits for its right-hand
    neighbour); :meth:`finish` returns the rest.
    """

    def __init__(self, rig):
        self._rig = rig
        self._times = np.zeros(0)
        self._signals = None
        self._written = 0     # rows of the kept context already written

    def add(self, times, signals):
        """Signal groups (list of SignalGroup) of the rows ready after this block."""
        if self._signals is None:
            self._signals = {k: v[:0] for k, v in signals.items()}
        times = np.concatenate([self._times, times])
        signals = {k: np.concatenate([self._signals[k], v]) for k, v in signals.items()}
        if len(times) < _CONTEXT_ROWS:
            self._times, self._signals = times, signals
            return []
        groups = self._rows(times, signals, self._written, len(times) - 1)
        keep = slice(len(times) - _CONTEXT_ROWS, None)
        self._times, self._signals = times[keep], {k: v[keep] for k, v in signals.items()}
        self._written = _CONTEXT_ROWS - 1
        return groups

    def finish(self):
        """Signal groups of the rows still held back."""
        if self._signals is None or self._written >= len(self._times):
            return []
        groups = self._rows(self._times, self._signals, self._written, len(self._times))
        self._written = len(self._times)
        return groups

    def _rows(self, times, signals, start, stop):
        groups = signal_groups(_Result(times, signals), self._rig)
        for group in groups:
            group.times_s = group.times_s[start:stop]
            group.values = group.values[start:stop]
        return groups


class LiveRunLog:
    """The parent's end of the writer process of one run's log.

    Blocks go to the writer through a ring in shared memory
    (:class:`wdpr_hil.log.shared_ring.SharedRing`, :data:`RING_BYTES`: about a minute of
    a 1-kHz run; on a host short of room in /dev/shm a file in the temp folder, or a
    smaller ring, down to :data:`RING_MIN_BYTES`, with a line on stderr saying so), each
    followed by a byte on a one-way pipe that wakes the writer.  The
    parent holds only the pipe's sending end, so when it dies the writer reads
    end-of-file, takes what the ring holds and finishes the log.  A block is in the
    ring when :meth:`add_block` returns (a memory copy, about 0.1 ms for 0.1 s of a
    1-kHz run), so a SIGKILL loses at most the block in progress; the loop waits for
    the writer only when the ring is full.

    Parameters
    ----------
    path : str or os.PathLike
        The MCAP file (``run.mcap``), written from the start.
    metadata : dict of str to str
        The run metadata (the writer adds a provisional summary until the run ends).
    attachments : dict of str to bytes
        The run's input files, attached at once.
    rig, gains, trajectory, acceptance
        What the summary is computed with (see ``SummaryAccumulator.summary``).
    duration_s : float
        The run's planned duration, s.
    wire_model, target : str
        As ``summarize`` takes them.
    ready_timeout_s : float
        Longest wait for the writer to be ready, s (it lowers its priority, imports
        and calls its kernels once before the run starts).
    """

    def __init__(self, path, metadata, attachments, rig, gains, trajectory, acceptance,
                 duration_s, wire_model, target, ready_timeout_s=600.0):
        context = multiprocessing.get_context("spawn")
        # reserved now, where the host has room (HostResourceError before the run if
        # nowhere): never a SIGBUS when the ring first fills a page in mid-run
        self._channel = RingChannel(context, RING_BYTES, RING_MIN_BYTES, "the run log's ring")
        self._replies, outbox_writer = context.Pipe(duplex=False)
        self._path = os.fspath(path)
        # the pipes go as arguments (multiprocessing passes their descriptors), the rest
        # pickled, so that the child lowers its priority before it imports anything
        payload = pickle.dumps((metadata, attachments, rig, gains, trajectory, acceptance,
                                duration_s, wire_model, target))
        self._process = context.Process(
            target=run_lowered, name="wdpr-hil-log", daemon=False,
            args=(True, f"{__name__}:_writer_main", payload, self._channel.ring_path,
                  self._channel.doorbell_reader, outbox_writer, self._path))
        with spawn_without_main():    # the child needs none of the caller's imports
            self._process.start()
        self._channel.started()     # only the writer reads: our death is its end of file
        outbox_writer.close()
        self.last_time_s = None
        self._ended = False
        # an interpreter that exits without close() or abandon() (an uncaught error)
        # must not wait forever for a writer that waits for its end of file
        atexit.register(self._end, 60.0)
        # the writer's imports and first kernel calls (a second or two; a minute with
        # an empty numba cache) happen before the run, not during its first periods
        self._wait("ready", ready_timeout_s, None)

    @property
    def pid(self):
        """Process id of the writer."""
        return self._process.pid

    def add_block(self, times, data, layout):
        """Hand one block of samples to the writer (it is in the pipe on return):
        ``times`` (n,) s, ``data`` (n, width) the muxed samples, ``layout`` their
        :class:`wdpr_hil.log.block_layout.BlockLayout` (the writer splits them)."""
        if len(times):
            self._send(("block", times, data, layout))
            self.last_time_s = float(times[-1])

    def summary(self, result, timeout_s=None, progress=sys.stderr):
        """Wait until the writer has written every block, then return the run's summary
        dict judged from them and ``result`` (a RunResult: its stop and times)."""
        self._send(("summary", result.diverged, result.simulated_s, result.wall_time_s,
                    result.stop_reason))
        return self._wait("summary", timeout_s, progress)

    def close(self, metadata, timeout_s=60.0):
        """Write the final metadata (with the summary), finish the file and wait for
        the writer to end."""
        self._send(("close", metadata))
        self._wait("closed", timeout_s, None)
        self._end(timeout_s)

    def abandon(self):
        """End the writer without a summary from this process (the writer judges what
        it has and records that the run stopped); waits a little for it.  A log that
        received no sample at all (the run never started) is removed."""
        self._send(("abandon",))
        self._end(30.0)
        if self.last_time_s is None:
            with contextlib.suppress(FileNotFoundError):
                os.remove(self._path)

    def _send(self, message):
        if not self._process.is_alive():
            return               # the writer is gone; _wait reports how it ended
        self._channel.send(message)

    def _end(self, timeout_s):
        if self._ended:
            return
        self._ended = True
        atexit.unregister(self._end)
        self._channel.close()
        self._process.join(timeout_s)

    def _wait(self, kind, timeout_s, progress):
        start = time.monotonic()
        last_line = start
        while True:
            if not self._replies.poll(0.5):
                if not self._process.is_alive() and not self._replies.poll(0):
                    raise RuntimeError(f"the log writer (pid {self.pid}) ended with exit "
                                       f"code {self._process.exitcode}")
                if timeout_s is not None and time.monotonic() - start > timeout_s:
                    raise TimeoutError(f"the log writer did not answer in {timeout_s} s")
                if progress is not None and time.monotonic() - last_line >= 2.0:
                    last_line = time.monotonic()
                    progress.write(f"wdpr-hil: writing the log ... "
                                   f"{last_line - start:.0f} s\n")
                continue
            reply = self._replies.recv()
            if reply[0] == "error":
                raise RuntimeError(f"the log writer failed: {reply[1]}")
            if reply[0] == kind:
                return reply[1]


class _Run:
    """What the writer knows of the run's end."""

    def __init__(self, diverged, simulated_s, wall_time_s, stop_reason):
        self.diverged, self.simulated_s = diverged, simulated_s
        self.wall_time_s, self.stop_reason = wall_time_s, stop_reason


def _warm_up(rig):
    """Call the kernels the writer uses once (on the rig's home pose), so that loading
    them happens before the run starts."""
    home = np.concatenate([rig.home_pose, np.zeros(12)])
    desired = np.tile(home, (_CONTEXT_ROWS, 1))
    pose = np.tile(rig.home_pose, (_CONTEXT_ROWS, 1))
    theoretical_motor_velocity(rig, desired)
    lumped_disturbance(rig, np.arange(_CONTEXT_ROWS) * rig.period_s, pose,
                       np.zeros_like(pose), np.zeros((_CONTEXT_ROWS, rig.p_PA.shape[0])))


def _writer_main(ring_path, doorbell, outbox, path, metadata, attachments, rig, gains,
                 trajectory, acceptance, duration_s, wire_model, target):
    """The writer process (see the module docstring)."""
    import json

    from wdpr_hil.json_values import json_safe
    from wdpr_hil.log.mcap_log import IncrementalRunLog

    _warm_up(rig)
    # the drain thread takes the GIL from the encoding sooner (default 5 ms), so a
    # full ring holds the run's process up for less
    sys.setswitchinterval(DRAIN_SWITCH_INTERVAL_S)
    items = queue.Queue()
    ending = threading.Event()    # the run is over: its summary asked for, or abandoned

    def take(item):
        if item is None or item[0] in ("summary", "abandon"):
            ending.set()
        items.put(item)

    threading.Thread(target=receive, args=(ring_path, doorbell, take, _RING_POLL_S),
                     daemon=True, name="drain").start()
    accumulator = SummaryAccumulator(rig, acceptance, trajectory.holds)
    deriver = BlockDeriver(rig)
    registered = set()
    last_t = 0.0

    def write(log, groups):
        for group in groups:
            if group.topic not in registered:
                log.add_group(group.topic, group.field_names, group.description)
                registered.add(group.topic)
            log.write_block(group.topic, group.times_s, group.values)

    def summary_of(run):
        return accumulator.summary(run, gains, trajectory, acceptance, duration_s,
                                   wire_model, target)

    if "summary" not in metadata:   # until the run ends: what a cut log falls back on
        running = _Run(False, 0.0, float("nan"), "running (the log was cut before the "
                                                 "run's end)")
        metadata = {**metadata, "summary": json.dumps(json_safe(
            {**summary_of(running), "provisional": True}))}
    try:
        with IncrementalRunLog(path, metadata) as log:
            for name, data in attachments.items():
                log.add_attachment(name, data)
            _reply(outbox, ("ready", None))
            normal = False
            while True:
                item = items.get()
                if ending.is_set() and not normal:
                    # the loop is over: what is left is ours, so leave the idle class
                    # (another busy process, an emulator, would starve us meanwhile)
                    normal = True
                    normal_scheduling()
                if item is None or item[0] == "abandon":
                    write(log, deriver.finish())
                    why = ("the harness process ended" if item is None
                           else "the harness abandoned the run")
                    run = _Run(False, last_t, float("nan"),
                               f"interrupted: {why} at t = {last_t:.3f} s, before the "
                               "run's end (its log ends there)")
                    final = dict(metadata)
                    final["summary"] = json.dumps(json_safe(summary_of(run)))
                    log.add_metadata(final)
                    break
                kind = item[0]
                if kind == "block":
                    _, times, data, layout = item
                    signals = with_balance_reading(rig, trajectory, times, layout.signals(data))
                    accumulator.add_block(times, signals)
                    write(log, deriver.add(times, signals))
                    last_t = float(times[-1])
                elif kind == "summary":
                    write(log, deriver.finish())
                    _reply(outbox, ("summary", summary_of(_Run(*item[1:]))))
                elif kind == "close":
                    log.add_metadata(item[1])
                    break
        _reply(outbox, ("closed", None))
    except Exception as err:  # reported to the parent, which names the log
        _reply(outbox, ("error", f"{path}: {type(err).__name__}: {err}"))
        raise


def _reply(outbox, message):
    """Send ``message`` to the run's process, if it is still there to read it."""
    with contextlib.suppress(BrokenPipeError, OSError):
        outbox.send(message)
