"""Process hygiene for a real-time loop, each step checked and reported
(``summary.json``'s ``timing.hygiene``: one entry a step, whether it took effect, and
why not).

The steps, in the order a paced HIL run takes them:

1. ``mlockall``: every page of the process locked in memory, now and later
   (``MCL_CURRENT | MCL_FUTURE``), before the bus is opened (0.15 s and some 340 MB
   more resident measured here with pydrake loaded: every mapped page is faulted in).
   Python's standard library has no mlockall and no maintained package wraps it, so
   ``ctypes`` calls libc's.
2. ``heap frozen``: ``gc.freeze()`` after the warm-up
   (:func:`wdpr_hil.runs.simulation.freeze_heap`): the objects alive then are out of
   the collector's reach; checked by ``gc.get_freeze_count()``, and the collections in
   the loop are counted (``bus.gc_collections``).
3. ``CPU affinity``: the loop's thread pinned to one CPU (the first the process may
   use, where ``wdpr-hil check-host`` measures), for the loop only.
4. ``SCHED_FIFO``: the loop's thread under SCHED_FIFO for the loop only
   (:func:`wdpr_hil.runs.hil.realtime_scheduling`); where it is not permitted, a line
   that says so and how to permit it.
5. ``no allocation in the loop``: measured, not enforced: the interpreter's allocated
   blocks before and after the loop (``sys.getallocatedblocks``, a counter: free to
   read) give the blocks a period the loop keeps.  What a period allocates and frees
   again, and where, needs ``tracemalloc``, which slows the loop several times: it is
   measured by ``benchmarks/hil_loop_allocation.py`` (:func:`traced_allocations`), not
   in a run.
"""

import contextlib
import ctypes
import ctypes.util
import dataclasses
import gc
import os
import resource
import sys
import tracemalloc

# mlockall(2)'s flags (<sys/mman.h>, Linux).
MCL_CURRENT = 1
MCL_FUTURE = 2


@dataclasses.dataclass
class HygieneStep:
    """One step: whether it took effect, what it did, and why not."""

    step: str
    took_effect: bool
    detail: str = ""
    why_not: str = ""

    def as_dict(self):
        return dataclasses.asdict(self)


def _libc():
    return ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)


@contextlib.contextmanager
def locked_memory():
    """The block with the process's memory locked (:func:`lock_memory`), unlocked after it
    (``munlockall``: a test process that runs several loops does not keep everything it
    maps later locked).

    Yields
    ------
    HygieneStep
    """
    step = lock_memory()
    try:
        yield step
    finally:
        if step.took_effect:
            _libc().munlockall()


def lock_memory():
    """mlockall(MCL_CURRENT | MCL_FUTURE).

    Returns
    -------
    HygieneStep
        ``why_not`` names the error and how to permit it (root, CAP_IPC_LOCK,
        ``ulimit -l``) where it fails.
    """
    try:
        failed = _libc().mlockall(MCL_CURRENT | MCL_FUTURE) != 0
        err = ctypes.get_errno()
    except (OSError, AttributeError) as exc:   # no libc mlockall (not Linux)
        return HygieneStep("mlockall", False, why_not=f"mlockall not available: {exc}")
    if failed:
        limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
        return HygieneStep(
            "mlockall", False,
            why_not=f"mlockall refused ({os.strerror(err)}; locked-memory limit {limit} "
                    "bytes): run as root, give the user CAP_IPC_LOCK, or raise the limit "
                    "(`ulimit -l unlimited`, memlock in /etc/security/limits.conf)")
    return HygieneStep("mlockall", True,
                       detail=f"MCL_CURRENT | MCL_FUTURE; {_locked_kib()} KiB locked")


