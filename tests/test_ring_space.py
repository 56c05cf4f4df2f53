"""Hosts with little or no /dev/shm: the log rings go where there is room, reserved up
front, and a run never dies of SIGBUS (issue 21, item 8).

A ring on tmpfs is a sparse file: created larger than the folder's free space, it maps
fine and its process dies of SIGBUS when the ring first writes a page tmpfs cannot give
(a 100-s pitch test on Docker's 64 MB /dev/shm died so at 58.6 s, without a summary).
The small folder here is a real tmpfs of a few MiB where this host lets the test mount
one (CI runs as root); elsewhere its free space is faked through
``ring_space.folder_space`` (the folder then only looks full: the reservation on the
real disk would succeed, so the fake covers the choice of folder, the mounted tmpfs the
reservation itself).  The rings are made small through the seams
(``live_log.RING_BYTES``), so a pitch test of a few seconds outlasts its ring.
"""

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import uuid
from pathlib import Path

import numpy as np
import pytest

from wdpr_hil.cli import app as cli
from wdpr_hil.cli.exit_codes import EXIT_HOST_UNFIT
from wdpr_hil.errors import HostResourceError
from wdpr_hil.log import ring_space
from wdpr_hil.log.mcap_log import read_run_log
from wdpr_hil.log.shared_ring import SharedRing

ROOT = Path(__file__).resolve().parents[1]
MiB = 1 << 20


def _env(**extra):
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in
                                                      [os.environ.get("PYTHONPATH")] if p])
    return env


@pytest.fixture
def small_folder(tmp_path, monkeypatch):
    """make(size_bytes) -> a folder that holds ``size_bytes``: a tmpfs mounted there when
    permitted, else a folder whose free space ``ring_space.folder_space`` says is that
    (then ``make.fakes[folder]`` is that size, for a run in another process)."""
    mounted = []

    def make(size_bytes):
        folder = tmp_path / f"small-{len(mounted)}"
        folder.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_bytes}", "tmpfs",
                               str(folder)], capture_output=True)
        if done.returncode == 0:
            mounted.append(folder)
            return folder
        make.fakes[folder] = size_bytes
        monkeypatch.setattr(ring_space, "folder_space", _faked_space(dict(make.fakes)))
        return folder

    make.fakes = {}
    yield make
    for folder in mounted:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def _faked_space(fakes, real=ring_space.folder_space):
    """A ``folder_space`` that says each folder of ``fakes`` (folder -> bytes) holds that
    much, free and in all."""
    def space(path):
        for folder, size in fakes.items():
            if Path(path).resolve().is_relative_to(Path(folder).resolve()):
                return size, size
        return real(path)
    return space


