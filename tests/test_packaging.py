"""The wheel holds every module of the checkout and the bundled input files, and an
installed copy finds those files from the package alone (no checkout beside it)."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The project's wheel, built as pip builds it (isolated build environment)."""
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w",
                    str(out), str(ROOT)], check=True, capture_output=True, timeout=300)
    (path,) = out.glob("wdpr_hil-*.whl")
    return path


def test_the_wheel_holds_every_module(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for package in ("wdpr_hil", "drake_systems"):
        for source in (ROOT / package).rglob("*.py"):
            assert source.relative_to(ROOT).as_posix() in names
    assert "wdpr_hil/report/templates/report.html" in names


def test_the_wheel_carries_rigs_as_the_bundled_files(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    bundled = {n.removeprefix("wdpr_hil/bundled/") for n in names
               if n.startswith("wdpr_hil/bundled/")}
    in_rigs = {p.relative_to(ROOT / "rigs").as_posix() for p in (ROOT / "rigs").rglob("*")
               if p.is_file() and "__pycache__" not in p.parts}
    assert bundled == in_rigs


def test_an_installed_copy_finds_its_bundled_files(wheel, tmp_path):
    target = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:  # a wheel is a zip laid out as site-packages
        z.extractall(target)
    code = ("from wdpr_hil import defaults; "
            "print(defaults.bundled_dir()); "
            "print(defaults.resolve_input('trajectory', 'pitch_sine')); "
            "print(defaults.resolve_input('rig', 'wind_tunnel_8w')); "
            "print(defaults.resolve_input('bus', defaults.DEFAULT_BUS))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True,
                         capture_output=True, text=True,
                         env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}).stdout.split()
    assert out == [str(target / "wdpr_hil" / "bundled"),
                   str(target / "wdpr_hil/bundled/trajectories/pitch_sine.yaml"),
                   str(target / "wdpr_hil/bundled/wind_tunnel_8w.yaml"),
                   str(target / "wdpr_hil/bundled/can/imac_fd.yaml")]
