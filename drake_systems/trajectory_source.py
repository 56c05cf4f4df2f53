"""DesiredTrajectorySource: X_d, X_d_dot, X_d_ddot of a sine trajectory.

Why Python and not Drake's C++ ``Sine``: ``Sine`` evaluates sin with the C library,
the trajectory files' reference values (:meth:`Trajectory.evaluate`) with numpy, and
the two differ by an ulp at some instants.  The tension distribution's ties on this
mirror-symmetric rig amplify that ulp: with ``Sine`` the 10-s pitch test's pitch
criterion moved by 1.9e-5 deg (0.25 %) and motor #1's by 5e-4 rad/s.  The source
therefore stays numpy, computed with the fewest calls.
"""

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
        tr = self._trajectory = trajectory
        # the products Trajectory.evaluate forms first, in its order: (a w) c, (-a w^2) s
        self._a_omega = tr.amplitude * tr.omega
        self._minus_a_omega2 = -tr.amplitude * tr.omega**2
        self.desired_state_output = self.DeclareVectorOutputPort(
            "desired_state", 18, self._calc_desired_state,
            prerequisites_of_calc={self.time_ticket()})

    def _calc_desired_state(self, context, output):
        tr, t = self._trajectory, context.get_time()
        if tr.ramp_s > 0 and t < tr.ramp_s:
            output.SetFromVector(np.concatenate(tr.evaluate(t)))
            return
        arg = tr.omega * t + tr.phase
        s = np.sin(arg)
        output.SetFromVector(np.concatenate([tr.offset + tr.amplitude * s,
                                             self._a_omega * np.cos(arg),
                                             self._minus_a_omega2 * s]))
