"""MotorDrives: the 8 servo drives in torque mode (amplifier side and encoders)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (BasicVector, LeafSystem, NumericParameterIndex,
                                       ValueProducer)

from drake_systems.cable_plant import PARAMETER_FIELDS
from drake_systems.rig_structure import require_same_structure
from wdpr_hil.model.drive_electronics import (delayed_command_response, encoder_angle,
                                              encoder_counts, encoder_velocity,
                                              saturated_torque, torque_loop_response)
from wdpr_hil.model.period_jitter import PeriodJitter


class MotorDrives(LeafSystem):
    """Torque-mode servo drives: torque loop, saturation and encoders.

    The commanded torque is clipped at the drive's peak torque and followed by
    a first-order torque loop (time constant tau_i).  The torque handed to the
    mechanism for the coming period is the exact mean of the loop's response
    over that period (so the impulse on the rotor is exact), and the loop
    state at the period's end is kept in the Context.  Motor angles are
    quantised to the encoder's counts; the velocity is the count difference
    over one period, as a drive computes it on its own clock: the drives and the
    mechanism run on uniform periods h.  Host jitter (``period_jitter``) acts where
    it does on a rig: the command of period k takes effect j_k after the period's
    start, the previous command holding until then (the loop's mean and end state
    stay exact, :func:`wdpr_hil.model.drive_electronics.delayed_command_response`).
    The rotor's inertia M0, viscous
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

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    initial_torque : (8,) N m, the torque loop's state and the command before the run
    period_jitter : wdpr_hil.model.period_jitter.PeriodJitter, optional
        Arrival delays of the host's commands (none by default).  The command in
        effect before the new one arrives is kept in the discrete state.

    Parameters in the Context: the jitter's scale and seed are a numeric parameter
    [std_s s, seed] (default: ``period_jitter``'s); the delay of the period at the
    Context's time is a cache entry of it.  Whether the jitter is active at all is the
    system's structure.  :meth:`set_plant` puts another drawn plant's jitter and initial
    torque into a Context.
    """

    def __init__(self, rig, initial_torque, period_jitter=None):
        super().__init__()
        self._rig = rig
        h = rig.period_s
        jitter = PeriodJitter() if period_jitter is None else period_jitter
        self._jitter_active = jitter.active
        self._jitter_index = self.DeclareNumericParameter(BasicVector(_jitter_vector(jitter)))
        jitter_ticket = self.numeric_parameter_ticket(NumericParameterIndex(self._jitter_index))
        self._decay = np.exp(-h / rig.torque_tau_s)
        # mean over [0, h] of exp(-t / tau):
        self._mean_decay = rig.torque_tau_s / h * (1.0 - self._decay)
        self._rad_per_count = 2.0 * np.pi / rig.encoder_counts_per_rev
        self._peak = float(rig.peak_torque_N_m)
        self._torque_index = self.DeclareDiscreteState(np.asarray(initial_torque, float))
        self._counts_index = self.DeclareDiscreteState(np.zeros(8))
        torque_tickets = {self.discrete_state_ticket(self._torque_index)}
        if self._jitter_active:
            # the command in effect until the period's new one arrives, N m
            self._previous_command_index = self.DeclareDiscreteState(
                np.asarray(initial_torque, float))
            # the delays of the Context's jitter parameter (a cache entry: made once per
            # Context, it memoises the delay of the current period, read twice a period)
            self._delays_cache = self.DeclareCacheEntry(
                "command delays", ValueProducer(
                    allocate=lambda: AbstractValue.Make(CommandDelays(jitter, h)),
                    calc=self._calc_command_delays),
                prerequisites_of_calc={jitter_ticket})
            torque_tickets |= {self.discrete_state_ticket(self._previous_command_index),
                               self.time_ticket(), jitter_ticket}
        self.torque_command_input = self.DeclareVectorInputPort("torque_command", 8)
        torque_tickets.add(self.torque_command_input.ticket())
        self.rotor_angle_input = self.DeclareVectorInputPort("rotor_angle", 8)
        self.applied_torque_output = self.DeclareVectorOutputPort(
            "applied_torque", 8, self._calc_applied_torque,
            prerequisites_of_calc=torque_tickets)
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

    @property
    def jitter_active(self):
        """Whether the system was built with host jitter (its structure)."""
        return self._jitter_active

    def period_jitter(self, context):
        """The :class:`PeriodJitter` of the parameters in ``context`` (this system's)."""
        std_s, seed = context.get_numeric_parameter(self._jitter_index).value()
        return PeriodJitter(std_s=float(std_s), seed=int(seed))

    def set_plant(self, context, plant_rig, initial_torque, period_jitter=None):
        """Make ``context`` (this system's) the drives of a drawn plant before its run:
        the torque loop and the command at ``initial_torque`` (8,) N m, the encoders at
        zero, the jitter parameter ``period_jitter`` (None: none).

        Raises
        ------
        ValueError
            ``plant_rig`` differs from the built rig in a drive field (period, torque
            loop, saturation, encoders), or the jitter is active where the system was
            built without (or the reverse): both are the system's structure.
        """
        require_same_structure(self._rig, plant_rig, (), "MotorDrives",
                               unused=PARAMETER_FIELDS + ("sensor",))
        jitter = PeriodJitter() if period_jitter is None else period_jitter
        if jitter.active != self._jitter_active:
            raise ValueError(f"MotorDrives: built {'with' if self._jitter_active else 'without'}"
                             f" host jitter, cannot run a plant "
                             f"{'without' if self._jitter_active else 'with'} it: build another")
        context.get_mutable_numeric_parameter(self._jitter_index).SetFromVector(
            _jitter_vector(jitter))
        state = context.get_mutable_discrete_state()
        torque = np.asarray(initial_torque, float)
        state.set_value(self._torque_index, torque)
        state.set_value(self._counts_index, np.zeros(8))
        if self._jitter_active:
            state.set_value(self._previous_command_index, torque)

    def _calc_command_delays(self, context, value):
        value.set_value(CommandDelays(self.period_jitter(context), self._rig.period_s))

    def _command_delay(self, context):
        """Delay j_k (s) of the command of the period that starts now."""
        return self._delays_cache.Eval(context).delay(
            int(round(context.get_time() / self._rig.period_s)))

    def _delayed_response(self, context):
        """(mean, end) of the torque loop over the period that starts now, the new
        command arriving j_k late (jitter active only)."""
        state = context.get_discrete_state()
        return delayed_command_response(
            state.value(self._previous_command_index), self.torque_command_input.Eval(context),
            state.value(self._torque_index), self._peak, self._command_delay(context),
            self._rig.period_s, self._rig.torque_tau_s)

    def _calc_applied_torque(self, context, output):
        if self._jitter_active:
            output.SetFromVector(self._delayed_response(context)[0])
            return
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
        if self._jitter_active:
            discrete_state.set_value(self._torque_index, self._delayed_response(context)[1])
            discrete_state.set_value(self._previous_command_index,
                                     self.torque_command_input.Eval(context))
        else:
            start = context.get_discrete_state().value(self._torque_index)
            discrete_state.set_value(self._torque_index, torque_loop_response(
                self.torque_command_input.Eval(context), start, self._peak, self._decay))
        discrete_state.set_value(self._counts_index, encoder_counts(
            self.rotor_angle_input.Eval(context), self._rad_per_count))


class CommandDelays:
    """The command delays j_k of one Context's :class:`PeriodJitter` (the value of the
    drives' cache entry of the jitter parameter, so each Context has its own), with the
    last period's memoised: each period reads it twice (the applied torque and the
    update), and j_k costs a generator seeding."""

    def __init__(self, jitter, period_s):
        self._jitter, self._period_s = jitter, period_s
        self._k, self._delay = None, 0.0

    def delay(self, k):
        """j_k, s, of drive period k (:meth:`PeriodJitter.command_delay`)."""
        if k != self._k:
            self._k, self._delay = k, self._jitter.command_delay(k, self._period_s)
        return self._delay


def _jitter_vector(jitter):
    """The drives' numeric parameter of a :class:`PeriodJitter`: [std_s s, seed]."""
    if not 0 <= int(jitter.seed) < 2 ** 53:   # a float64 holds every integer below 2^53
        raise ValueError(f"jitter seed must be in [0, 2^53), got {jitter.seed}")
    return np.array([float(jitter.std_s), float(jitter.seed)])
