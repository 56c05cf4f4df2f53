"""The SocketCAN cases of the HIL tests, on a real kernel vcan inside user-mode-linux.

This machine's kernel has no CAN, so CI gets its vcan from user-mode-linux
(``wdpr_hil.testing.uml_vcan``, installed by ``scripts/install.sh``): this test boots
it, brings up ``vcan0`` (mtu 72; and vcan1..vcan3 for the CiA 402 bus of 4 channels,
``hil_support.socketcan_channels``) and runs every test marked ``socketcan`` there
(the shared HIL body of ``test_hil.py`` over python-can's ``socketcan``
interface with the emulator as its own process, the candump capture, the
paced run), and passes only if all of them pass.  Where the host kernel has
vcan0 the same tests are collected and run directly, and this one is skipped.

Which cases those are is not written down here: the test collects them on the host
(``pytest --collect-only -m socketcan``, with conftest's ``COLLECT_SOCKETCAN_ENV``
set so that the host collects them as a kernel with vcan0 would), runs their modules
in the guest, and requires the guest's JUnit report to hold exactly those cases, each
passed.  A new socketcan test is run and checked without an edit here.
"""

import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from conftest import COLLECT_SOCKETCAN_ENV
from hil_support import ROOT, host_has_socketcan_channels, socketcan_channels
from wdpr_hil.cli import app as cli
from wdpr_hil.testing.uml_vcan import run_in_uml, running_inside_uml

pytestmark = pytest.mark.skipif(
    running_inside_uml() or host_has_socketcan_channels(),
    reason="this kernel has vcan: the socketcan tests run natively here")


def collect_socketcan_cases():
    """Node ids (list of str) of every test marked ``socketcan`` under tests/, collected
    on this host as on a kernel with vcan0."""
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
         "-m", "socketcan", "tests"],
        cwd=ROOT, env={**os.environ, COLLECT_SOCKETCAN_ENV: "1"}, capture_output=True,
        text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return [line.strip() for line in done.stdout.splitlines() if "::" in line]


def junit_name(node_id):
    """(classname, name) that pytest's JUnit XML gives the case ``node_id``: the file's
    path dotted without ``.py``, then any class, and the function with its parameters."""
    path, bracket, params = node_id.partition("[")
    names = path.split("::")
    names[0] = re.sub(r"\.py$", "", names[0].replace("/", "."))
    return ".".join(names[:-1]), names[-1] + bracket + params


def junit_outcomes(path):
    """(classname, name) -> list of the outcomes ("passed", "failed", "error" or
    "skipped", which includes xfail) reported for that case in a JUnit XML report (a
    case whose teardown errs is reported twice)."""
    outcomes = {}
    for case in ET.parse(path).getroot().iter("testcase"):
        kinds = [child.tag for child in case if child.tag in ("failure", "error", "skipped")]
        outcome = {"failure": "failed", "error": "error", "skipped": "skipped"}.get(
            kinds[0] if kinds else None, "passed")
        outcomes.setdefault((case.get("classname"), case.get("name")), []).append(outcome)
    return outcomes


def test_junit_report_helpers(tmp_path):
    """The two helpers on a report written here, one case of each outcome."""
    report = tmp_path / "report.xml"
    report.write_text(
        '<testsuites><testsuite name="pytest">'
        '<testcase classname="tests.test_a" name="test_ok[socketcan]" time="1.0"/>'
        '<testcase classname="tests.test_a" name="test_bad"><failure message="x"/></testcase>'
        '<testcase classname="tests.test_b" name="test_xf"><skipped type="pytest.xfail"/>'
        '</testcase><testcase classname="tests.test_b" name="test_err"><error/></testcase>'
        '<testcase classname="tests.test_b" name="test_err"/>'
        '</testsuite></testsuites>')
    assert junit_outcomes(report) == {
        ("tests.test_a", "test_ok[socketcan]"): ["passed"],
        ("tests.test_a", "test_bad"): ["failed"],
        ("tests.test_b", "test_xf"): ["skipped"],
        ("tests.test_b", "test_err"): ["error", "passed"]}
    assert junit_name("tests/test_a.py::test_ok[socketcan]") == ("tests.test_a",
                                                                "test_ok[socketcan]")
    assert junit_name("tests/test_hil.py::test_fault_emergency_stop[socketcan]") == (
        "tests.test_hil", "test_fault_emergency_stop[socketcan]")
    assert junit_name("tests/test_hil_paced.py::test_paced_hil_pitch_test_keeps_real_time") \
        == ("tests.test_hil_paced", "test_paced_hil_pitch_test_keeps_real_time")
    assert junit_name("tests/sub/test_a.py::TestB::test_c[x.y-1]") == (
        "tests.sub.test_a.TestB", "test_c[x.y-1]")


def test_socketcan_tests_pass_inside_user_mode_linux(tmp_path):
    expected = collect_socketcan_cases()
    # both ways a case becomes socketcan-only: the [socketcan] transport of the shared
    # HIL body, and modules that the host without vcan does not collect at all
    assert any(case.endswith("[socketcan]") for case in expected), expected
    assert any("[" not in case for case in expected), expected
    modules = sorted({case.split("::")[0] for case in expected})
    # the simulated pitch test they compare with, run here (a guest is about 10x slower
    # at anything that makes system calls), and a short run with the Jacobian table the
    # HIL runs use, which builds it and compiles the tabulated kernels here too
    sim = tmp_path / "sim_pitch"
    assert cli.main(["pitch-test", "--target", "sim", "--out", str(sim), "--quiet",
                     "--no-report"]) == 0
    table = tmp_path / "pitch_table.npz"
    assert cli.main(["tables", "build", "--rig", str(ROOT / "rigs" / "wind_tunnel_8w.yaml"),
                     "--trajectory", str(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"),
                     "--out", str(table)]) == 0
    assert cli.main(["pitch-test", "--target", "sim", "--duration", "0.05", "--quiet",
                     "--no-report", "--jacobian-table", str(table),
                     "--out", str(tmp_path / "warm")]) == 0
    report = tmp_path / "uml.xml"
    # --durations: each guest case's time in the output (printed below), where the
    # suite's time goes
    command = [sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider",
               "-m", "socketcan", "--durations=0", "--junitxml", str(report), *modules]
    result = run_in_uml(command, cwd=ROOT, env={"WDPR_SIM_PITCH_RUN": str(sim)},
                        timeout_s=1200, channels=socketcan_channels())
    print(result.output[-6000:])
    print(f"user-mode-linux: boot {result.boot_s:.1f} s, wall {result.wall_s:.1f} s")
    assert result.returncode == 0, result.output[-6000:]
    ran = junit_outcomes(report)
    wanted = {junit_name(case): case for case in expected}
    missing = sorted(case for key, case in wanted.items() if key not in ran)
    extra = sorted(f"{c}::{n}" for c, n in set(ran) - set(wanted))
    assert not missing and not extra, f"not run in the guest: {missing}; not expected: {extra}"
    not_passed = {wanted[key]: outcome for key, outcome in ran.items() if outcome != ["passed"]}
    assert not not_passed, not_passed
    print(f"{len(ran)} socketcan cases passed in the guest (collected on the host: "
          f"{len(expected)})")
