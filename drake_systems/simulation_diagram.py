"""build_simulation_diagram: trajectory -> controller -> drives -> plant -> sensor -> back."""

import dataclasses

import numpy as np

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource

from drake_systems.aero_loads import add_aero_loads
from drake_systems.cable_plant import CablePlant
from drake_systems.controller import build_controller_subsystem
from drake_systems.encoder_pose_sensor import EncoderPoseSensor
from drake_systems.feedback_age import add_feedback_age
from drake_systems.motor_drives import MotorDrives
from drake_systems.pose_sensor import PoseSensor, add_pose_sensor, sensor_is_ideal
from drake_systems.rig_structure import require_same_structure
from drake_systems.signal_logger import add_signal_logger
from drake_systems.trajectory_source import DesiredTrajectorySource
from wdpr_hil.config.motion_program import MotionProgram
from wdpr_hil.log.block_layout import BlockLayout
from wdpr_hil.model.kinematics import wire_jacobian
from wdpr_hil.model.pose_estimation import EncoderPoseEstimator
from wdpr_hil.model.tension_distribution import distribute_tensions


def home_tensions(rig, gains):
    """Tensions (8,) N that hold the platform at rest at home, from the
    tension distribution with the gain set's reference tension."""
    J = wire_jacobian(rig, rig.home_pose)
    T, _ = distribute_tensions(J, -rig.weight_wrench, gains.tension_reference_N,
                               rig.tension_min_N, rig.tension_max_N)
    return T


@dataclasses.dataclass
class SimulationDiagram:
    """The built Diagram, its named subsystems and the logger of every signal.

    The drawn parameters of the plant (masses, stiffness, friction, the host jitter, the
    load and the sensor noise) are parameters of its systems' Contexts: the Diagram's
    default Context is the plant it was built with, and :meth:`create_context` (or
    :meth:`set_plant`) makes a Context of another plant of the same structure, so one
    built Diagram runs any number of them (robustness campaigns), each from a Context of
    its own.
    """

    diagram: object
    plant: CablePlant
    drives: MotorDrives
    controller: object
    logger: object  # drake_systems.signal_logger.SignalLogger
    aero: object = None  # drake_systems.aero_loads.AeroLoads, or None (constant wrench)
    rig: object = None      # the controller's (nominal) rig
    gains: object = None
    plant_rig: object = None  # the plant it was built with (its default Context's)
    aero_loading: object = None  # the AeroLoading it was built with, or None
    wrench_source: object = None  # the ConstantVectorSource of the constant wrench, or None
    pose_sensor: object = None  # the pose sensor system whose noise is a parameter, or None

    @property
    def block_layout(self):
        """The :class:`wdpr_hil.log.block_layout.BlockLayout` of the logger's blocks:
        its columns, and ``motor_angle`` (the encoder angles) derived from the logged
        true rotor angles with the drives' resolution (no Python calc runs each period
        for them)."""
        return BlockLayout(columns=dict(self.logger.layout),
                           encoder_rad_per_count=self.drives.rad_per_count)

    def create_context(self, plant_rig=None, external_wrench=None, period_jitter=None,
                       aero=None):
        """A new default Context of the Diagram with the plant of :meth:`set_plant`."""
        context = self.diagram.CreateDefaultContext()
        self.set_plant(context, plant_rig, external_wrench, period_jitter, aero)
        return context

    def set_plant(self, context, plant_rig=None, external_wrench=None, period_jitter=None,
                  aero=None):
        """Make the Diagram's ``context`` (before its run) the plant ``plant_rig`` (default:
        the controller's rig) at rest at home on the tensions of its own weight, with the
        host jitter ``period_jitter`` and the load ``aero`` (a
        :class:`wdpr_hil.config.aero.AeroLoading`) or the constant ``external_wrench``
        (6,) N, N m (None: zero), exactly as a Diagram built with them starts
        (:func:`build_simulation_diagram`'s arguments of the same names).  Every parameter
        of the plant is set, whatever the Context held.

        Raises
        ------
        ValueError
            The plant is another structure than the built one (geometry, transmission,
            period, wire model, the sensor's mode or latency, jitter on or off, the
            aerodynamic load on or off, another program's q): build another Diagram.
        """
        rig = self.rig
        plant_rig = rig if plant_rig is None else plant_rig
        _require_same_mechanism(rig, plant_rig)
        T0 = home_tensions(plant_rig, self.gains)
        self.plant.set_plant(self.plant.GetMyMutableContextFromRoot(context), plant_rig, T0)
        self.drives.set_plant(self.drives.GetMyMutableContextFromRoot(context), plant_rig,
                              plant_rig.mu * T0, period_jitter)
        wrench = np.zeros(6) if external_wrench is None else np.asarray(external_wrench, float)
        if self.aero is None:
            if aero is not None:
                raise ValueError("this Diagram was built without the aerodynamic load: "
                                 "build another for a plant with it")
            self.wrench_source.get_mutable_source_value(
                self.wrench_source.GetMyMutableContextFromRoot(context)).SetFromVector(wrench)
        else:
            if aero is None or np.any(wrench != 0):
                raise ValueError("this Diagram was built with the aerodynamic load: give "
                                 "its loading (aero), and no constant wrench")
            if aero.motion is not self.aero_loading.motion:
                raise ValueError("the aerodynamic load's program (its q schedule) is not "
                                 "the one this Diagram was built with")
            self.aero.set_loading(self.aero.GetMyMutableContextFromRoot(context), aero)
        self._set_sensor(context, plant_rig.sensor)

    def _set_sensor(self, context, sensor):
        """The sensor's noise parameter; refuses another measurement structure."""
        built = self.plant_rig.sensor
        if sensor.mode == "ideal":   # as add_pose_sensor builds it: no noise in ideal mode
            sensor = dataclasses.replace(sensor, position_noise_m=0.0, attitude_noise_rad=0.0)
        if self.pose_sensor is not None:   # a PoseSensor: its noise is its parameter
            self.pose_sensor.set_sensor(
                self.pose_sensor.GetMyMutableContextFromRoot(context), sensor)
            return
        if built.mode != "encoders" and not sensor_is_ideal(sensor):
            raise ValueError("this Diagram measures the pose without noise: build another "
                             "for a plant whose sensor has noise or latency")
        # the encoders' estimator knows the nominal rig; an ideal sensor has no parameter
        require_same_structure(built, sensor, ("position_noise_m", "attitude_noise_rad",
                                               "seed"), "the pose sensor")


