"""DesiredTrajectorySource: X_d, X_d_dot, X_d_ddot of a sine trajectory."""

import numpy as np
from pydrake.systems.framework import LeafSystem


class DesiredTrajectorySource(LeafSystem):
    """Evaluates a :class:`wdpr_hil.config.trajectory.Trajectory` at the context time.

    Output ports
    ------------
    desired_state : (18,) [X_d (m, rad); X_d_dot (m/s, rad/s); X_d_ddot (m/s^2, rad/s^2)],
        stacked like Drake's TrajectorySource stacks a value and its derivatives.
    """

    def __init__(self, trajectory):
        super().__init__()
        self._trajectory = trajectory
        self.desired_state_output = self.DeclareVectorOutputPort(
            "desired_state", 18, self._calc_desired_state,
            prerequisites_of_calc={self.time_ticket()})

    def _calc_desired_state(self, context, output):
        X, Xd, Xdd = self._trajectory.evaluate(context.get_time())
        output.SetFromVector(np.concatenate([X, Xd, Xdd]))
