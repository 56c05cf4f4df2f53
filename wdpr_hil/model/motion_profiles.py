"""Motion profiles of test programs as exact polynomial pieces.

Every profile here is a list of polynomial pieces in local time (each piece's own time
from 0 to its duration, as Drake's ``PiecewisePolynomial`` evaluates its segments), of
degree at most 5, so a whole program is one piecewise polynomial that is C2 at every
join (value, first and second derivative continuous):

* :func:`s_curve_pieces`: the rest-to-rest jerk-limited ("S-curve") profile of a path
  parameter from 0 to 1, seven phases of constant jerk (+J, 0, -J, 0, -J, 0, +J): cubic
  pieces, exact;
* :func:`smoothstep_pieces`: a quintic smoothstep ramp between two values (zero first
  and second derivative at both ends), exact;
* :func:`faded_sine_pieces`: ``A e(t) sin(omega t)`` with a smoothstep fade in and out
  ``e(t)``, approximated by quintic Hermite pieces (value, first and second derivative
  of the sine matched at every break, so C2 exactly at the breaks) with breaks dense
  enough for an error below a given tolerance (:func:`hermite_error_bound`);
* :func:`piece_extrema`: the exact smallest and largest value of any derivative of the
  pieces (roots of the next derivative), to check a program against its limits.

Units: time in s; values in the unit of the coordinate (m or rad, or Pa for the tunnel's
dynamic pressure), derivatives in that unit per s, s^2, s^3.
"""

import dataclasses
import math

import numpy as np

# Every piece is stored as a quintic: coefficients of t^0 .. t^5 (lower degrees padded).
DEGREE = 5
# A constant-jerk-free phase (constant acceleration, or cruise) shorter than this, s, is
# left out of an S-curve (rounding leaves such slivers where a limit is just reached); the
# distance it would have covered is absorbed by normalising the profile to end at 1.
SLIVER_S = 1e-9
# Largest |(t - a)^3 (t - b)^3| on [a, b] is (h / 2)^6; the Hermite remainder has 1 / 6!.
_HERMITE_REMAINDER = 1.0 / (math.factorial(6) * 2**6)
# Largest |d^k/dtau^k| of the quintic smoothstep 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1],
# k = 0..6 (k = 2: 10 / sqrt(3) at tau = 1/2 -+ 1/(2 sqrt 3); k = 3..5 at tau = 0 or 1).
SMOOTHSTEP_DERIVATIVE_MAX = (1.0, 1.875, 10.0 / math.sqrt(3.0), 60.0, 360.0, 720.0, 0.0)
# Coefficients (ascending) of the quintic smoothstep in tau = t / duration.
_SMOOTHSTEP = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])


@dataclasses.dataclass(frozen=True)
class Pieces:
    """Polynomial pieces one after the other.

    Attributes
    ----------
    durations : (n,) s, each > 0
    coefficients : (n, rows, DEGREE + 1) ascending powers of the piece's local time (s)
    """

    durations: np.ndarray
    coefficients: np.ndarray

    @property
    def rows(self):
        """Number of coordinates (rows) of each piece."""
        return self.coefficients.shape[1]

    @property
    def duration_s(self):
        """Total duration, s."""
        return float(np.sum(self.durations))

    def end_state(self):
        """(rows, 3): value, first and second derivative at the end of the last piece."""
        return derivatives_at(self.coefficients[-1], self.durations[-1], 2)


def concatenate(pieces):
    """One :class:`Pieces` of several, in order (same number of rows)."""
    return Pieces(np.concatenate([p.durations for p in pieces]),
                  np.concatenate([p.coefficients for p in pieces]))


