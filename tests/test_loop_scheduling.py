"""The paced HIL loop's scheduling: SCHED_FIFO only while the drives are on
(``realtime_scheduling``: building and warming up the Diagram under SCHED_FIFO starved an
emulator on the same CPU), and the garbage collector's pauses in the loop counted
(``GcPauses``)."""

import gc
import io
import os

import pytest

from wdpr_hil.runs.hil import GcPauses, realtime_scheduling


def _may_use_fifo():
    """True where this process may take SCHED_FIFO (root or CAP_SYS_NICE)."""
    former = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError:
        return False
    os.sched_setscheduler(0, *former)
    return True


def test_priority_0_leaves_the_scheduling_alone():
    former = os.sched_getscheduler(0)
    with realtime_scheduling(0) as fifo:
        assert fifo is False
        assert os.sched_getscheduler(0) == former


def test_fifo_inside_the_block_and_the_former_policy_after():
    former = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    stream = io.StringIO()
    with realtime_scheduling(1, who="test", stream=stream) as fifo:
        inside = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == former
    if _may_use_fifo():
        assert fifo is True and inside == (os.SCHED_FIFO, 1)
        assert stream.getvalue() == ""
    else:   # refused: said so, and the block ran with normal scheduling
        assert fifo is False and inside == former
        assert "SCHED_FIFO priority 1 is not permitted" in stream.getvalue()
        assert "CAP_SYS_NICE" in stream.getvalue() and "ulimit -r 1" in stream.getvalue()


def test_fifo_is_given_back_when_the_block_raises():
    former = os.sched_getscheduler(0)
    with pytest.raises(RuntimeError):
        with realtime_scheduling(1, stream=io.StringIO()):
            raise RuntimeError("the run failed")
    assert os.sched_getscheduler(0) == former


def test_gc_pauses_counts_the_collections_in_the_block():
    with GcPauses() as pauses:
        gc.collect()
        gc.collect()
    assert pauses.collections == 2
    assert 0.0 < pauses.max_s <= pauses.total_s
    with GcPauses() as none:
        pass
    assert none.collections == 0 and none.max_s == 0.0
    assert pauses._callback not in gc.callbacks and none._callback not in gc.callbacks
