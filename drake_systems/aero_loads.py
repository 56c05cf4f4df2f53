"""AeroLoads: the aerodynamic wrench on the aircraft model, from its pose, twist and q.

One Python output calc a period (the numba kernel
:func:`wdpr_hil.model.aero_loads.aero_state_into`) gives the whole aero state, the wrench
and what a run logs of it (alpha, beta, q, the coefficients), on ONE output port; the
plant's wrench is picked out of it by a C++ ``Demultiplexer``, so the logger and the
plant share the one calc.  The dynamic pressure comes from a C++ ``TrajectorySource`` of
the run's q schedule with the turbulence sampled into it beforehand
(:func:`effective_dynamic_pressure`): nothing of q costs Python per period.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Demultiplexer, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from wdpr_hil.model.aero_loads import AERO_STATE_SIZE, aero_state_into
from wdpr_hil.model.turbulence import gauss_markov_sequence, turbulent_dynamic_pressure

# Names of the systems add_aero_loads adds to a Diagram.
AERO_LOADS_NAME = "aero_loads"
DYNAMIC_PRESSURE_NAME = "dynamic_pressure"
AERO_WRENCH_NAME = "aero_wrench"


class AeroLoads(LeafSystem):
    """The aerodynamic load of :mod:`wdpr_hil.model.aero_loads`, as a Drake system.

    Input ports
    -----------
    pose : (6,) X = (x, y, z, roll, pitch, yaw), m and rad.
    twist : (6,) [v_WP; w_WP] in W, m/s and rad/s.
    dynamic_pressure : (1,) q the model sees, Pa (<= 0: no load).

    Output ports
    ------------
    aero_state : (15,) the wrench [f; m about P] in W (N, N m), alpha, beta (rad), q (Pa)
        and C_L, C_D, C_Y, C_l, C_m, C_n (damping included); the layout of
        :mod:`wdpr_hil.model.aero_loads`.  Direct feedthrough of all three inputs (the
        plant's pose and twist are state outputs, so there is no algebraic loop).

    Parameters
    ----------
    model : wdpr_hil.config.aero.AeroModel
    tunnel : wdpr_hil.config.rig.Tunnel
        Flow direction and air density.
    """

    def __init__(self, model, tunnel):
        super().__init__()
        self._args = model.kernel_args(tunnel)
        self.pose_input = self.DeclareVectorInputPort("pose", 6)
        self.twist_input = self.DeclareVectorInputPort("twist", 6)
        self.dynamic_pressure_input = self.DeclareVectorInputPort("dynamic_pressure", 1)
        self.aero_state_output = self.DeclareVectorOutputPort(
            "aero_state", AERO_STATE_SIZE, self._calc_aero_state)

    def _calc_aero_state(self, context, output):
        aero_state_into(self.pose_input.Eval(context), self.twist_input.Eval(context),
                        self.dynamic_pressure_input.Eval(context)[0], *self._args,
                        output.get_mutable_value())


def effective_dynamic_pressure(loading, period_s):
    """The dynamic pressure the model sees, sampled at the control period: a 1-row
    ``PiecewisePolynomial`` (first-order hold) for a C++ ``TrajectorySource``.

    q_eff(t_k) = s q(t_k) (1 + I n_k)^2 at t_k = k h from 0 to the first grid time at or
    after the schedule's end, with s the load's ``dynamic_pressure_scale``, I the model's
    turbulence intensity and n_k the unit Gauss-Markov sequence of the model's bandwidth
    and the load's seed (:mod:`wdpr_hil.model.turbulence`).  After the last grid time the
    source holds the last value.  It costs about 0.4 kB of memory a period (41 MB for a
    100-s schedule at 1 kHz).

    Parameters
    ----------
    loading : wdpr_hil.config.aero.AeroLoading
    period_s : float
        Control period h, s.

    Raises
    ------
    ValueError
        The schedule is not 1 x 1, ends at or before 0 s or not at all, or takes a value
        that is not finite, is negative or is above the tunnel's ``dynamic_pressure_max_Pa``.
    """
    schedule = loading.dynamic_pressure_Pa
    if (schedule.rows(), schedule.cols()) != (1, 1):
        raise ValueError(f"the q schedule must be a 1-row trajectory, got "
                         f"{schedule.rows()} x {schedule.cols()}")
    end = schedule.end_time()
    if not (np.isfinite(end) and end > 0):
        raise ValueError(f"the q schedule must end after 0 s, ends at {end} s")
    count = int(np.ceil(end / period_s - 1e-9)) + 1
    times = np.arange(count) * period_s
    q = np.asarray(schedule.vector_values(times), dtype=float)[0]
    q_max = loading.tunnel.dynamic_pressure_max_Pa
    if not np.all(np.isfinite(q)) or q.min() < 0 or q.max() > q_max:
        raise ValueError(f"the q schedule must stay in [0, {q_max:g}] Pa (the tunnel's "
                         f"dynamic_pressure_max_Pa), takes [{q.min():g}, {q.max():g}] Pa")
    model = loading.model
    noise = gauss_markov_sequence(count, period_s, model.turbulence_bandwidth_rad_s,
                                  loading.seed)
    q_eff = turbulent_dynamic_pressure(q * loading.dynamic_pressure_scale, noise,
                                       model.turbulence_intensity)
    return PiecewisePolynomial.FirstOrderHold(times, q_eff[np.newaxis, :])


def add_aero_loads(builder, loading, period_s, pose, twist):
    """Add the aerodynamic load to ``builder``: the q source, :class:`AeroLoads` and the
    ``Demultiplexer`` that picks its wrench.

    Parameters
    ----------
    builder : pydrake.systems.framework.DiagramBuilder
    loading : wdpr_hil.config.aero.AeroLoading
    period_s : float
        Control period, s (the grid of the turbulence).
    pose, twist : pydrake.systems.framework.OutputPort
        The plant's pose (6) and twist (6) outputs.

    Returns
    -------
    (AeroLoads, OutputPort)
        The system (its ``aero_state_output`` is what a run logs) and the port of the
        wrench [f; m about P] in W, N and N m.
    """
    aero = builder.AddNamedSystem(AERO_LOADS_NAME,
                                  AeroLoads(loading.scaled_model, loading.tunnel))
    source = builder.AddNamedSystem(DYNAMIC_PRESSURE_NAME, TrajectorySource(
        effective_dynamic_pressure(loading, period_s)))
    pick = builder.AddNamedSystem(AERO_WRENCH_NAME,
                                  Demultiplexer([6, AERO_STATE_SIZE - 6]))
    builder.Connect(pose, aero.pose_input)
    builder.Connect(twist, aero.twist_input)
    builder.Connect(source.get_output_port(), aero.dynamic_pressure_input)
    builder.Connect(aero.aero_state_output, pick.get_input_port(0))
    return aero, pick.get_output_port(0)
