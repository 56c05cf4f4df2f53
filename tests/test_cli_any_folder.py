"""The installed ``wdpr-hil`` works from any folder: bundled names, paths, exit codes.

Each command runs as a user runs it, the installed entry point in a fresh temporary
folder that holds none of the project's files.
"""

import json
import shutil
import hashlib
import subprocess

import pytest

from wdpr_hil import defaults

WDPR_HIL = shutil.which("wdpr-hil")  # scripts/install.sh installs it (pip install -e .)


def _wdpr_hil(cwd, *args, timeout=600):
    """Run the installed command in ``cwd``; returns the CompletedProcess."""
    assert WDPR_HIL is not None, "wdpr-hil is not on PATH: run scripts/install.sh"
    return subprocess.run([WDPR_HIL, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def test_the_command_is_installed():
    assert WDPR_HIL is not None, "the project's install step must put wdpr-hil on PATH"


def test_pitch_test_runs_from_an_empty_folder(tmp_path):
    done = _wdpr_hil(tmp_path, "pitch-test", "--target", "sim", "--duration", "0.5",
                     "--out", "p", "--quiet")
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert summary["simulated_s"] == pytest.approx(0.5)
    for name in ("run.mcap", "index.html"):
        assert (tmp_path / "p" / name).stat().st_size > 0
    bundled = defaults.bundled_dir()
    assert summary["trajectory"] == str(bundled / "trajectories" / "pitch_sine.yaml")
    # the run read the bundled files, not anything of the working folder
    assert summary["rig_sha256"] == hashlib.sha256(
        (bundled / "wind_tunnel_8w.yaml").read_bytes()).hexdigest()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p"]


def test_simulate_takes_a_bundled_trajectory_name(tmp_path):
    done = _wdpr_hil(tmp_path, "simulate", "--trajectory", "pitch_sine", "--duration", "0.3",
                     "--out", "s", "--quiet", "--no-report")
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "s" / "summary.json").read_text())["stop_reason"] == "completed"


def test_a_path_still_works_and_wins_over_a_bundled_name(tmp_path):
    """A file in the working folder named like a bundled one is the file given."""
    shutil.copy(defaults.bundled_dir() / "trajectories" / "pitch_sine.yaml",
                tmp_path / "pitch_sine")
    assert defaults.resolve_input("trajectory", tmp_path / "pitch_sine") == tmp_path / "pitch_sine"
    done = _wdpr_hil(tmp_path, "check-trajectory", "--trajectory", "pitch_sine", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["pass"] is True


@pytest.mark.parametrize("args, message", [
    (["simulate", "--trajectory", "pitch_sine", "--duration", "-1", "--out", "n"],
     "argument --duration: must be a number > 0, got -1"),
    (["simulate", "--trajectory", "pitch_sine", "--duration", "nan", "--out", "n"],
     "argument --duration: must be a number > 0, got nan"),
    (["simulate", "--trajectory", "no_such_trajectory", "--out", "n"],
     "no_such_trajectory: no such file, nor a bundled trajectory (bundled: pitch_sine"),
    (["pitch-test", "--rig", "no_such_rig", "--out", "n"],
     "nor a bundled rig (bundled: paper_assumptions, wind_tunnel_8w"),
    (["pitch-test", "--period", "0", "--out", "n"], "argument --period: must be a number > 0"),
    (["campaign", "--trajectory", "pitch_sine", "--samples", "0", "--out", "n"],
     "argument --samples: must be an integer >= 1, got 0"),
    (["emulate-rig", "--can-interface", "virtual", "--can-channel", "x", "--idle-exit", "-2"],
     "argument --idle-exit: must be a number > 0"),
    (["bus-load", "--period", "x"], "argument --period: expected a number > 0, got 'x'"),
    (["report", "no_such_run.mcap", "--out", "r"], "no_such_run.mcap: no such file or folder"),
])
def test_bad_arguments_exit_2_naming_the_option(tmp_path, args, message):
    done = _wdpr_hil(tmp_path, *args, timeout=120)
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert message in done.stderr
    assert not (tmp_path / "n").exists()


def test_a_bad_file_exits_2_naming_the_file_and_field(tmp_path):
    rig = tmp_path / "rig.yaml"
    text = (defaults.bundled_dir() / "wind_tunnel_8w.yaml").read_text()
    rig.write_text(text.replace("mass_kg:", "mass_kg: -1.0 #", 1))
    done = _wdpr_hil(tmp_path, "check-trajectory", "--rig", str(rig), "--trajectory", "pitch_sine",
                     timeout=120)
    assert done.returncode == 2, done.stderr
    assert f"{rig}: field 'platform.mass_kg'" in done.stderr
