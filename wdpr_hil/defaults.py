"""The bundled rig, gain, trajectory, acceptance and campaign files, and the defaults
of the command line, found from the installed package (never from the working folder).

A wheel carries the project's ``rigs/`` folder as ``wdpr_hil/bundled`` (see
``pyproject.toml``); an editable install or a checkout reads ``rigs/`` beside the
package.  Every ``--rig/--gains/--trajectory/--acceptance/--campaign/--bus`` option takes a
bundled name (``pitch_sine``) or a path: :func:`resolve_input`.
"""

import os
from pathlib import Path

# Kinds of input file -> their folder inside the bundled rigs folder.
BUNDLED_FOLDERS = {"rig": ".", "gains": "gains", "trajectory": "trajectories",
                   "program": "programs", "acceptance": "acceptance",
                   "campaign": "campaigns", "design": "design", "bus": "can", "aero": "aero",
                   "host_check": "host"}
# Kinds whose bundled names are looked up in the folders of other kinds too, in order: a
# desired motion (--trajectory) is a sine trajectory or a wind-tunnel test program.
ALSO_BUNDLED_AS = {"trajectory": ("program",)}

DEFAULT_RIG = "wind_tunnel_8w"                   # the paper's rig (Tables 1 and 2)
DEFAULT_GAINS = "designed_sampled"               # LMI-designed, sampled at 1 kHz
DEFAULT_ACCEPTANCE = "paper_section6"            # the paper's Section 6 bounds
PITCH_TRAJECTORY = "pitch_sine"                  # the single-DOF pitch test
DEFAULT_CAMPAIGN = "wind_tunnel_8w_uncertainty"  # the rig's uncertain parameters
DEFAULT_DESIGN_TARGETS = "sampled_loop"          # the rules of design-gains
DEFAULT_BUS = "imac_fd"                          # a rig file that names no bus: IMAC-style, CAN FD
DEFAULT_HOST_CHECK = "check_host"                # the rules of `wdpr-hil check-host`
# SCHED_FIFO priority scripts/paced_hil_native.sh gives both processes by default (its
# RT_PRIORITY; tests/test_check_host.py keeps the two equal): what check-host measures with.
PACED_REALTIME_PRIORITY = 10
# `wdpr-hil paper-simulation`: the paper's own simulation (Section 5, Figures 3-11)
PAPER_RIG = "paper_assumptions"                  # rigid bilateral wires, no Coulomb friction
PAPER_GAINS = "paper_simulation"                 # (J^T)^+, Table 2 where it runs at 1 kHz
PAPER_TRAJECTORY = "six_dof_sine"                # eq. (54)
PAPER_ACCEPTANCE = "paper_section5"              # the bounds of Figures 4, 6 and 8

_PACKAGE_DIR = Path(__file__).resolve().parent


def bundled_dir():
    """The folder of the bundled input files.

    Returns
    -------
    pathlib.Path
        ``wdpr_hil/bundled`` of an installed wheel, else the checkout's ``rigs/``.

    Raises
    ------
    FileNotFoundError
        Neither exists (a broken installation).
    """
    for candidate in (_PACKAGE_DIR / "bundled", _PACKAGE_DIR.parent / "rigs"):
        if (candidate / "gains").is_dir():
            return candidate
    raise FileNotFoundError(f"no bundled rig files beside {_PACKAGE_DIR}: reinstall wdpr-hil")


def _bundled_folders(kind):
    """The bundled folders a name of ``kind`` is looked up in, in order."""
    return [bundled_dir() / BUNDLED_FOLDERS[k] for k in (kind, *ALSO_BUNDLED_AS.get(kind, ()))]


def bundled_names(kind):
    """Names (file stems) of the bundled files of ``kind``, sorted (for ``"trajectory"``
    the test programs too)."""
    return sorted({stem for k in (kind, *ALSO_BUNDLED_AS.get(kind, ())) for stem in _stems(k)})


def resolve_input(kind, name_or_path):
    """The file an input option names.

    Parameters
    ----------
    kind : str
        One of :data:`BUNDLED_FOLDERS` (``"rig"``, ``"gains"``, ``"trajectory"``, ...).
    name_or_path : str or os.PathLike
        An existing file (relative to the working folder, or absolute), or the name of
        a bundled file of that kind, with or without ``.yaml``.  An existing file wins;
        a ``"trajectory"`` name is looked up among the sine trajectories, then among the
        test programs (``rigs/programs/``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileNotFoundError
        Neither a file nor a bundled name; the message lists the bundled names.
    """
    if kind not in BUNDLED_FOLDERS:
        raise ValueError(f"unknown kind of input file {kind!r}; one of {sorted(BUNDLED_FOLDERS)}")
    given = Path(name_or_path)
    if given.is_file():
        return given
    name = os.fspath(name_or_path)
    if given.name == name:  # a bare name: look it up among the bundled files
        stem = name[:-5] if name.endswith(".yaml") else name
        for folder in _bundled_folders(kind):
            bundled = folder / f"{stem}.yaml"
            if bundled.is_file():
                return bundled
    also = "".join(f"; bundled {other}s: {', '.join(_stems(other)) or 'none'}"
                   for other in ALSO_BUNDLED_AS.get(kind, ()))
    raise FileNotFoundError(
        f"{name}: no such file, nor a bundled {kind} "
        f"(bundled: {', '.join(_stems(kind)) or 'none'}{also})")


def _stems(kind):
    """Names (file stems) of the files of ``kind``'s own bundled folder, sorted."""
    return sorted(p.stem for p in (bundled_dir() / BUNDLED_FOLDERS[kind]).glob("*.yaml"))


def cache_dir():
    """The harness's per-user cache folder (numba kernels, Jacobian tables, the UML shim).

    Returns
    -------
    pathlib.Path
        ``$XDG_CACHE_HOME/wdpr-hil``, or ``~/.cache/wdpr-hil`` where XDG_CACHE_HOME is
        unset or empty (as the XDG base-directory specification says).
    """
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "wdpr-hil"


def table_cache_dir():
    """Folder of the Jacobian tables a HIL run builds on first use.

    Returns
    -------
    pathlib.Path
        ``<cache_dir()>/tables``.
    """
    return cache_dir() / "tables"
