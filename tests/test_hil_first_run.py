"""A first HIL run on a fresh machine (issue 21, item 5).

On a fresh machine ``scripts/paced_hil_native.sh`` used to fail its first run: the
harness connected to the emulator, then compiled its numba kernels while warming up
its Diagram (35 s measured in a fresh cache), and the emulator, seeing no frame for
its 30-s idle exit, ended (or, with a longer one, the rig faulted COMMAND_TIMEOUT
behind the backlog of frames a python-can-remote server had queued).  The missing
Jacobian table also read like an error ("not a readable Jacobian table ([Errno 2] No
such file or directory ...)").  Now the table is built before anything is opened (by
``tables build --if-missing`` before the script starts the emulator, or by the run),
saying it is a first run, and the harness warms its Diagram up before it opens the
bus.  The table cache is pointed at ``tmp_path`` through ``defaults.table_cache_dir``
(not XDG_CACHE_HOME: that would move the numba cache as well, and every kernel would
compile again).
"""

import json

import pytest

from hil_support import ROOT, rig_file_variant, virtual_rig
from wdpr_hil import defaults
from wdpr_hil.cli import app as cli
from wdpr_hil.runs import hil, hil_link

FIRST_RUN = "building the table (first run for this rig and trajectory)"


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty Jacobian table cache (the folder does not exist yet)."""
    folder = tmp_path / "cache" / "tables"
    monkeypatch.setattr(defaults, "table_cache_dir", lambda: folder)
    return folder


def test_first_table_build_in_a_fresh_cache_says_so(fresh_cache, tmp_path, capsys):
    assert cli.main(["tables", "build", "--if-missing"]) == 0
    err = capsys.readouterr().err
    table = fresh_cache / "wind_tunnel_8w__pitch_sine.npz"
    assert f"wdpr-hil: {FIRST_RUN}: {table}" in err
    assert "Errno" not in err and "not a readable" not in err
    assert table.is_file()
    stamp = table.stat().st_mtime_ns
    # the second time the table is there: loaded, not built
    assert cli.main(["tables", "build", "--if-missing"]) == 0
    assert "building" not in capsys.readouterr().err
    assert table.stat().st_mtime_ns == stamp
    # a table made for another rig file (of the same rig name: the same path) is built
    # again, saying why (not a first run)
    other = rig_file_variant(tmp_path, preflight={"max_jacobian_condition_number": 1e3})
    assert cli.main(["tables", "build", "--if-missing", "--rig", str(other)]) == 0
    assert "building the table again (" in capsys.readouterr().err
    assert cli.main(["tables", "build", "--if-missing"]) == 0
    err = capsys.readouterr().err
    assert "building the table again (" in err and "was built for rig" in err
    assert FIRST_RUN not in err


def test_first_hil_run_with_a_fresh_cache_enables_and_completes(fresh_cache, tmp_path,
                                                                monkeypatch, capsys):
    """The pitch test over the virtual bus with no table yet: it builds the table, warms
    its Diagram up (every first call) before it opens the bus, then connects, enables
    and completes."""
    events = []
    real_warm_up, real_open_link = hil.warm_up, hil_link.open_link

    def warm_up(*args, **kwargs):
        events.append("warm-up")
        return real_warm_up(*args, **kwargs)

    def open_link(*args, **kwargs):
        events.append("bus opened")
        return real_open_link(*args, **kwargs)
    monkeypatch.setattr(hil, "warm_up", warm_up)
    monkeypatch.setattr(hil_link, "open_link", open_link)
    out = tmp_path / "out"
    with virtual_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml", tmp_path, "lockstep") as rig:
        code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep",
                         "--duration", "0.3", "--can-interface", rig.interface,
                         "--can-channel", rig.channel, "--out", str(out), "--quiet",
                         "--no-report"])
        assert rig.wait(30)
    err = capsys.readouterr().err
    assert code == 0, err
    assert FIRST_RUN in err and "Errno" not in err
    assert (fresh_cache / "wind_tunnel_8w__pitch_sine.npz").is_file()
    # the first calls (a minute of compiling on a fresh machine) before the bus is open;
    # after the connect only the run's own Diagram is warmed up
    assert events == ["warm-up", "bus opened", "warm-up"]
    assert "drives enabled" in rig.output() and "FAULT" not in rig.output()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "completed"
    assert summary["jacobian_table"] == str(fresh_cache / "wind_tunnel_8w__pitch_sine.npz")
