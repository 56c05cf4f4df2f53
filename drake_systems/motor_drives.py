"""MotorDrives: the 8 servo drives in torque mode (amplifier side and encoders)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from wdpr_hil.model.drive_electronics import (encoder_angle, encoder_counts,
                                              encoder_velocity, saturated_torque,
                                              torque_loop_response)


class MotorDrives(LeafSystem):
    """Torque-mode servo drives: torque loop, saturation and encoders.

    The commanded torque is clipped at the drive's peak torque and followed by
    a first-order torque loop (time constant tau_i).  The torque handed to the
    mechanism for the coming period is the exact mean of the loop's response
    over that period (so the impulse on the rotor is exact), and the loop
    state at the period's end is kept in the Context.  Motor angles are
    quantised to the encoder's counts; the velocity is the count difference
    over one period, as a drive computes it.  The rotor's inertia M0, viscous
    and Coulomb friction and the transmission mu act in the mechanism
    integrator (``CablePlant``), where the stiff wire couples them to the
    platform; they are the same rig parameters.

    Input ports
    -----------
    torque_command : (8,) N m
    rotor_angle : (8,) true rotor angles from the plant, rad

    Output ports
    ------------
    applied_torque : (8,) mean torque applied over the coming period, N m
    motor_angle : (8,) encoder angles, rad (quantised)
    motor_velocity : (8,) encoder velocities, rad/s (count difference / period)
    """

    def __init__(self, rig, initial_torque):
        super().__init__()
        self._rig = rig
        h = rig.period_s
        self._decay = np.exp(-h / rig.torque_tau_s)
        # mean over [0, h] of exp(-t / tau):
        self._mean_decay = rig.torque_tau_s / h * (1.0 - self._decay)
        self._rad_per_count = 2.0 * np.pi / rig.encoder_counts_per_rev
        self._peak = float(rig.peak_torque_N_m)
        self._torque_index = self.DeclareDiscreteState(np.asarray(initial_torque, float))
        self._counts_index = self.DeclareDiscreteState(np.zeros(8))
        self.torque_command_input = self.DeclareVectorInputPort("torque_command", 8)
        self.rotor_angle_input = self.DeclareVectorInputPort("rotor_angle", 8)
        self.applied_torque_output = self.DeclareVectorOutputPort(
            "applied_torque", 8, self._calc_applied_torque,
            prerequisites_of_calc={self.torque_command_input.ticket(),
                                   self.discrete_state_ticket(self._torque_index)})
        self.motor_angle_output = self.DeclareVectorOutputPort(
            "motor_angle", 8, self._calc_encoder_angle,
            prerequisites_of_calc={self.rotor_angle_input.ticket()})
        self.motor_velocity_output = self.DeclareVectorOutputPort(
            "motor_velocity", 8, self._calc_encoder_velocity,
            prerequisites_of_calc={self.rotor_angle_input.ticket(),
                                   self.discrete_state_ticket(self._counts_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(h, 0.0, self._advance_drives)

    def saturate(self, torque):
        """Torque clipped at the peak torque, N m."""
        return saturated_torque(np.asarray(torque, dtype=float), self._peak)

    @property
    def rad_per_count(self):
        """The encoders' resolution, rad."""
        return self._rad_per_count

    def encoder_angle(self, rotor_angle):
        """Encoder angles, rad, of true rotor angles ``rotor_angle`` (rad, any shape):
        the rotor angle rounded to whole counts.  The ``motor_angle`` port computes
        this; runs that log the true angles apply it afterwards instead
        (:class:`wdpr_hil.log.block_layout.BlockLayout`), so that no Python calc runs
        each period for the log alone."""
        return encoder_angle(rotor_angle, self._rad_per_count)

    def _calc_applied_torque(self, context, output):
        start = context.get_discrete_state().value(self._torque_index)
        output.SetFromVector(torque_loop_response(self.torque_command_input.Eval(context),
                                                  start, self._peak, self._mean_decay))

    def _calc_encoder_angle(self, context, output):
        output.SetFromVector(self.encoder_angle(self.rotor_angle_input.Eval(context)))

    def _calc_encoder_velocity(self, context, output):
        previous = context.get_discrete_state().value(self._counts_index)
        output.SetFromVector(encoder_velocity(self.rotor_angle_input.Eval(context), previous,
                                              self._rad_per_count, self._rig.period_s))

    def _advance_drives(self, context, discrete_state):
        start = context.get_discrete_state().value(self._torque_index)
        discrete_state.set_value(self._torque_index, torque_loop_response(
            self.torque_command_input.Eval(context), start, self._peak, self._decay))
        discrete_state.set_value(self._counts_index, encoder_counts(
            self.rotor_angle_input.Eval(context), self._rad_per_count))
