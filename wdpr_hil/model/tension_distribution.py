"""Tension distribution: wire tensions T in [T_min, T_max] with -J^T T = w.

The 8 x 6 Jacobian leaves a 2-D null space of J^T, so the wrench w needed on
the platform has infinitely many tension solutions.  The improved closed-form
method (Pott, "An improved force distribution algorithm for over-constrained
cable-driven parallel robots", 2014) takes the one nearest a reference
tension T_ref (closed form), and when a tension leaves [T_min, T_max] fixes
the worst one at its bound and solves again with the remaining wires, at
most r = 8 - 6 = 2 times.  The result is continuous in w while no bound is
active, cheap (no iterations of a QP solver), and falls back to the
closest bounded solution (``feasible = False``) when none exists.
"""

import numpy as np
from numba import njit

from wdpr_hil.model.kinematics import CACHE


@njit(cache=CACHE)
def distribute_tensions(J, w, T_ref, T_min, T_max):
    """Tensions (8,) N with -J^T T = w (w: 6-D wrench in N, N m about P, in W).

    Returns
    -------
    T : (8,) tensions, N, always within [T_min, T_max]
    feasible : bool, whether -J^T T = w holds with all tensions in bounds
    """
    n = J.shape[0]
    At = -J.T
    free = np.ones(n, dtype=np.bool_)
    T = np.full(n, 1.0 * T_ref)
    for _ in range(n - 6 + 1):
        idx = np.where(free)[0]
        fixed = np.where(~free)[0]
        rhs = w.copy()
        for j in fixed:
            rhs -= At[:, j] * T[j]
        Af = At[:, idx]
        Tf0 = np.full(idx.shape[0], 1.0 * T_ref)
        # minimum-norm correction about T_ref: Tf = Tf0 + Af^T (Af Af^T)^-1 (rhs - Af Tf0)
        Tf = Tf0 + Af.T @ np.linalg.solve(Af @ Af.T, rhs - Af @ Tf0)
        worst, worst_violation = -1, 0.0
        for k in range(idx.shape[0]):
            v = max(T_min - Tf[k], Tf[k] - T_max)
            if v > worst_violation:
                worst, worst_violation = k, v
        for k in range(idx.shape[0]):
            T[idx[k]] = Tf[k]
        if worst < 0:
            return T, True
        if idx.shape[0] == 6:
            break
        j = idx[worst]
        T[j] = T_min if Tf[worst] < T_min else T_max
        free[j] = False
    for k in range(n):
        T[k] = min(T_max, max(T_min, T[k]))
    return T, False
