"""The shared ring that carries a run's log blocks: every message once, in order, across
the end of its data area; it waits (or says so) when full; what it holds outlives the
producer's mapping and its file."""

import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from wdpr_hil.log.shared_ring import RingFull, SharedRing


@pytest.fixture
def ring():
    ring = SharedRing.create(1000)
    yield ring
    ring.unlink()
    ring.close()


def test_messages_come_out_once_in_order_across_the_wrap(ring, rng):
    consumer = SharedRing.open(ring.path)
    sent, received = [], []
    for _ in range(400):                  # ~50 kB through a 1-kB ring: many wraps
        message = rng.bytes(int(rng.integers(0, 120)))
        ring.put(message, timeout_s=0)
        sent.append(message)
        if rng.random() < 0.3:
            received += consumer.get_all()
    received += consumer.get_all()
    assert received == sent
    assert consumer.get_all() == [] and ring.used() == 0
    consumer.close()


def test_a_full_ring_waits_then_says_so(ring):
    ring.put(b"x" * 900, timeout_s=0)
    with pytest.raises(RingFull):
        ring.put(b"y" * 200, timeout_s=0.05)
    with pytest.raises(ValueError, match="exceeds"):
        ring.put(b"z" * 1000)
    consumer = SharedRing.open(ring.path)
    assert consumer.get_all() == [b"x" * 900]
    ring.put(b"y" * 200, timeout_s=0)      # room again
    assert consumer.get_all() == [b"y" * 200]
    consumer.close()


def test_what_the_ring_holds_outlives_its_producer(tmp_path):
    """A producer process fills the ring and is SIGKILLed; the consumer, which opened
    the ring and unlinked its file before, still reads every message."""
    ring = SharedRing.create(1 << 20)
    consumer = SharedRing.open(ring.path)
    ring.close()
    code = (f"import pickle, numpy as np, os, signal; "
            f"from wdpr_hil.log.shared_ring import SharedRing; "
            f"r = SharedRing.open({ring.path!r}); "
            f"[r.put(pickle.dumps(np.full(100, k))) for k in range(50)]; "
            f"os.kill(os.getpid(), signal.SIGKILL)")
    done = subprocess.run([sys.executable, "-c", code], timeout=60)
    assert done.returncode == -9
    consumer.unlink()
    assert not os.path.exists(consumer.path)
    arrays = [pickle.loads(m) for m in consumer.get_all()]
    assert len(arrays) == 50
    for k, array in enumerate(arrays):
        np.testing.assert_array_equal(array, np.full(100, k))
    consumer.close()
