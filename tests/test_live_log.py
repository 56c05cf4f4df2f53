"""The log written while the run goes on: same content as the whole-run writer, flat
memory, and what is left after a SIGKILL is a run log the report reads.

- the topics derived block by block are those of the whole run (the central
  differences of the disturbance to rounding: the blocks' spacing check of np.gradient);
- the summary judged block by block is the whole-run summary (criteria exactly; the RMS
  figures to rounding);
- a simulation and a HIL harness (against the rig emulator over python-can-remote)
  killed with SIGKILL at 5 s of a 10-s run each leave a log holding at least 4.8 s,
  judged as interrupted, that ``wdpr-hil report`` turns into a page; so does a
  harness killed together with its log writer (a cut, footer-less file);
- the harness's memory stays flat over a 14-s run.
"""

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.runs.live_log import BlockDeriver
from wdpr_hil.runs.outputs import signal_groups
from wdpr_hil.runs.record import load_run_record
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.runs.summary import SummaryAccumulator, summarize

ROOT = Path(__file__).resolve().parents[1]
# The disturbance's X_ddot by central differences: np.gradient picks its uniform-spacing
# formula when a block's sample times happen to be evenly spaced, the whole run's
# non-uniform one otherwise; the two differ by rounding.  |D| here is below 10 (N m,
# N m^2), so 1e-12 is a thousand ulps and far below any physical effect.
DISTURBANCE_ATOL = 1e-12
DERIVED_BY_DIFFERENCES = ("/disturbance/actual", "/disturbance/estimation_error")


@pytest.fixture(scope="module")
def pitch_run(rig):
    gains = load_gains(ROOT / "rigs/gains/designed_sampled.yaml")
    trajectory = load_trajectory(ROOT / "rigs/trajectories/pitch_sine.yaml")
    acceptance = load_acceptance(ROOT / "rigs/acceptance/paper_section6.yaml")
    result = run_simulation(rig, gains, trajectory, 1.5, acceptance, progress=None)
    return gains, trajectory, acceptance, result


def _blocks(result, sizes):
    """The run cut into consecutive blocks of the given sizes (the rest as one)."""
    edges = np.cumsum([0] + list(sizes))
    edges = [e for e in edges if e < len(result.times)] + [len(result.times)]
    for a, b in zip(edges[:-1], edges[1:]):
        yield result.times[a:b], {k: v[a:b] for k, v in result.signals.items()}


@pytest.mark.parametrize("sizes", [[100] * 20, [1, 1, 2, 500, 3, 1, 250], [1500]])
def test_blocks_give_the_topics_of_the_whole_run(rig, pitch_run, sizes):
    _, _, _, result = pitch_run
    whole = {g.topic: g for g in signal_groups(result, rig)}
    deriver = BlockDeriver(rig)
    parts = {}
    for times, signals in _blocks(result, sizes):
        for group in deriver.add(times, signals):
            parts.setdefault(group.topic, []).append(group)
    for group in deriver.finish():
        parts.setdefault(group.topic, []).append(group)
    assert set(parts) == set(whole)
    for topic, groups in parts.items():
        times = np.concatenate([g.times_s for g in groups])
        values = np.vstack([g.values for g in groups])
        assert_array_equal(times, whole[topic].times_s)   # every sample once, in order
        if topic in DERIVED_BY_DIFFERENCES:
            assert_allclose(values, whole[topic].values, rtol=0, atol=DISTURBANCE_ATOL)
        else:
            assert_array_equal(values, whole[topic].values)


