"""Offline Jacobian tables: J, dJ/dq and (J^T)^+ precomputed along a trajectory.

The paper computes the wire Jacobian J and the pseudo-inverse of J^T offline
and looks them up in the control loop.  This module builds such a table for
one rig and one trajectory, stores it as ``.npz`` with the provenance needed
to refuse it for any other rig, and provides the numba lookup that the
tabulated controller and observer kernels of :mod:`wdpr_hil.model.control_law`
call.

What a table covers
-------------------
The trajectory's pose range over its duration is its ``pose_range()`` (a sine
trajectory sampled densely, a test program's exact).  The pose coordinates whose range
exceeds ``VARYING_TOLERANCE`` are *gridded*: a regular grid over
the coordinate's range widened by a margin on both sides (``margin`` =
(position m, attitude rad), default ``DEFAULT_MARGIN``).  The other
coordinates are *held* at their constant trajectory value.  At each node the
table stores

* J (8, 6), the twist Jacobian of :func:`wdpr_hil.model.kinematics.wire_jacobian`;
* dJ/dq_k (8, 6) for each gridded coordinate q_k, computed analytically as
  :func:`~wdpr_hil.model.kinematics.wire_jacobian_dot_kernel` with a unit rate on
  q_k (J_dot is linear in X_dot), not by differences;
* (J^T)^+ (8, 6) from ``numpy.linalg.pinv``, and its derivatives
  d(J^T)^+/dq_k from the analytic derivative of the pseudo-inverse of a
  full-row-rank matrix A = J^T:
  dA^+ = -A^+ dA A^+ + (I - A^+ A) dA^T (A^+)^T A^+.

Interpolation
-------------
* 1-D grids (the pitch test): cubic Hermite on every entry, with the stored
  analytic derivatives as the node slopes.  The error of J is at most
  h^4 / 384 max|d^4 J / dq^4| (h the spacing), so halving h divides it by 16.
  J_dot = (d/dq of the same interpolant) q_dot, the exact time derivative of
  the tabulated J, accurate to O(h^3).
* N-D grids: multilinear in J, dJ/dq_k and (J^T)^+, error O(h^2);
  J_dot = sum_k interp(dJ/dq_k) q_dot_k.

Unless the number of points or the spacing is given, the builder halves the
spacing until the measured relative interpolation error (below) is at most
``DEFAULT_TOLERANCE[interpolation]``.  Relative error of a matrix M at a
point means max|M_table - M_online| / max|M_online| (entry-wise max norm).
It is measured at every cell midpoint (1-D) or cell centre (N-D, or a random
subset of the centres on large grids) and at random points, and stored in the
table.

Exact only on the trajectory's sub-manifold
-------------------------------------------
The table knows J only for poses whose held coordinates have the
trajectory's constant values; J_dot has no terms along the held coordinates
(zero by construction).  It serves the trajectory it was built for.  Tracking
errors in the held coordinates cause J errors of first order in the
deviation, which :func:`off_manifold_jacobian_error` measures: for the shipped
rig and the pitch table, a deviation of 1e-4 m or 1e-4 rad gives relative J
errors of 1.4e-4 (x), 1.5e-4 (y), 1.1e-4 (z), 8.5e-6 (roll) and 2.4e-5 (yaw),
2.8e-4 with all five at once.  In the closed-loop pitch test the held
coordinates stray up to 1.6e-4 m (z, at the abrupt start), so there the
table's J is off by about 1.3e-4 -- eight orders of magnitude above the
interpolation error, and the part that decides how far the tabulated
controller's torques differ from the online ones.

Lookups outside the table are refused: a gridded coordinate outside its grid,
or a held coordinate farther than the margin from its value.  The numba
lookup clamps and reports ``in_range = False``; the Python wrappers and the
Drake systems raise, naming the coordinate, its value and the accepted range.
"""

from __future__ import annotations

import dataclasses
import json
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE, wire_jacobian_dot_kernel, wire_jacobian_kernel
from wdpr_hil.errors import JacobianTableError
from wdpr_hil.files import atomic_writer