def _fill_every_page(ring):
    """Write messages through ``ring`` until every byte of it was written twice (each page
    touched: a sparse file without room would SIGBUS here) and read them back."""
    consumer = SharedRing.open(ring.path)
    payload = bytes(range(256)) * (ring.capacity // 1024)
    for k in range(8):
        ring.put(payload[k:], timeout_s=0)
        assert consumer.get_all() == [payload[k:]]
    consumer.close()


def test_a_ring_too_large_for_shm_goes_to_the_temp_folder(small_folder, tmp_path,
                                                          monkeypatch):
    shm = small_folder(MiB)
    monkeypatch.setattr(ring_space, "SHM_FOLDER", str(shm))
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    ring = SharedRing.create(2 * MiB, MiB // 4, "the test's ring")
    try:
        assert Path(ring.path).parent == temp and ring.capacity == 2 * MiB
        assert os.stat(ring.path).st_blocks * 512 >= 2 * MiB    # reserved, not sparse
        assert f"{shm} has 1.0 MiB free of 1.0 MiB" in ring.note
        assert f"the test's ring needs 2.0 MiB: it is a file in {temp} instead" in ring.note
        _fill_every_page(ring)
    finally:
        ring.unlink()
        ring.close()


def test_without_room_anywhere_a_smaller_ring_with_back_pressure(small_folder, monkeypatch):
    shm = small_folder(2 * MiB)
    monkeypatch.setattr(ring_space, "SHM_FOLDER", str(shm))
    monkeypatch.setattr(tempfile, "tempdir", str(shm))   # TMPDIR on the same tmpfs
    ring = SharedRing.create(4 * MiB, MiB // 4, "the test's ring")
    try:
        # half of the free space, in whole pages, less the ring's header
        assert MiB // 4 <= ring.capacity <= MiB
        assert Path(ring.path).parent == shm
        assert "the test's ring needs 4.0 MiB: a ring of" in ring.note
        assert "waits for the log writer whenever that ring is full" in ring.note
        _fill_every_page(ring)
    finally:
        ring.unlink()
        ring.close()


def test_no_room_at_all_is_refused_naming_the_folders(small_folder, monkeypatch):
    shm = small_folder(MiB)
    monkeypatch.setattr(ring_space, "SHM_FOLDER", str(shm))
    monkeypatch.setattr(tempfile, "tempdir", str(shm))
    before = set(os.listdir(shm))
    with pytest.raises(HostResourceError) as refused:
        SharedRing.create(4 * MiB, 2 * MiB, "the test's ring")
    text = str(refused.value)
    assert "no room for the test's ring: it needs 4.0 MiB (at least 2.0 MiB)" in text
    assert f"{shm} has 1.0 MiB free of 1.0 MiB" in text and "--shm-size" in text
    assert set(os.listdir(shm)) == before     # no file left behind


def test_a_missing_shm_folder_is_named_and_the_temp_folder_used(tmp_path, monkeypatch):
    missing = tmp_path / "no-dev-shm"
    monkeypatch.setattr(ring_space, "SHM_FOLDER", str(missing))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    ring = SharedRing.create(MiB, MiB, "the test's ring")
    try:
        assert Path(ring.path).parent == tmp_path
        assert ring.note.startswith(f"{missing} is missing; the test's ring needs 1.0 MiB")
        _fill_every_page(ring)
    finally:
        ring.unlink()
        ring.close()


# A run in a process of its own (a SIGBUS would kill the test's interpreter), with the
# seams set: the folder standing for /dev/shm, the run log's ring, and, with
# "no-semaphores", every multiprocessing SemLock failing as without /dev/shm.
_DRIVER = textwrap.dedent("""
    import json, sys
    settings = json.loads(sys.argv[1])
    from wdpr_hil.log import ring_space
    from wdpr_hil.runs import live_log
    ring_space.SHM_FOLDER = settings["shm"]
    if settings["fake_free"] is not None:
        sys.path.insert(0, settings["tests"])
        from test_ring_space import _faked_space
        ring_space.folder_space = _faked_space({settings["shm"]: settings["fake_free"]})
    live_log.RING_BYTES = settings["ring_bytes"]
    live_log.RING_MIN_BYTES = settings["ring_min_bytes"]
    if settings["no_semaphores"]:
        import multiprocessing.synchronize

        def no_semaphores(*args, **kwargs):
            raise FileNotFoundError(2, "No such file or directory")
        multiprocessing.synchronize.SemLock.__init__ = no_semaphores
    from wdpr_hil.cli import app
    sys.exit(app.main(sys.argv[2:]))
""")


def _pitch_test(tmp_path, shm, duration_s, ring_bytes, ring_min_bytes, no_semaphores=False,
                temp=None, fake_free=None):
    out = tmp_path / "run"
    settings = json.dumps({"shm": str(shm), "ring_bytes": ring_bytes,
                           "ring_min_bytes": ring_min_bytes, "no_semaphores": no_semaphores,
                           "fake_free": fake_free, "tests": str(ROOT / "tests")})
    done = subprocess.run(
        [sys.executable, "-c", _DRIVER, settings, "pitch-test", "--duration", repr(duration_s),
         "--out", str(out), "--quiet", "--no-report"],
        capture_output=True, text=True, timeout=600,
        env=_env(TMPDIR=str(temp or tmp_path)))
    return done, out


def test_pitch_test_longer_than_its_ring_on_a_small_shm_completes(small_folder, tmp_path):
    """The run log's ring (asked 4 MiB) on a 2-MiB "/dev/shm" with the temp folder on it
    too: a ring of at most 1 MiB, which 3 s of a 1-kHz run (about 3.5 MB of blocks) fill
    several times; the run waits for its writer and ends with its summary and log."""
    shm = small_folder(2 * MiB)
    duration = 3.0
    done, out = _pitch_test(tmp_path, shm, duration, 4 * MiB, MiB // 4, temp=shm,
                            fake_free=small_folder.fakes.get(shm))
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Bus error" not in done.stderr and done.returncode != -7
    assert f"{shm} has 2.0 MiB free of 2.0 MiB" in done.stderr
    assert "the run log's ring needs 4.0 MiB: a ring of" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "completed"
    assert summary["simulated_s"] == pytest.approx(duration, abs=2e-3)
    log = read_run_log(out / "run.mcap")
    pose = log.groups["/pose_error"]
    # every period of the run is in the log: the ring wrapped, nothing was lost
    np.testing.assert_allclose(np.diff(pose.times_s), 1e-3, atol=1e-9)
    assert pose.times_s[-1] >= duration - 2e-3
    written = sum(v.values.nbytes for v in log.groups.values())
    assert written > 2 * MiB    # more than the tmpfs could have held


def test_pitch_test_without_dev_shm_or_semaphores_completes(tmp_path):
    """No /dev/shm at all (the folder missing, and every SemLock failing with the bare
    [Errno 2] a guest without /dev/shm gives): the ring is a file in the temp folder,
    the run says so and completes."""
    missing = tmp_path / "no-dev-shm"
    done, out = _pitch_test(tmp_path, missing, 0.5, 2 * MiB, MiB, no_semaphores=True)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"{missing} is missing; the run log's ring needs 2.0 MiB: it is a file in " \
           f"{tmp_path} instead" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "completed"


def test_pitch_test_with_no_room_for_its_ring_is_refused_before_the_run(small_folder,
                                                                        tmp_path,
                                                                        monkeypatch, capsys):
    shm = small_folder(MiB)
    monkeypatch.setattr(ring_space, "SHM_FOLDER", str(shm))
    monkeypatch.setattr(tempfile, "tempdir", str(shm))
    out = tmp_path / "run"
    code = cli.main(["pitch-test", "--duration", "0.1", "--out", str(out), "--quiet",
                     "--no-report"])
    assert code == EXIT_HOST_UNFIT
    err = capsys.readouterr().err
    assert "wdpr-hil: refused: no room for the run log's ring: it needs 64.0 MiB" in err
    assert f"{shm} has 1.0 MiB free of 1.0 MiB" in err
    assert "Errno" not in err and "Traceback" not in err
    assert not (out / "run.mcap").exists() and not (out / "summary.json").exists()


def test_emulator_log_without_dev_shm_or_semaphores(tmp_path, monkeypatch, capsys):
    """``emulate-rig`` on a host without /dev/shm: its log writer (ProcessRunLog) needs no
    SemLock, its ring is a file in the temp folder; it serves, idles out and leaves a
    complete log."""
    import multiprocessing.synchronize

    def no_semaphores(*args, **kwargs):
        raise FileNotFoundError(2, "No such file or directory")
    monkeypatch.setattr(multiprocessing.synchronize.SemLock, "__init__", no_semaphores)
    missing = tmp_path / "no-dev-shm"
    monkeypatch.setattr(ring_space, "SHM_FOLDER", str(missing))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    log = tmp_path / "rig_emulator.mcap"
    code = cli.main(["emulate-rig", "--can-interface", "virtual", "--can-channel",
                     uuid.uuid4().hex, "--log", str(log), "--idle-exit", "1"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"{missing} is missing" in err and "Errno" not in err
    assert log.read_bytes().endswith(b"\x89MCAP0\r\n")    # closed: summary and footer
    assert "/rig/status" in read_run_log(log).groups