def _locked_kib():
    """VmLck of this process, KiB (None where /proc does not say)."""
    try:
        for line in open("/proc/self/status", encoding="ascii"):
            if line.startswith("VmLck:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def heap_frozen():
    """Whether the heap is frozen (``gc.freeze`` was called: objects moved to the permanent
    generation), as a :class:`HygieneStep`."""
    frozen = gc.get_freeze_count()
    if frozen:
        return HygieneStep("heap frozen", True,
                           detail=f"gc.freeze(): {frozen} objects out of the collector's "
                                  f"reach; collector {'on' if gc.isenabled() else 'off'}")
    return HygieneStep("heap frozen", False, why_not="gc.freeze() was not called")


@contextlib.contextmanager
def pinned_to(cpu):
    """Pin the calling thread to ``cpu`` for the block, then give it back its former CPUs.

    Yields
    ------
    HygieneStep
    """
    former = os.sched_getaffinity(0)
    if cpu is None:
        yield HygieneStep("CPU affinity", False,
                          why_not="no CPU to pin to (the process may use none)")
        return
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as err:
        yield HygieneStep("CPU affinity", False,
                          why_not=f"sched_setaffinity to CPU {cpu} refused ({err})")
        return
    try:
        now = os.sched_getaffinity(0)
        yield HygieneStep("CPU affinity", now == {cpu},
                          detail=f"loop thread on CPU {cpu} (the process may use "
                                 f"{sorted(former)})")
    finally:
        os.sched_setaffinity(0, former)


def scheduling_step(priority, under_fifo, refusal):
    """The SCHED_FIFO step of a loop asked to run at ``priority`` (0: not asked).

    Parameters
    ----------
    under_fifo : bool
        What :func:`wdpr_hil.runs.hil.realtime_scheduling` yielded.
    refusal : str
        Why SCHED_FIFO is not permitted, with how to permit it
        (:func:`wdpr_hil.runs.cyclictest.fifo_refusal`), "" when it is.
    """
    if priority <= 0:
        return HygieneStep("SCHED_FIFO", False,
                           why_not="not asked (--realtime-priority 0): normal scheduling")
    if under_fifo:
        return HygieneStep("SCHED_FIFO", True,
                           detail=f"the loop's thread at priority {priority}, for the loop "
                                  "only (set-up and warm-up under normal scheduling)")
    return HygieneStep("SCHED_FIFO", False, why_not=refusal or "refused; normal scheduling")


class AllocatedBlocks:
    """The interpreter's allocated blocks over a block of periods (``sys.getallocatedblocks``:
    what the loop keeps, not what it allocates and frees again)."""

    def __init__(self):
        self.start = self.end = None

    def __enter__(self):
        self.start = sys.getallocatedblocks()
        return self

    def __exit__(self, *_):
        self.end = sys.getallocatedblocks()

    def step(self, periods):
        """The ``no allocation in the loop`` :class:`HygieneStep` over ``periods``."""
        kept = self.end - self.start
        per_period = kept / max(1, periods)
        detail = (f"{kept:+d} allocated blocks over {periods} periods ({per_period:+.3f} a "
                  "period; sys.getallocatedblocks, what the loop keeps: the logger's "
                  "samples between two drains count); what a period allocates and frees "
                  "again: benchmarks/hil_loop_allocation.py (tracemalloc)")
        # "took effect": the loop keeps less than one block a period
        return HygieneStep("no allocation in the loop", abs(per_period) < 1.0, detail=detail,
                           why_not="" if abs(per_period) < 1.0 else
                           f"the loop keeps {per_period:.2f} blocks a period")


def traced_allocations(run_periods, periods, top=10):
    """What ``run_periods(n)`` allocates over ``periods`` periods, by ``tracemalloc``.

    Parameters
    ----------
    run_periods : callable
        ``run_periods(n)`` runs n periods of the loop.
    periods : int
    top : int
        Allocation sites listed.

    Returns
    -------
    dict
        ``bytes_per_period`` (net: what the periods keep), ``peak_above_start_bytes``
        (the traced peak over the periods above the start: the most alive at once),
        ``blocks_per_period`` (net) and ``sites``: the ``top`` sites by bytes kept
        (file:line, bytes, blocks).
    """
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.take_snapshot()
        current0, _ = tracemalloc.get_traced_memory()
        run_periods(periods)
        current1, peak = tracemalloc.get_traced_memory()
        after = tracemalloc.take_snapshot()
    finally:
        if not was_tracing:
            tracemalloc.stop()
    filters = [tracemalloc.Filter(False, tracemalloc.__file__)]
    stats = after.filter_traces(filters).compare_to(before.filter_traces(filters), "lineno")
    kept = sum(s.size_diff for s in stats)
    blocks = sum(s.count_diff for s in stats)
    sites = [{"site": f"{s.traceback[0].filename}:{s.traceback[0].lineno}",
              "bytes": s.size_diff, "blocks": s.count_diff}
             for s in sorted(stats, key=lambda s: -abs(s.size_diff))[:top] if s.size_diff]
    return {"periods": periods, "bytes_per_period": kept / periods,
            "blocks_per_period": blocks / periods,
            "traced_growth_bytes": current1 - current0,
            "peak_above_start_bytes": peak - current0, "sites": sites}
