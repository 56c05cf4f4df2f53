"""Tests of wdpr_hil.testing.uml_vcan that really boot user-mode-linux (no mocking).

Boots are shared: one guest runs CHECK_SCRIPT, which does several checks (vcan0 with
mtu 72, the heavy imports, a CAN FD and a classic round trip between two python-can
socketcan Buses, candump capturing them to a host folder) and prints a JSON report.
Other boots cover exit codes / environment / classic mtu, the timeout, and the CLI.
When the host kernel itself has vcan0 the same script also runs directly on the host.
"""

import io
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from wdpr_hil.testing import uml_vcan

ROOT = Path(__file__).resolve().parents[1]
CHECK_OK = 42

CHECK_SCRIPT = r'''
"""Runs inside the guest (or on a host with vcan0); prints one JSON report line."""
import json, os, signal, subprocess, sys, time
log_dir, channel, want_mtu = sys.argv[1], sys.argv[2], int(sys.argv[3])
report = {"guest_flag": os.environ.get("WDPR_UML_GUEST"), "cwd": os.getcwd()}
report["mtu"] = int(open(f"/sys/class/net/{channel}/mtu").read())
t = time.perf_counter()
import pydrake.systems.framework, numba, numpy, can
report["import_s"] = time.perf_counter() - t

rx = can.Bus(interface="socketcan", channel=channel, fd=True)
tx = can.Bus(interface="socketcan", channel=channel, fd=True)
log_path = os.path.join(log_dir, "candump.log")
dump = subprocess.Popen(["candump", "-L", channel], stdout=open(log_path, "w"))
# Wait until candump is listening: send probe frames until one shows up in its log.
probe = can.Message(arbitration_id=0x7FF, data=b"\xAA", is_extended_id=False)
deadline = time.monotonic() + 10
while time.monotonic() < deadline and "7FF#AA" not in open(log_path).read():
    tx.send(probe)
    time.sleep(0.05)
while rx.recv(0.05) is not None:  # drop the probes
    pass

fd = can.Message(arbitration_id=0x123, data=bytes(range(64)), is_fd=True,
                 bitrate_switch=True, is_extended_id=False)
t = time.perf_counter()
tx.send(fd)
got = rx.recv(2.0)
report["fd_rtt_s"] = time.perf_counter() - t
report["fd_ok"] = bool(got is not None and got.is_fd and got.arbitration_id == 0x123
                       and bytes(got.data) == bytes(range(64)) and got.bitrate_switch)

classic = can.Message(arbitration_id=0x1ABCDE, data=bytes([1, 2, 3, 4, 5, 6, 7, 8]),
                      is_extended_id=True)
tx.send(classic)
got = rx.recv(2.0)
report["classic_ok"] = bool(got is not None and not got.is_fd and got.is_extended_id
                            and got.arbitration_id == 0x1ABCDE
                            and bytes(got.data) == bytes(range(1, 9)))
time.sleep(0.2)
dump.send_signal(signal.SIGINT)
report["candump_rc"] = dump.wait(5)
rx.shutdown()
tx.shutdown()
report["mtu_ok"] = report["mtu"] == want_mtu
ok = all(report[k] for k in ("fd_ok", "classic_ok", "mtu_ok"))
print(json.dumps(report), flush=True)
sys.exit(42 if ok else 1)
'''


def _uml_pids_with(text: str) -> list[int]:
    """Host pids whose command line contains ``text``."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if text.encode() in Path(f"/proc/{entry}/cmdline").read_bytes():
                    pids.append(int(entry))
            except OSError:
                pass
    return pids


def _report(output: str) -> dict:
    """The JSON report line of CHECK_SCRIPT's output."""
    lines = [line for line in output.splitlines() if line.startswith("{")]
    assert lines, f"no JSON report in output:\n{output}"
    return json.loads(lines[-1])


def _assert_candump_log(path: Path) -> None:
    """candump -L wrote the FD frame (with BRS) and the extended classic frame."""
    log = path.read_text()
    fd_hex = bytes(range(64)).hex().upper()
    fd_line = re.search(r"^\(\d+\.\d+\) vcan0 123##([0-9A-F])" + fd_hex + "$", log, re.M)
    assert fd_line and int(fd_line.group(1), 16) & 0x1, log  # CANFD_BRS (FDF may be set too)
    assert re.search(r"^\(\d+\.\d+\) vcan0 001ABCDE#0102030405060708$", log, re.M), log