def desired_state_source(trajectory):
    """The system whose only output is the desired state (18) = [X_d; X_d_dot; X_d_ddot].

    A test program (:class:`wdpr_hil.config.motion_program.MotionProgram`, whose ``pose``
    is a 6-row Drake PiecewisePolynomial) gets Drake's C++ ``TrajectorySource`` with ``output_derivative_order=2``, which stacks
    the value and its two derivatives the same way and costs no Python per period; a sine
    trajectory keeps the Python :class:`DesiredTrajectorySource` (its docstring says why).
    """
    if isinstance(trajectory, MotionProgram):
        return TrajectorySource(trajectory.pose, output_derivative_order=2)
    return DesiredTrajectorySource(trajectory)


def add_trajectory_and_controller(builder, rig, gains, trajectory, initial_tensions,
                                  jacobian_table=None):
    """Add the trajectory source (:func:`desired_state_source`, named ``trajectory``) and
    the controller subsystem, connected; the part of the loop that simulation and HIL
    share.  Returns (desired_state port, controller)."""
    desired_state = builder.AddNamedSystem(
        "trajectory", desired_state_source(trajectory)).get_output_port(0)
    controller = builder.AddSystem(build_controller_subsystem(
        rig, gains, initial_tensions, jacobian_table=jacobian_table))
    builder.Connect(desired_state, controller.GetInputPort("desired_state"))
    return desired_state, controller


def controller_log_ports(controller):
    """The controller subsystem's outputs that every run logs, by signal group name."""
    return {name: controller.GetOutputPort(port) for name, port in (
        ("torque_command", "motor_torque_command"), ("model_torque", "model_torque"),
        ("disturbance_estimate", "disturbance_estimate"),
        ("sliding_surface", "sliding_surface"), ("commanded_tension", "commanded_tension"),
        ("tension_feasible", "tension_feasible"), ("friction_estimate", "friction_estimate"))}


# Name of the constant wrench's source (the plant's load without the aerodynamic one).
EXTERNAL_WRENCH_NAME = "external_wrench"