COORDINATES = ("x", "y", "z", "roll", "pitch", "yaw")
UNITS = ("m", "m", "m", "rad", "rad", "rad")
NUM_POSE = 6
INTERP_HERMITE, INTERP_MULTILINEAR = 0, 1
INTERPOLATION_NAMES = {INTERP_HERMITE: "cubic_hermite", INTERP_MULTILINEAR: "multilinear"}
# Margin added on both sides of each gridded coordinate's range, and the
# accepted deviation of each held coordinate: (position m, attitude rad).
# 10 mm / 0.05 rad (2.9 deg) is ~20x the pitch test's tracking bounds
# (0.5 mm, 0.05 deg) and well inside the divergence stop (50 mm, 20 deg).
DEFAULT_MARGIN = (0.01, 0.05)
# Largest relative interpolation error the automatic spacing accepts.  With
# cubic Hermite 1e-11 costs 257 nodes for the pitch test and keeps the
# tabulated controller within ~1e-10 of the online one; multilinear tables
# are O(h^2) and cannot reach that with a sane number of nodes.
DEFAULT_TOLERANCE = {INTERP_HERMITE: 1e-11, INTERP_MULTILINEAR: 1e-4}
# A coordinate whose range along the trajectory is below this (m or rad) is held.
VARYING_TOLERANCE = 1e-9
# The automatic spacing starts with this many points per gridded axis.
INITIAL_POINTS = 5
# Largest number of grid nodes the builder makes (768 (1 + n) bytes per node for
# n gridded axes).
MAX_NODES = 200_000
# Error check points: random points per gridded axis, and the most cell centres
# checked on N-D grids.
RANDOM_CHECKS_PER_AXIS = 200
MAX_CENTRE_CHECKS = 2000
CHECK_SEED = 0
FORMAT_VERSION = 1


# ------------------------------------------------------------- numba lookup

@njit(cache=CACHE)
def _cell(q, q0, step, n):
    """Cell index i (0 <= i <= n - 2) and local coordinate t in [0, 1] of q
    on the grid q0 + step * (0 .. n - 1); q outside is clamped."""
    s = (q - q0) / step
    if not np.isfinite(s):
        s = 0.0
    i = int(np.floor(s))
    if i < 0:
        i = 0
    elif i > n - 2:
        i = n - 2
    t = s - i
    return i, min(1.0, max(0.0, t))


@njit(cache=CACHE)
def _in_bounds(X, lower, upper):
    """True when every coordinate of X lies in [lower, upper] (NaN does not)."""
    for c in range(X.shape[0]):
        if not (lower[c] <= X[c] <= upper[c]):
            return False
    return True


@njit(cache=CACHE)
def _hermite_lookup(X, Xd, axis, q0, step, n, J_tab, dJ_tab, P_tab, dP_tab):
    """Cubic Hermite interpolation along one gridded coordinate (see module doc)."""
    i, t = _cell(X[axis], q0, step, n)
    t2 = t * t
    t3 = t2 * t
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = (t3 - 2.0 * t2 + t) * step
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = (t3 - t2) * step
    rate = Xd[axis]
    g00 = (6.0 * t2 - 6.0 * t) / step * rate
    g10 = (3.0 * t2 - 4.0 * t + 1.0) * rate
    g01 = -g00
    g11 = (3.0 * t2 - 2.0 * t) * rate
    Ji, Jj, dJi, dJj = J_tab[i], J_tab[i + 1], dJ_tab[i, 0], dJ_tab[i + 1, 0]
    Pi, Pj, dPi, dPj = P_tab[i], P_tab[i + 1], dP_tab[i, 0], dP_tab[i + 1, 0]
    nw, nc = Ji.shape
    J = np.empty((nw, nc))
    Jd = np.empty((nw, nc))
    P = np.empty((nw, nc))
    for a in range(nw):
        for b in range(nc):
            J[a, b] = h00 * Ji[a, b] + h10 * dJi[a, b] + h01 * Jj[a, b] + h11 * dJj[a, b]
            Jd[a, b] = g00 * Ji[a, b] + g10 * dJi[a, b] + g01 * Jj[a, b] + g11 * dJj[a, b]
            P[a, b] = h00 * Pi[a, b] + h10 * dPi[a, b] + h01 * Pj[a, b] + h11 * dPj[a, b]
    return J, Jd, P


