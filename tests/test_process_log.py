"""The run log written by a writer process (wdpr_hil.log.process_log).

Round trip against IncrementalRunLog's own file; a SIGKILLed caller (a small script,
and ``wdpr-hil emulate-rig`` itself) leaves a complete, readable log holding what it
had handed over; failures of the writer are raised by close().
"""

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from wdpr_hil.log.mcap_log import IncrementalRunLog, read_run_log
from wdpr_hil.log.process_log import ProcessRunLog

ROOT = Path(__file__).resolve().parents[1]
MAGIC = b"\x89MCAP0\r\n"
GROUPS = [("/a", ["x_m", "y_m", "z_m"], "three"), ("/b", ["n_counts"], "one"),
          ("/c", [f"w{i}_N" for i in range(8)], "eight")]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in
                                                      [os.environ.get("PYTHONPATH")] if p])
    return env


def _complete(path):
    """True when the file ends with the MCAP magic (closed: summary and footer)."""
    data = Path(path).read_bytes()
    return data.startswith(MAGIC) and data.endswith(MAGIC)


def _wait_gone(pids, timeout_s=30.0):
    """Wait until none of ``pids`` runs (processes that need not be our children)."""
    procs = []
    for pid in pids:
        try:
            procs.append(psutil.Process(pid))
        except psutil.NoSuchProcess:
            pass
    _, alive = psutil.wait_procs(procs, timeout=timeout_s)
    assert not alive, f"still running after {timeout_s} s: {alive}"


def _rows(rng, n):
    """(topic, t_s, values) rows of the three groups, interleaved, with NaN and inf."""
    rows = []
    for k in range(n):
        t = k * 1e-3
        for topic, names, _ in GROUPS:
            values = rng.normal(size=len(names)) * 10.0 ** rng.integers(-6, 6)
            if k % 97 == 3:
                values[0] = np.nan
            if k % 89 == 5:
                values[-1] = -np.inf
            rows.append((topic, t, values))
    return rows


def test_round_trip_equals_incremental_run_log(tmp_path):
    rng = np.random.default_rng(7)
    rows = _rows(rng, 1500)
    metadata = {"role": "test", "rig": "wdpr8"}
    direct, through = tmp_path / "direct.mcap", tmp_path / "process.mcap"
    with IncrementalRunLog(direct, metadata) as log:
        for group in GROUPS:
            log.add_group(*group)
        for row in rows:
            log.write(*row)
    # small batches, so that many hand-overs happen, by count and by time
    with ProcessRunLog(through, metadata, batch_interval_s=0.002, batch_rows=100) as log:
        for group in GROUPS:
            log.add_group(*group)
        for k, row in enumerate(rows):
            log.write(*row)
            if k % 700 == 0:
                time.sleep(0.003)
    assert _complete(through)
    a, b = read_run_log(direct), read_run_log(through)
    assert a.metadata == b.metadata == metadata
    assert sorted(a.groups) == sorted(b.groups) == ["/a", "/b", "/c"]
    for topic, names, description in GROUPS:
        ga, gb = a.groups[topic], b.groups[topic]
        assert gb.field_names == ga.field_names == names
        assert gb.description == description
        assert gb.values.shape == (1500, len(names))
        np.testing.assert_array_equal(gb.times_s, ga.times_s)
        np.testing.assert_array_equal(gb.values, ga.values)   # NaN where NaN, bit for bit
    assert np.isnan(b.groups["/a"].values[3, 0]) and np.isnan(b.groups["/c"].values[5, -1])


def test_write_checks_like_incremental_run_log(tmp_path):
    log = ProcessRunLog(tmp_path / "x.mcap", {})
    try:
        log.add_group("/a", ["x_m"], "one")
        with pytest.raises(ValueError, match="already registered"):
            log.add_group("/a", ["y_m"], "again")          # refused by the writer
        with pytest.raises(ValueError):
            log.add_group("/bad", ["x_m", "x_m"], "twice")  # an invalid name list, ditto
        with pytest.raises(ValueError, match="list of strings"):
            log.add_group("/bad", "x_m", "a string")
        with pytest.raises(KeyError):
            log.write("/nope", 0.0, [1.0])
        with pytest.raises(ValueError, match="expected 1 values"):
            log.write("/a", 0.0, [1.0, 2.0])
        with pytest.raises(ValueError, match="finite"):
            log.write("/a", math.nan, [1.0])
        log.write("/a", 0.5, [2.0])                        # the refusals did no harm
    finally:
        log.close()
    assert log.closed
    g = read_run_log(tmp_path / "x.mcap").groups
    assert list(g) == ["/a"] and g["/a"].values.tolist() == [[2.0]]
    with pytest.raises(RuntimeError, match="closed"):
        log.write("/a", 1.0, [1.0])
    log.close()   # idempotent


CALLER = textwrap.dedent("""
    import sys, time
    from wdpr_hil.log.process_log import ProcessRunLog
    log = ProcessRunLog(sys.argv[1], {"role": "killed"}, batch_interval_s=3600.0,
                        batch_rows=10_000)
    log.add_group("/a", ["k"], "row index")
    for k in range(1000):
        log.write("/a", k * 1e-3, [k])
    log.flush()                      # rows 0-999 handed over
    for k in range(1000, 1500):      # rows 1000-1499 only buffered here
        log.write("/a", k * 1e-3, [k])
    print(log._process.pid, flush=True)
    time.sleep(600)
""")


