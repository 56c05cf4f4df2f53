"""CablePlant: the end effector on 8 wires, with the drive rotors they wind on."""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (BasicVector, LeafSystem, NumericParameterIndex,
                                       ValueProducer)

from drake_systems.rig_structure import require_same_structure
from wdpr_hil.config.rig import WIRE_MODELS
from wdpr_hil.model.kinematics import cable_lengths, euler_rate_matrix
from wdpr_hil.model.plant_dynamics import (E_P, E_Q, E_SIZE, ELASTIC_OUTPUTS, R_SIZE, R_X,
                                           R_XD, elastic_outputs, elastic_step,
                                           rigid_accelerations, rigid_step, rigid_tensions,
                                           rpy_to_quat)


def wire_stretch_for_tension(rig, L_geo, T):
    """Stretch (m) that gives tension T (N) on wires of geometric length L_geo (m).

    Solves T = EA s / (L_geo - s + l_drum) for s.
    """
    return T * (L_geo + rig.wire_extra_length_m) / (rig.wire_EA_N + T)


# The fields of a rig that are the plant's numeric parameter (the Context's; what a
# robustness campaign draws), in the parameter vector's order after the mass: the
# inertia's 9 entries (row-major), E A, Coulomb and viscous friction; then the 8 initial
# tensions (N) the plant starts from at rest at home.  Every other field of the rig is
# the plant's structure, fixed when the system is built.
PARAMETER_FIELDS = ("mass_kg", "inertia_P_kg_m2", "wire_EA_N", "coulomb_N_m", "C0")


def plant_parameter_vector(rig, initial_tensions):
    """The plant's numeric parameter (see :data:`PARAMETER_FIELDS`) of ``rig`` and the
    initial tensions (8,) N: [mass kg; I_P (9) kg m^2; E A N; Coulomb N m; C0 N m s/rad;
    T0 (8) N]."""
    return np.concatenate([[rig.mass_kg], np.asarray(rig.inertia_P_kg_m2, float).ravel(),
                           [rig.wire_EA_N, rig.coulomb_N_m, rig.C0],
                           np.asarray(initial_tensions, dtype=float)])


@dataclasses.dataclass(frozen=True)
class MechanismModel:
    """What the kernels need of the plant's parameters: the cache entry computed once per
    Context from its numeric parameter (never per period).

    Attributes
    ----------
    rig : wdpr_hil.config.rig.Rig
        The built rig with the parameters' values (mass, inertia, E A, friction).
    initial_tensions : numpy.ndarray
        (8,) N at home at rest.
    L_rest0 : numpy.ndarray
        (8,) rest lengths at motor angle 0, m, that give ``initial_tensions`` at home.
    slip_speed : float
        Slip speed of the rigid integrator's smooth Coulomb model, rad/s.
    elastic_step_args, elastic_output_args : tuple
        The arguments of ``elastic_step`` (before and after the wrench) and of
        ``elastic_outputs``, in their order.
    """

    rig: object
    initial_tensions: np.ndarray
    L_rest0: np.ndarray
    slip_speed: float
    elastic_step_args: tuple
    elastic_output_args: tuple


