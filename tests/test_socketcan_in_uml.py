"""The SocketCAN cases of the HIL tests, on a real kernel vcan inside user-mode-linux.

This machine's kernel has no CAN, so CI gets its vcan from user-mode-linux
(``wdpr_hil.testing.uml_vcan``, installed by ``scripts/install.sh``): this test boots
it, brings up ``vcan0`` (mtu 72) and runs every test marked ``socketcan`` there
(the shared HIL body of ``test_hil.py`` over python-can's ``socketcan``
interface with the emulator as its own process, the candump capture, the
paced run), and passes only if all of them pass.  Where the host kernel has
vcan0 the same tests are collected and run directly, and this one is skipped.
"""

import re
import sys

import pytest

from hil_support import ROOT, VCAN_CHANNEL
from wdpr_hil.cli import app as cli
from wdpr_hil.testing.uml_vcan import host_has_vcan, run_in_uml, running_inside_uml

SOCKETCAN_MODULES = ["tests/test_hil.py", "tests/test_hil_capture.py", "tests/test_hil_paced.py"]
# socketcan cases: test_hil.py's 15 over socketcan, the capture, the paced run
EXPECTED_CASES = 18

pytestmark = pytest.mark.skipif(
    running_inside_uml() or host_has_vcan(VCAN_CHANNEL),
    reason="this kernel has vcan: the socketcan tests run natively here")


def test_socketcan_tests_pass_inside_user_mode_linux(tmp_path):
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
    command = [sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider",
               "-m", "socketcan", "--junitxml", str(tmp_path / "uml.xml"), *SOCKETCAN_MODULES]
    result = run_in_uml(command, cwd=ROOT, env={"WDPR_SIM_PITCH_RUN": str(sim)},
                        timeout_s=1200)
    print(result.output[-6000:])
    print(f"user-mode-linux: boot {result.boot_s:.1f} s, wall {result.wall_s:.1f} s")
    assert result.returncode == 0, result.output[-6000:]
    summary = result.output.strip().splitlines()[-1]
    passed = re.search(r"(\d+) passed", summary)
    assert passed and int(passed.group(1)) == EXPECTED_CASES, summary
    assert not re.search(r"failed|error|skipped|xfail", summary), summary