def test_sigkilled_caller_leaves_a_closed_log_of_what_it_handed_over(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CALLER, str(path)], env=_env(),
                            stdout=subprocess.PIPE, text=True)
    try:
        writer_pid = int(proc.stdout.readline())
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        _wait_gone([writer_pid])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert _complete(path)   # the writer closed the file: summary and footer
    log = read_run_log(path)
    assert log.metadata == {"role": "killed"}
    assert log.groups["/a"].values[:, 0].tolist() == list(range(1000))


PACED_CALLER = textwrap.dedent("""
    import sys, time
    from wdpr_hil.log.process_log import ProcessRunLog
    log = ProcessRunLog(sys.argv[1], {})
    log.add_group("/t", ["wall_s"], "wall time since the start")
    t0 = time.time()
    print(log._process.pid, t0, flush=True)
    while True:                      # about 1 kHz, until killed
        log.write("/t", time.time() - t0, [0.0])
        time.sleep(0.001)
""")


def test_sigkilled_paced_caller_loses_at_most_the_last_0_2_s(tmp_path):
    path = tmp_path / "paced.mcap"
    proc = subprocess.Popen([sys.executable, "-c", PACED_CALLER, str(path)], env=_env(),
                            stdout=subprocess.PIPE, text=True)
    try:
        writer_pid, t0 = proc.stdout.readline().split()
        time.sleep(1.0)
        killed_at = time.time() - float(t0)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        _wait_gone([int(writer_pid)])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert _complete(path)
    times = read_run_log(path).groups["/t"].times_s
    assert times.size > 300
    assert killed_at - 0.2 <= times[-1] <= killed_at


def test_sigkilled_emulator_leaves_a_readable_log(tmp_path):
    # a paced emulator logs every period even with no host on its bus
    path = tmp_path / "rig_emulator.mcap"
    err_path = tmp_path / "emulator.err"
    with open(err_path, "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "wdpr_hil.cli.app", "emulate-rig", "--mode", "paced",
             "--can-interface", "virtual", "--can-channel", f"kill-{os.getpid()}",
             "--log", str(path)], cwd=ROOT, env=_env(), stdout=err, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while "waiting for the host" not in err_path.read_text():
            assert proc.poll() is None, err_path.read_text()
            assert time.monotonic() < deadline
            time.sleep(0.02)
        started = time.monotonic()
        children = psutil.Process(proc.pid).children()
        writers = [c.pid for c in children if "spawn_main" in " ".join(c.cmdline())]
        assert len(writers) == 1   # the log's writer process (beside multiprocessing's
        #                            resource tracker)
        time.sleep(1.5)
        ran_s = time.monotonic() - started
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        _wait_gone([c.pid for c in children])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert _complete(path)
    log = read_run_log(path)
    assert log.metadata["role"] == "rig emulator"
    timing = log.groups["/rig/timing"]
    status = log.groups["/rig/status"]
    assert timing.times_s.size == status.times_s.size
    # one row a period (1 ms) from the start until at most ~0.2 s before the kill
    # (the emulator's clock may run behind the wall clock, never ahead of it)
    assert ran_s - 0.2 - 0.15 <= timing.times_s[-1] <= ran_s + 0.05
    np.testing.assert_allclose(np.diff(status.values[:, -1]), 1.0)


def test_close_raises_the_writers_failure(tmp_path):
    path = tmp_path / "fails.mcap"
    log = ProcessRunLog(path, {}, batch_rows=10)
    log.add_group("/a", ["x_m"], "one")
    for k in range(20):
        log.write("/a", k * 1e-3, [k])
    log.flush()
    log.write("/a", -1.0, [0.0])   # a negative log time: the writer refuses it
    for k in range(50):            # after the failure: no harm to the caller, not written
        log.write("/a", 1.0 + k * 1e-3, [k])
    with pytest.raises(ValueError, match="log time"):
        log.close()
    assert log._process.exitcode == 1
    assert _complete(path)   # closed cleanly all the same, with the rows before
    assert read_run_log(path).groups["/a"].values[:, 0].tolist() == list(range(20))


def test_close_raises_when_the_writer_died(tmp_path):
    log = ProcessRunLog(tmp_path / "dies.mcap", {})
    log.add_group("/a", ["x_m"], "one")
    os.kill(log._process.pid, signal.SIGKILL)
    log._process.join(timeout=10)
    for k in range(300):   # hand-overs to a dead writer are dropped, not blocking
        log.write("/a", k * 1e-3, [k])
    with pytest.raises(RuntimeError, match="writer"):
        log.close()


def test_writer_that_cannot_open_the_file_fails_the_constructor(tmp_path):
    with pytest.raises(OSError):
        ProcessRunLog(tmp_path / "no" / "such" / "dir" / "x.mcap", {})


def test_writer_runs_below_the_caller(tmp_path):
    log = ProcessRunLog(tmp_path / "nice.mcap", {})
    try:
        writer = psutil.Process(log._process.pid)
        assert writer.nice() >= psutil.Process().nice() + 10 or writer.nice() == 19
        if hasattr(os, "SCHED_IDLE"):
            assert os.sched_getscheduler(writer.pid) == os.SCHED_IDLE
    finally:
        log.close()
