"""MotionProgram: a compiled wind-tunnel test program, the desired motion of a run.

It offers what the harness asks of every desired motion (the sine trajectories of
:mod:`wdpr_hil.config.trajectory` too): ``path``, ``name``, ``duration_s``,
``evaluate(t) -> (X, X_dot, X_ddot)``, ``sample(times)``, ``pose_range()``, ``holds`` and
``dynamic_pressure_Pa``; and, for the Diagram, ``pose``, the Drake
``PiecewisePolynomial`` (6 rows) that a C++ ``TrajectorySource`` evaluates.  The segment
table (``segments``) says what each span of run time is.

The pieces are kept as numpy arrays (:class:`wdpr_hil.model.motion_profiles.Pieces`): a
``PiecewisePolynomial`` does not pickle, and a run hands its trajectory to its log writer
process and a campaign to its Dask workers, so ``__getstate__`` drops the polynomials
and they are built again from the arrays on first use wherever the program goes.
"""

import dataclasses
import functools

import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from wdpr_hil.model.motion_profiles import Pieces, piece_extrema


@dataclasses.dataclass(frozen=True)
class ProgramSegment:
    """One row of a program's segment table.

    Attributes
    ----------
    number : int, the segment's number (from 0, as in the file's field names; the
        segments the compiler appended follow the file's)
    kind : str, ``move``, ``hold``, ``sweep``, ``oscillate`` or ``wind``
    start_s, end_s : float, run time, s
    description : str, what the segment does, in words
    appended : bool, added by the compiler (the program did not end at home with the wind
        off)
    """

    number: int
    kind: str
    start_s: float
    end_s: float
    description: str
    appended: bool = False


@dataclasses.dataclass(frozen=True)
class HoldPoint:
    """A hold of a program: where the balance averages.

    Attributes
    ----------
    index : int, the hold's place among the program's holds, from 0
    segment : int, the number of its segment
    start_s, end_s : float, the hold, run time s
    window_start_s, window_end_s : float, the averaging window (the last window_s of the
        hold), run time s
    pose : (6,) commanded pose, m and rad
    dynamic_pressure_Pa : float, the tunnel's q during the hold, Pa
    """

    index: int
    segment: int
    start_s: float
    end_s: float
    window_start_s: float
    window_end_s: float
    pose: np.ndarray
    dynamic_pressure_Pa: float


def piecewise_polynomial(pieces):
    """The Drake ``PiecewisePolynomial`` (rows x 1) of ``pieces``, starting at t = 0 s."""
    breaks = np.concatenate([[0.0], np.cumsum(pieces.durations)])
    matrices = [np.array([[Polynomial(row)] for row in piece]) for piece in pieces.coefficients]
    return PiecewisePolynomial(matrices, breaks.tolist())


@dataclasses.dataclass(frozen=True)
class MotionProgram:
    """A compiled test program (:func:`wdpr_hil.config.program_compiler.compile_program`).

    Attributes
    ----------
    path : str, the program file
    name : str
    description : str, the file's description and what the compiler appended
    rig_path : str, the rig file whose motion_limits it was compiled against
    pose_pieces : Pieces, X_d (6 rows, m and rad) from t = 0 s
    pressure_pieces : Pieces, q (1 row, Pa) from t = 0 s
    segments : tuple of ProgramSegment
    holds : tuple of HoldPoint
    hermite_error_bound : float, largest error of the oscillations' quintic Hermite pieces
        against their sines, rad (0 when the program has none)
    """

    path: str
    name: str
    description: str
    rig_path: str
    pose_pieces: Pieces
    pressure_pieces: Pieces
    segments: tuple
    holds: tuple
    hermite_error_bound: float

    def __getstate__(self):
        """The fields only (numpy arrays and plain values): the cached Drake polynomials
        (``pose``, ``dynamic_pressure_Pa``, the derivatives) do not pickle."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state):
        """Restore the fields; the polynomials are built again from ``pose_pieces`` and
        ``pressure_pieces`` on first use (frozen dataclass: set through ``__dict__``)."""
        self.__dict__.update(state)

    @property
    def duration_s(self):
        """Run time the program takes, s."""
        return self.pose_pieces.duration_s

    @functools.cached_property
    def pose(self):
        """X_d(t) as a Drake ``PiecewisePolynomial`` (6 rows: m and rad; t in s of run
        time from 0); C2 at every break.  Beyond its end it holds its end value (Drake
        clamps the time), at rest."""
        return piecewise_polynomial(self.pose_pieces)

    @functools.cached_property
    def dynamic_pressure_Pa(self):
        """The tunnel's dynamic pressure q(t) as a Drake ``PiecewisePolynomial`` (1 row, Pa;
        t in s of run time from 0): constant but for the wind segments' smoothstep ramps,
        so C2; 0 at the start and at the end."""
        return piecewise_polynomial(self.pressure_pieces)

    @functools.cached_property
    def _derivatives(self):
        """X_d_dot and X_d_ddot as PiecewisePolynomials, each the derivative of the one
        before (as ``TrajectorySource`` forms them)."""
        first = self.pose.derivative(1)
        return first, first.derivative(1)

    def evaluate(self, t):
        """(X_d, X_d_dot, X_d_ddot), each (6,), at run time t (s): m, rad and their rates."""
        first, second = self._derivatives
        return (self.pose.value(t)[:, 0], first.value(t)[:, 0],
                second.value(t)[:, 0])

    def sample(self, times):
        """Arrays (n, 6) of X_d, X_d_dot, X_d_ddot at ``times`` (s)."""
        times = np.asarray(times, dtype=float)
        return tuple(np.asarray(p.vector_values(times)).T.reshape(times.size, 6)
                     for p in (self.pose, *self._derivatives))

    def pose_range(self, duration_s=None):
        """(lowest, highest) (6,) pose over the pieces that start before ``duration_s``
        (s; default the program's duration), exact (extremes of the polynomials), m and
        rad."""
        starts = np.concatenate([[0.0], np.cumsum(self.pose_pieces.durations)[:-1]])
        end = self.duration_s if duration_s is None else float(duration_s)
        low, high = piece_extrema(self.pose_pieces, 0)
        used = starts < end
        used[0] = True
        return low[used].min(axis=0), high[used].max(axis=0)

    def pose_centre_and_amplitude(self):
        """(centre, amplitude) (6,): the middle and half of :meth:`pose_range`, m and rad."""
        low, high = self.pose_range()
        return 0.5 * (low + high), 0.5 * (high - low)