@njit(cache=CACHE)
def _multilinear_lookup(X, Xd, axes, grid_min, grid_step, n_points, J_tab, dJ_tab, P_tab):
    """Multilinear interpolation on an N-D grid (N = 0 gives the single node)."""
    n_axes = axes.shape[0]
    cells = np.empty(n_axes, dtype=np.int64)
    ts = np.empty(n_axes)
    strides = np.empty(n_axes, dtype=np.int64)
    stride = 1
    for a in range(n_axes - 1, -1, -1):
        strides[a] = stride
        stride *= n_points[a]
        cells[a], ts[a] = _cell(X[axes[a]], grid_min[a], grid_step[a], n_points[a])
    nw, nc = J_tab.shape[1], J_tab.shape[2]
    J = np.zeros((nw, nc))
    Jd = np.zeros((nw, nc))
    P = np.zeros((nw, nc))
    for corner in range(1 << n_axes):
        w = 1.0
        node = 0
        for a in range(n_axes):
            if (corner >> a) & 1:
                w *= ts[a]
                node += (cells[a] + 1) * strides[a]
            else:
                w *= 1.0 - ts[a]
                node += cells[a] * strides[a]
        if w == 0.0:
            continue
        for r in range(nw):
            for c in range(nc):
                J[r, c] += w * J_tab[node, r, c]
                P[r, c] += w * P_tab[node, r, c]
                jd = 0.0
                for a in range(n_axes):
                    jd += dJ_tab[node, a, r, c] * Xd[axes[a]]
                Jd[r, c] += w * jd
    return J, Jd, P


@njit(cache=CACHE)
def jacobian_table_lookup(X, Xd, axes, grid_min, grid_step, n_points, interpolation,
                          lower, upper, J_tab, dJ_tab, JTpinv_tab, dJTpinv_tab):
    """J, J_dot and (J^T)^+ at pose X moving with rate Xd, from a table.

    Parameters
    ----------
    X, Xd : (6,) pose (m, rad) and pose rate (m/s, rad/s)
    axes : (n,) int64, the gridded pose coordinates (0..5)
    grid_min, grid_step : (n,) first node and spacing of each gridded axis, m or rad
    n_points : (n,) int64, nodes per gridded axis (>= 2)
    interpolation : INTERP_HERMITE (1-D only) or INTERP_MULTILINEAR
    lower, upper : (6,) accepted pose bounds (grid range, or held value +- margin)
    J_tab : (N, 8, 6) J at the N = prod(n_points) nodes, C order over the axes
    dJ_tab : (N, n, 8, 6) dJ/dq_k along each gridded axis k
    JTpinv_tab : (N, 8, 6) (J^T)^+ (the pseudo-inverse of the 6 x 8 J^T is 8 x 6)
    dJTpinv_tab : (N, n, 8, 6) d(J^T)^+/dq_k

    Returns
    -------
    J : (8, 6) ; J_dot : (8, 6), 1/s and m/s ; JT_pinv : (8, 6)
    in_range : bool, False when X is outside [lower, upper] (the gridded
        coordinates were clamped into the grid; do not use the results)
    """
    in_range = _in_bounds(X, lower, upper)
    if interpolation == INTERP_HERMITE and axes.shape[0] == 1:
        J, Jd, P = _hermite_lookup(X, Xd, axes[0], grid_min[0], grid_step[0], n_points[0],
                                   J_tab, dJ_tab, JTpinv_tab, dJTpinv_tab)
    else:
        J, Jd, P = _multilinear_lookup(X, Xd, axes, grid_min, grid_step, n_points,
                                       J_tab, dJ_tab, JTpinv_tab)
    return J, Jd, P, in_range


# ----------------------------------------------------------------- the table

