"""BacksteppingSmcController and NonlinearDisturbanceObserver, and their Diagram
(which takes the computed-torque baseline of :mod:`drake_systems.computed_torque` in
place of the backstepping law when the gain set says so).

Both systems take an optional offline Jacobian table
(:class:`wdpr_hil.model.jacobian_tables.JacobianTable`, as the paper precomputes J
and (J^T)^+): with one they call the tabulated kernels of
:mod:`wdpr_hil.model.control_law`, which look J, J_dot and (J^T)^+ up instead of
computing them from the geometry, and raise ``RuntimeError`` naming the pose
coordinate when the measured pose leaves the table.  Without one (the
default) they compute exactly what they computed before tables existed.
"""

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_systems.computed_torque import ComputedTorqueController
from drake_systems.controller_model import (FEASIBLE as _FEASIBLE, INFEASIBLE as _INFEASIBLE,
                                            declare_controller_ports,
                                            model_args as _model_args,
                                            raise_out_of_table as _raise_out_of_table,
                                            tabulated_model_args as _tabulated_model_args)
from wdpr_hil.model import breakaway
from wdpr_hil.model import control_law as law


def _highpass_factor(corner_rad_s, period_s):
    """The low-pass step factor 1 - exp(-w h) of a corner w (rad/s) at period h (0: off)."""
    return 0.0 if corner_rad_s <= 0 else float(-np.expm1(-corner_rad_s * period_s))


class NonlinearDisturbanceObserver(LeafSystem):
    """Sampled nonlinear disturbance observer of eq. (25), Q = P X_dot, K = P A^-1,
    with the on-line identification of the drives' friction from its estimate.

    See :mod:`wdpr_hil.model.control_law` for the discretisation and
    :func:`wdpr_hil.model.control_law.friction_identification_update` for the
    identification.  The estimate computed at sample k is held in the Context
    and read by the controller at sample k + 1 (one period of computation
    latency, as on the rig); so are the friction parameters.

    Input ports
    -----------
    measured_state : (12,) [X; X_dot]
    motor_torque : (8,) model torque of the command applied from this sample
        to the next, N m (the controller's ``model_torque``)
    friction_regressor : (24,) the controller's friction regressor
        [tanh(th_r_dot / slip); th_r_dot rad/s; tanh(th_d_dot / slip) of the
        planned motion] (see :data:`wdpr_hil.model.control_law.REGRESSOR_SIZE`)

    Output ports
    ------------
    disturbance_estimate : (6,) D_hat, N m (torque-scaled generalized force)
    friction_parameters : (2,) identified [Coulomb level N m, viscous correction
        N m s/rad] of the drives, starting from the gain set's
        ``friction_compensation_N_m`` and 0

    ``jacobian_table`` (optional): take J and J_dot from this table of ``rig``.
    """

    def __init__(self, rig, gains, jacobian_table=None):
        super().__init__()
        self._rig = rig
        self._table = jacobian_table
        self._model = (_model_args(rig) if jacobian_table is None
                       else _tabulated_model_args(rig, jacobian_table))
        self._P = np.asarray(gains.P, dtype=float)
        self._kind = (law.OBS_FORWARD if gains.observer_discretisation == "forward_euler"
                      else law.OBS_BACKWARD)
        self._identification = (gains.friction_adaptation_rate_per_s,
                                 gains.friction_adaptation_hold_s,
                                 gains.friction_identification_window_s,
                                 gains.friction_compensation_max_N_m,
                                 gains.viscous_correction_max_N_m_s_per_rad,
                                 gains.identify_viscous_friction,
                                 _highpass_factor(gains.friction_highpass_rad_s, rig.period_s),
                                 gains.friction_identification_speed_rad_s,
                                 rig.period_s)
        self._enabled = gains.observer_enabled
        initial = np.zeros(law.ID_STATE_SIZE)
        initial[law.ID_PARAMS] = gains.friction_compensation_N_m
        self._z_index = self.DeclareDiscreteState(np.zeros(6))
        self._estimate_index = self.DeclareDiscreteState(np.zeros(6))
        self._identification_index = self.DeclareDiscreteState(initial)
        self._parameters_index = self.DeclareDiscreteState(
            initial[law.ID_PARAMS:law.ID_PARAMS + 2])
        self.measured_state_input = self.DeclareVectorInputPort("measured_state", 12)
        self.motor_torque_input = self.DeclareVectorInputPort("motor_torque", 8)
        self.friction_regressor_input = self.DeclareVectorInputPort("friction_regressor",
                                                                    law.REGRESSOR_SIZE)
        self.disturbance_estimate_output = self.DeclareStateOutputPort(
            "disturbance_estimate", self._estimate_index)
        self.friction_parameters_output = self.DeclareStateOutputPort(
            "friction_parameters", self._parameters_index)
        if self._enabled:
            self.DeclarePeriodicDiscreteUpdateEvent(rig.period_s, 0.0, self._estimate)

    def _estimate(self, context, discrete_state):
        y = self.measured_state_input.Eval(context)
        tau = self.motor_torque_input.Eval(context)
        state = context.get_discrete_state()
        z = state.value(self._z_index)
        if self._table is None:
            D_hat, z_next, Phi, J = law.observer_step(
                z, y[:6], y[6:], tau, *self._model, self._P, self._rig.period_s, self._kind)
        else:
            D_hat, z_next, Phi, J, in_range = law.observer_step_tabulated(
                z, y[:6], y[6:], tau, *self._model, self._P, self._rig.period_s, self._kind)
            if not in_range:
                _raise_out_of_table(self.get_name(), self._table, y[:6], context.get_time())
        identification = law.friction_identification_update(
            state.value(self._identification_index), Phi, J, D_hat,
            self.friction_regressor_input.Eval(context), *self._identification)
        discrete_state.set_value(self._estimate_index, D_hat)
        discrete_state.set_value(self._z_index, z_next)
        discrete_state.set_value(self._identification_index, identification)
        discrete_state.set_value(self._parameters_index,
                                 identification[law.ID_PARAMS:law.ID_PARAMS + 2])