@pytest.fixture(scope="module")
def uml_ok():
    """Fail (not skip) if UML is not usable: the project's set-up installs it."""
    if uml_vcan.running_inside_uml():
        pytest.skip("already inside user-mode-linux")
    ok, why = uml_vcan.uml_available()
    assert ok, why


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """Point tempfile at a fresh folder so the test can see that run_in_uml cleans up."""
    runs = tmp_path / "runs"
    runs.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(runs))
    return runs


def test_round_trip_candump_and_imports_in_uml(uml_ok, tmp_path, private_tmp):
    """vcan0 (mtu 72), FD + classic round trip, candump log on the host, heavy imports."""
    script = tmp_path / "check.py"
    script.write_text(CHECK_SCRIPT)
    logs = tmp_path / "logs"
    logs.mkdir()
    stream = io.StringIO()
    result = uml_vcan.run_in_uml(["python3", str(script), str(logs), "vcan0", "72"],
                                 cwd=tmp_path, timeout_s=120, stream=stream)
    report = _report(result.output)
    print(f"\nUML boot {result.boot_s:.2f} s, wall {result.wall_s:.2f} s, imports "
          f"(pydrake, numba, numpy, can) {report['import_s']:.2f} s, "
          f"one FD send->recv {report['fd_rtt_s'] * 1e3:.2f} ms")
    assert result.returncode == CHECK_OK, result.output
    assert report["guest_flag"] == "1" and report["cwd"] == str(tmp_path)
    assert report["mtu"] == 72 and report["fd_ok"] and report["classic_ok"]
    assert stream.getvalue() == result.output  # streamed while running, nothing lost
    assert "Linux version" not in result.output  # no kernel chatter mixed in
    assert 0 < result.boot_s < result.wall_s
    _assert_candump_log(logs / "candump.log")
    assert list(private_tmp.iterdir()) == []  # the run folder was removed


def test_exit_code_env_and_classic_mtu(uml_ok, tmp_path, private_tmp):
    """A failing command's exit code comes back; env, cwd, two channels, no FD mtu."""
    cmd = ["sh", "-c", 'echo "v=$WDPR_TEST_VALUE pwd=$(pwd)"; '
                       "cat /sys/class/net/vcan0/mtu /sys/class/net/vcan1/mtu; "
                       "echo to-stderr >&2; exit 7"]
    result = uml_vcan.run_in_uml(cmd, cwd=tmp_path, env={"WDPR_TEST_VALUE": "a b"},
                                 channels=("vcan0", "vcan1"), fd_mtu=False, timeout_s=60)
    assert result.returncode == 7, result.output
    assert f"v=a b pwd={tmp_path}" in result.output
    assert result.output.split().count("16") == 2  # classic CAN mtu on both channels
    assert "to-stderr" in result.output
    assert list(private_tmp.iterdir()) == []


def test_timeout_kills_guest(uml_ok, tmp_path, private_tmp):
    """A hanging command is killed after timeout_s and reported with partial output."""
    stream = io.StringIO()
    t0 = time.monotonic()
    with pytest.raises(uml_vcan.UmlTimeoutError, match="timed out after 12 s") as info:
        uml_vcan.run_in_uml(["sh", "-c", "echo sleeping; sleep 1000"], cwd=tmp_path,
                            timeout_s=12, stream=stream)
    assert time.monotonic() - t0 < 25
    assert "sleeping" in info.value.result.output and "sleeping" in stream.getvalue()
    assert info.value.result.returncode < 0
    assert _uml_pids_with(info.value.umid) == []  # no UML process of ours left
    assert list(private_tmp.iterdir()) == []