def derivatives_at(coefficients, t, highest):
    """(rows, highest + 1): derivatives 0..highest of polynomials at local time t (s).

    Parameters
    ----------
    coefficients : (rows, DEGREE + 1) ascending
    t : float, s
    highest : int
    """
    c = np.asarray(coefficients, dtype=float)
    out = np.empty((c.shape[0], highest + 1))
    for k in range(highest + 1):
        out[:, k] = np.polynomial.polynomial.polyval(t, c.T)
        c = c[:, 1:] * np.arange(1, c.shape[1])
    return out


def _padded(coefficients):
    """(rows, DEGREE + 1) from (rows, <= DEGREE + 1) ascending coefficients."""
    c = np.atleast_2d(np.asarray(coefficients, dtype=float))
    return np.pad(c, ((0, 0), (0, DEGREE + 1 - c.shape[1])))


def constant_pieces(value, duration_s):
    """One piece holding ``value`` (rows,) for ``duration_s`` (s, > 0)."""
    value = np.atleast_1d(np.asarray(value, dtype=float))
    return Pieces(np.array([float(duration_s)]), _padded(value[:, None])[None])


# ------------------------------------------------------------------ S-curve

@dataclasses.dataclass(frozen=True)
class SCurve:
    """A rest-to-rest jerk-limited profile of a coordinate over ``distance``.

    Attributes
    ----------
    durations : (7,) s, the phases: jerk +J, constant acceleration, jerk -J, cruise,
        jerk -J, constant deceleration, jerk +J (zero-length phases 0)
    jerks : (7,) unit/s^3
    peak_rate : reached rate, unit/s (the rate limit when there is a cruise)
    peak_acceleration : reached acceleration, unit/s^2
    """

    durations: np.ndarray
    jerks: np.ndarray
    peak_rate: float
    peak_acceleration: float

    @property
    def duration_s(self):
        """Total time, s."""
        return float(np.sum(self.durations))

    @property
    def cruise_s(self):
        """Time at the peak rate (the 4th phase), s."""
        return float(self.durations[3])


def _acceleration_phase(rate, acceleration_max, jerk_max):
    """(jerk time, constant-acceleration time) s to go from rest to ``rate``."""
    if rate * jerk_max >= acceleration_max**2:
        return acceleration_max / jerk_max, rate / acceleration_max - acceleration_max / jerk_max
    return math.sqrt(rate / jerk_max), 0.0


def blend_distance(rate, acceleration_max, jerk_max):
    """Distance (unit) the jerk-limited blends from rest into ``rate`` (unit/s) and from it
    back to rest cover together: rate x (time of one blend), since a blend's rate curve
    is symmetric about half the rate."""
    t_jerk, t_acc = _acceleration_phase(rate, acceleration_max, jerk_max)
    return rate * (2 * t_jerk + t_acc)


def s_curve(distance, rate_max, acceleration_max, jerk_max):
    """The fastest rest-to-rest profile over ``distance`` within the limits.

    Parameters
    ----------
    distance : float > 0, unit (m, rad, or 1 for a path parameter)
    rate_max, acceleration_max, jerk_max : float > 0, unit/s, unit/s^2, unit/s^3

    Returns
    -------
    SCurve
        Cruises at ``rate_max`` if the distance allows it; otherwise its peak rate is
        the largest whose acceleration and deceleration fill the distance exactly (with a
        constant-acceleration phase if the acceleration limit is reached on the way).
    """
    D, V, A, J = (float(v) for v in (distance, rate_max, acceleration_max, jerk_max))
    if not (D > 0 and V > 0 and A > 0 and J > 0):
        raise ValueError(f"S-curve needs distance and limits > 0, got {D}, {V}, {A}, {J}")
    t_jerk, t_acc = _acceleration_phase(V, A, J)
    ramp_distance = blend_distance(V, A, J)
    if ramp_distance <= D:
        peak, t_cruise = V, (D - ramp_distance) / V
    else:
        t_cruise = 0.0
        if D >= 2 * A**3 / J**2:   # the acceleration limit is reached on the way
            peak = A / 2 * (-A / J + math.sqrt((A / J) ** 2 + 4 * D / A))
        else:
            peak = (D * D * J / 4) ** (1.0 / 3.0)
        t_jerk, t_acc = _acceleration_phase(peak, A, J)
    t_acc = 0.0 if t_acc < SLIVER_S else t_acc
    t_cruise = 0.0 if t_cruise < SLIVER_S else t_cruise
    durations = np.array([t_jerk, t_acc, t_jerk, t_cruise, t_jerk, t_acc, t_jerk])
    jerks = np.array([J, 0.0, -J, 0.0, -J, 0.0, J])
    return SCurve(durations, jerks, peak, J * t_jerk)


