"""Closest distance between 3-D line segments, vectorised over any batch shape.

The clamped method of Ericson, *Real-Time Collision Detection* (2005),
section 5.1.9: segment 1 is ``P(s) = p1 + s d1`` and segment 2 is
``Q(t) = p2 + t d2`` with ``s, t`` in [0, 1], ``d1 = q1 - p1``, ``d2 = q2 - p2``.
The squared distance ``|P(s) - Q(t)|^2`` is a convex quadratic on the unit
square; its minimiser is found by

1. the closest points of the two infinite lines, ``s`` clamped to [0, 1]
   (``s = 0`` when the lines are parallel: any ``s`` is then a minimiser
   of the line problem),
2. ``t`` of the point of line 2 closest to ``P(s)``,
3. if that ``t`` is outside [0, 1], ``t`` clamped and ``s`` recomputed as the
   point of segment 1 closest to ``Q(t)`` (clamped).

Degenerate segments (points) are handled separately: both points, or a
point against a segment (the projection of the point, clamped).

"Degenerate" and "parallel" are decided relative to the size of the problem,
not with an absolute epsilon, so the same code is right for segments of a
micrometre and of a kilometre: a segment is a point when its squared length
is below ``eps * scale^2`` (``scale`` the largest of the two lengths and the
distance between the start points), and two segments are parallel when
``a e - b^2 <= eps a e`` (the squared sine of their angle is below ``eps``).
Everything is plain numpy: ``np.where`` selects the branch element-wise, so
a call over (n_samples, n_pairs) segment pairs has no Python loop.
"""

import numpy as np

# Relative tolerance of the "point" and "parallel" decisions (a few ulps of
# the squared quantities involved; see the module docstring).
RELATIVE_EPS = 64.0 * np.finfo(float).eps


def _dot(a, b):
    """Row-wise dot product over the last axis (length 3)."""
    return np.einsum("...k,...k->...", a, b)


def _clamp01(x):
    """x clipped to [0, 1] (NaN-free inputs)."""
    return np.clip(x, 0.0, 1.0)


def _safe_ratio(num, den, use):
    """num / den where ``use``, 0 elsewhere (no division by zero is evaluated)."""
    return np.where(use, num / np.where(use, den, 1.0), 0.0)


def closest_parameters(p1, q1, p2, q2):
    """Parameters (s, t) of the closest points of segments p1-q1 and p2-q2.

    Parameters
    ----------
    p1, q1 : (..., 3) arrays, start and end of the first segments, m (any
        length unit; broadcast against each other and against p2, q2)
    p2, q2 : (..., 3) arrays, start and end of the second segments, m

    Returns
    -------
    s : (...) array in [0, 1], the closest point of segment 1 is p1 + s (q1 - p1)
    t : (...) array in [0, 1], the closest point of segment 2 is p2 + t (q2 - p2)
    """
    p1, q1, p2, q2 = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                           for v in (p1, q1, p2, q2)))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    scale2 = np.maximum(np.maximum(a, e), _dot(r, r))
    point1 = a <= RELATIVE_EPS * scale2
    point2 = e <= RELATIVE_EPS * scale2
    denom = a * e - b * b
    skew = denom > RELATIVE_EPS * a * e
    # 1. closest points of the lines, s clamped (s = 0 for parallel lines)
    s = _clamp01(_safe_ratio(b * f - c * e, denom, skew & ~point1 & ~point2))
    # 2. t of the point of line 2 nearest P(s); 3. clamp t and recompute s
    t_line = _safe_ratio(b * s + f, e, ~point2)
    t = _clamp01(t_line)
    s_again = _clamp01(_safe_ratio(b * t - c, a, ~point1))
    s = np.where(t_line != t, s_again, s)
    # degenerate cases: segment 1 a point (s = 0), segment 2 a point (t = 0)
    s = np.where(point1, 0.0, np.where(point2, _clamp01(_safe_ratio(-c, a, ~point1)), s))
    t = np.where(point2, 0.0, np.where(point1, _clamp01(_safe_ratio(f, e, ~point2)), t))
    return s, t


def segment_distance(p1, q1, p2, q2):
    """Smallest distance between segments p1-q1 and p2-q2 (same unit as the inputs).

    Parameters
    ----------
    p1, q1, p2, q2 : (..., 3) arrays of segment end points, m (broadcast)

    Returns
    -------
    distance : (...) array, m, >= 0
    s, t : (...) arrays in [0, 1], the parameters of the closest points (see
        :func:`closest_parameters`)
    """
    p1, q1, p2, q2 = (np.asarray(v, dtype=float) for v in (p1, q1, p2, q2))
    s, t = closest_parameters(p1, q1, p2, q2)
    gap = (p1 + s[..., None] * (q1 - p1)) - (p2 + t[..., None] * (q2 - p2))
    return np.sqrt(_dot(gap, gap)), s, t


def signed_line_distance(p1, q1, p2, q2):
    """Signed distance between the lines through p1-q1 and p2-q2 (NaN where parallel).

    The sign is that of ``(p2 - p1) . (d1 x d2)``: it changes when one segment
    passes through the other (the interior closest points meet), which a
    distance sampled in time can miss between two samples.

    Parameters
    ----------
    p1, q1, p2, q2 : (..., 3) arrays of segment end points, m (broadcast)

    Returns
    -------
    distance : (...) array, m (NaN for parallel or degenerate segments)
    """
    p1, q1, p2, q2 = (np.asarray(v, dtype=float) for v in (p1, q1, p2, q2))
    d1, d2 = q1 - p1, q2 - p2
    normal = np.cross(d1, d2)
    n2 = _dot(normal, normal)
    skew = n2 > RELATIVE_EPS * _dot(d1, d1) * _dot(d2, d2)
    return np.where(skew, _dot(p2 - p1, normal) / np.sqrt(np.where(skew, n2, 1.0)), np.nan)
