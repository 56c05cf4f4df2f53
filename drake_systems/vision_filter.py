"""The vision measurement's tracking filter as a Drake C++ discrete LinearSystem."""

import numpy as np
from pydrake.systems.primitives import LinearSystem

from wdpr_hil.model.tracking_filter import filter_matrices


def vision_tracking_filter(bandwidth_rad_s, period_s, initial_pose):
    """One alpha-beta tracker per pose coordinate
    (:mod:`wdpr_hil.model.tracking_filter`), a C++ ``LinearSystem`` updated every
    ``period_s`` s.

    Input port ``u0``: the vision measurement [X; X_dot] (12,) (its rate unused).
    Output port ``y0``: the filtered [X; X_dot] (12,), m, rad, m/s, rad/s.  The filter
    starts at ``initial_pose`` (6,) m, rad at rest (its default state).
    """
    A, B, C, D = filter_matrices(bandwidth_rad_s, period_s)
    system = LinearSystem(A, B, C, D, period_s)
    system.configure_default_state(np.concatenate([np.asarray(initial_pose, float),
                                                   np.zeros(6)]))
    return system
