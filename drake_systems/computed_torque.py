"""ComputedTorqueController: the computed-torque PD baseline, with the ports of
:class:`drake_systems.controller.BacksteppingSmcController`.

The law is :mod:`wdpr_hil.model.computed_torque` (CASPR's ``ComputedTorqueController``
with the backstepping law's tension distribution and drive-side torque map); with a
Jacobian table (:class:`wdpr_hil.model.jacobian_tables.JacobianTable`) it calls the
tabulated kernel and raises ``RuntimeError`` naming the pose coordinate when the
measured pose leaves the table, as the backstepping law does.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_systems.controller_model import (FEASIBLE, INFEASIBLE, declare_controller_ports,
                                            model_args,
                                            raise_out_of_table, tabulated_model_args)
from wdpr_hil.model import computed_torque as ctc


class ComputedTorqueController(LeafSystem):
    """Computed-torque PD law, sampled at the rig period.

    The torque computed at sample k is held over the next period (zero-order hold
    with one period of computation latency), as the backstepping law's.

    Input ports
    -----------
    desired_state : (18,) [X_d; X_d_dot; X_d_ddot]
    measured_state : (12,) [X; X_dot]
    disturbance_estimate : (6,) D_hat, N m; not used by the law (the baseline has no
        observer), declared so the controller Diagram connects either law alike
    motor_velocity : (8,) measured drive speeds, rad/s; not used (no drive-mode damping,
        no joint-speed feedback)
    friction_parameters : (2,) the observer's identified friction; not used (no
        friction compensation)

    Output ports
    ------------
    motor_torque_command : (8,) N m
    model_torque : (8,) the same torques: all of the command is the rigid model's
    sliding_surface : (6,) the error combination s = e_dot + K_d^-1 K_p e (the PD's
        feedback is K_d s), pose units per s
    commanded_tension : (8,) tensions the law asks for, N
    tension_feasible : (1,) 1.0 when the tension distribution stayed in bounds
    friction_estimate : (8,) zeros, N m (no friction compensation)
    friction_regressor : (24,) zeros (no compensation: nothing for the observer's
        friction identification to learn from)

    ``jacobian_table`` (optional): take J and J_dot from this table of ``rig``.
    """

    def __init__(self, rig, gains, initial_tensions, jacobian_table=None):
        super().__init__()
        self._table = jacobian_table
        self._model = (model_args(rig) if jacobian_table is None
                       else tabulated_model_args(rig, jacobian_table))
        self._args = (np.asarray(gains.ctc_K_p, dtype=float),
                      np.asarray(gains.ctc_K_d, dtype=float), gains.tension_reference_N,
                      rig.tension_min_N, rig.tension_max_N)
        declare_controller_ports(self, rig, initial_tensions, 0.0,
                                 model_torque_of_its_own=False)
        self.DeclarePeriodicDiscreteUpdateEvent(rig.period_s, 0.0, self._compute_torques)

    def _compute_torques(self, context, discrete_state):
        d = self.desired_state_input.Eval(context)
        y = self.measured_state_input.Eval(context)
        if self._table is None:
            tau, s, T, feasible = ctc.computed_torque_step(
                y[:6], y[6:], d[:6], d[6:12], d[12:], *self._model, *self._args)
        else:
            tau, s, T, feasible, in_range = ctc.computed_torque_step_tabulated(
                y[:6], y[6:], d[:6], d[6:12], d[12:], *self._model, *self._args)
            if not in_range:
                raise_out_of_table(self.get_name(), self._table, y[:6], context.get_time())
        discrete_state.set_value(self._torque_index, tau)
        discrete_state.set_value(self._s1_index, s)
        discrete_state.set_value(self._tension_index, T)
        discrete_state.set_value(self._feasible_index, FEASIBLE if feasible else INFEASIBLE)
