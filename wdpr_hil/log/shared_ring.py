"""SharedRing: a one-producer, one-consumer ring of messages in shared memory.

A run's process hands its log blocks to the log writer process through this ring
instead of a pipe: a pipe holds 1 MiB (Linux's unprivileged limit), about 0.8 s of a
1-kHz run, so a fast run that shares a CPU with its writer stops at every block until
the writer's thread has read the previous one.  The ring holds tens of seconds, costs a
memory copy to fill, and what is in it survives the producer's death (the consumer
maps the same pages).  Written here because the standard library's queues are pipes
underneath and ``multiprocessing.shared_memory`` before Python 3.13 has the consumer's
resource tracker unlink the segment when it exits.

Layout of the mapping: two little-endian uint64 counters, then the data area.  The
counters count bytes ever written and ever read (they only grow, so full and empty are
never confused); a message is its length (uint64) and its bytes, and may wrap around
the end of the data area.  The producer writes a message's bytes before it publishes
the new write counter; the consumer reads up to the counter it saw, then publishes its
read counter.  The producer wakes the consumer with a byte on a pipe (see
:class:`wdpr_hil.runs.live_log.LiveRunLog`), whose system calls also order the two
processes' memory accesses on any CPU.
"""

import contextlib
import mmap
import os
import pickle
import select
import struct
import sys
import time

from wdpr_hil.log.ring_space import reserve_ring_file

_COUNTER = struct.Struct("<Q")
_HEADER_BYTES = 64          # the two counters, padded to a cache line
_WRITE_AT, _READ_AT = 0, 8


class RingFull(Exception):
    """The ring has no room for a message after the time allowed."""


class SharedRing:
    """A ring of ``capacity`` bytes in a file mapping both processes open.

    Create it in the producer (``SharedRing.create``), pass :attr:`path` to the
    consumer, which opens it (``SharedRing.open``) and then calls :meth:`unlink`, after
    which the pages live as long as a process maps them.
    """

    def __init__(self, path, mapping, capacity):
        self.path = path
        self._map = mapping
        self.capacity = capacity
        self.note = None

    @classmethod
    def create(cls, capacity, min_capacity=None, what="a shared ring"):
        """A new ring of ``capacity`` bytes, its pages reserved now: in /dev/shm, else
        in the temp folder, else smaller, down to ``min_capacity`` (default
        ``capacity``): :func:`wdpr_hil.log.ring_space.reserve_ring_file`.

        The ring's :attr:`note` says where it went when that is not /dev/shm or it is
        smaller than asked (None otherwise).  Raises
        :class:`wdpr_hil.errors.HostResourceError` when no folder has room (``what``
        names the ring in its message).
        """
        reserved = reserve_ring_file(capacity, capacity if min_capacity is None
                                     else min_capacity, _HEADER_BYTES, what)
        fd = os.open(reserved.path, os.O_RDWR)
        try:
            mapping = mmap.mmap(fd, _HEADER_BYTES + reserved.capacity)
        finally:
            os.close(fd)
        ring = cls(reserved.path, mapping, reserved.capacity)
        ring.note = reserved.note
        return ring

    @classmethod
    def open(cls, path):
        """The ring a producer created at ``path``."""
        fd = os.open(path, os.O_RDWR)
        try:
            size = os.fstat(fd).st_size
            mapping = mmap.mmap(fd, size)
        finally:
            os.close(fd)
        return cls(path, mapping, size - _HEADER_BYTES)

    def unlink(self):
        """Remove the file; the mapping stays valid in every process holding it."""
        try:
            os.remove(self.path)
        except FileNotFoundError:
            pass

    def close(self):
        """Unmap the ring in this process."""
        self._map.close()

    def _counter(self, offset):
        return _COUNTER.unpack_from(self._map, offset)[0]

    def used(self):
        """Bytes written and not yet read."""
        return self._counter(_WRITE_AT) - self._counter(_READ_AT)

    def put(self, payload, timeout_s=None, poll_s=0.001):
        """Append one message (bytes); waits while the ring is full.

        Raises
        ------
        ValueError
            The message can never fit.
        RingFull
            No room after ``timeout_s`` s (None: wait as long as it takes).
        """
        size = _COUNTER.size + len(payload)
        if size > self.capacity:
            raise ValueError(f"a message of {len(payload)} bytes exceeds the ring's "
                             f"{self.capacity}")
        start = time.monotonic()
        while self.capacity - self.used() < size:
            if timeout_s is not None and time.monotonic() - start > timeout_s:
                raise RingFull(f"no room for {size} bytes in {timeout_s} s")
            time.sleep(poll_s)
        written = self._counter(_WRITE_AT)
        self._copy_in(written, _COUNTER.pack(len(payload)))
        self._copy_in(written + _COUNTER.size, payload)
        _COUNTER.pack_into(self._map, _WRITE_AT, written + size)

    def get_all(self):
        """Every complete message written so far and not read yet (list of bytes)."""
        end, position = self._counter(_WRITE_AT), self._counter(_READ_AT)
        messages = []
        while position < end:
            length = _COUNTER.unpack(self._copy_out(position, _COUNTER.size))[0]
            messages.append(self._copy_out(position + _COUNTER.size, length))
            position += _COUNTER.size + length
        _COUNTER.pack_into(self._map, _READ_AT, position)
        return messages

    def _copy_in(self, position, data):
        start = _HEADER_BYTES + position % self.capacity
        first = min(len(data), _HEADER_BYTES + self.capacity - start)
        self._map[start:start + first] = data[:first]
        if first < len(data):
            self._map[_HEADER_BYTES:_HEADER_BYTES + len(data) - first] = data[first:]

    def _copy_out(self, position, length):
        start = _HEADER_BYTES + position % self.capacity
        first = min(length, _HEADER_BYTES + self.capacity - start)
        data = self._map[start:start + first]
        if first < length:
            data += self._map[_HEADER_BYTES:_HEADER_BYTES + length - first]
        return data