def test_summary_judged_by_blocks_is_the_whole_run_summary(rig, pitch_run):
    gains, trajectory, acceptance, result = pitch_run
    whole = summarize(result, rig, gains, trajectory, acceptance, 1.5, "elastic")
    accumulator = SummaryAccumulator(rig, acceptance)
    for times, signals in _blocks(result, [7, 300, 1, 450]):
        accumulator.add_block(times, signals)
    by_blocks = accumulator.summary(result, gains, trajectory, acceptance, 1.5, "elastic")
    assert [c["value"] for c in by_blocks["criteria"]] == \
        [c["value"] for c in whole["criteria"]]
    assert by_blocks["pass"] == whole["pass"]
    for key in ("torque_abs_max_Nm", "tension_min_N", "tension_max_N",
                "torque_command_abs_max_Nm", "slack_wire_fraction",
                "tension_distribution_infeasible_fraction"):
        assert by_blocks[key] == whole[key], key
    # sums of squares per block, one pairwise sum for the whole run: equal to rounding
    for axis, value in whole["pose_error_rms"].items():
        assert_allclose(by_blocks["pose_error_rms"][axis], value, rtol=1e-12)


def _start_pitch_test(out, duration_s, extra=(), target="sim"):
    command = [sys.executable, "-m", "wdpr_hil.cli.app", "pitch-test", "--target", target,
               "--duration", str(duration_s), "--out", str(out), "--no-report",
               "--progress-every", "0.002", *extra]
    return subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _kill_at(process, t_kill, timeout_s=120.0):
    """SIGKILL ``process`` once its progress line reports run time >= t_kill; returns
    the run time it reported last and its descendants (the log writer) at that
    moment."""
    progress = re.compile(r"simulated\s+([0-9.]+)\s*/")
    deadline = time.monotonic() + timeout_s
    buffer = ""
    while time.monotonic() < deadline:
        chunk = process.stderr.read(1)
        if not chunk:
            pytest.fail(f"the run ended before t = {t_kill} s:\n{buffer[-2000:]}")
        buffer += chunk
        if chunk in "\r\n":
            found = progress.findall(buffer[-200:])
            if found and float(found[-1]) >= t_kill:
                children = psutil.Process(process.pid).children(recursive=True)
                process.send_signal(signal.SIGKILL)
                process.wait(30)
                return float(found[-1]), children
    process.kill()
    pytest.fail(f"no progress to t = {t_kill} s within {timeout_s} s:\n{buffer[-2000:]}")


def _logged_until(record):
    return max(float(g.times_s[-1]) for g in record.groups.values() if len(g.times_s))