def add_drives_and_plant(builder, rig, initial_tensions, wire_model="elastic",
                         external_wrench=None, period_jitter=None, aero=None):
    """Add the 8 drives and the mechanism, connected, to ``builder``, with the load on
    the platform.

    This is the part of the loop that the rig emulator runs on its own (and
    that the CAN bridge replaces in a HIL Diagram).  ``drives.torque_command_input`` is
    left unconnected.  ``period_jitter`` (a
    :class:`wdpr_hil.model.period_jitter.PeriodJitter`) delays the drives' commands.

    The plant's ``external_wrench`` input is either the aerodynamic load ``aero`` (a
    :class:`wdpr_hil.config.aero.AeroLoading`: aero model, tunnel, q schedule, turbulence
    seed and scales; :func:`drake_systems.aero_loads.add_aero_loads`), or a C++
    ``ConstantVectorSource`` of ``external_wrench`` ((6,) [f; m about P] in W, N and N m;
    None: zero), as before the aerodynamic loads existed.

    Returns
    -------
    (MotorDrives, CablePlant, AeroLoads or None)
        The drives, the plant and the aerodynamic load's system (None without ``aero``).

    Raises
    ------
    ValueError
        Both ``aero`` and a non-zero ``external_wrench`` given (one load or the other).
    """
    T0 = np.asarray(initial_tensions, dtype=float)
    drives = builder.AddNamedSystem("motor_drives", MotorDrives(rig, rig.mu * T0, period_jitter))
    plant = builder.AddNamedSystem("cable_plant", CablePlant(rig, T0, wire_model))
    builder.Connect(drives.applied_torque_output, plant.motor_torque_input)
    builder.Connect(plant.motor_angle_output, drives.rotor_angle_input)
    wrench = np.zeros(6) if external_wrench is None else np.asarray(external_wrench, float)
    if aero is None:
        source = builder.AddNamedSystem(EXTERNAL_WRENCH_NAME, ConstantVectorSource(wrench))
        builder.Connect(source.get_output_port(), plant.external_wrench_input)
        return drives, plant, None
    if np.any(wrench != 0):
        raise ValueError("give either the aerodynamic load (aero) or a constant external "
                         f"wrench, not both (external_wrench = {wrench.tolist()})")
    aero_loads, aero_wrench = add_aero_loads(builder, aero, rig.period_s, plant.pose_output,
                                             plant.twist_output)
    builder.Connect(aero_wrench, plant.external_wrench_input)
    return drives, plant, aero_loads


# Name of the pose measurement's system (the encoders' or the vision or ideal sensor).
POSE_SENSOR_NAME = "pose_sensor"


def add_measurement(builder, rig, gains, plant_rig, plant, feedback, controller,
                    wire_model="elastic"):
    """Add the pose measurement of ``plant_rig.sensor`` (its ``mode``) and connect it
    from the plant (``ideal``, ``vision``) or from the drives' encoders (``feedback``, a
    :class:`drake_systems.feedback_age.DriveFeedbackPorts`: the drives' ports, or those
    ports aged by :func:`drake_systems.feedback_age.add_feedback_age`) and the
    controller's commanded tensions (``encoders``, with the estimator of the
    controller's ``rig``: the harness knows the nominal rig, not the drawn plant).
    Against the ``bilateral_rigid`` wire model the estimator's wires do not stretch
    either (axial stiffness infinite: the lengths are the rest lengths), so that the
    paper's idealised plant is measured without a stretch model it does not have.
    Returns the port of the measured state the controller gets."""
    sensor_config = plant_rig.sensor
    if sensor_config.mode == "encoders":
        model_rig = rig if wire_model == "elastic" else dataclasses.replace(
            rig, wire_EA_N=np.inf)
        estimator = EncoderPoseEstimator.for_rig(model_rig, home_tensions(rig, gains))
        sensor = builder.AddNamedSystem(POSE_SENSOR_NAME, EncoderPoseSensor(
            rig, estimator, rig.home_pose, sensor_config.latency_periods))
        builder.Connect(feedback.motor_angle, sensor.motor_angle_input)
        builder.Connect(feedback.motor_velocity, sensor.motor_velocity_input)
        builder.Connect(controller.GetOutputPort("commanded_tension"),
                        sensor.commanded_tension_input)
        return sensor.measured_state_output
    sensor = add_pose_sensor(builder, sensor_config, plant_rig.period_s, rig.home_pose,
                             name=POSE_SENSOR_NAME)
    builder.Connect(plant.pose_output, sensor.pose_input)
    builder.Connect(plant.pose_rate_output, sensor.pose_rate_input)
    return sensor.measured_state_output