@dataclasses.dataclass(frozen=True, eq=False)
class JacobianTable:
    """A Jacobian table of one rig along one trajectory (see module doc).

    Arrays are those of :func:`jacobian_table_lookup`; ``fixed_pose`` (6,)
    holds the held coordinates' values (its gridded entries are the grid
    centres), ``margin`` (2,) the (m, rad) margin, ``errors`` the measured
    maximum relative interpolation errors (keys ``J``, ``JT_pinv``, ``dJ_dq``,
    and ``nodes_J``, ``nodes_JT_pinv`` at the nodes themselves).
    """

    rig_name: str
    rig_sha256: str
    rig_path: str
    trajectory_name: str
    trajectory_path: str
    created_utc: str
    software_version: str
    axes: np.ndarray
    grid_min: np.ndarray
    grid_step: np.ndarray
    n_points: np.ndarray
    interpolation: int
    lower: np.ndarray
    upper: np.ndarray
    fixed_pose: np.ndarray
    margin: np.ndarray
    J: np.ndarray
    dJ: np.ndarray
    JT_pinv: np.ndarray
    dJT_pinv: np.ndarray
    errors: dict

    @property
    def axis_names(self):
        """Names of the gridded coordinates, e.g. ('pitch',)."""
        return tuple(COORDINATES[k] for k in self.axes)

    @property
    def grid_max(self):
        """(n,) last node of each gridded axis, m or rad."""
        return self.grid_min + self.grid_step * (self.n_points - 1)

    @property
    def num_nodes(self):
        return int(np.prod(self.n_points))

    def grid(self, a):
        """Nodes (n_points[a],) of gridded axis number ``a``, m or rad."""
        return self.grid_min[a] + self.grid_step[a] * np.arange(self.n_points[a])

    def node_poses(self):
        """Poses (N, 6) of the nodes, in the storage order of the arrays."""
        return node_poses(self.fixed_pose, self.axes, self.grid_min, self.grid_step,
                          self.n_points)

    def kernel_args(self):
        """The table arguments of :func:`jacobian_table_lookup` (after X, Xd)
        and of the tabulated kernels of :mod:`wdpr_hil.model.control_law`, in order."""
        return (self.axes, self.grid_min, self.grid_step, self.n_points, self.interpolation,
                self.lower, self.upper, self.J, self.dJ, self.JT_pinv, self.dJT_pinv)

    def out_of_range_message(self, X):
        """Why pose X (6,) is outside the table (str), or None when it is inside."""
        X = np.asarray(X, dtype=float)
        gridded = set(int(k) for k in self.axes)
        for c in range(NUM_POSE):
            if not (self.lower[c] <= X[c] <= self.upper[c]):
                kind = ("grid range" if c in gridded else
                        f"held at {self.fixed_pose[c]:.6g} +- margin")
                return (f"pose coordinate {COORDINATES[c]} = {X[c]:.6g} {UNITS[c]} is outside "
                        f"the Jacobian table's {kind} [{self.lower[c]:.6g}, "
                        f"{self.upper[c]:.6g}] {UNITS[c]} (table of rig {self.rig_name} for "
                        f"trajectory {self.trajectory_name})")
        return None

    def check_in_range(self, X):
        """Raise JacobianTableError naming the coordinate when X is outside."""
        message = self.out_of_range_message(X)
        if message is not None:
            raise JacobianTableError(message)

    def lookup(self, X, X_dot=None):
        """(J, J_dot, (J^T)^+) at pose X with rate X_dot (default 0).

        Raises JacobianTableError when X is outside the table.
        """
        X = np.asarray(X, dtype=float)
        Xd = np.zeros(NUM_POSE) if X_dot is None else np.asarray(X_dot, dtype=float)
        J, Jd, P, in_range = jacobian_table_lookup(X, Xd, *self.kernel_args())
        if not in_range:
            self.check_in_range(X)
        return J, Jd, P

    def describe(self):
        """Lines of text: the grid of each axis, the node count and the errors."""
        lines = [f"Jacobian table of rig {self.rig_name} for trajectory "
                 f"{self.trajectory_name} ({INTERPOLATION_NAMES[self.interpolation]})"]
        for a, k in enumerate(self.axes):
            lines.append(f"  {COORDINATES[k]:5s} [{self.grid_min[a]:.6g}, "
                         f"{self.grid_max[a]:.6g}] {UNITS[k]}, {self.n_points[a]} points, "
                         f"spacing {self.grid_step[a]:.4g} {UNITS[k]}")
        for c in range(NUM_POSE):
            if c not in set(int(k) for k in self.axes):
                lines.append(f"  {COORDINATES[c]:5s} held at {self.fixed_pose[c]:.6g} "
                             f"{UNITS[c]} (accepted [{self.lower[c]:.6g}, "
                             f"{self.upper[c]:.6g}])")
        e = self.errors
        lines.append(f"  nodes: {self.num_nodes}")
        lines.append(f"  max relative interpolation error between nodes: J {e['J']:.2e}, "
                     f"(J^T)^+ {e['JT_pinv']:.2e}, dJ/dq {e['dJ_dq']:.2e}")
        lines.append(f"  max relative error at the nodes: J {e['nodes_J']:.2e}, "
                     f"(J^T)^+ {e['nodes_JT_pinv']:.2e}")
        return lines

    def save(self, path):
        """Write the table to ``path`` (.npz) with its provenance; returns the Path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        metadata = {
            "format_version": FORMAT_VERSION,
            "rig_name": self.rig_name, "rig_sha256": self.rig_sha256,
            "rig_path": self.rig_path, "trajectory_name": self.trajectory_name,
            "trajectory_path": self.trajectory_path, "created_utc": self.created_utc,
            "software_version": self.software_version,
            "axes": [COORDINATES[k] for k in self.axes],
            "interpolation": INTERPOLATION_NAMES[self.interpolation],
            "errors": self.errors,
        }
        # written beside and renamed: a reader never sees half a table
        with atomic_writer(path) as f:
            np.savez(f, metadata=np.array(json.dumps(metadata)), axes=self.axes,
                     grid_min=self.grid_min, grid_step=self.grid_step,
                     n_points=self.n_points, lower=self.lower, upper=self.upper,
                     fixed_pose=self.fixed_pose, margin=self.margin, J=self.J, dJ=self.dJ,
                     JT_pinv=self.JT_pinv, dJT_pinv=self.dJT_pinv)
        return path


def load_jacobian_table(path, rig):
    """Load a table written by :meth:`JacobianTable.save` for ``rig``.

    Raises
    ------
    JacobianTableError
        When the file is not a table of this format, when the table was built
        for another rig file (its sha256 differs from ``rig.sha256``; the
        message names both hashes and both files), or when its J at a few
        nodes does not match the rig's geometry.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as err:
        raise JacobianTableError(f"{path}: not a readable Jacobian table ({err})") from err
    if "metadata" not in arrays:
        raise JacobianTableError(f"{path}: not a Jacobian table (no metadata)")
    meta = json.loads(str(arrays.pop("metadata")))
    if meta.get("format_version") != FORMAT_VERSION:
        raise JacobianTableError(f"{path}: table format {meta.get('format_version')}, "
                                 f"this software reads format {FORMAT_VERSION}")
    if meta["rig_sha256"] != rig.sha256:
        raise JacobianTableError(
            f"{path}: the Jacobian table was built for rig '{meta['rig_name']}' with sha256 "
            f"{meta['rig_sha256']} (file {meta['rig_path']}), but the given rig "
            f"'{rig.name}' (file {rig.path}) has sha256 {rig.sha256}; rebuild it with "
            f"'wdpr-hil tables build --rig {rig.path} --trajectory "
            f"{meta['trajectory_path']}'")
    interpolation = {v: k for k, v in INTERPOLATION_NAMES.items()}[meta["interpolation"]]
    table = JacobianTable(
        rig_name=meta["rig_name"], rig_sha256=meta["rig_sha256"], rig_path=meta["rig_path"],
        trajectory_name=meta["trajectory_name"], trajectory_path=meta["trajectory_path"],
        created_utc=meta["created_utc"], software_version=meta["software_version"],
        axes=arrays["axes"].astype(np.int64), grid_min=arrays["grid_min"],
        grid_step=arrays["grid_step"], n_points=arrays["n_points"].astype(np.int64),
        interpolation=interpolation, lower=arrays["lower"], upper=arrays["upper"],
        fixed_pose=arrays["fixed_pose"], margin=arrays["margin"], J=arrays["J"],
        dJ=arrays["dJ"], JT_pinv=arrays["JT_pinv"], dJT_pinv=arrays["dJT_pinv"],
        errors=meta["errors"])
    _verify_against_rig(table, rig, path)
    return table