class RingChannel:
    """The sending end of a one-way channel to a child process: messages (pickled
    objects) in a :class:`SharedRing`, a byte on a pipe after each to wake the child.

    The child gets :attr:`ring_path` and :attr:`doorbell_reader` as process arguments
    and reads with :func:`receive`.  The parent holds the pipe's only sending end, so
    when the parent dies the child reads end-of-file; what the ring holds then is still
    there for it.  Call :meth:`started` once the child runs, :meth:`close` at the end.

    The ring is reserved at once (``SharedRing.create`` with ``capacity``,
    ``min_capacity`` and ``what``); where it is not in /dev/shm or is smaller than asked,
    one line saying so goes to ``stream`` (default: stderr; ``wdpr-hil: <the ring's
    note>``).
    """

    def __init__(self, context, capacity, min_capacity=None, what="a shared ring",
                 stream=None):
        self._ring = SharedRing.create(capacity, min_capacity, what)
        if self._ring.note is not None:
            print(f"wdpr-hil: {self._ring.note}", file=stream or sys.stderr, flush=True)
        self.doorbell_reader, self._doorbell = context.Pipe(duplex=False)
        self.ring_path = self._ring.path
        self.capacity = self._ring.capacity

    def started(self):
        """The child has its ends: drop ours of the pipe's reading side."""
        self.doorbell_reader.close()
        os.set_blocking(self._doorbell.fileno(), False)

    def send(self, message, timeout_s=None):
        """Put ``message`` (any picklable object) in the ring and ring the doorbell;
        waits only while the ring is full (``RingFull`` after ``timeout_s``)."""
        self._ring.put(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL), timeout_s)
        # a full doorbell pipe only means the child has wake-ups pending already
        with contextlib.suppress(BlockingIOError, BrokenPipeError, OSError):
            os.write(self._doorbell.fileno(), b"\x01")

    def close(self):
        """Close the pipe (the child reads end-of-file) and free the ring here."""
        with contextlib.suppress(OSError):
            self._doorbell.close()
        self._ring.unlink()       # the child did, unless it never started
        self._ring.close()


def receive(ring_path, doorbell, deliver, poll_s=0.05):
    """The receiving end, in the child: open and unlink the ring, then pass every
    message, in order, to ``deliver(message)`` as it arrives (woken by the doorbell, or
    every ``poll_s`` s); at the doorbell's end of file pass what is left, then None,
    and return."""
    ring = SharedRing.open(ring_path)
    ring.unlink()                 # the pages live as long as a process maps them
    fd = doorbell.fileno()
    while True:
        readable, _, _ = select.select([fd], [], [], poll_s)
        gone = bool(readable) and os.read(fd, 65536) == b""
        for message in ring.get_all():
            deliver(pickle.loads(message))
        if gone:
            deliver(None)
            return