def s_curve_with_duration(distance, duration_s, rate_max, acceleration_max, jerk_max):
    """The rest-to-rest profile over ``distance`` that takes ``duration_s``: the
    acceleration and jerk limits as given, the cruise rate lowered until it fits.

    Returns
    -------
    SCurve, or None when even the fastest profile (:func:`s_curve`) takes longer.
    """
    fastest = s_curve(distance, rate_max, acceleration_max, jerk_max)
    if duration_s < fastest.duration_s * (1 - 1e-12):
        return None
    low, high = 0.0, fastest.peak_rate   # the profile's time falls as its rate rises
    for _ in range(200):
        middle = 0.5 * (low + high)
        if middle <= low or middle >= high:
            break
        if s_curve(distance, middle, acceleration_max, jerk_max).duration_s > duration_s:
            low = middle
        else:
            high = middle
    return s_curve(distance, high, acceleration_max, jerk_max)


def s_curve_pieces(profile):
    """The path parameter s(t) of ``profile`` scaled to run from 0 to 1, as cubic pieces
    (one row), its empty phases left out.

    Returns
    -------
    Pieces
        s = 0 at rest at the start, s = 1 at rest at the end (within rounding).
    """
    durations, rows = [], []
    s = v = a = 0.0
    for h, j in zip(profile.durations, profile.jerks):
        if h <= 0:
            continue
        durations.append(h)
        rows.append([s, v, a / 2, j / 6])
        s, v, a = s + v * h + a * h * h / 2 + j * h**3 / 6, v + a * h + j * h * h / 2, a + j * h
    coefficients = np.array([_padded(r) for r in rows]) / s   # normalised: ends at 1
    return Pieces(np.array(durations), coefficients)


def straight_line(start, delta, path):
    """Pieces of ``start + delta * s(t)`` for a one-row path parameter ``path``.

    Parameters
    ----------
    start, delta : (rows,) pose and displacement
    path : Pieces with one row (s from 0 to 1)
    """
    start, delta = np.asarray(start, dtype=float), np.asarray(delta, dtype=float)
    c = delta[None, :, None] * path.coefficients[:, :1, :]
    c[:, :, 0] += start
    return Pieces(path.durations.copy(), c)


def path_limits(delta, rate_max, acceleration_max, jerk_max):
    """Limits (rate, acceleration, jerk) of the path parameter s of a straight line:
    the lowest over the moving axes of limit_i / |delta_i| (1/s, 1/s^2, 1/s^3).

    Parameters
    ----------
    delta : (rows,) displacement, not all zero
    rate_max, acceleration_max, jerk_max : (rows,) per-axis limits > 0
    """
    moving = np.abs(np.asarray(delta, dtype=float)) > 0
    d = np.abs(np.asarray(delta, dtype=float)[moving])
    return tuple(float(np.min(np.asarray(lim, dtype=float)[moving] / d))
                 for lim in (rate_max, acceleration_max, jerk_max))


# --------------------------------------------------------------- smoothstep

def smoothstep_pieces(start, stop, duration_s):
    """One quintic piece from ``start`` to ``stop`` (floats) over ``duration_s`` (s > 0),
    with zero first and second derivatives at both ends."""
    h = float(duration_s)
    scaled = _SMOOTHSTEP / h ** np.arange(DEGREE + 1)
    c = start * np.eye(1, DEGREE + 1)[0] + (stop - start) * scaled
    return Pieces(np.array([h]), c[None, None, :])