def test_cli_propagates_exit_code(uml_ok, tmp_path):
    """python3 -m wdpr_hil.cli.uml_vcan -- CMD: streams output, exits with CMD's code."""
    proc = subprocess.run(
        [sys.executable, "-m", "wdpr_hil.cli.uml_vcan", "--timeout", "60", "--no-fd", "--",
         "sh", "-c", "cat /sys/class/net/vcan0/mtu; exit 5"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 5, proc.stderr
    assert proc.stdout.strip() == "16"


def test_missing_binary_is_a_clear_error(monkeypatch, tmp_path):
    """Without linux.uml, run_in_uml says what is missing and how to install it."""
    monkeypatch.setattr(uml_vcan, "find_uml_binary", lambda: None)
    ok, why = uml_vcan.uml_available()
    assert not ok and "install.sh" in why
    with pytest.raises(RuntimeError, match="linux.uml.*scripts/install.sh"):
        uml_vcan.run_in_uml(["true"], cwd=tmp_path)


def test_guest_setup_failure_is_a_clear_error(uml_ok, tmp_path, private_tmp):
    """A channel the guest cannot create stops the run with the guest's reason."""
    with pytest.raises(RuntimeError, match="set-up failed: ip link add vcan-name-too-long0"):
        uml_vcan.run_in_uml(["true"], cwd=tmp_path, channels=("vcan-name-too-long0",),
                            timeout_s=60)
    assert list(private_tmp.iterdir()) == []


@pytest.mark.skipif(not uml_vcan._host_xsave_is_large(), reason="small XSAVE area")
def test_without_shim_large_xsave_is_explained(uml_ok, tmp_path, monkeypatch):
    """This CPU needs the ptrace shim; without it the failed boot names the cause."""
    monkeypatch.setenv("WDPR_UML_NO_SHIM", "1")
    assert not uml_vcan.uml_available()[0]  # refused up front ...
    monkeypatch.setattr(uml_vcan, "_host_xsave_is_large", lambda: False)
    with pytest.raises(RuntimeError, match="XSAVE area(.|\n)*ptrace set fp regs failed"):
        uml_vcan.run_in_uml(["true"], cwd=tmp_path, timeout_s=60)  # ... and at boot


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie counts as ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def test_kill_tree_ends_our_tree_and_nothing_else():
    """The tree killer (psutil) ends the runner's process, its process group and a
    descendant that left the group (setsid), by pid; a process it did not start lives."""
    bystander = subprocess.Popen(["sleep", "1000"])  # ours too, but not in the tree
    tree = subprocess.Popen(["sh", "-c", "sleep 1000 & setsid sleep 1000 & wait"],
                            start_new_session=True)
    try:
        def groups():
            """Process groups of the tree's descendants (once both exist and setsid ran)."""
            try:
                return {os.getpgid(p.pid) for p in uml_vcan._descendants(tree.pid)}
            except ProcessLookupError:
                return set()

        deadline = time.monotonic() + 10
        while len(groups()) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        in_groups = groups()
        assert len(in_groups) == 2 and tree.pid in in_groups  # one left the tree's group
        grandchildren = [p.pid for p in uml_vcan._descendants(tree.pid)]
        assert len(grandchildren) == 2
        uml_vcan._kill_tree(tree)
        assert tree.returncode == -9
        assert not any(_alive(pid) for pid in grandchildren)
        assert bystander.poll() is None and _alive(bystander.pid)
    finally:
        for proc in (tree, bystander):
            proc.kill()
            proc.wait(10)
    assert uml_vcan._descendants(tree.pid) == []  # a pid that is gone: no descendants


def test_module_order_puts_dependencies_first():
    """can before can-raw and can-bcm, can-dev before vcan (from modules.dep)."""
    binary = uml_vcan.find_uml_binary()
    if binary is None:
        pytest.skip("linux.uml not installed")
    module_dir = uml_vcan.find_module_dir(uml_vcan._uml_version(binary))
    names = [uml_vcan._module_name(p) for p in uml_vcan.resolve_module_paths(module_dir)]
    assert set(names) >= {"can", "can_raw", "can_bcm", "vcan"}
    assert names.index("can") < names.index("can_raw")
    assert names.index("can") < names.index("can_bcm")
    if "can_dev" in names:
        assert names.index("can_dev") < names.index("vcan")


@pytest.mark.skipif(not uml_vcan.host_has_vcan(), reason="host kernel has no vcan0")
def test_round_trip_on_host_vcan(tmp_path):
    """Where the host kernel has vcan0, the same checks pass natively."""
    script = tmp_path / "check.py"
    script.write_text(CHECK_SCRIPT)
    mtu = int(Path("/sys/class/net/vcan0/mtu").read_text())
    if mtu != 72:
        pytest.skip("host vcan0 is not CAN FD (mtu 72)")
    proc = subprocess.run([sys.executable, str(script), str(tmp_path), "vcan0", "72"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == CHECK_OK, proc.stdout + proc.stderr
    _assert_candump_log(tmp_path / "candump.log")