class CablePlant(LeafSystem):
    """The mechanism, integrated with fixed sub-steps once per control period.

    Input ports
    -----------
    motor_torque : (8,) torque applied by each drive over the period, N m
        (positive reels the wire in).
    external_wrench : (6,) wrench [f; m about P] on the platform in W, N and N m (the
        aerodynamic load): read once per control period, at its start, and held over the
        period's sub-steps.  ``drake_systems.simulation_diagram.add_drives_and_plant``
        connects it to a constant source or to the aerodynamic loads; left unconnected
        it is zero.

    Output ports (all taken from the discrete state, so they cost no callback)
    ------------
    pose : (6,) X = (x, y, z, roll, pitch, yaw), m and rad
    pose_rate : (6,) X_dot, m/s and rad/s
    twist : (6,) [v_WP; w_WP] in W, m/s and rad/s
    wire_lengths : (8,) geometric wire lengths A_i B_i, m
    tensions : (8,) wire tensions, N (negative allowed only by bilateral_rigid)
    motor_angle : (8,) rotor angles from the home pose, rad (positive reels in)
    motor_velocity : (8,) rotor speeds, rad/s

    Parameters
    ----------
    rig : wdpr_hil.config.rig.Rig
    initial_tensions : (8,) N, tensions at the home pose at rest; the wires'
        rest lengths are set so that the elastic model starts with them.
    wire_model : "elastic" (unilateral elastic wires) or "bilateral_rigid"
        (the paper's eq. 16 with drive Coulomb friction).

    The mechanism runs on the drives' clock: every period lasts exactly h (host
    jitter delays the drives' commands, ``drake_systems.motor_drives.MotorDrives``).

    Parameters in the Context: the mass, the inertia, the wires' E A, the drives' Coulomb
    and viscous friction and the initial tensions are one numeric parameter
    (:data:`PARAMETER_FIELDS`, :func:`plant_parameter_vector`; its default: ``rig`` and
    ``initial_tensions``), from which a cache entry computes the kernels' arguments once
    per Context.  :meth:`set_plant` puts another plant of the same structure (a
    campaign's draw) into a Context, with the initial state that goes with it, so one
    built Diagram runs any number of drawn plants.
    """

    def __init__(self, rig, initial_tensions, wire_model="elastic"):
        super().__init__()
        if wire_model not in WIRE_MODELS:
            raise ValueError(f"wire_model must be one of {WIRE_MODELS}, got {wire_model!r}")
        self._rig = rig
        self._wire_model = wire_model
        self._h = rig.period_s / rig.plant_substeps
        self._L_home = cable_lengths(rig, rig.home_pose)
        T0 = np.asarray(initial_tensions, dtype=float)
        default = plant_parameter_vector(rig, T0)
        self._default_model = self._model_of(default)
        self._parameter_index = self.DeclareNumericParameter(BasicVector(default))
        self._model_cache = self.DeclareCacheEntry(
            "mechanism model", ValueProducer(
                allocate=lambda: AbstractValue.Make(self._default_model),
                calc=self._calc_model),
            prerequisites_of_calc={self.numeric_parameter_ticket(
                NumericParameterIndex(self._parameter_index))})
        self._mech_index = self.DeclareDiscreteState(self._initial_mechanism_state())
        self._outputs = {}
        n = rig.p_PA.shape[0]
        sizes = {"pose": 6, "pose_rate": 6, "twist": 6, "wire_lengths": n, "tensions": n,
                 "motor_angle": n, "motor_velocity": n}
        starts = np.cumsum([0] + [sizes[name] for name in ELASTIC_OUTPUTS])
        # (name, columns) of elastic_outputs' packed array
        self._output_columns = [(name, slice(starts[i], starts[i + 1]))
                                for i, name in enumerate(ELASTIC_OUTPUTS)]
        initial = self._initial_outputs(self._default_model)
        for name in ELASTIC_OUTPUTS:
            index = self.DeclareDiscreteState(initial[name])
            self._outputs[name] = index
        # (state group, columns of elastic_outputs' array) of each output signal
        self._output_slots = [(self._outputs[name], columns)
                              for name, columns in self._output_columns]
        self.motor_torque_input = self.DeclareVectorInputPort("motor_torque", 8)
        self.external_wrench_input = self.DeclareVectorInputPort("external_wrench", 6)
        self._no_wrench = np.zeros(6)   # the external wrench when the port is not connected
        self.pose_output = self.DeclareStateOutputPort("pose", self._outputs["pose"])
        self.pose_rate_output = self.DeclareStateOutputPort("pose_rate",
                                                            self._outputs["pose_rate"])
        self.twist_output = self.DeclareStateOutputPort("twist", self._outputs["twist"])
        self.wire_lengths_output = self.DeclareStateOutputPort(
            "wire_lengths", self._outputs["wire_lengths"])
        self.tensions_output = self.DeclareStateOutputPort("tensions",
                                                           self._outputs["tensions"])
        self.motor_angle_output = self.DeclareStateOutputPort(
            "motor_angle", self._outputs["motor_angle"])
        self.motor_velocity_output = self.DeclareStateOutputPort(
            "motor_velocity", self._outputs["motor_velocity"])
        self.DeclarePeriodicDiscreteUpdateEvent(rig.period_s, 0.0, self._advance_mechanism)

    @property
    def wire_model(self):
        """"elastic" or "bilateral_rigid"."""
        return self._wire_model

    @property
    def wire_rest_lengths_at_home(self):
        """(8,) rest lengths of the wires at motor angle 0, m, of the default parameters
        (:meth:`model` gives a Context's)."""
        return self._default_model.L_rest0.copy()

    def model(self, context):
        """The :class:`MechanismModel` of the parameters in ``context`` (this system's)."""
        return self._model_cache.Eval(context)

    def set_plant(self, context, plant_rig, initial_tensions):
        """Make ``context`` (this system's) the plant ``plant_rig`` at rest at home on the
        tensions ``initial_tensions`` (8,) N: the numeric parameter, and the mechanism
        state and outputs a system built for them starts with.

        Raises
        ------
        ValueError
            ``plant_rig`` differs from the built rig in more than :data:`PARAMETER_FIELDS`
            (geometry, transmission, rotor inertia, wires' extra length or damping,
            period, sub-steps: another machine, which needs another system).
        """
        require_same_structure(self._rig, plant_rig, PARAMETER_FIELDS, "CablePlant",
                               unused=("sensor",))
        vector = plant_parameter_vector(plant_rig, initial_tensions)
        context.get_mutable_numeric_parameter(self._parameter_index).SetFromVector(vector)
        initial = self._initial_outputs(self.model(context))
        state = context.get_mutable_discrete_state()
        state.set_value(self._mech_index, self._initial_mechanism_state())
        for name in ELASTIC_OUTPUTS:
            state.set_value(self._outputs[name], initial[name])

    def _model_of(self, vector):
        """The :class:`MechanismModel` of a parameter vector (:func:`plant_parameter_vector`)."""
        base, n = self._rig, self._L_home.size
        v = np.array(vector, dtype=float)      # a copy: the model outlives the Context's
        rig = dataclasses.replace(base, mass_kg=float(v[0]),
                                  inertia_P_kg_m2=v[1:10].reshape(3, 3).copy(),
                                  wire_EA_N=float(v[10]), coulomb_N_m=float(v[11]),
                                  C0=float(v[12]))
        T0 = v[13:13 + n].copy()
        L_rest0 = self._L_home - wire_stretch_for_tension(rig, self._L_home, T0)
        # Slip speed of the smooth Coulomb model in the rigid integrator, rad/s:
        # the speed a drive gains in one sub-step from its friction torque.
        slip_speed = self._h * max(rig.coulomb_N_m, 1e-12) / rig.M0
        # the kernels' model arguments, in their order (elastic_step after n_sub and h),
        # before and after the period's external wrench
        step_args = ((rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.gravity_W),
                     (rig.M0, rig.C0, rig.mu, rig.coulomb_N_m, L_rest0, rig.wire_EA_N,
                      rig.wire_extra_length_m, rig.wire_damping_N_s_m))
        output_args = (rig.p_PA, rig.p_WB, L_rest0, rig.mu, rig.wire_EA_N,
                       rig.wire_extra_length_m, rig.wire_damping_N_s_m)
        return MechanismModel(rig=rig, initial_tensions=T0, L_rest0=L_rest0,
                              slip_speed=slip_speed, elastic_step_args=step_args,
                              elastic_output_args=output_args)

    def _calc_model(self, context, value):
        value.set_value(self._model_of(context.get_numeric_parameter(
            self._parameter_index).value()))

    def _initial_outputs(self, model):
        """{output: value} at rest at home, held by the model's initial tensions (at rest
        they do not depend on the wrench)."""
        T0 = model.initial_tensions
        initial = self._derived_outputs(self._initial_mechanism_state(), model.rig.mu * T0,
                                        np.zeros(6), model)
        initial["tensions"] = T0.copy()
        return initial

    def _initial_mechanism_state(self):
        home = self._rig.home_pose
        if self._wire_model == "elastic":
            s = np.zeros(E_SIZE)
            s[E_P:E_P + 3] = home[:3]
            s[E_Q:E_Q + 4] = rpy_to_quat(home[3:])
            return s
        s = np.zeros(R_SIZE + 6)  # [X, X_dot, X_ddot of the last sub-step]
        s[R_X:R_X + 6] = home
        return s

    @staticmethod
    def _rigid_args(model, wrench):
        r = model.rig
        return (r.p_PA, r.p_WB, r.mass_kg, r.inertia_P_kg_m2, r.weight_wrench,
                wrench, r.M0, r.C0, r.mu, r.coulomb_N_m, model.slip_speed)

    def _derived_outputs(self, s, tau, wrench, model):
        """The output signals of mechanism state ``s`` under torque ``tau`` (8,) N m and
        the external wrench ``wrench`` (6,) N, N m, with the :class:`MechanismModel`
        ``model``: {name: array} in the order of ``ELASTIC_OUTPUTS``."""
        r = model.rig
        if self._wire_model == "elastic":
            packed = elastic_outputs(s, *model.elastic_output_args)
            return {name: packed[columns] for name, columns in self._output_columns}
        X, Xd, Xdd = s[R_X:R_X + 6], s[R_XD:R_XD + 6], s[R_SIZE:R_SIZE + 6]
        L = cable_lengths(r, X)
        T, theta_d = rigid_tensions(X, Xd, Xdd, tau, *self._rigid_args(model, wrench))
        twist = np.concatenate([Xd[:3], euler_rate_matrix(X[3:]) @ Xd[3:]])
        theta = -(L - self._L_home) / r.mu
        return {"pose": X, "pose_rate": Xd, "twist": twist, "wire_lengths": L,
                "tensions": T, "motor_angle": theta, "motor_velocity": theta_d}

    def _advance_mechanism(self, context, discrete_state):
        r = self._rig
        model = self._model_cache.Eval(context)
        tau = self.motor_torque_input.Eval(context)
        # held over the sub-steps; optional, as Drake's MultibodyPlant's applied-force
        # inputs are: unconnected (a plant on its own, in a test) it is zero
        wrench = (self.external_wrench_input.Eval(context)
                  if self.external_wrench_input.HasValue(context) else self._no_wrench)
        s = context.get_discrete_state().value(self._mech_index)
        h = self._h
        if self._wire_model == "elastic":
            before, after = model.elastic_step_args
            s_new = elastic_step(s, tau, r.plant_substeps, h, *before, wrench, *after)
            discrete_state.set_value(self._mech_index, s_new)
            packed = elastic_outputs(s_new, *model.elastic_output_args)
            for index, columns in self._output_slots:
                discrete_state.set_value(index, packed[columns])
            return
        args = self._rigid_args(model, wrench)
        x = rigid_step(s[:R_SIZE], tau, r.plant_substeps, h, *args)
        Xdd, _, _, _ = rigid_accelerations(x[R_X:R_X + 6], x[R_XD:R_XD + 6], tau, *args)
        s_new = np.concatenate([x, Xdd])
        discrete_state.set_value(self._mech_index, s_new)
        for name, value in self._derived_outputs(s_new, tau, wrench, model).items():
            discrete_state.set_value(self._outputs[name], value)
