"""Numerics of the robot: kinematics, the nominal model, the plant and control kernels
(numba), the tension distribution, the offline Jacobian tables and the pose estimation
from the encoders.  No file format and no configuration lives here: the functions take
arrays and the typed objects of :mod:`wdpr_hil.config` by duck typing.

numba's on-disk cache (``cache=True``) checks only the source file of the function it
loads, not the modules that function calls: a cached control-law kernel would keep an
old, inlined kinematics kernel after ``kinematics.py`` changed.  So the cache folder is
keyed on the source of every compiled module of this package, and any change to any of
them recompiles.  It is set in numba's configuration (``numba.config.CACHE_DIR``) before
any kernel is decorated, never in the process environment; a ``NUMBA_CACHE_DIR`` of the
user's own wins.
"""

import hashlib
from pathlib import Path

import numba

from wdpr_hil import defaults

_COMPILED_MODULES = ("kinematics.py", "nominal_model.py", "plant_dynamics.py",
                     "drive_electronics.py",
                     "tension_distribution.py", "control_law.py", "jacobian_tables.py",
                     "pose_estimation.py", "turbulence.py", "aero_loads.py")


def numba_cache_dir():
    """Cache folder of the compiled kernels, keyed on the source of every compiled module.

    Returns
    -------
    pathlib.Path
        ``<wdpr_hil.defaults.cache_dir()>/numba-<digest>``.
    """
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _COMPILED_MODULES:
        digest.update((here / name).read_bytes())
    return defaults.cache_dir() / f"numba-{digest.hexdigest()[:16]}"


if not numba.config.CACHE_DIR:
    numba.config.CACHE_DIR = str(numba_cache_dir())