def _require_same_mechanism(rig, plant_rig):
    """Refuse a plant rig with another geometry, transmission or control period than the
    controller's rig: those are not uncertain parameters but another machine."""
    same = (np.array_equal(rig.p_PA, plant_rig.p_PA) and np.array_equal(rig.p_WB, plant_rig.p_WB)
            and np.array_equal(rig.home_pose, plant_rig.home_pose) and rig.mu == plant_rig.mu
            and rig.period_s == plant_rig.period_s)
    if not same:
        raise ValueError("the plant rig must have the controller rig's geometry, home pose, "
                         "transmission and control period")


def build_simulation_diagram(rig, gains, trajectory, wire_model="elastic",
                             external_wrench=None, jacobian_table=None, plant_rig=None,
                             period_jitter=None, aero=None):
    """Build the closed loop with its signal logger at the control period.

    The controller's model is ``rig``; the drives, the mechanism and the pose
    sensor are ``plant_rig`` (default ``rig``): a rig whose masses, stiffness,
    friction or sensor noise differ from the nominal ones the controller knows
    (robustness campaigns).  Both must share the geometry and the control period.
    The load on the plant is the aerodynamic load ``aero`` (a
    :class:`wdpr_hil.config.aero.AeroLoading`) or the constant ``external_wrench``
    (6,) N, N m (:func:`add_drives_and_plant`); the controller is not told either.
    ``period_jitter`` delays the drives' commands.  The pose measurement is
    ``plant_rig.sensor.mode``'s (:func:`add_measurement`).

    Signal groups (``SimulationDiagram.signals``): desired_state, measured_state,
    pose, pose_rate, twist, wire_lengths, tensions, motor_angle_true,
    motor_velocity_true, motor_angle, motor_velocity, torque_command, model_torque,
    applied_torque, disturbance_estimate, sliding_surface, commanded_tension,
    tension_feasible, friction_estimate, and with ``aero`` aero_applied (the aero
    state the plant got: wrench, alpha, beta, q, coefficients).  All but motor_angle
    are logged; that one is computed from motor_angle_true.
    """
    plant_rig = rig if plant_rig is None else plant_rig
    _require_same_mechanism(rig, plant_rig)
    # the plant starts at rest at home, held by the tensions of its own weight; the
    # controller starts from the tensions its nominal model expects there
    builder = DiagramBuilder()
    desired_state, controller = add_trajectory_and_controller(
        builder, rig, gains, trajectory, home_tensions(rig, gains), jacobian_table)
    drives, plant, aero_loads = add_drives_and_plant(
        builder, plant_rig, home_tensions(plant_rig, gains), wire_model, external_wrench,
        period_jitter, aero)
    # the drives' feedback as the controller side reads it (sensor.feedback_age_periods late)
    feedback = add_feedback_age(builder, drives, plant_rig.sensor.feedback_age_periods,
                                rig.period_s)
    measured_state = add_measurement(builder, rig, gains, plant_rig, plant, feedback,
                                     controller, wire_model)

    builder.Connect(controller.GetOutputPort("motor_torque_command"),
                    drives.torque_command_input)
    builder.Connect(feedback.motor_velocity, controller.GetInputPort("motor_velocity"))
    builder.Connect(measured_state, controller.GetInputPort("measured_state"))

    ports = {
        "desired_state": desired_state,
        "measured_state": measured_state,
        "pose": plant.pose_output,
        "pose_rate": plant.pose_rate_output,
        "twist": plant.twist_output,
        "wire_lengths": plant.wire_lengths_output,
        "tensions": plant.tensions_output,
        "motor_angle_true": plant.motor_angle_output,
        "motor_velocity_true": plant.motor_velocity_output,
        "motor_velocity": drives.motor_velocity_output,
        "applied_torque": drives.applied_torque_output,
        **controller_log_ports(controller),
    }
    if aero_loads is not None:   # logged only when the load is on (a wind-off log as before)
        ports["aero_applied"] = aero_loads.aero_state_output
    logger = add_signal_logger(builder, ports, rig.period_s)
    diagram = builder.Build()
    diagram.set_name("wdpr_simulation")
    sensor = diagram.GetSubsystemByName(POSE_SENSOR_NAME)
    return SimulationDiagram(
        diagram=diagram, plant=plant, drives=drives, controller=controller, logger=logger,
        aero=aero_loads, rig=rig, gains=gains, plant_rig=plant_rig, aero_loading=aero,
        wrench_source=(diagram.GetSubsystemByName(EXTERNAL_WRENCH_NAME) if aero is None
                       else None),
        pose_sensor=sensor if isinstance(sensor, PoseSensor) else None)