def law_gain_arguments(rig, gains, torque_map=None):
    """The gain-set arguments of :func:`wdpr_hil.model.control_law.controller_step` (and
    of its tabulated twin), after the model's, in their order: the one place they are
    listed (the system, the tests and the benchmarks call the kernel with them).

    ``torque_map``: law.MAP_PINV or law.MAP_TENSION instead of the gain set's.
    """
    g = gains
    if torque_map is None:
        torque_map = law.MAP_PINV if g.torque_map == "pseudo_inverse" else law.MAP_TENSION
    return (g.vartheta, g.chi, g.K_P, g.sliding_feedback_in_law,
            law.SWITCH_SGN if g.switching == "sgn" else law.SWITCH_BOUNDARY,
            g.boundary_layer_width, torque_map, g.tension_reference_N, rig.tension_min_N,
            rig.tension_max_N, g.friction_slip_speed_rad_s, g.drive_damping_N_m_s_per_rad,
            g.joint_speed_gain_N_m_s_per_rad, g.friction_lead_s)


class BacksteppingSmcController(LeafSystem):
    """Backstepping sliding-mode law of eq. (40)-(48), sampled at the rig period.

    The torque computed at sample k is held over the next period (zero-order
    hold with one period of computation latency).

    Input ports
    -----------
    desired_state : (18,) [X_d; X_d_dot; X_d_ddot]
    measured_state : (12,) [X; X_dot]
    disturbance_estimate : (6,) D_hat, N m
    motor_velocity : (8,) measured drive speeds, rad/s (drive-mode damping and
        joint-speed feedback)
    friction_parameters : (2,) [Coulomb level N m, viscous correction N m s/rad]
        of the friction compensation (the observer's identification)

    Output ports
    ------------
    motor_torque_command : (8,) N m
    model_torque : (8,) the part of the command the rigid model explains, N m
    sliding_surface : (6,) s1 = e_dot + (kappa + Gamma) e
    commanded_tension : (8,) tensions the law asks for, N
    tension_feasible : (1,) 1.0 when the tension distribution stayed in bounds
    friction_estimate : (8,) the Coulomb friction level each drive's
        compensation uses, N m
    friction_regressor : (24,) [tanh(th_r_dot / slip); th_r_dot rad/s], the
        factors of the compensation, and tanh(th_d_dot / slip) of the planned
        motion (for the identification: when the program makes the drives slide)

    ``jacobian_table`` (optional): take J, J_dot and (J^T)^+ from this table
    of ``rig``.

    With ``breakaway_offset_time_constant_s`` > 0 the command also carries each drive's
    breakaway offset at a start from rest (:mod:`wdpr_hil.model.breakaway`: the edge of
    its friction band that the hold left it at, from its creep), clipped, as the
    joint-speed feedback is, so that it never moves a wire's tension out of
    [T_min, T_max]; its state is one more discrete state group of the Context.  Like the
    compensation it is not model torque: the observer is not told it.
    """

    def __init__(self, rig, gains, initial_tensions, jacobian_table=None):
        super().__init__()
        self._rig = rig
        self._table = jacobian_table
        self._model = (_model_args(rig) if jacobian_table is None
                       else _tabulated_model_args(rig, jacobian_table))
        g = gains
        self._args = law_gain_arguments(rig, gains)
        self._law = law.controller_step if jacobian_table is None else \
            law.controller_step_tabulated
        declare_controller_ports(self, rig, initial_tensions, g.friction_compensation_N_m)
        self._breakaway_args = None
        if g.breakaway_offset_time_constant_s > 0:
            h = rig.period_s
            self._breakaway_args = (min(1.0, h / g.breakaway_creep_time_constant_s),
                                    g.breakaway_creep_speed_rad_s,
                                    float(np.exp(-h / g.breakaway_offset_time_constant_s)))
            self._breakaway_index = self.DeclareDiscreteState(breakaway.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(rig.period_s, 0.0, self._compute_torques)

    @property
    def law_kernel(self):
        """The numba kernel each update calls: :func:`wdpr_hil.model.control_law.controller_step`,
        or ``controller_step_tabulated`` with a Jacobian table (which returns ``in_range``
        after the six results)."""
        return self._law

    def law_arguments(self, desired_state, measured_state, disturbance_estimate,
                      motor_velocity, friction_parameters):
        """The arguments of :attr:`law_kernel` for these input values, in its order: what
        each update passes (the one place they are listed, so that a benchmark or a test
        calling the kernel cannot drift from the system).

        Parameters
        ----------
        desired_state : (18,) [X_d; X_d_dot; X_d_ddot], m, rad and their rates
        measured_state : (12,) [X; X_dot], m, rad, m/s, rad/s
        disturbance_estimate : (6,) D_hat, N m
        motor_velocity : (8,) measured drive speeds, rad/s
        friction_parameters : (2,) [Coulomb level N m, viscous correction N m s/rad]

        Returns
        -------
        tuple
            The pose and rate slices, the inputs, the rig's model arguments (from the
            geometry or the table) and the gain set's arguments.
        """
        d, y = desired_state, measured_state
        return (y[:6], y[6:], d[:6], d[6:12], d[12:], disturbance_estimate, motor_velocity,
                friction_parameters, *self._model, *self._args)

    def _compute_torques(self, context, discrete_state):
        d = self.desired_state_input.Eval(context)
        y = self.measured_state_input.Eval(context)
        D_hat = self.disturbance_estimate_input.Eval(context)
        theta_dot = self.motor_velocity_input.Eval(context)
        friction = self.friction_parameters_input.Eval(context)
        results = self._law(*self.law_arguments(d, y, D_hat, theta_dot, friction))
        if self._table is not None:
            *results, in_range = results
            if not in_range:
                _raise_out_of_table(self.get_name(), self._table, y[:6], context.get_time())
        tau, tau_model, s1, T, feasible, regressor = results
        if self._breakaway_args is not None:
            tau = tau + self._breakaway_offset(context, discrete_state, tau, regressor,
                                               theta_dot, friction, T)
        discrete_state.set_value(self._friction_index, np.full(law.NUM_DRIVES, friction[0]))
        discrete_state.set_value(self._regressor_index, regressor)
        discrete_state.set_value(self._torque_index, tau)
        discrete_state.set_value(self._model_torque_index, tau_model)
        discrete_state.set_value(self._s1_index, s1)
        discrete_state.set_value(self._tension_index, T)
        discrete_state.set_value(self._feasible_index, _FEASIBLE if feasible else _INFEASIBLE)

    def _breakaway_offset(self, context, discrete_state, tau, regressor, theta_dot, friction,
                          T):
        """The breakaway offset of this period (N m, clipped to the wires' tension bounds
        beyond T), with its state advanced in ``discrete_state``."""
        n = law.NUM_DRIVES
        compensation = friction[0] * regressor[:n] + friction[1] * regressor[n:2 * n]
        offset, state = breakaway.breakaway_offset_update(
            context.get_discrete_state(self._breakaway_index).value(), regressor[2 * n:],
            theta_dot, tau, compensation, friction[0], *self._breakaway_args)
        discrete_state.set_value(self._breakaway_index, state)
        rig = self._rig
        return law.within_tension_bounds(offset, T, rig.mu, rig.tension_min_N,
                                         rig.tension_max_N)


def build_controller_subsystem(rig, gains, initial_tensions, jacobian_table=None):
    """Observer + controller as one Diagram, the unit that simulation and HIL share.

    The controller is the gain set's ``controller``: the backstepping law
    (:class:`BacksteppingSmcController`, named ``backstepping_smc``) or the
    computed-torque baseline (:class:`drake_systems.computed_torque.ComputedTorqueController`,
    named ``computed_torque``), which have the same ports.  The observer runs in both
    (its estimate stays zero with ``observer_enabled: false``); the computed-torque law
    does not use it.

    ``jacobian_table`` (optional, a JacobianTable of ``rig``): both systems take
    J, J_dot and (J^T)^+ from it; a measured pose outside the table raises
    RuntimeError naming the coordinate during the simulation.

    Exported inputs: desired_state (18), measured_state (12), motor_velocity (8).
    Exported outputs: motor_torque_command (8), model_torque (8), disturbance_estimate (6),
    sliding_surface (6), commanded_tension (8), tension_feasible (1),
    friction_estimate (8).
    """
    builder = DiagramBuilder()
    law_system = (ComputedTorqueController if gains.controller == "computed_torque"
                  else BacksteppingSmcController)
    controller = builder.AddNamedSystem(
        gains.controller, law_system(rig, gains, initial_tensions, jacobian_table))
    observer = builder.AddNamedSystem("disturbance_observer",
                                      NonlinearDisturbanceObserver(rig, gains, jacobian_table))
    builder.Connect(observer.disturbance_estimate_output,
                    controller.disturbance_estimate_input)
    builder.Connect(controller.model_torque_output, observer.motor_torque_input)
    builder.Connect(controller.friction_regressor_output, observer.friction_regressor_input)
    builder.Connect(observer.friction_parameters_output, controller.friction_parameters_input)
    builder.ExportInput(controller.desired_state_input, "desired_state")
    measured = builder.ExportInput(controller.measured_state_input, "measured_state")
    builder.ConnectInput(measured, observer.measured_state_input)
    builder.ExportInput(controller.motor_velocity_input, "motor_velocity")
    builder.ExportOutput(controller.motor_torque_command_output, "motor_torque_command")
    builder.ExportOutput(controller.model_torque_output, "model_torque")
    builder.ExportOutput(observer.disturbance_estimate_output, "disturbance_estimate")
    builder.ExportOutput(controller.sliding_surface_output, "sliding_surface")
    builder.ExportOutput(controller.commanded_tension_output, "commanded_tension")
    builder.ExportOutput(controller.tension_feasible_output, "tension_feasible")
    builder.ExportOutput(controller.friction_estimate_output, "friction_estimate")
    diagram = builder.Build()
    diagram.set_name("controller")
    return diagram
