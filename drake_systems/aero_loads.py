"""AeroLoads: the aerodynamic wrench on the aircraft model, from its pose, twist and q.

The tunnel's mean dynamic pressure q(t) comes from a C++ ``TrajectorySource`` of the
run's program (:attr:`wdpr_hil.config.aero.AeroLoading.dynamic_pressure_Pa`), so nothing
of the schedule costs Python per period.  :class:`AeroLoads` adds the tunnel's turbulence
(a seeded first-order Gauss-Markov sequence, :mod:`wdpr_hil.model.turbulence`, whose
sample is discrete state in the Context) and evaluates the load with one numba kernel
(:func:`wdpr_hil.model.aero_loads.aero_state_into`: frames, angles and wrench are
documented there) in one output calc a period.  Its one output port is the whole aero
state (wrench, angles, q, coefficients), what a run logs as ``/aero/applied``; the
plant's 6-vector is picked out of it by a C++ ``Demultiplexer``, so the logger and the
plant share that one calc.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import Demultiplexer, TrajectorySource

from wdpr_hil.model.aero_loads import AERO_STATE_SIZE, aero_state_into
from wdpr_hil.model.turbulence import gauss_markov_next, gauss_markov_pole, unit_normal

# Names of the systems add_aero_loads adds to a Diagram.
AERO_LOADS_NAME = "aero_loads"
DYNAMIC_PRESSURE_NAME = "dynamic_pressure"
AERO_WRENCH_NAME = "aero_wrench"


class AeroLoads(LeafSystem):
    """The aerodynamic load of :mod:`wdpr_hil.model.aero_loads`, as a Drake system.

    Input ports
    -----------
    dynamic_pressure : (1,) the tunnel's mean q, Pa (<= 0: no load).
    pose : (6,) X = (x, y, z, roll, pitch, yaw) of P, m and rad.
    twist : (6,) [v_WP_W; w_WP_W], m/s and rad/s.

    Output ports
    ------------
    aero_state : (15,) the wrench [f; m about P] in W (N, N m), alpha, beta (rad), the q
        the load was computed with (Pa, turbulence and scale included) and C_L, C_D, C_Y,
        C_l, C_m, C_n (damping included); :mod:`wdpr_hil.model.aero_loads`'s layout.
        Direct feedthrough of all three inputs (the plant's pose and twist are state
        outputs, so there is no algebraic loop).

    State (Context)
    ---------------
    discrete state ``turbulence`` (1,): the unit Gauss-Markov sample n_k of the current
    period, advanced every ``period_s`` from t = 0 (n_{k+1} = a n_k + sqrt(1 - a^2)
    e_{k+1}, e_k a pure function of the seed and k); numeric parameter
    ``turbulence_seed`` (1,): the seed, so that a Context can be given another one
    (:meth:`set_turbulence_seed`) without building the system again.  Without
    turbulence (intensity 0) there is no update event at all.

    The load uses q_eff = s q (1 + I n_k)^2 with s the dynamic-pressure scale and I the
    tunnel's turbulence intensity (longitudinal velocity fluctuation u' = I V n).

    Parameters
    ----------
    model : wdpr_hil.config.aero.AeroModel
        The aero model (coefficient scale already applied).
    tunnel : wdpr_hil.config.rig.Tunnel
        Flow direction, air density, turbulence intensity and bandwidth.
    period_s : float
        Control period h, s: the turbulence's sample period.
    turbulence_seed : int
        Seed of the turbulence (>= 0).
    dynamic_pressure_scale : float
        Factor s on the input q, 1.
    """

    def __init__(self, model, tunnel, period_s, turbulence_seed, dynamic_pressure_scale=1.0):
        super().__init__()
        self._args = model.kernel_args(tunnel)
        self._period_s = float(period_s)
        self._intensity = float(tunnel.turbulence_intensity)
        self._q_scale = float(dynamic_pressure_scale)
        self._pole, self._gain = gauss_markov_pole(period_s, tunnel.turbulence_bandwidth_Hz)
        self.dynamic_pressure_input = self.DeclareVectorInputPort("dynamic_pressure", 1)
        self.pose_input = self.DeclareVectorInputPort("pose", 6)
        self.twist_input = self.DeclareVectorInputPort("twist", 6)
        seed = int(turbulence_seed)
        self._seed_index = self.DeclareNumericParameter(BasicVector([float(seed)]))
        self._turbulence_index = self.DeclareDiscreteState([unit_normal(seed, 0)])
        if self._intensity > 0:
            self.DeclarePeriodicDiscreteUpdateEvent(self._period_s, 0.0,
                                                    self._advance_turbulence)
        self.aero_state_output = self.DeclareVectorOutputPort(
            "aero_state", AERO_STATE_SIZE, self._calc_aero_state)

    def set_turbulence_seed(self, context, seed):
        """Give ``context`` (this system's) the turbulence seed ``seed`` (>= 0) and the
        first sample n_0 of its sequence."""
        seed = int(seed)
        context.get_mutable_numeric_parameter(self._seed_index).SetAtIndex(0, float(seed))
        context.SetDiscreteState(self._turbulence_index, [unit_normal(seed, 0)])

    def turbulence(self, context):
        """n_k, the unit turbulence sample of ``context`` (this system's), 1."""
        return context.get_discrete_state(self._turbulence_index).GetAtIndex(0)

    def _advance_turbulence(self, context, discrete_state):
        k = round(context.get_time() / self._period_s)
        seed = int(context.get_numeric_parameter(self._seed_index).GetAtIndex(0))
        n = context.get_discrete_state(self._turbulence_index).GetAtIndex(0)
        discrete_state.get_mutable_vector(self._turbulence_index).SetAtIndex(
            0, gauss_markov_next(n, k, self._pole, self._gain, seed))

    def _calc_aero_state(self, context, output):
        n = context.get_discrete_state(self._turbulence_index).GetAtIndex(0)
        gust = 1.0 + self._intensity * n
        q = self._q_scale * self.dynamic_pressure_input.Eval(context)[0] * gust * gust
        aero_state_into(self.pose_input.Eval(context), self.twist_input.Eval(context), q,
                        *self._args, output.get_mutable_value())


def add_aero_loads(builder, loading, period_s, pose, twist):
    """Add the aerodynamic load to ``builder``: the C++ q source, :class:`AeroLoads` and
    the C++ ``Demultiplexer`` that picks its wrench.

    Parameters
    ----------
    builder : pydrake.systems.framework.DiagramBuilder
    loading : wdpr_hil.config.aero.AeroLoading
    period_s : float
        Control period, s (the turbulence's sample period).
    pose, twist : pydrake.systems.framework.OutputPort
        The plant's pose (6) and twist (6) outputs.

    Returns
    -------
    (AeroLoads, OutputPort)
        The system (its ``aero_state_output`` is what a run logs) and the port of the
        wrench [f; m about P] in W, N and N m.
    """
    aero = builder.AddNamedSystem(AERO_LOADS_NAME, AeroLoads(
        loading.scaled_model, loading.tunnel, period_s, loading.seed,
        loading.dynamic_pressure_scale))
    source = builder.AddNamedSystem(DYNAMIC_PRESSURE_NAME,
                                    TrajectorySource(loading.dynamic_pressure_Pa))
    pick = builder.AddNamedSystem(AERO_WRENCH_NAME, Demultiplexer([6, AERO_STATE_SIZE - 6]))
    builder.Connect(source.get_output_port(), aero.dynamic_pressure_input)
    builder.Connect(pose, aero.pose_input)
    builder.Connect(twist, aero.twist_input)
    builder.Connect(aero.aero_state_output, pick.get_input_port(0))
    return aero, pick.get_output_port(0)
