"""AeroLoads: the aerodynamic wrench on the aircraft model, from its pose, twist and q.

The tunnel's mean dynamic pressure q(t) comes from a C++ ``TrajectorySource`` of the
run's program (:attr:`wdpr_hil.config.aero.AeroLoading.dynamic_pressure_Pa`; 0 for a
sine trajectory), joined with the plant's pose and twist by a C++ ``Multiplexer`` into
the one input of :class:`AeroLoads`.  That system keeps the tunnel's turbulence (a seeded
first-order Gauss-Markov sequence, :mod:`wdpr_hil.model.turbulence`) and the load itself
as discrete state in the Context, both advanced by ONE Python update a period that calls
ONE numba kernel (:func:`wdpr_hil.model.aero_loads.aero_period_packed`; the frames, the
angles and the wrench are documented in :mod:`wdpr_hil.model.aero_loads`).  Its output is
that state (a state output port: no Python calc): the aero state and the turbulence
sample, what a run logs as ``/aero/applied``; the plant's 6-vector is picked out of it by
a C++ ``Demultiplexer``.

Timing: the update at t_k computes the load the plant applies over the period that starts
at t_{k+1}, from the pose, twist and q at t_k (an initialization event gives period 0's
from t_0's).  The load thus lags the motion by one control period (1 ms on the shipped
rig): a quasi-steady model leaves out the air's own lag, of the order of c / (2 V) (2.5 ms
for the bundled model at 16 m/s), which is larger; the update costs one Python callback a
period instead of two (an output calc and a separate turbulence update), and every
pydrake accessor in a Python callback costs microseconds.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (BasicVector, LeafSystem, NumericParameterIndex,
                                       ValueProducer)
from pydrake.systems.primitives import Demultiplexer, Multiplexer, TrajectorySource

from wdpr_hil.model import aero_loads as kernel
from wdpr_hil.model.turbulence import gauss_markov_pole

# Names of the systems add_aero_loads adds to a Diagram.
AERO_LOADS_NAME = "aero_loads"
DYNAMIC_PRESSURE_NAME = "dynamic_pressure"
AERO_INPUT_NAME = "aero_input"
AERO_WRENCH_NAME = "aero_wrench"


def aero_parameters(model, tunnel, period_s, turbulence_seed, dynamic_pressure_scale=1.0,
                    coefficient_scale=1.0):
    """The parameter vector of :func:`wdpr_hil.model.aero_loads.aero_period_into`
    (``P_*`` layout), (20,).

    Parameters
    ----------
    model : wdpr_hil.config.aero.AeroModel
    tunnel : wdpr_hil.config.rig.Tunnel
        Flow direction, air density, turbulence intensity and bandwidth.
    period_s : float
        Control period h, s: the turbulence's sample period.
    turbulence_seed : int
        Seed of the turbulence, 0 <= seed < 2^53.
    dynamic_pressure_scale, coefficient_scale : float
        Factors on the input q and on every coefficient, 1.
    """
    seed = int(turbulence_seed)
    if not 0 <= seed < 2 ** 53:
        raise ValueError(f"turbulence seed must be in [0, 2^53), got {seed}")
    p = np.zeros(kernel.PARAMETER_SIZE)
    p[kernel.P_AIR_DENSITY] = tunnel.air_density_kg_m3
    p[kernel.P_FLOW] = tunnel.flow_direction_W
    p[[kernel.P_AREA, kernel.P_CHORD, kernel.P_SPAN]] = (model.area_m2, model.chord_m,
                                                         model.span_m)
    p[kernel.P_REFERENCE_POINT] = model.p_PR
    p[kernel.P_DAMPING] = model.damping_per_rad
    p[kernel.P_PERIOD] = period_s
    p[kernel.P_INTENSITY] = tunnel.turbulence_intensity
    p[[kernel.P_POLE, kernel.P_GAIN]] = gauss_markov_pole(period_s,
                                                          tunnel.turbulence_bandwidth_Hz)
    p[kernel.P_SEED] = seed
    p[kernel.P_Q_SCALE] = dynamic_pressure_scale
    p[kernel.P_COEFFICIENT_SCALE] = coefficient_scale
    return p


class AeroLoads(LeafSystem):
    """The aerodynamic load of :mod:`wdpr_hil.model.aero_loads`, as a Drake system.

    Input ports
    -----------
    q_pose_twist : (13,) [q; X; twist]: the tunnel's mean dynamic pressure q (Pa, <= 0:
        no load), the pose X = (x, y, z, roll, pitch, yaw) of P (m, rad) and its twist
        [v_WP_W; w_WP_W] (m/s, rad/s); read at each period's start.

    Output ports
    ------------
    aero_state : (16,) the load applied over the current period: the wrench [f; m about
        P] in W (N, N m), alpha, beta (rad), the q it was computed with (Pa, turbulence and
        scale included), C_L, C_D, C_Y, C_l, C_m, C_n (damping and scale included) in
        :mod:`wdpr_hil.model.aero_loads`'s layout, then the unit turbulence sample n_k
        (1) of the period.  The system's discrete state (a state output port: no Python
        calc, no direct feedthrough; the module docstring says when it was computed).

    All the system's state is that one discrete state group (16,) of the Context: the
    turbulence sample n_k that the next update advances is its last element.  The
    reference geometry, the tunnel, the seed and the scales are the system's numeric
    parameter (:func:`aero_parameters`, in the Context; default: the constructor's), so
    one built system runs the loads of any drawn plant (:meth:`set_loading`); the
    coefficient tables and their grids are its structure, fixed at construction.

    Parameters
    ----------
    model : wdpr_hil.config.aero.AeroModel
    tunnel : wdpr_hil.config.rig.Tunnel
    period_s : float
        Control period h, s.
    turbulence_seed : int
    dynamic_pressure_scale, coefficient_scale : float
        As :func:`aero_parameters`.
    """

    def __init__(self, model, tunnel, period_s, turbulence_seed, dynamic_pressure_scale=1.0,
                 coefficient_scale=1.0):
        super().__init__()
        self._period_s = float(period_s)
        self._tables = (model.alpha_rad, model.beta_rad, model.coefficients)
        default = aero_parameters(model, tunnel, period_s, turbulence_seed,
                                  dynamic_pressure_scale, coefficient_scale)
        self._parameter_index = self.DeclareNumericParameter(BasicVector(default))
        # the kernel's arguments after the state: the parameter and the tables, packed
        # once per Context (and per change of the parameter) into one array
        self._args_cache = self.DeclareCacheEntry(
            "aero kernel arguments", ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    kernel.pack_period_arguments(default, *self._tables)),
                calc=self._calc_args),
            prerequisites_of_calc={self.numeric_parameter_ticket(
                NumericParameterIndex(self._parameter_index))})
        self.q_pose_twist_input = self.DeclareVectorInputPort("q_pose_twist",
                                                              kernel.INPUT_SIZE)
        self._state_index = self.DeclareDiscreteState(kernel.SYSTEM_STATE_SIZE)
        # the same index as a plain int, for the updates: pybind converts an int faster
        # than a DiscreteStateIndex (about 0.35 us a call)
        self._state_group = int(self._state_index)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_s), 0.0, self._advance)
        self.aero_state_output = self.DeclareStateOutputPort("aero_state", self._state_index)

    def set_loading(self, context, loading):
        """Put the load ``loading`` (a :class:`wdpr_hil.config.aero.AeroLoading`: a drawn
        plant's seed and scales) into ``context`` (this system's), with the state at zero
        (the initialization event computes period 0's load).

        Raises
        ------
        ValueError
            Its aero model's tables or grids are not the built ones (the structure).
        """
        model = loading.tunnel.aero_model
        tables = (model.alpha_rad, model.beta_rad, model.coefficients)
        if not all(a is b or np.array_equal(a, b) for a, b in zip(tables, self._tables)):
            raise ValueError("AeroLoads: the aero model's tables differ from the ones the "
                             "system was built with: build another system")
        context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(
            aero_parameters(model, loading.tunnel, self._period_s, loading.seed,
                            loading.dynamic_pressure_scale, loading.coefficient_scale))
        context.get_mutable_discrete_state(self._state_index).SetFromVector(
            np.zeros(kernel.SYSTEM_STATE_SIZE))

    def _calc_args(self, context, value):
        value.set_value(kernel.pack_period_arguments(
            context.get_numeric_parameter(self._parameter_index).value(), *self._tables))

    # Both updates run the kernel in place on the DiscreteValues Drake hands them, which
    # it fills with a copy of the Context's discrete state before calling (so n_k is
    # there; the kernel reads it before it writes): one accessor (get_mutable_value)
    # instead of a read of the Context's state, a scratch array and a set_value, and no
    # Python call between Drake's callback and the kernel.  Why: this update is the
    # system's only Python a period (its output is a state port, read by C++ only), and
    # in the closed loop every pydrake accessor in it costs 1-2 us; the in-place update
    # took the load's cost from about 21 to 17 us a period (benchmarks/sim_speed.py
    # --sections aero), with every logged signal bit-identical.  The state is indexed by
    # a plain int and the cache entry read with EvalAbstract().get_value() (pydrake's
    # CacheEntry.Eval does the same through a Python-level lookup), each about 0.4 us
    # cheaper; the kernel takes one packed array instead of four (0.25 us).
    # Where the load's ~20 us a period go in the closed loop (ablations of the running
    # Diagram on a loaded 2-core host, +-1.5 us): ~9 us Drake's framework for the four
    # systems (the q source, the Multiplexer, this system's event, the Demultiplexer:
    # a C++ ZeroOrderHold in this system's place costs as much), and this callback,
    # ~11-12 us timed in place: the input's Eval ~4.5 (the Multiplexer's and the q
    # source's calcs included), the cache entry ~2.5, the state's view ~1.8, the time
    # ~0.7, the kernel call ~2.5.

    def _initialize(self, context, discrete_state):
        state = discrete_state.get_mutable_value(self._state_group)
        kernel.aero_period_packed(self.q_pose_twist_input.Eval(context), context.get_time(),
                                  state, self._args_cache.EvalAbstract(context).get_value(),
                                  True)

    def _advance(self, context, discrete_state):
        state = discrete_state.get_mutable_value(self._state_group)
        kernel.aero_period_packed(self.q_pose_twist_input.Eval(context), context.get_time(),
                                  state, self._args_cache.EvalAbstract(context).get_value(),
                                  False)

    def turbulence(self, context):
        """n_k, the unit turbulence sample of the current period in ``context`` (this
        system's), 1."""
        return context.get_discrete_state(self._state_index).GetAtIndex(kernel.TURBULENCE)


def add_aero_loads(builder, loading, period_s, pose, twist):
    """Add the aerodynamic load to ``builder``: the C++ q source and ``Multiplexer`` of
    its input, :class:`AeroLoads` and the C++ ``Demultiplexer`` that picks its wrench.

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
        loading.tunnel.aero_model, loading.tunnel, period_s, loading.seed,
        loading.dynamic_pressure_scale, loading.coefficient_scale))
    source = builder.AddNamedSystem(DYNAMIC_PRESSURE_NAME,
                                    TrajectorySource(loading.dynamic_pressure_Pa))
    join = builder.AddNamedSystem(AERO_INPUT_NAME, Multiplexer([1, 6, 6]))
    pick = builder.AddNamedSystem(AERO_WRENCH_NAME, Demultiplexer(
        [6, kernel.SYSTEM_STATE_SIZE - 6]))
    for i, port in enumerate((source.get_output_port(), pose, twist)):
        builder.Connect(port, join.get_input_port(i))
    builder.Connect(join.get_output_port(), aero.q_pose_twist_input)
    builder.Connect(aero.aero_state_output, pick.get_input_port(0))
    return aero, pick.get_output_port(0)
