"""What the controller LeafSystems share: the rig's model as kernel arguments (from
the geometry or from a Jacobian table), and the out-of-table error."""

import numpy as np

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
