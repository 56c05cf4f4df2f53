"""What the controller LeafSystems share: the rig's model as kernel arguments (from
the geometry or from a Jacobian table), and the out-of-table error."""

import numpy as np

from wdpr_hil.model import control_law as law
from wdpr_hil.model.jacobian_tables import JacobianTableError

# The tension_feasible signal's two values (set_value copies them).
FEASIBLE, INFEASIBLE = np.ones(1), np.zeros(1)


def model_args(rig):
    """The nominal model as the kernels take it: p_PA, p_WB, mass, I_P, weight wrench,
    M0, C0, mu (m, kg, kg m^2, N and N m, kg m^2, N m s/rad, m/rad)."""
    return (rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.weight_wrench,
            rig.M0, rig.C0, rig.mu)


def tabulated_model_args(rig, jacobian_table):
    """The table's kernel arguments followed by the model without the geometry
    (what the tabulated kernels take in place of :func:`model_args`)."""
    if jacobian_table.rig_sha256 != rig.sha256:
        raise JacobianTableError(
            f"the Jacobian table was built for rig '{jacobian_table.rig_name}' (sha256 "
            f"{jacobian_table.rig_sha256}, file {jacobian_table.rig_path}), not for rig "
            f"'{rig.name}' (sha256 {rig.sha256}, file {rig.path})")
    return jacobian_table.kernel_args() + model_args(rig)[2:]


def raise_out_of_table(system_name, jacobian_table, X, time):
    """Raise RuntimeError: the measured pose X left the Jacobian table."""
    message = jacobian_table.out_of_range_message(X) or "pose outside the Jacobian table"
    raise RuntimeError(f"{system_name} at t = {time:.6g} s: {message}")


def declare_controller_ports(system, rig, initial_tensions, initial_friction_N_m,
                             model_torque_of_its_own=True):
    """Declare the state and the ports every controller LeafSystem has (the backstepping
    law's and the computed-torque baseline's), so that either fits the controller Diagram.

    Sets on ``system`` the discrete-state indices ``_torque_index``,
    ``_model_torque_index`` (the torque's own index when ``model_torque_of_its_own`` is
    False: a law whose whole torque is model torque), ``_s1_index``, ``_tension_index``,
    ``_feasible_index``, ``_friction_index``, ``_regressor_index``, and the ports
    ``desired_state_input`` (18), ``measured_state_input`` (12),
    ``disturbance_estimate_input`` (6, N m), ``motor_velocity_input`` (8, rad/s),
    ``friction_parameters_input`` (2) and the state outputs ``motor_torque_command``,
    ``model_torque`` (8, N m), ``sliding_surface`` (6), ``commanded_tension`` (8, N),
    ``tension_feasible`` (1), ``friction_estimate`` (8, N m), ``friction_regressor``.
    The torques start at mu T0 for the initial tensions T0 (N), the friction estimates at
    ``initial_friction_N_m``.
    """
    T0 = np.asarray(initial_tensions, dtype=float)
    s = system
    s._torque_index = s.DeclareDiscreteState(rig.mu * T0)
    s._model_torque_index = (s.DeclareDiscreteState(rig.mu * T0) if model_torque_of_its_own
                             else s._torque_index)
    s._s1_index = s.DeclareDiscreteState(np.zeros(6))
    s._tension_index = s.DeclareDiscreteState(T0)
    s._feasible_index = s.DeclareDiscreteState(np.ones(1))
    s._friction_index = s.DeclareDiscreteState(np.full(law.NUM_DRIVES,
                                                       float(initial_friction_N_m)))
    s._regressor_index = s.DeclareDiscreteState(np.zeros(law.REGRESSOR_SIZE))
    s.desired_state_input = s.DeclareVectorInputPort("desired_state", 18)
    s.measured_state_input = s.DeclareVectorInputPort("measured_state", 12)
    s.disturbance_estimate_input = s.DeclareVectorInputPort("disturbance_estimate", 6)
    s.motor_velocity_input = s.DeclareVectorInputPort("motor_velocity", law.NUM_DRIVES)
    s.friction_parameters_input = s.DeclareVectorInputPort("friction_parameters", 2)
    for name, index in (("motor_torque_command", s._torque_index),
                        ("model_torque", s._model_torque_index),
                        ("sliding_surface", s._s1_index),
                        ("commanded_tension", s._tension_index),
                        ("tension_feasible", s._feasible_index),
                        ("friction_estimate", s._friction_index),
                        ("friction_regressor", s._regressor_index)):
        setattr(s, f"{name}_output", s.DeclareStateOutputPort(name, index))
