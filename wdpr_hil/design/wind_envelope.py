"""The wind envelope: for each attitude, the highest dynamic pressure the rig carries.

At a held attitude the wires must supply the static wrench ``-w_g - w_e(X, q)``
(:mod:`wdpr_hil.design.wrench_feasibility`); the max-margin LP gives the best tension
margin s*(q) of that wrench.  The envelope at that attitude is the highest q with
``s*(q_peak) >= margin`` where ``q_peak = gust_factor * q`` is the peak the tunnel's
turbulence reaches (its 3-sigma), and ``margin`` the tension margin the rig file asks of
a wind-on program: the pre-flight check refuses a program whose loads leave less, so a
program inside the envelope passes it and one above it does not.

The search scans q on a grid up to ``q_max`` (one block LP for every angle and grid
value), then bisects between the last q that holds and the first that does not to
``resolution``: an envelope that is not monotone in q (a load that first relieves a
wire, then overloads another) is found at its first crossing, the conservative one.
"""

import dataclasses

import numpy as np

from wdpr_hil.design.wrench_feasibility import (max_margin_tensions, sample_kinematics,
                                                static_wrench, wires_at_bounds)

# Grid points of the first scan in [0, q_max].
SCAN_POINTS = 41
AXIS_INDEX = {"x": 0, "y": 1, "z": 2, "roll": 3, "pitch": 4, "yaw": 5}


@dataclasses.dataclass(frozen=True)
class WindEnvelope:
    """The envelope along one axis.

    Attributes
    ----------
    axis : str, the swept pose axis ("pitch", "yaw", ...)
    angles_rad : (k,) the attitudes (or positions, m) of the sweep
    q_max_Pa : (k,) the highest mean dynamic pressure held with the margin, Pa (0 where
        the rig cannot hold the model even with the wind off; ``q_limit_Pa`` where the
        search limit was reached: at least that)
    limited : (k,) bool, the search limit was reached
    binding_wires : list of k lists of 1-based wires at their bounds at the envelope
    margin_N : the tension margin asked, N
    gust_factor : the peak-to-mean ratio of q used
    q_limit_Pa : the search's upper limit, Pa
    """

    axis: str
    angles_rad: np.ndarray
    q_max_Pa: np.ndarray
    limited: np.ndarray
    binding_wires: list
    margin_N: float
    gust_factor: float
    q_limit_Pa: float

    def at(self, angle_rad):
        """The envelope's q at an angle inside the sweep (linear between points), Pa."""
        return float(np.interp(angle_rad, self.angles_rad, self.q_max_Pa))

    def lowest(self):
        """(q, angle) of the lowest point of the envelope, Pa and rad."""
        k = int(np.argmin(self.q_max_Pa))
        return float(self.q_max_Pa[k]), float(self.angles_rad[k])


def gust_factor(intensity, sigmas=3.0):
    """Peak-to-mean ratio of the dynamic pressure under longitudinal turbulence of
    intensity ``intensity`` (sigma_u / V): ``(1 + sigmas * intensity)^2``."""
    return (1.0 + sigmas * float(intensity)) ** 2


def _margins(rig, X, q, wrench_at):
    """LP margins (n,) N, tensions (n, 8) N of poses X (n, 6) at dynamic pressures q (n,)."""
    kin = sample_kinematics(rig, X, np.zeros_like(X))
    w = np.array([static_wrench(rig, wrench_at(X[k], q[k])) for k in range(len(q))])
    solution = max_margin_tensions(kin.J, w, rig.tension_min_N, rig.tension_max_N)
    return solution.margin_N, solution.tensions_N


def wind_envelope(rig, wrench_at, axis, angles_rad, margin_N, q_limit_Pa, resolution_Pa=1.0,
                  peak_factor=1.0, base_pose=None):
    """The wind envelope along ``axis`` (see the module docstring).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    wrench_at : callable ``(X (6,), q Pa) -> (6,)`` the aerodynamic wrench [f; m about P]
        in W (N, N m) on the model held at pose X in a flow of dynamic pressure q
    axis : one of :data:`AXIS_INDEX`
    angles_rad : (k,) values of that axis, rad (m for x, y, z)
    margin_N : tension margin the wires must keep, N
    q_limit_Pa : highest q searched, Pa
    resolution_Pa : bisection resolution, Pa
    peak_factor : peak-to-mean ratio of q (:func:`gust_factor`)
    base_pose : (6,) the pose the other axes hold (default the rig's home pose)
    """
    if axis not in AXIS_INDEX:
        raise ValueError(f"axis must be one of {sorted(AXIS_INDEX)}, got {axis!r}")
    if not (q_limit_Pa > 0 and resolution_Pa > 0 and peak_factor >= 1.0):
        raise ValueError("q_limit_Pa and resolution_Pa must be > 0 and peak_factor >= 1")
    angles = np.asarray(angles_rad, dtype=float)
    poses = np.tile(rig.home_pose if base_pose is None else base_pose, (len(angles), 1))
    poses[:, AXIS_INDEX[axis]] = angles
    grid = np.linspace(0.0, q_limit_Pa, SCAN_POINTS)
    X = np.repeat(poses, len(grid), axis=0)
    q = np.tile(grid, len(angles))
    holds = np.asarray(_margins(rig, X, peak_factor * q, wrench_at)[0] >= margin_N)
    holds = holds.reshape(len(angles), len(grid))
    # last grid q that holds before the first that does not (-1: not even wind off)
    first_fail = np.where(holds.all(axis=1), len(grid), np.argmin(holds, axis=1))
    lo = np.where(first_fail > 0, grid[np.maximum(first_fail - 1, 0)], 0.0)
    hi = np.where(first_fail < len(grid), grid[np.minimum(first_fail, len(grid) - 1)], np.inf)
    search = (first_fail > 0) & (first_fail < len(grid))
    while search.any() and np.max((hi - lo)[search]) > resolution_Pa:
        mid = 0.5 * (lo + hi)
        k = np.flatnonzero(search)
        ok = _margins(rig, poses[k], peak_factor * mid[k], wrench_at)[0] >= margin_N
        lo[k[ok]], hi[k[~ok]] = mid[k[ok]], mid[k[~ok]]
    q_env = np.where(first_fail == 0, 0.0, lo)
    limited = first_fail == len(grid)
    margins, tensions = _margins(rig, poses, peak_factor * q_env, wrench_at)
    binding = []
    for k in range(len(angles)):
        lower, upper = wires_at_bounds(tensions[k], margins[k], rig.tension_min_N,
                                       rig.tension_max_N)
        binding.append(sorted(i + 1 for i in lower + upper))
    return WindEnvelope(axis=axis, angles_rad=angles, q_max_Pa=q_env, limited=limited,
                        binding_wires=binding, margin_N=float(margin_N),
                        gust_factor=float(peak_factor), q_limit_Pa=float(q_limit_Pa))
