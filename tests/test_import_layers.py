"""The package's layers: each imports only those below it, and no module cycle.

The rule and the checker are :mod:`wdpr_hil.testing.import_layers`; the graph is read
from the source with ast (function-level imports included), so a lazy import of a
higher layer fails here as well as one at the top of a module.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from wdpr_hil.testing import import_layers as L

ROOT = Path(__file__).resolve().parents[1]
TOP_LEVEL_MODULE_LIMIT = 10  # the ceiling on wdpr_hil/*.py


def test_the_package_keeps_its_layers():
    assert L.check_import_layers(ROOT) == []


def test_every_module_is_in_a_layer():
    modules, _ = L.import_edges(ROOT)
    assert len(modules) > 60
    for name in modules:
        L.layer_of(name)  # raises for a module outside every layer


def test_top_level_of_wdpr_hil_is_small():
    top = sorted(p.name for p in (ROOT / "wdpr_hil").glob("*.py"))
    assert len(top) <= TOP_LEVEL_MODULE_LIMIT, top


@pytest.fixture
def tree_copy(tmp_path):
    """A copy of the two packages' sources, to plant bad imports in."""
    for package in L.PACKAGES:
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    assert L.check_import_layers(tmp_path) == []
    return tmp_path


def _append(path, text):
    path.write_text(path.read_text() + "\n\n" + text + "\n")


def test_a_planted_cycle_fails(tree_copy):
    # control_law imports kinematics; a lazy import back closes a cycle within one layer
    _append(tree_copy / "wdpr_hil/model/kinematics.py",
            "def _planted():\n    from wdpr_hil.model import control_law  # noqa: F401")
    problems = L.check_import_layers(tree_copy)
    assert len(problems) == 1, problems
    assert problems[0].startswith("import cycle: ")
    cycle = problems[0].removeprefix("import cycle: ").split(" -> ")
    assert cycle[0] == cycle[-1]
    assert {"wdpr_hil.model.kinematics", "wdpr_hil.model.control_law"} <= set(cycle)


def test_a_planted_upward_import_fails(tree_copy):
    _append(tree_copy / "wdpr_hil/can/protocol.py",
            "def _planted():\n    import drake_systems.can_bridge  # noqa: F401")
    problems = L.check_import_layers(tree_copy)
    assert any("wdpr_hil.can.protocol imports drake_systems.can_bridge (layer drake_systems "
               "is above layer wdpr_hil.can)" in p for p in problems), problems


def test_a_planted_sibling_import_fails(tree_copy):
    _append(tree_copy / "wdpr_hil/log/mcap_log.py",
            "from wdpr_hil.can.protocol import ImacProtocol  # noqa: F401")
    problems = L.check_import_layers(tree_copy)
    assert any("layer wdpr_hil.can is beside layer wdpr_hil.log" in p for p in problems), problems


def test_from_package_import_module_counts_as_that_module(tree_copy):
    _append(tree_copy / "wdpr_hil/config/gains.py",
            "def _planted():\n    from wdpr_hil.runs import summary  # noqa: F401")
    problems = L.check_import_layers(tree_copy)
    assert any("wdpr_hil.config.gains imports wdpr_hil.runs.summary" in p for p in problems)


def _loaded_modules(statement):
    """The modules loaded in a fresh interpreter after ``statement``."""
    code = f"import sys\n{statement}\nprint('\\n'.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, cwd=ROOT).stdout
    return set(out.split())


def test_the_can_link_and_the_reports_load_no_drake_system():
    """The CAN link runs without pydrake, and a report needs none of the Diagram."""
    loaded = _loaded_modules("import wdpr_hil.can.host_link")
    assert not any(m.startswith(("pydrake", "drake_systems")) for m in loaded)
    loaded = _loaded_modules("import wdpr_hil.report.run_page, wdpr_hil.report.compare")
    assert not any(m.startswith("drake_systems") for m in loaded)


def test_importing_the_package_leaves_the_environment_alone():
    code = ("import os; before = dict(os.environ); import wdpr_hil, wdpr_hil.model.kinematics;"
            " assert dict(os.environ) == before, set(os.environ) ^ set(before)")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
