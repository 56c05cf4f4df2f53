"""CanBridge: the rig over CAN, in place of the drives and the plant."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from wdpr_hil.can.host_link import LINK_STATUS_FIELDS, RigLinkError
from wdpr_hil.model.pose_estimation import speed_at_sample

_FRESH = LINK_STATUS_FIELDS.index("fresh")
_COUNTER = LINK_STATUS_FIELDS.index("feedback_counter")
_PERIOD_WALL = LINK_STATUS_FIELDS.index("period_wall_s")
_ROUND_TRIP = LINK_STATUS_FIELDS.index("round_trip_s")


class CanBridge(LeafSystem):
    """Sends the controller's torques to the rig and outputs what the rig measures.

    Once per control period, half a period after the controller's sample (so
    the command of sample k is the one the controller has just computed), the
    bridge hands the torque command to its link, which sends it and collects the
    rig's feedback of that period: :class:`wdpr_hil.can.host_link.HostLink` on the
    IMAC-style protocol, or :class:`wdpr_hil.can.cia402.drive_link.CanopenDriveLink`
    on CiA 402 drives (the same methods, the same :class:`RigFeedback`; over CiA 402
    the rig's state, fault and error counters of ``link_status`` stay at ENABLED and 0,
    since the link stops the run itself on an EMCY or a node that leaves Operational,
    and the applied torques are the commanded ones as the drives got them, rounded to
    per mille: TPDO1 carries no torque actual).  The pose
    is estimated from the 8 encoder counts by forward kinematics (least
    squares, warm-started from the last pose, wire stretch compensated with
    the commanded tensions) and the pose rate from the wire-length rates.  A
    period without fresh feedback carries the pose and the motor angles forward at
    their last rates (velocities and torques held); the link raises
    :class:`wdpr_hil.can.host_link.RigLinkError` (drives disabled first) when
    feedback stays missing or the rig faults, and so does the bridge when the 8 encoder
    lengths fit no pose (``control.pose_residual_max_m``); that ends the run.

    The bus and the link's frame counters are I/O resources held by the link;
    everything the Diagram computes with lives in the Context.

    Input ports
    -----------
    motor_torque_command : (8,) N m
    commanded_tension : (8,) N, the tensions the controller asks for (stretch model)

    Output ports
    ------------
    measured_state : (12,) [X; X_dot] estimated from the encoders, m, rad, m/s, rad/s
    motor_velocity : (8,) encoder velocities reported by the drives, rad/s
    motor_angle : (8,) encoder angles, rad
    applied_torque : (8,) torques the drives report, N m
    link_status : (17,) see ``LINK_STATUS_FIELDS``

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    link : HostLink or CanopenDriveLink, connected
    estimator : wdpr_hil.model.pose_estimation.EncoderPoseEstimator
    first_feedback : RigFeedback received before the drives were enabled (at rest)
    initial_pose : (6,) pose the first estimate starts from, m and rad
    compensate_stretch : bool, use the commanded tensions in the wire model (False:
        the tensions at home, the estimator's reference)
    """

    def __init__(self, rig, link, estimator, first_feedback, initial_pose,
                 compensate_stretch=True):
        super().__init__()
        self._rig = rig
        self._link = link
        self._estimator = estimator
        self._compensate_stretch = compensate_stretch
        self._rad_per_count = 2.0 * np.pi / rig.encoder_counts_per_rev
        # (with tensions given, as in the loop: this also compiles that path now)
        X0, Xd0, residual, iterations = estimator.estimate(
            first_feedback.position_counts, first_feedback.velocity_rad_s,
            np.asarray(initial_pose, float), estimator.reference_tensions.copy())
        status0 = self._status(first_feedback, True, np.nan, np.nan, residual, iterations)
        self._state_index = self.DeclareDiscreteState(np.concatenate([X0, Xd0]))
        self._velocity_index = self.DeclareDiscreteState(first_feedback.velocity_rad_s)
        self._angle_index = self.DeclareDiscreteState(
            first_feedback.position_counts * self._rad_per_count)
        self._torque_index = self.DeclareDiscreteState(first_feedback.applied_torque_N_m)
        self._status_index = self.DeclareDiscreteState(status0)
        self.motor_torque_command_input = self.DeclareVectorInputPort("motor_torque_command", 8)
        self.commanded_tension_input = self.DeclareVectorInputPort("commanded_tension", 8)
        self.measured_state_output = self.DeclareStateOutputPort("measured_state",
                                                                 self._state_index)
        self.motor_velocity_output = self.DeclareStateOutputPort("motor_velocity",
                                                                 self._velocity_index)
        self.motor_angle_output = self.DeclareStateOutputPort("motor_angle", self._angle_index)
        self.applied_torque_output = self.DeclareStateOutputPort("applied_torque",
                                                                 self._torque_index)
        self.link_status_output = self.DeclareStateOutputPort("link_status",
                                                              self._status_index)
        h = rig.period_s
        self.DeclarePeriodicDiscreteUpdateEvent(h, 0.5 * h, self._exchange_with_rig)

    def _status(self, fb, fresh, period_wall, round_trip, residual, iterations):
        st = self._link.stats
        return np.array([1.0 if fresh else 0.0, fb.counter, int(fb.state), int(fb.fault),
                         fb.fault_axis, fb.commands_lost, fb.checksum_errors,
                         fb.counter_errors, fb.bad_frames, st.feedback_lost, st.feedback_late,
                         st.bad_checksum, st.bad_frames, period_wall, round_trip, residual,
                         iterations], dtype=float)

    def _check_pose_solution(self, t, residual, iterations):
        """Stop the run (drives disabled first) when the 8 encoder lengths do not fit one
        pose: a slipping drum, a broken wire or encoder must not steer the controller."""
        limit = self._rig.pose_residual_max_m
        converged = iterations < self._estimator.max_iterations
        if converged and residual <= limit:
            return
        self._link.disable()
        why = (f"residual {residual * 1e3:.3f} mm > {limit * 1e3:g} mm"
               if converged else f"no convergence in {iterations} iterations")
        raise RigLinkError(f"the encoder wire lengths fit no pose at t = {t:.3f} s "
                           f"(forward kinematics {why}): a slipping drum, a broken wire or "
                           "encoder; drives disabled")

    def _predict_missing_period(self, old, discrete_state):
        """A period without fresh feedback: carry the pose and the motor angles one
        period forward at their last rates (a frozen pose would tell the controller the
        model stopped while the reference moved on)."""
        h = self._rig.period_s
        state = old.value(self._state_index)
        discrete_state.set_value(self._state_index,
                                 np.concatenate([state[:6] + h * state[6:], state[6:]]))
        discrete_state.set_value(self._angle_index, old.value(self._angle_index)
                                 + h * old.value(self._velocity_index))

    def _speed_at_sample(self, fb, old):
        """The drives' speeds (8,) rad/s at the sample instant.

        Their count-difference speeds are period means, half a period old: extrapolate
        linearly from the last used ones, which are ``s`` rig periods older (``s`` from
        the feedback counters: 1 normally, more after periods without feedback or when
        the rig ran several periods between two exchanges).
        """
        spacing = (fb.counter - int(old.value(self._status_index)[_COUNTER])) % 256 or 1
        return speed_at_sample(fb.velocity_rad_s, old.value(self._velocity_index), spacing)

    def _exchange_with_rig(self, context, discrete_state):
        tau = self.motor_torque_command_input.Eval(context)
        sample_time = context.get_time() - 0.5 * self._rig.period_s
        n_rtt = self._link.stats.round_trip.count
        fb = self._link.step(sample_time, tau)
        st = self._link.stats
        period_wall = st.last_period_wall_s
        round_trip = st.round_trip.last_s if st.round_trip.count > n_rtt else np.nan
        old = context.get_discrete_state()
        if fb is None:
            self._predict_missing_period(old, discrete_state)
            status = old.value(self._status_index).copy()
            status[_FRESH], status[_PERIOD_WALL], status[_ROUND_TRIP] = 0.0, period_wall, \
                round_trip
            discrete_state.set_value(self._status_index, status)
            return
        X_last = old.value(self._state_index)[:6]
        tensions = (self.commanded_tension_input.Eval(context) if self._compensate_stretch
                    else None)
        velocity_now = self._speed_at_sample(fb, old)
        X, Xd, residual, iterations = self._estimator.estimate(
            fb.position_counts, velocity_now, X_last, tensions)
        self._check_pose_solution(sample_time, residual, iterations)
        discrete_state.set_value(self._state_index, np.concatenate([X, Xd]))
        discrete_state.set_value(self._velocity_index, fb.velocity_rad_s)
        discrete_state.set_value(self._angle_index, fb.position_counts * self._rad_per_count)
        discrete_state.set_value(self._torque_index, fb.applied_torque_N_m)
        discrete_state.set_value(self._status_index, self._status(
            fb, True, period_wall, round_trip, residual, iterations))
