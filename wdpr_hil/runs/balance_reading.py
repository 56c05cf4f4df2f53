"""``/aero/estimated``: the observer read as a balance, in the terms of the applied load.

The reading (B1 of :mod:`wdpr_hil.model.load_balance`) is the external wrench the
observer's estimate implies at the measured pose; at the program's nominal dynamic
pressure q(t) (the tunnel's set point: the harness knows the program, not the air's
turbulence) and the flow angles of the measured pose it becomes the coefficients a
balance would report (:meth:`wdpr_hil.config.aero.AeroModel.read_states`), laid out as
``/aero/applied`` is (:data:`wdpr_hil.log.channels.AERO_FIELDS`, less its turbulence
sample), so each hold's estimated and applied coefficients compare field by field.

The turbulence makes the applied mean q exceed the nominal one by the factor
E[(1 + I n)^2] = 1 + I^2 (I the intensity): 1e-4 of the coefficients at I = 0.01, well
below what the balance resolves.
"""

import numpy as np

from wdpr_hil.config.aero import wind_on
from wdpr_hil.log.channels import AERO_FIELDS
from wdpr_hil.model.kinematics import twists_from_pose_rates
from wdpr_hil.model.load_balance import balance_reading_of_samples

# The fields of /aero/estimated: those of /aero/applied without the turbulence sample,
# which a balance cannot see.
ESTIMATED_AERO_FIELDS = [f for f in AERO_FIELDS if f != "turbulence"]
ESTIMATED_AERO_DESCRIPTION = (
    "the observer read as a balance (D_hat / mu + N + J^T (tau_cmd - tau_model) / mu at "
    "the measured pose): wrench [f; m about P] in W, alpha and beta of the measured pose "
    "(rad), the program's nominal q (Pa), and the coefficients that wrench means at that q")


def estimated_aero_state(rig, motion, times, signals):
    """The balance's reading (n, 15) of a block of a run's signals, or None when the run
    has no wind (a rig without a tunnel section, a motion that never runs the tunnel).

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig, the nominal model and the tunnel
    motion : MotionProgram or Trajectory, gives the nominal q(t)
    times : (n,) s of run time
    signals : dict with ``disturbance_estimate`` (n, 6), ``measured_state`` (n, 12),
        ``torque_command`` and ``model_torque`` (n, 8), as a run records them
    """
    if rig.tunnel is None or not wind_on(motion) or len(times) == 0:
        return None
    s = signals
    measured = np.ascontiguousarray(s["measured_state"], dtype=float)
    X, X_dot = np.ascontiguousarray(measured[:, :6]), np.ascontiguousarray(measured[:, 6:12])
    wrench = balance_reading_of_samples(rig, s["disturbance_estimate"], measured,
                                        s["torque_command"], s["model_torque"])
    q = np.asarray(motion.dynamic_pressure_Pa.vector_values(np.asarray(times, dtype=float)),
                   dtype=float).reshape(-1)
    return rig.tunnel.aero_model.read_states(X, twists_from_pose_rates(X, X_dot), q, wrench,
                                             rig.tunnel)


def with_balance_reading(rig, motion, times, signals):
    """``signals`` with ``aero_estimated`` (:func:`estimated_aero_state`) added when the
    run has wind; unchanged otherwise."""
    estimate = estimated_aero_state(rig, motion, times, signals)
    return signals if estimate is None else {**signals, "aero_estimated": estimate}
