"""Shared fixtures for the model tests.

``rig``  the shipped rig description (rigs/wind_tunnel_8w.yaml), loaded once.
``rng``  a seeded numpy Generator, fresh per test so results do not depend on
         test order.
"""

import json
import os
from pathlib import Path
import sys

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # allow running pytest from any directory
    sys.path.insert(0, str(ROOT))

from wdpr_hil.config.rig import load_rig  # noqa: E402

RIG_PATH = ROOT / "rigs" / "wind_tunnel_8w.yaml"


@pytest.fixture(scope="session")
def rig_path():
    """Path of the shipped rig file."""
    return RIG_PATH


@pytest.fixture(scope="session")
def rig():
    """The validated shipped rig (wdpr_hil.config.rig.Rig)."""
    return load_rig(RIG_PATH)


@pytest.fixture
def rng():
    """A seeded numpy random Generator (same numbers on every run)."""
    return np.random.default_rng(20240611)


# Set to "1" to collect the socketcan cases as on a kernel with vcan0, for
# ``pytest --collect-only -m socketcan``: test_socketcan_in_uml.py lists that way what the
# user-mode-linux guest must run (the cases cannot pass here: no vcan0).
COLLECT_SOCKETCAN_ENV = "WDPR_COLLECT_SOCKETCAN"


def _socketcan_collected():
    """True where this kernel has vcan0 (and vcan1..vcan3 for the CiA 402 bus of the
    shared HIL body), or where COLLECT_SOCKETCAN_ENV asks for it."""
    from hil_support import host_has_socketcan_channels
    return (os.environ.get(COLLECT_SOCKETCAN_ENV) == "1"
            or host_has_socketcan_channels())


def _hil_transports():
    """python-can's virtual bus always; SocketCAN where this kernel has vcan0."""
    socketcan = pytest.param("socketcan", marks=pytest.mark.socketcan)
    return ["virtual"] + ([socketcan] if _socketcan_collected() else [])


def pytest_generate_tests(metafunc):
    if "hil_transport" in metafunc.fixturenames:
        metafunc.parametrize("hil_transport", _hil_transports(), scope="module")
    # The IMAC-style faults whose outcome no transport can change (frames the emulator
    # drops or corrupts on purpose, an emergency stop, an encoder slip, a refused control
    # period, commands the harness stops sending): their logic lives in the harness and
    # the emulator, the same objects on every bus, so they run over the virtual bus only.
    # The faults that a real kernel bus can change (a frame the kernel may refuse, a peer
    # process killed, a host gone silent on the wire) and all the CiA 402 faults take
    # hil_transport and run over SocketCAN in the user-mode-linux guest as well, where
    # every case costs 20-50 s of the suite's time (a system call is a ptrace round trip).
    if "fault_logic_transport" in metafunc.fixturenames:
        metafunc.parametrize("fault_logic_transport", ["virtual"], scope="module")
    if "hil_bus" in metafunc.fixturenames:   # the shared HIL body: both profiles
        from hil_support import PITCH_BUSES
        metafunc.parametrize("hil_bus", PITCH_BUSES, scope="module")


def _socketcan_only_modules():
    """Modules that need a kernel vcan: collected only where one exists (elsewhere
    ``test_socketcan_in_uml.py`` runs them inside user-mode-linux)."""
    return [] if _socketcan_collected() else ["test_hil_capture.py", "test_hil_paced.py"]


collect_ignore = _socketcan_only_modules()


# ---------------------------------------------------------------------------------
# Short runs through the CLI, shared by the report tests (each writes its index.html)
# ---------------------------------------------------------------------------------
REPORT_RUN_S = 2.0  # long enough to pass the 1-s settle time of the criteria


def read_summary(run):
    """The ``summary.json`` of a run folder (dict)."""
    return json.loads((run / "summary.json").read_text())


def _cli_run(out, *args):
    from wdpr_hil.cli.app import main
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def sim_pitch_report_run(tmp_path_factory):
    """Folder of a 2-s simulated pitch test (summary.json, run.mcap, index.html)."""
    return _cli_run(tmp_path_factory.mktemp("report_sim_pitch"), "pitch-test", "--target",
                    "sim", "--duration", str(REPORT_RUN_S))


@pytest.fixture(scope="session")
def simulate_report_run(tmp_path_factory):
    """Folder of a 2-s ``simulate`` of the paper's six-DOF trajectory."""
    return _cli_run(tmp_path_factory.mktemp("report_simulate"), "simulate", "--trajectory",
                    "six_dof_sine", "--duration", str(REPORT_RUN_S))


@pytest.fixture(scope="session")
def hil_pitch_report_run(tmp_path_factory):
    """Folder of a 2-s lock-step HIL pitch test against the emulator on a virtual bus."""
    from hil_support import virtual_rig
    out = tmp_path_factory.mktemp("report_hil_pitch")
    with virtual_rig(RIG_PATH, out, "lockstep") as rig_handle:
        _cli_run(out, "pitch-test", "--target", "hil", "--mode", "lockstep", "--duration",
                 str(REPORT_RUN_S), "--can-interface", rig_handle.interface,
                 "--can-channel", rig_handle.channel)
    return out


# ---------------------------------------------------------------------------------
# Two workers (scripts/run_tests.sh: pytest-xdist, --dist loadgroup)
# ---------------------------------------------------------------------------------
# Tests that must share one worker, by module: the user-mode-linux boots (one guest at a
# time: two guests at once starve each other's lock-step loops of the host's ptrace
# round trips, measured), and test_hil.py, whose tests share the session's 10-s pitch
# runs (hil_support.shared_pitch_run).  xdist starts the groups with the most tests
# first, so each of these begins on a worker of its own while the other tests fill in.
XDIST_GROUPS = {"test_socketcan_in_uml.py": "user-mode-linux",
                "test_uml_vcan.py": "user-mode-linux",
                "test_hil.py": "shared-hil-pitch-runs"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        group = XDIST_GROUPS.get(item.path.name)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(name=group))
