"""One loader for every desired motion: a sine trajectory file
(``rigs/trajectories/*.yaml``, :mod:`wdpr_hil.config.trajectory`) or a wind-tunnel test
program (``rigs/programs/*.yaml``, :mod:`wdpr_hil.config.program_file`), told apart by
their keys.  A program is compiled against the rig it is flown on (its motion_limits);
a sine file needs none.
"""

from pathlib import Path

from wdpr_hil.config.loading import ConfigError, load_raw
from wdpr_hil.config.program_compiler import compile_program
from wdpr_hil.config.program_file import read_program
from wdpr_hil.config.rig import Rig, load_rig
from wdpr_hil.config.trajectory import load_trajectory

# The keys that make a file a sine trajectory, and the key that makes it a program.
SINE_KEYS = ("offset", "amplitude", "omega_rad_s", "phase_rad")
PROGRAM_KEY = "segments"


def desired_motion_kind(path):
    """``"sine"`` or ``"program"``: the kind of a desired-motion file, by its keys.

    Raises
    ------
    ConfigError
        No such file, not YAML, or neither kind (naming the file).
    """
    raw = load_raw(path)
    keys = set(raw) if isinstance(raw, dict) else set()
    if PROGRAM_KEY in keys:
        return "program"
    if keys & set(SINE_KEYS):
        return "sine"
    raise ConfigError(path, "<top>", "neither a sine trajectory (fields "
                      + ", ".join(SINE_KEYS) + f") nor a test program (field {PROGRAM_KEY})")


def load_desired_motion(path, rig):
    """Load a sine trajectory or a test program.

    Parameters
    ----------
    path : str or os.PathLike
    rig : wdpr_hil.config.rig.Rig, or a rig file (str or os.PathLike)
        The rig a program is compiled for (its ``motion_limits`` and home pose); a command
        that has not loaded its rig yet may pass the rig file.  A sine file ignores it.

    Returns
    -------
    wdpr_hil.config.trajectory.Trajectory or wdpr_hil.config.motion_program.MotionProgram
        Both give ``path``, ``name``, ``duration_s``, ``evaluate(t)``, ``sample(times)``,
        ``pose_range()``, ``holds`` and ``dynamic_pressure_Pa``.

    Raises
    ------
    ConfigError
        A file of neither kind, a bad file, a program the rig cannot fly, or a rig without
        motion_limits (naming the file, the field and for a program the segment).
    """
    path = Path(path)
    if desired_motion_kind(path) == "sine":
        return load_trajectory(path)
    config = read_program(path)
    if not isinstance(rig, Rig):
        rig = load_rig(rig)
    return compile_program(path, config, rig)
