"""EncoderPoseSensor: the pose as the HIL bridge measures it, from the drives' encoders."""

import numpy as np
from pydrake.systems.framework import LeafSystem



class EncoderPoseSensor(LeafSystem):
    """Pose and pose rate from the 8 encoders, by the HIL bridge's estimator.

    Once per control period, half a period after the drives' and the mechanism's
    update (so the drives' ports hold the counts of the coming sample instant, as
    the rig's feedback does when the CAN bridge reads it), the sensor solves the
    pose from the encoder counts with
    :class:`wdpr_hil.model.pose_estimation.EncoderPoseEstimator`, exactly as
    :class:`drake_systems.can_bridge.CanBridge` does: warm-started from its last
    estimate (kept in the Context), wire stretch compensated with the controller's
    commanded tensions, and the pose rate from the wire-length rates with the
    drives' speeds extrapolated to the sample instant
    (:func:`wdpr_hil.model.pose_estimation.speed_at_sample`), all in one compiled call
    (``EncoderPoseEstimator.state_from_encoder_angles``).  The controller at
    sample k thus gets the estimate of the counts at t_k.  The estimator knows only
    what the harness knows of the rig (the nominal rig's geometry, stiffness and
    home tensions), not the simulated plant's drawn ones.

    Where the bridge stops a HIL run because the 8 lengths fit no pose (a slack or
    broken wire: RMS residual above ``control.pose_residual_max_m``), the sensor
    hands on its least-squares estimate: a simulation is judged on the true pose, and
    its divergence check ends a run whose wires went slack as diverged, with the bound
    it left (the estimate itself is then as wrong as the slack wire makes it).

    ``latency_periods`` > 0 delays the estimate by whole periods more (the first ones
    read the estimate at rest before the run).

    Input ports
    -----------
    motor_angle : (8,) encoder angles, rad (whole counts; MotorDrives.motor_angle)
    motor_velocity : (8,) encoder speeds, rad/s (count difference over the drives'
        period; MotorDrives.motor_velocity)
    commanded_tension : (8,) N, the tensions the controller asks for (stretch model)

    Output ports
    ------------
    measured_state : (12,) [X; X_dot] estimated from the encoders, m, rad, m/s, rad/s

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig, the controller's (nominal) rig
    estimator : wdpr_hil.model.pose_estimation.EncoderPoseEstimator
    initial_pose : (6,) pose at rest before the run, m and rad (the encoders read 0
        there; the first estimate starts from it)
    latency_periods : int, whole periods of added latency (>= 0)
    """

    def __init__(self, rig, estimator, initial_pose, latency_periods=0):
        super().__init__()
        self._estimator = estimator
        X0, Xd0, _, _ = estimator.estimate(np.zeros(8), np.zeros(8),
                                           np.asarray(initial_pose, float),
                                           estimator.reference_tensions.copy())
        state0 = np.concatenate([X0, Xd0])
        # estimates, oldest first: [k - latency, ..., k]; the output is the oldest
        self._estimate_indices = [self.DeclareDiscreteState(state0)
                                  for _ in range(int(latency_periods) + 1)]
        self._velocity_index = self.DeclareDiscreteState(np.zeros(8))
        self.motor_angle_input = self.DeclareVectorInputPort("motor_angle", 8)
        self.motor_velocity_input = self.DeclareVectorInputPort("motor_velocity", 8)
        self.commanded_tension_input = self.DeclareVectorInputPort("commanded_tension", 8)
        self.measured_state_output = self.DeclareStateOutputPort(
            "measured_state", self._estimate_indices[0])
        h = rig.period_s
        self.DeclarePeriodicDiscreteUpdateEvent(h, 0.5 * h, self._estimate_pose)

    def _estimate_pose(self, context, discrete_state):
        old = context.get_discrete_state()
        velocity = self.motor_velocity_input.Eval(context)
        state = self._estimator.state_from_encoder_angles(
            self.motor_angle_input.Eval(context), velocity, old.value(self._velocity_index),
            old.value(self._estimate_indices[-1])[:6],
            self.commanded_tension_input.Eval(context))
        for older, newer in zip(self._estimate_indices, self._estimate_indices[1:]):
            discrete_state.set_value(older, old.value(newer))
        discrete_state.set_value(self._estimate_indices[-1], state)
        discrete_state.set_value(self._velocity_index, velocity)