def smoothstep_derivatives(tau):
    """(3, ...) value, d/dtau, d2/dtau2 of the quintic smoothstep at tau in [0, 1]."""
    tau = np.asarray(tau, dtype=float)
    return np.array([tau**3 * (10 - 15 * tau + 6 * tau**2),
                     30 * tau**2 * (1 - tau) ** 2,
                     60 * tau * (1 - tau) * (1 - 2 * tau)])


# ---------------------------------------------------------- faded sine

def faded_sine_derivatives(t, amplitude, omega, fade_s, duration_s):
    """(3, n): value and first two derivatives of ``amplitude e(t) sin(omega t)`` at
    times ``t`` (s) in [0, duration_s], with the envelope e the quintic smoothstep over
    the first and the last ``fade_s`` (s) and 1 between.

    Units: amplitude in the coordinate's unit, omega rad/s.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    rising = smoothstep_derivatives(np.clip(t / fade_s, 0.0, 1.0))
    falling = smoothstep_derivatives(np.clip((duration_s - t) / fade_s, 0.0, 1.0))
    falling[1] *= -1.0   # d/dt of S((T - t) / T_f) = -S'(.) / T_f
    e = np.where(t < 0.5 * duration_s, rising, falling) / np.array(
        [1.0, fade_s, fade_s * fade_s])[:, None]
    s, c = np.sin(omega * t), np.cos(omega * t)
    return amplitude * np.array([e[0] * s,
                                 e[1] * s + e[0] * omega * c,
                                 e[2] * s + 2 * e[1] * omega * c - e[0] * omega**2 * s])


def faded_sine_sixth_derivative_bound(amplitude, omega, fade_s):
    """Upper bound of |d^6/dt^6 (amplitude e(t) sin(omega t))| on a fade (unit/s^6), by
    Leibniz's rule: sum_k C(6, k) max|e^(k)| omega^(6-k) with max|e^(k)| =
    SMOOTHSTEP_DERIVATIVE_MAX[k] / fade_s^k.  Between the fades (e = 1) the bound is
    amplitude omega^6, the k = 0 term."""
    return abs(amplitude) * sum(math.comb(6, k) * SMOOTHSTEP_DERIVATIVE_MAX[k]
                                / fade_s**k * omega ** (6 - k) for k in range(7))


def hermite_error_bound(sixth_derivative_max, h):
    """Largest error of the quintic Hermite interpolant (value, first and second
    derivative matched at both ends) of a C6 function on a piece of length h (s):
    max|f^(6)| max|(t-a)^3 (t-b)^3| / 6! = max|f^(6)| h^6 / (6! 2^6)."""
    return sixth_derivative_max * h**6 * _HERMITE_REMAINDER


def quintic_hermite(left, right, h):
    """Coefficients (rows, 6) of the quintic matching value, first and second derivative
    ``left`` (rows, 3) at local time 0 and ``right`` (rows, 3) at h (s)."""
    p0, v0, a0 = np.asarray(left, dtype=float).T
    p1, v1, a1 = np.asarray(right, dtype=float).T
    dp = p1 - (p0 + v0 * h + a0 * h * h / 2)
    dv = v1 - (v0 + a0 * h)
    da = a1 - a0
    c3 = (20 * dp - 8 * dv * h + da * h * h) / (2 * h**3)
    c4 = (-30 * dp + 14 * dv * h - 2 * da * h * h) / (2 * h**4)
    c5 = (12 * dp - 6 * dv * h + da * h * h) / (2 * h**5)
    return np.stack([p0, v0, a0 / 2, c3, c4, c5], axis=-1)


def _hermite_of(derivatives_at_times, breaks):
    """Quintic Hermite pieces (one row) of a function given by ``derivatives_at_times``
    (times -> (3, n)) on the sorted ``breaks`` (s)."""
    d = derivatives_at_times(breaks)   # (3, n)
    h = np.diff(breaks)
    c = quintic_hermite(d[:, :-1].T, d[:, 1:].T, h)   # (n - 1, 6)
    return Pieces(h, c[:, None, :])


def faded_sine_pieces(amplitude, frequency_hz, cycles, fade_cycles, tolerance):
    """``amplitude e(t) sin(2 pi f t)`` over ``cycles`` periods with a smoothstep fade
    over ``fade_cycles`` periods at each end, as quintic Hermite pieces.

    The fades and the part between are cut into equal pieces of length h each, with h
    the largest for which :func:`hermite_error_bound` with the part's sixth-derivative
    bound (:func:`faded_sine_sixth_derivative_bound`; ``amplitude omega^6`` between the
    fades) is at most ``tolerance``.  The function is C-infinity inside each part (the
    envelope is only C2 where a fade meets the constant part, so a break is put there),
    so the bound holds on every piece.  Value, first and second derivative are the
    sine's exactly at every break: the pieces are C2, and start and end at rest.

    Parameters
    ----------
    amplitude : float, unit of the coordinate
    frequency_hz : float > 0
    cycles : float > 0, periods
    fade_cycles : float > 0, periods, 2 fade_cycles <= cycles
    tolerance : float > 0, largest error allowed, unit of the coordinate

    Returns
    -------
    pieces : Pieces (one row)
    error_bound : float, the largest error bound of any piece, unit of the coordinate
    """
    omega = 2 * math.pi * frequency_hz
    duration, fade = cycles / frequency_hz, fade_cycles / frequency_hz
    bounds = [faded_sine_sixth_derivative_bound(amplitude, omega, fade),
              abs(amplitude) * omega**6, faded_sine_sixth_derivative_bound(amplitude, omega, fade)]
    parts = [(0.0, fade), (fade, duration - fade), (duration - fade, duration)]
    breaks, worst = [np.array([0.0])], 0.0
    for (a, b), m6 in zip(parts, bounds):
        if b - a <= 0:
            continue
        h_max = (tolerance / (m6 * _HERMITE_REMAINDER)) ** (1 / 6) if m6 > 0 else b - a
        n = max(1, math.ceil((b - a) / h_max))
        breaks.append(np.linspace(a, b, n + 1)[1:])
        worst = max(worst, hermite_error_bound(m6, (b - a) / n))
    breaks = np.concatenate(breaks)
    breaks[-1] = duration
    return _hermite_of(lambda t: faded_sine_derivatives(t, amplitude, omega, fade, duration),
                       breaks), worst


# ------------------------------------------------------------------ extrema

def piece_extrema(pieces, order):
    """Exact lowest and highest value of derivative ``order`` of every piece and row.

    The extremes of a polynomial on [0, h] are at the ends or at real roots of its next
    derivative inside; rows whose derivative is constant need no roots.

    Returns
    -------
    low, high : (n, rows) unit/s^order
    """
    coefficients = pieces.coefficients
    P = np.polynomial.polynomial
    derivative = P.polyder(coefficients, order, axis=2) if order else coefficients
    # a derivative that is constant over its piece is its own extreme
    low, high = derivative[:, :, 0].copy(), derivative[:, :, 0].copy()
    for k, r in zip(*np.nonzero(np.any(derivative[:, :, 1:] != 0, axis=2))):
        h, c = pieces.durations[k], derivative[k, r]
        candidates = [0.0, h]
        roots = P.polyroots(np.trim_zeros(P.polyder(c), "b"))
        candidates.extend(roots.real[(np.abs(roots.imag) <= 1e-12 * max(h, 1.0))
                                     & (roots.real > 0) & (roots.real < h)])
        values = P.polyval(np.array(candidates), c)
        low[k, r], high[k, r] = values.min(), values.max()
    return low, high
