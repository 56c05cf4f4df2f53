"""Desired trajectories: schema of ``rigs/trajectories/*.yaml`` and evaluation.

A trajectory is a sum of per-axis sines about an offset,
``X_d(t) = offset + amplitude * sin(omega t + phase)``, optionally faded in
with a smooth ramp (quintic smoothstep on the amplitude) over ``ramp_s``.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from wdpr_hil.config.loading import ConfigError, load_typed, require_shape

# Sampling of pose_range: at most this step (s), and at least SAMPLES_PER_PERIOD samples
# per period of the fastest axis (the Jacobian tables' margin covers what lies between).
SAMPLE_STEP_S = 1e-3
SAMPLES_PER_PERIOD = 200


@dataclasses.dataclass
class TrajectoryConfig:
    # Name of the trajectory.
    name: str = ""
    # Pose about which the axes oscillate (x, y, z m; roll, pitch, yaw rad).
    offset: list[float] = dataclasses.field(default_factory=list)
    # Amplitude per axis, m and rad.
    amplitude: list[float] = dataclasses.field(default_factory=list)
    # Angular frequency per axis, rad/s.
    omega_rad_s: list[float] = dataclasses.field(default_factory=list)
    # Phase per axis, rad.
    phase_rad: list[float] = dataclasses.field(default_factory=list)
    # Duration of a smooth fade-in of the amplitude, s (0: start abruptly, as the paper).
    ramp_s: float = 0.0
    # Default run duration, s.
    duration_s: float = 10.0


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A validated sine trajectory; call :meth:`evaluate`."""

    path: str
    name: str
    offset: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    ramp_s: float
    duration_s: float

    def evaluate(self, t):
        """Return (X_d, X_d_dot, X_d_ddot), each (6,), at time t (s)."""
        arg = self.omega * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        a = self.amplitude
        x, xd, xdd = a * s, a * self.omega * c, -a * self.omega**2 * s
        if self.ramp_s > 0 and t < self.ramp_s:
            tau = t / self.ramp_s
            r = tau**3 * (10 - 15 * tau + 6 * tau**2)
            rd = 30 * tau**2 * (1 - tau)**2 / self.ramp_s
            rdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / self.ramp_s**2
            x, xd, xdd = r * x, r * xd + rd * x, r * xdd + 2 * rd * xd + rdd * x
        return self.offset + x, xd, xdd

    def sample(self, times):
        """Arrays (n, 6) of X_d, X_d_dot, X_d_ddot at ``times`` (s)."""
        out = [self.evaluate(t) for t in np.asarray(times, dtype=float)]
        return tuple(np.array([o[k] for o in out]) for k in range(3))

    def pose_range(self, duration_s=None):
        """(lowest, highest) (6,) pose over 0 .. ``duration_s`` (s; default the
        trajectory's), m and rad: sampled at most every SAMPLE_STEP_S and at least
        SAMPLES_PER_PERIOD times per period of the fastest axis."""
        duration = self.duration_s if duration_s is None else float(duration_s)
        omega_max = float(np.max(np.abs(self.omega)))
        step = SAMPLE_STEP_S
        if omega_max > 0:
            step = min(step, 2 * math.pi / omega_max / SAMPLES_PER_PERIOD)
        n = int(math.ceil(duration / step)) + 1
        X, _, _ = self.sample(np.linspace(0.0, duration, n))
        return X.min(axis=0), X.max(axis=0)

    def pose_centre_and_amplitude(self):
        """(centre, amplitude) (6,): the pose the sine moves about and how far, m and rad
        (its offset and |amplitude|)."""
        return self.offset, np.abs(self.amplitude)

    @property
    def holds(self):
        """A sine trajectory holds nowhere: () (a test program's are HoldPoints)."""
        return ()

    @property
    def dynamic_pressure_Pa(self):
        """The tunnel's dynamic pressure, Pa, as a 1-row Drake PiecewisePolynomial: 0 (a
        sine trajectory runs with the wind off, as the paper)."""
        return PiecewisePolynomial(np.zeros((1, 1)))


def load_trajectory(path) -> Trajectory:
    """Load and validate a trajectory file; errors name file and field."""
    path = Path(path)
    c = load_typed(path, TrajectoryConfig)
    arrays = {f: require_shape(path, f, getattr(c, f), (6,))
              for f in ("offset", "amplitude", "omega_rad_s", "phase_rad")}
    if c.ramp_s < 0 or not np.isfinite(c.ramp_s):
        raise ConfigError(path, "ramp_s", "must be finite and >= 0")
    if not c.duration_s > 0:
        raise ConfigError(path, "duration_s", "must be > 0")
    return Trajectory(path=str(path), name=c.name, offset=arrays["offset"],
                      amplitude=arrays["amplitude"], omega=arrays["omega_rad_s"],
                      phase=arrays["phase_rad"], ramp_s=float(c.ramp_s),
                      duration_s=float(c.duration_s))
