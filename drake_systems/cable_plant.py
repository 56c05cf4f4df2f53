"""CablePlant: the end effector on 8 wires, with the drive rotors they wind on."""

import numpy as np
from pydrake.systems.framework import LeafSystem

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
    """

    def __init__(self, rig, initial_tensions, wire_model="elastic"):
        super().__init__()
        if wire_model not in WIRE_MODELS:
            raise ValueError(f"wire_model must be one of {WIRE_MODELS}, got {wire_model!r}")
        self._rig = rig
        self._wire_model = wire_model
        self._h = rig.period_s / rig.plant_substeps
        # Slip speed of the smooth Coulomb model in the rigid integrator, rad/s:
        # the speed a drive gains in one sub-step from its friction torque.
        self._slip_speed = self._h * max(rig.coulomb_N_m, 1e-12) / rig.M0
        home = rig.home_pose
        T0 = np.asarray(initial_tensions, dtype=float)
        L_home = cable_lengths(rig, home)
        self._L_home = L_home
        self._L_rest0 = L_home - wire_stretch_for_tension(rig, L_home, T0)
        # the kernels' model arguments, in their order (elastic_step after n_sub and h),
        # before and after the period's external wrench
        self._elastic_step_args = ((rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
                                    rig.gravity_W),
                                   (rig.M0, rig.C0, rig.mu, rig.coulomb_N_m, self._L_rest0,
                                    rig.wire_EA_N, rig.wire_extra_length_m,
                                    rig.wire_damping_N_s_m))
        self._elastic_output_args = (rig.p_PA, rig.p_WB, self._L_rest0, rig.mu, rig.wire_EA_N,
                                     rig.wire_extra_length_m, rig.wire_damping_N_s_m)
        self._mech_index = self.DeclareDiscreteState(self._initial_mechanism_state())
        self._outputs = {}
        n = rig.p_PA.shape[0]
        sizes = {"pose": 6, "pose_rate": 6, "twist": 6, "wire_lengths": n, "tensions": n,
                 "motor_angle": n, "motor_velocity": n}
        starts = np.cumsum([0] + [sizes[name] for name in ELASTIC_OUTPUTS])
        # (name, columns) of elastic_outputs' packed array
        self._output_columns = [(name, slice(starts[i], starts[i + 1]))
                                for i, name in enumerate(ELASTIC_OUTPUTS)]
        # at rest the initial outputs do not depend on the wrench (the tensions are T0)
        initial = self._derived_outputs(self._initial_mechanism_state(), rig.mu * T0,
                                        np.zeros(6))
        initial["tensions"] = T0.copy()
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
        """(8,) rest lengths of the wires at motor angle 0, m."""
        return self._L_rest0.copy()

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

    def _rigid_args(self, wrench):
        r = self._rig
        return (r.p_PA, r.p_WB, r.mass_kg, r.inertia_P_kg_m2, r.weight_wrench,
                wrench, r.M0, r.C0, r.mu, r.coulomb_N_m, self._slip_speed)

    def _derived_outputs(self, s, tau, wrench):
        """The output signals of mechanism state ``s`` under torque ``tau`` (8,) N m and
        the external wrench ``wrench`` (6,) N, N m: {name: array} in the order of
        ``ELASTIC_OUTPUTS``."""
        r = self._rig
        if self._wire_model == "elastic":
            packed = elastic_outputs(s, *self._elastic_output_args)
            return {name: packed[columns] for name, columns in self._output_columns}
        X, Xd, Xdd = s[R_X:R_X + 6], s[R_XD:R_XD + 6], s[R_SIZE:R_SIZE + 6]
        L = cable_lengths(r, X)
        T, theta_d = rigid_tensions(X, Xd, Xdd, tau, *self._rigid_args(wrench))
        twist = np.concatenate([Xd[:3], euler_rate_matrix(X[3:]) @ Xd[3:]])
        theta = -(L - self._L_home) / r.mu
        return {"pose": X, "pose_rate": Xd, "twist": twist, "wire_lengths": L,
                "tensions": T, "motor_angle": theta, "motor_velocity": theta_d}

    def _advance_mechanism(self, context, discrete_state):
        r = self._rig
        tau = self.motor_torque_input.Eval(context)
        # held over the sub-steps; optional, as Drake's MultibodyPlant's applied-force
        # inputs are: unconnected (a plant on its own, in a test) it is zero
        wrench = (self.external_wrench_input.Eval(context)
                  if self.external_wrench_input.HasValue(context) else self._no_wrench)
        s = context.get_discrete_state().value(self._mech_index)
        h = self._h
        if self._wire_model == "elastic":
            before, after = self._elastic_step_args
            s_new = elastic_step(s, tau, r.plant_substeps, h, *before, wrench, *after)
            discrete_state.set_value(self._mech_index, s_new)
            packed = elastic_outputs(s_new, *self._elastic_output_args)
            for index, columns in self._output_slots:
                discrete_state.set_value(index, packed[columns])
            return
        args = self._rigid_args(wrench)
        x = rigid_step(s[:R_SIZE], tau, r.plant_substeps, h, *args)
        Xdd, _, _, _ = rigid_accelerations(x[R_X:R_X + 6], x[R_XD:R_XD + 6], tau, *args)
        s_new = np.concatenate([x, Xdd])
        discrete_state.set_value(self._mech_index, s_new)
        for name, value in self._derived_outputs(s_new, tau, wrench).items():
            discrete_state.set_value(self._outputs[name], value)