def _report_reads(run_dir, tmp_path):
    done = subprocess.run([sys.executable, "-m", "wdpr_hil.cli.app", "report",
                           str(run_dir / "run.mcap"), "--out", str(tmp_path / "page")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "page" / "index.html").is_file()


def test_a_simulation_killed_at_5_s_leaves_a_log_of_at_least_4_8_s(tmp_path):
    out = tmp_path / "run"
    process = _start_pitch_test(out, 10)
    reached, writers = _kill_at(process, 5.0)
    assert writers, "the log is written by a process of its own"
    # the writer outlives the harness: it writes what it was handed, then ends
    _, alive = psutil.wait_procs(writers, timeout=120)
    assert not alive, f"log writer(s) still running: {alive}"
    record = load_run_record(out / "run.mcap")
    assert _logged_until(record) >= 4.8
    assert record.summary["stop_reason"].startswith("interrupted: the harness process ended")
    assert not record.complete() and not record.summary["pass"]
    # the writer judged what it had; the log's own signals agree with it
    assert record.criteria_disagreements() == []
    assert not (out / "summary.json").exists()   # the harness never got that far
    _report_reads(out, tmp_path)


def _free_loopback_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _wait_for_listener(port, emulator, timeout_s=120.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert emulator.poll() is None, "the emulator ended before its server listened"
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    pytest.fail(f"nothing listens on 127.0.0.1:{port}")


def test_a_hil_harness_killed_at_5_s_leaves_a_log_of_at_least_4_8_s(tmp_path):
    """The rig emulator and the harness as processes of their own over python-can-remote
    on the loopback address (lock-step: no watchdog of this shared machine's scheduling
    in the way); the harness is killed, the emulator sees its heartbeat stop."""
    port = _free_loopback_port()
    emulator = subprocess.Popen(
        [sys.executable, "-m", "wdpr_hil.cli.app", "emulate-rig", "--mode", "lockstep",
         "--can-interface", "virtual", "--can-channel", f"kill-test-{os.getpid()}",
         "--serve-remote", f"127.0.0.1:{port}", "--log", str(tmp_path / "rig.mcap"),
         "--once", "--idle-exit", "20"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_listener(port, emulator)
        out = tmp_path / "run"
        harness = _start_pitch_test(out, 10, target="hil", extra=[
            "--mode", "lockstep", "--can-interface", "remote",
            "--can-channel", f"ws://127.0.0.1:{port}/"])
        _, writers = _kill_at(harness, 5.0)
        _, alive = psutil.wait_procs(writers, timeout=120)
        assert not alive, f"log writer(s) still running: {alive}"
        record = load_run_record(out / "run.mcap")
        assert record.target == "hil" and record.has("/bus/link_status")
        assert _logged_until(record) >= 4.8
        assert record.summary["stop_reason"].startswith(
            "interrupted: the harness process ended")
        assert record.criteria_disagreements() == []
        _report_reads(out, tmp_path)
        assert emulator.wait(60) is not None   # it ends by itself: the host went silent
    finally:
        if emulator.poll() is None:
            emulator.terminate()
            emulator.wait(30)


def test_a_log_cut_with_its_writer_is_still_a_run_log(tmp_path):
    out = tmp_path / "run"
    process = _start_pitch_test(out, 10, extra=["--quiet"])
    harness = psutil.Process(process.pid)
    log = out / "run.mcap"
    deadline = time.monotonic() + 120
    # kill once the writer has written some chunks (it starts a second after the run)
    while not (log.is_file() and log.stat().st_size > 300_000):
        assert process.poll() is None and time.monotonic() < deadline, "the run ended"
        time.sleep(0.005)
    tree = [harness, *harness.children(recursive=True)]
    for member in tree:          # the whole process tree at once
        member.send_signal(signal.SIGKILL)
    psutil.wait_procs(tree, timeout=30)
    record = load_run_record(out / "run.mcap")
    assert record.summary["stop_reason"].startswith("cut: the log ends at t = ")
    assert record.summary["simulated_s"] == pytest.approx(_logged_until(record), abs=1e-9)
    assert record.summary["simulated_s"] > 0
    assert not record.complete()
    assert [c["id"] for c in record.summary["criteria"]][0] == "completed"
    _report_reads(out, tmp_path)


def test_the_harness_memory_stays_flat_while_its_log_grows(tmp_path):
    """A 14-s simulation: from 4 s of run time on, the harness's own memory (its unique
    set size: not the ring it shares with its writer, whose size is fixed) stays within
    15 MB (it keeps one block, not the run; before the live log its RSS grew by about
    13.5 MB a simulated second, 135 MB over those 10 s)."""
    out = tmp_path / "run"
    process = _start_pitch_test(out, 14)
    harness = psutil.Process(process.pid)
    progress = re.compile(r"simulated\s+([0-9.]+)\s*/")
    run_time = [0.0]

    def follow_progress():
        buffer = ""
        for chunk in iter(lambda: process.stderr.read(1), ""):
            buffer = (buffer + chunk)[-200:]
            found = progress.findall(buffer)
            if chunk in "\r\n" and found:
                run_time[0] = float(found[-1])

    reader = threading.Thread(target=follow_progress, daemon=True)
    reader.start()
    samples = []
    while process.poll() is None:
        try:
            samples.append((run_time[0], harness.memory_full_info().uss / 1e6))
        except psutil.NoSuchProcess:
            break
        time.sleep(0.01)
    assert process.wait(120) == 0
    reader.join(10)
    assert _logged_until(load_run_record(out / "run.mcap")) == pytest.approx(14.0)
    rss = np.array([r for t, r in samples if 4.0 <= t < 14.0])
    assert len(rss) >= 20, f"too few samples of the run: {samples}"
    assert rss.max() - rss.min() < 15.0, rss