def _verify_against_rig(table, rig, path):
    """Spot-check J at the first, middle and last node against the rig's geometry."""
    poses = table.node_poses()
    for node in sorted({0, len(poses) // 2, len(poses) - 1}):
        J = wire_jacobian_kernel(rig.p_PA, rig.p_WB, poses[node])
        if not np.allclose(table.J[node], J, rtol=0, atol=1e-12 * np.abs(J).max()):
            raise JacobianTableError(f"{path}: J at node {node} does not match the geometry "
                                     f"of rig {rig.path}: the file is corrupt")


# ----------------------------------------------------------------- building

def node_poses(fixed_pose, axes, grid_min, grid_step, n_points):
    """Poses (prod(n_points), 6) of a grid's nodes in C order over the axes."""
    grids = [grid_min[a] + grid_step[a] * np.arange(n_points[a]) for a in range(len(axes))]
    mesh = np.meshgrid(*grids, indexing="ij") if grids else []
    poses = np.tile(np.asarray(fixed_pose, dtype=float), (int(np.prod(n_points)), 1))
    for a, k in enumerate(axes):
        poses[:, k] = mesh[a].ravel()
    return poses


def _margin_per_coordinate(margin):
    m_pos, m_att = (float(v) for v in margin)
    if not (m_pos >= 0 and m_att >= 0):
        raise JacobianTableError(f"margin must be >= 0 (m, rad), got {margin}")
    return np.array([m_pos] * 3 + [m_att] * 3)


def _per_axis(value, n_axes, name):
    """A scalar or a sequence of n_axes values as a list."""
    values = np.atleast_1d(np.asarray(value, dtype=float))
    if values.size == 1:
        values = np.full(n_axes, values[0])
    if values.size != n_axes:
        raise JacobianTableError(f"{name} needs 1 or {n_axes} values, got {values.size}")
    return values


def pinv_derivative(P, A, dA):
    """d(A^+) (8, 6) of a full-row-rank A (6, 8) with pseudo-inverse P = A^+ (8, 6)
    along the change dA (6, 8)."""
    return -P @ dA @ P + (np.eye(A.shape[1]) - P @ A) @ dA.T @ P.T @ P


def _node_values(rig, poses, axes):
    """J, dJ/dq_k, (J^T)^+ and d(J^T)^+/dq_k at the node poses."""
    n, n_axes = len(poses), len(axes)
    nw = rig.p_PA.shape[0]
    J = np.empty((n, nw, NUM_POSE))
    dJ = np.empty((n, n_axes, nw, NUM_POSE))
    P = np.empty((n, nw, NUM_POSE))
    dP = np.empty((n, n_axes, nw, NUM_POSE))
    for i, X in enumerate(poses):
        J[i] = wire_jacobian_kernel(rig.p_PA, rig.p_WB, X)
        P[i] = np.linalg.pinv(J[i].T)
        for a, k in enumerate(axes):
            unit_rate = np.zeros(NUM_POSE)
            unit_rate[k] = 1.0
            dJ[i, a] = wire_jacobian_dot_kernel(rig.p_PA, rig.p_WB, X, unit_rate)
            dP[i, a] = pinv_derivative(P[i], J[i].T, dJ[i, a].T)
    return J, dJ, P, dP


def _relative_error(approx, exact):
    return float(np.abs(approx - exact).max() / np.abs(exact).max())


def check_points(table, rng=None):
    """Poses (k, 6) between the nodes: cell midpoints/centres plus random points."""
    rng = np.random.default_rng(CHECK_SEED) if rng is None else rng
    n_axes = len(table.axes)
    if n_axes == 0:
        return table.fixed_pose[None, :].copy()
    centres = node_poses(table.fixed_pose, table.axes, table.grid_min + 0.5 * table.grid_step,
                         table.grid_step, table.n_points - 1)
    if len(centres) > MAX_CENTRE_CHECKS:
        centres = centres[rng.choice(len(centres), MAX_CENTRE_CHECKS, replace=False)]
    random = np.tile(table.fixed_pose, (RANDOM_CHECKS_PER_AXIS * n_axes, 1))
    for a, k in enumerate(table.axes):
        random[:, k] = rng.uniform(table.grid_min[a], table.grid_max[a], len(random))
    return np.vstack([centres, random])


def interpolation_errors(table, rig, poses):
    """Max relative errors of the table against the online kernels at ``poses``.

    Returns a dict: ``J`` and ``JT_pinv`` (values), ``dJ_dq`` (J_dot of a unit
    rate along each gridded axis, i.e. dJ/dq_k).
    """
    err = {"J": 0.0, "JT_pinv": 0.0, "dJ_dq": 0.0}
    for X in poses:
        J_online = wire_jacobian_kernel(rig.p_PA, rig.p_WB, X)
        J, _, P, _ = jacobian_table_lookup(X, np.zeros(NUM_POSE), *table.kernel_args())
        err["J"] = max(err["J"], _relative_error(J, J_online))
        err["JT_pinv"] = max(err["JT_pinv"], _relative_error(P, np.linalg.pinv(J_online.T)))
        for k in table.axes:
            unit_rate = np.zeros(NUM_POSE)
            unit_rate[k] = 1.0
            _, Jd, _, _ = jacobian_table_lookup(X, unit_rate, *table.kernel_args())
            Jd_online = wire_jacobian_dot_kernel(rig.p_PA, rig.p_WB, X, unit_rate)
            err["dJ_dq"] = max(err["dJ_dq"], _relative_error(Jd, Jd_online))
    return err


def off_manifold_jacobian_error(table, rig, deviation=(1e-4, 1e-4)):
    """Relative J error of the table when a held coordinate deviates.

    For each held coordinate c, and at the table's check points, the pose is
    moved by +-deviation (m for x, y, z; rad for the angles) along c; the
    table (which ignores c) is compared with the online J there.

    Returns
    -------
    dict coordinate name -> max relative error of J
    """
    dev = _margin_per_coordinate(deviation)
    gridded = set(int(k) for k in table.axes)
    poses = check_points(table)
    out = {}
    for c in range(NUM_POSE):
        if c in gridded:
            continue
        worst = 0.0
        for X in poses:
            J, _, _, _ = jacobian_table_lookup(X, np.zeros(NUM_POSE), *table.kernel_args())
            for sign in (-1.0, 1.0):
                Y = X.copy()
                Y[c] += sign * dev[c]
                worst = max(worst, _relative_error(
                    J, wire_jacobian_kernel(rig.p_PA, rig.p_WB, Y)))
        out[COORDINATES[c]] = worst
    return out


def _grid_for(lo, hi, points_per_axis, spacing, n_axes):
    """(grid_min, grid_step, n_points) of each gridded axis over [lo, hi]."""
    width = hi - lo
    if points_per_axis is not None:
        n = _per_axis(points_per_axis, n_axes, "points_per_axis").astype(np.int64)
        if np.any(n < 2):
            raise JacobianTableError(f"points_per_axis must be >= 2, got {n.tolist()}")
    else:
        s = _per_axis(spacing, n_axes, "spacing")
        if np.any(~(s > 0)):
            raise JacobianTableError(f"spacing must be > 0, got {s.tolist()}")
        n = (np.ceil(width / s - 1e-9).astype(np.int64) + 1).clip(min=2)
    return lo.copy(), width / (n - 1), n


def _make_table(rig, trajectory, axes, fixed_pose, lower, upper, margin, interpolation,
                grid_min, grid_step, n_points):
    if int(np.prod(n_points)) > MAX_NODES:
        raise JacobianTableError(
            f"a grid of {n_points.tolist()} points over {[COORDINATES[k] for k in axes]} has "
            f"{int(np.prod(n_points))} nodes, more than {MAX_NODES}: use fewer points")
    lower, upper = lower.copy(), upper.copy()
    for a, k in enumerate(axes):
        lower[k], upper[k] = grid_min[a], grid_min[a] + grid_step[a] * (n_points[a] - 1)
    poses = node_poses(fixed_pose, axes, grid_min, grid_step, n_points)
    J, dJ, P, dP = _node_values(rig, poses, axes)
    from wdpr_hil import __version__
    table = JacobianTable(
        rig_name=rig.name, rig_sha256=rig.sha256, rig_path=str(rig.path),
        trajectory_name=trajectory.name, trajectory_path=str(trajectory.path),
        created_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        software_version=f"wdpr-hil {__version__}, numpy {np.__version__}",
        axes=axes, grid_min=grid_min, grid_step=grid_step, n_points=n_points,
        interpolation=interpolation, lower=lower, upper=upper, fixed_pose=fixed_pose,
        margin=margin, J=J, dJ=dJ, JT_pinv=P, dJT_pinv=dP, errors={})
    errors = interpolation_errors(table, rig, check_points(table))
    at_nodes = interpolation_errors(table, rig, poses)
    errors["nodes_J"], errors["nodes_JT_pinv"] = at_nodes["J"], at_nodes["JT_pinv"]
    table.errors.update(errors)
    return table


def build_jacobian_table(rig, trajectory, points_per_axis=None, spacing=None,
                         margin=DEFAULT_MARGIN, interpolation=None, tolerance=None):
    """Build the Jacobian table of ``rig`` along ``trajectory``.

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    trajectory : wdpr_hil.config.trajectory.Trajectory or
        wdpr_hil.config.motion_program.MotionProgram (anything with ``pose_range()``)
    points_per_axis : int or sequence, optional
        Nodes per gridded axis (>= 2).
    spacing : float or sequence, optional
        Largest node spacing per gridded axis, m or rad.  With neither this
        nor ``points_per_axis`` the spacing is halved from INITIAL_POINTS
        points until the measured relative errors of J and (J^T)^+ between
        the nodes are at most ``tolerance``.
    margin : (float, float)
        (m, rad) added on both sides of each gridded range, and the accepted
        deviation of each held coordinate (default DEFAULT_MARGIN).
    interpolation : "cubic_hermite" or "multilinear", optional
        Default: cubic Hermite for one gridded axis, multilinear otherwise
        (cubic Hermite needs exactly one gridded axis).
    tolerance : float, optional
        Default DEFAULT_TOLERANCE of the interpolation.

    Returns
    -------
    JacobianTable (``errors`` holds the measured errors)
    """
    if points_per_axis is not None and spacing is not None:
        raise JacobianTableError("give points_per_axis or spacing, not both")
    lo, hi = trajectory.pose_range()
    axes = np.flatnonzero(hi - lo > VARYING_TOLERANCE).astype(np.int64)
    n_axes = len(axes)
    m = _margin_per_coordinate(margin)
    fixed_pose = 0.5 * (lo + hi)
    lower, upper = fixed_pose - m, fixed_pose + m
    kind = _interpolation_kind(interpolation, n_axes)
    tol = DEFAULT_TOLERANCE[kind] if tolerance is None else float(tolerance)
    g_lo, g_hi = lo[axes] - m[axes], hi[axes] + m[axes]
    common = (rig, trajectory, axes, fixed_pose, lower, upper, np.array(margin, dtype=float),
              kind)
    if n_axes == 0 or points_per_axis is not None or spacing is not None:
        if n_axes == 0:
            grid = (np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))
        else:
            grid = _grid_for(g_lo, g_hi, points_per_axis, spacing, n_axes)
        return _make_table(*common, *grid)
    n = INITIAL_POINTS
    while True:
        table = _make_table(*common, *_grid_for(g_lo, g_hi, n, None, n_axes))
        worst = max(table.errors["J"], table.errors["JT_pinv"])
        if worst <= tol:
            return table
        n = 2 * (n - 1) + 1
        if n ** n_axes > MAX_NODES:
            raise JacobianTableError(
                f"relative interpolation error {worst:.2e} > tolerance {tol:.2e} with "
                f"{table.n_points.tolist()} points over {list(table.axis_names)}; finer "
                f"grids exceed {MAX_NODES} nodes: raise the tolerance or give the points")


def _interpolation_kind(interpolation, n_axes):
    if interpolation is None:
        return INTERP_HERMITE if n_axes == 1 else INTERP_MULTILINEAR
    kinds = {v: k for k, v in INTERPOLATION_NAMES.items()}
    if interpolation not in kinds:
        raise JacobianTableError(f"interpolation must be one of {sorted(kinds)}, "
                                 f"got {interpolation!r}")
    kind = kinds[interpolation]
    if kind == INTERP_HERMITE and n_axes != 1:
        raise JacobianTableError(f"cubic_hermite needs exactly one gridded axis, the "
                                 f"trajectory varies {n_axes}")
    return kind
