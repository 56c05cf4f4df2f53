"""Tests of the Drake systems of ``drake_systems/`` (plant, drives, sensor,
observer and controller) built and run the Drake way: Diagrams from a
DiagramBuilder, inputs fixed with ``port.FixValue`` or fed by primitive
sources, runs with a ``Simulator`` and signals read from ``VectorLogSink``s.

Timing convention used throughout (Drake's): ``Simulator.AdvanceTo(t_k)``
ends *before* the discrete updates scheduled at t_k; the publish events at
t_k (the loggers) record the outputs a discrete consumer sees at t_k.  So
the logger sample at t_k of a CablePlant output is the mechanism after the
updates at t_0 .. t_{k-1}, i.e. the mechanism at time t_k.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, LogVectorOutput

from drake_systems.cable_plant import CablePlant
from drake_systems.controller import (BacksteppingSmcController, law_gain_arguments,
                                      NonlinearDisturbanceObserver,
                                      build_controller_subsystem)
from drake_systems.motor_drives import MotorDrives
from drake_systems.pose_sensor import PoseSensor
from drake_systems.simulation_diagram import build_simulation_diagram, home_tensions
from drake_systems.trajectory_source import DesiredTrajectorySource
from wdpr_hil.model import control_law as law
from wdpr_hil.config.gains import load_gains
from wdpr_hil.model.kinematics import (cable_lengths, rotation_zyx, wire_jacobian,
                                 wrench_of_tensions)
from wdpr_hil.model.plant_dynamics import E_P, E_Q, E_SIZE, E_THD, E_V, E_W
from wdpr_hil.config.rig import SensorConfig
from wdpr_hil.config.trajectory import load_trajectory

ROOT = Path(__file__).resolve().parents[1]
GAINS_PATH = ROOT / "rigs" / "gains" / "designed_sampled.yaml"

REST_TRAJECTORY_YAML = """\
# Zero-amplitude copy of rigs/trajectories/pitch_sine.yaml: hold the home pose.
name: rest_at_home
offset: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
amplitude: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
omega_rad_s: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
phase_rad: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
ramp_s: 0.0
duration_s: 2.0
"""


@pytest.fixture(scope="module")
def gains():
    return load_gains(GAINS_PATH)


@pytest.fixture(scope="module")
def rig0(rig):
    """The shipped rig without drive Coulomb friction."""
    return dataclasses.replace(rig, coulomb_N_m=0.0)


def wire_stiffness_at_home(rig):
    """k_i = EA / free length (N/m) of the wires at the home pose."""
    return rig.wire_EA_N / (cable_lengths(rig, rig.home_pose) + rig.wire_extra_length_m)


PLANT_SIGNALS = ("pose", "pose_rate", "twist", "wire_lengths", "tensions",
                 "motor_angle", "motor_velocity")


def run_plant(rig, initial_tensions, wire_model, torque, duration_s,
              external_wrench=None, mechanism_state=None):
    """CablePlant driven by a constant torque; returns (plant, times, logs).

    ``logs[name]`` is an (n, k) array of the output ``name`` sampled at every
    control period (row i at times[i]).  ``mechanism_state`` (optional)
    overwrites discrete state group 0 of the plant before the run.
    """
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", CablePlant(rig, initial_tensions, wire_model))
    source = builder.AddNamedSystem("torque", ConstantVectorSource(np.asarray(torque, float)))
    builder.Connect(source.get_output_port(), plant.motor_torque_input)
    wrench = builder.AddNamedSystem("wrench", ConstantVectorSource(
        np.zeros(6) if external_wrench is None else np.asarray(external_wrench, float)))
    builder.Connect(wrench.get_output_port(), plant.external_wrench_input)
    loggers = {name: LogVectorOutput(getattr(plant, f"{name}_output"), builder, rig.period_s)
               for name in PLANT_SIGNALS}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    if mechanism_state is not None:
        plant.GetMyMutableContextFromRoot(context).SetDiscreteState(0, mechanism_state)
    simulator.Initialize()
    simulator.AdvanceTo(duration_s)
    logs = {name: lg.FindLog(context).data().T.copy() for name, lg in loggers.items()}
    times = loggers["pose"].FindLog(context).sample_times().copy()
    return plant, times, logs


# ------------------------------------------------------------------ 1. ports

def _assert_ports(system, inputs, outputs):
    """The system has exactly these named input/output ports with these sizes."""
    have_inputs = {system.get_input_port(i).get_name(): system.get_input_port(i).size()
                   for i in range(system.num_input_ports())}
    have_outputs = {system.get_output_port(i).get_name(): system.get_output_port(i).size()
                    for i in range(system.num_output_ports())}
    assert have_inputs == inputs
    assert have_outputs == outputs
    for name, size in inputs.items():
        assert system.GetInputPort(name).size() == size
    for name, size in outputs.items():
        assert system.GetOutputPort(name).size() == size


def test_port_names_and_sizes(rig, gains):
    T0 = home_tensions(rig, gains)
    plant_outputs = {"pose": 6, "pose_rate": 6, "twist": 6, "wire_lengths": 8,
                     "tensions": 8, "motor_angle": 8, "motor_velocity": 8}
    for model in ("elastic", "bilateral_rigid"):
        plant = CablePlant(rig, T0, model)
        _assert_ports(plant, {"motor_torque": 8, "external_wrench": 6}, plant_outputs)
        # The attributes the classes keep are those ports.
        assert plant.motor_torque_input.get_name() == "motor_torque"
        assert plant.external_wrench_input.get_name() == "external_wrench"
        for name in plant_outputs:
            assert getattr(plant, f"{name}_output").get_name() == name
        assert plant.wire_model == model
    with pytest.raises(ValueError):
        CablePlant(rig, T0, "rigid")

    drives = MotorDrives(rig, rig.mu * T0)
    _assert_ports(drives, {"torque_command": 8, "rotor_angle": 8},
                  {"applied_torque": 8, "motor_angle": 8, "motor_velocity": 8})
    assert drives.torque_command_input.get_name() == "torque_command"
    assert drives.rotor_angle_input.get_name() == "rotor_angle"
    assert drives.applied_torque_output.get_name() == "applied_torque"
    assert drives.motor_angle_output.get_name() == "motor_angle"
    assert drives.motor_velocity_output.get_name() == "motor_velocity"

    for latency in (0, 3):
        sensor = PoseSensor(dataclasses.replace(rig.sensor, latency_periods=latency),
                            rig.period_s)
        _assert_ports(sensor, {"pose": 6, "pose_rate": 6}, {"measured_state": 12})
        assert sensor.pose_input.get_name() == "pose"
        assert sensor.pose_rate_input.get_name() == "pose_rate"
        assert sensor.measured_state_output.get_name() == "measured_state"

    source = DesiredTrajectorySource(load_trajectory(ROOT / "rigs/trajectories/pitch_sine.yaml"))
    _assert_ports(source, {}, {"desired_state": 18})
    assert source.desired_state_output.get_name() == "desired_state"

    observer = NonlinearDisturbanceObserver(rig, gains)
    _assert_ports(observer, {"measured_state": 12, "motor_torque": 8, "friction_regressor": 24},
                  {"disturbance_estimate": 6, "friction_parameters": 2})
    for name in ("measured_state", "motor_torque", "friction_regressor"):
        assert getattr(observer, f"{name}_input").get_name() == name
    for name in ("disturbance_estimate", "friction_parameters"):
        assert getattr(observer, f"{name}_output").get_name() == name

    controller = BacksteppingSmcController(rig, gains, T0)
    controller_outputs = {"motor_torque_command": 8, "model_torque": 8,
                          "sliding_surface": 6, "commanded_tension": 8,
                          "tension_feasible": 1, "friction_estimate": 8,
                          "friction_regressor": 24}
    _assert_ports(controller,
                  {"desired_state": 18, "measured_state": 12, "disturbance_estimate": 6,
                   "motor_velocity": 8, "friction_parameters": 2},
                  controller_outputs)
    for name in ("desired_state", "measured_state", "disturbance_estimate", "motor_velocity",
                 "friction_parameters"):
        assert getattr(controller, f"{name}_input").get_name() == name
    for name in controller_outputs:
        assert getattr(controller, f"{name}_output").get_name() == name

    subsystem = build_controller_subsystem(rig, gains, T0)
    _assert_ports(subsystem, {"desired_state": 18, "measured_state": 12, "motor_velocity": 8},
                  {"motor_torque_command": 8, "model_torque": 8, "disturbance_estimate": 6,
                   "sliding_surface": 6, "commanded_tension": 8, "tension_feasible": 1,
                   "friction_estimate": 8})


# --------------------------------------------------- 2.-5. CablePlant physics

def test_elastic_plant_rests_at_home(rig0, gains):
    T0 = home_tensions(rig0, gains)
    plant, times, logs = run_plant(rig0, T0, "elastic", rig0.mu * T0, 0.5)
    assert_allclose(times[-1], 0.5, rtol=0, atol=1e-12)
    n = len(times)
    # The rest lengths are set for exact static equilibrium at home, so the
    # state only moves by rounding (measured: 3e-16 m / 3e-16 rad after 0.5 s).
    # A force error dF would deflect the platform by dF / k with k ~ 5e4 N/m
    # per wire: 1e-8 m allows dF ~ 5e-4 N (still under the 1e-3 N tension
    # tolerance), while a rest-length error of 1e-8 m (5e-5 of the 2e-4 m
    # stretch) already moves the platform by ~1e-8 m and a sign error by mm.
    assert_allclose(logs["pose"], np.tile(rig0.home_pose, (n, 1)), rtol=0, atol=1e-8)
    assert_allclose(logs["pose_rate"], np.zeros((n, 6)), rtol=0, atol=1e-8)
    assert_allclose(logs["motor_velocity"], np.zeros((n, 8)), rtol=0, atol=1e-6)
    assert_allclose(logs["tensions"], np.tile(T0, (n, 1)), rtol=0, atol=1e-3)
    # Wire wrench balances gravity: sum T_i [u_i; r_i x u_i] + w_g = 0
    # (measured ~1e-12 N; 1e-6 N / N m is 1e-7 of the 10 N weight).
    for k in (0, n // 2, n - 1):
        wrench = wrench_of_tensions(rig0, logs["pose"][k], logs["tensions"][k])
        assert_allclose(wrench + rig0.weight_wrench, np.zeros(6), rtol=0, atol=1e-6)
    # The home tensions do hold the weight (not a trivially zero wrench).
    assert_allclose(wrench_of_tensions(rig0, rig0.home_pose, T0), -rig0.weight_wrench,
                    rtol=0, atol=1e-9)
    assert rig0.weight_wrench[2] > 10.0


def test_elastic_plant_goes_slack_without_torque(rig, gains):
    T0 = home_tensions(rig, gains)
    plant, times, logs = run_plant(rig, T0, "elastic", np.zeros(8), 0.2)
    T = logs["tensions"]
    assert np.all(np.isfinite(T))
    # Unilateral wires: never negative, and exactly zero once slack.
    assert T.min() >= 0.0
    assert np.count_nonzero(T == 0.0) > 0
    # A wire whose geometric length is below its rest length pulls with
    # exactly zero (rest length = L_rest0 - mu theta).
    stretch = logs["wire_lengths"] - (plant.wire_rest_lengths_at_home
                                      - rig.mu * logs["motor_angle"])
    assert np.count_nonzero(stretch <= 0.0) > 0
    assert_array_equal(T[stretch <= 0.0], 0.0)
    # The drives let go: the platform falls (W's z axis points down).  The
    # 10 N weight drives the platform and the rotors it unwinds (each rotor
    # reflects M0 / mu^2 = 1.1 kg); measured +14 mm after 0.2 s, and the
    # equilibrium stretch scale T/k is only 2e-4 m.
    assert logs["pose"][-1, 2] - rig.home_pose[2] > 5e-3
    assert np.all(np.diff(logs["pose"][:, 2]) > -1e-9)


def test_rigid_and_elastic_agree_for_slow_motion(rig0, gains):
    T0 = home_tensions(rig0, gains)
    # A small constant torque perturbation (0.5 N and -0.3 N of wire pull on
    # two drives): the mechanism starts a slow motion (mm and mrad in 0.2 s).
    d_tau = np.zeros(8)
    d_tau[0], d_tau[4] = 0.5 * rig0.mu, -0.3 * rig0.mu
    tau = rig0.mu * T0 + d_tau
    _, _, elastic = run_plant(rig0, T0, "elastic", tau, 0.2)
    _, _, rigid = run_plant(rig0, T0, "bilateral_rigid", tau, 0.2)
    diff = elastic["pose"] - rigid["pose"]
    motion = rigid["pose"][-1] - rig0.home_pose
    # Non-trivial motion, much larger than the model difference (pose units
    # m and rad mixed in one norm; measured 5.8e-3 vs 1.2e-5).
    assert np.linalg.norm(motion) > 1e-3
    assert np.linalg.norm(motion) > 50 * np.linalg.norm(diff[-1])

    k = wire_stiffness_at_home(rig0)
    J = wire_jacobian(rig0, rig0.home_pose)
    J_pinv = np.linalg.pinv(J)
    # Estimate 1 (quasi-static compliance): the elastic wires are longer by
    # dT / k, dT = tension change the rigid model needs; the pose follows
    # J^+ (dT / k) (at home H = I, so twist and pose rate coincide).  The
    # estimate leaves out the wire vibration the torque step excites and the
    # difference between the models' rotor motions; measured residual 22 % of
    # the estimate, allowed 50 %.
    dT_rigid = rigid["tensions"][-1] - T0
    estimate = J_pinv @ (dT_rigid / k)
    assert_allclose(diff[-1], estimate, rtol=0, atol=0.5 * np.linalg.norm(estimate))
    # Estimate 2 (envelope over the whole run): the stretch of the whole
    # perturbation tension d_tau / mu mapped to the pose, doubled for the
    # overshoot of a step response: 2 ||J^+|| |d_tau / mu| / k_min = 2.2e-4
    # (measured max 1.1e-5: the mechanism gives way, so the tensions change
    # by only ~0.1 N, not by the 0.5 N of the perturbation).
    envelope = 2 * np.linalg.norm(J_pinv, 2) * np.linalg.norm(d_tau / rig0.mu) / k.min()
    assert np.abs(diff).max() <= envelope
    # The tensions agree too once the wire vibration the step excited has
    # decayed (wire damping): at 0.2 s within 5 % of the tension change the
    # motion needs (measured 1.4e-4 N against a 0.11 N change).
    dT_scale = np.abs(rigid["tensions"] - T0).max()
    assert dT_scale > 0.05
    assert_allclose(elastic["tensions"][-1], rigid["tensions"][-1], rtol=0,
                    atol=0.05 * dT_scale)


def _mechanism_energy(rig, L_rest0, T0, tau, pose, twist, theta, theta_dot, L, T):
    """Energy (J) of the elastic mechanism, constant torque work subtracted.

    E = 1/2 m v^2 + 1/2 w^T I_W w + 1/2 M0 |theta_dot|^2
        + sum 1/2 T s - tau . theta - sum 1/2 (T0^2 / EA) mu theta.

    The wire model T = EA s / lam with free length lam = L_rest + l_drum,
    L_rest = L_rest0 - mu theta, is not exactly conservative: the stored
    1/2 k s^2 changes by T ds + 1/2 s^2 dk while the forces only do T ds.
    To first order in the strain eps = T / EA ~ 2.5e-4 the extra term
    1/2 s^2 dk = 1/2 eps^2 EA mu dtheta integrates to the state function
    1/2 (T0^2 / EA) mu theta (the last term); what remains is O(eps) of the
    exchanged energy (measured 1.7e-4 of the kinetic energy with 16x finer
    sub-steps, where the integrator's share is small; at the rig's sub-steps
    the integrator dominates: 8.0e-4 with the term, 1.0e-3 without).
    """
    R = rotation_zyx(np.asarray(pose[3:], float))
    I_W = R @ rig.inertia_P_kg_m2 @ R.T
    v, w = twist[:3], twist[3:]
    stretch = L - (L_rest0 - rig.mu * theta)
    return (0.5 * rig.mass_kg * v @ v + 0.5 * w @ I_W @ w
            + 0.5 * rig.M0 * theta_dot @ theta_dot + np.sum(0.5 * T * stretch)
            - tau @ theta - np.sum(0.5 * T0**2 / rig.wire_EA_N * rig.mu * theta))


@pytest.mark.parametrize("rotors_follow, bound", [
    # Rotor speeds consistent with inextensible wires: the slow mechanism
    # motion, wires hardly vibrate.  Measured relative error 8.0e-4 (3.0e-4 at
    # 4x sub-steps: semi-implicit Euler's O(h) plus the O(eps) model residual).
    (True, 2e-3),
    # Rotors at rest while the platform moves: the 200-900 rad/s wire modes
    # are excited; symplectic Euler's energy then oscillates by ~h omega / 2
    # of their energy (h omega ~ 0.09).  Measured 1.4 % (0.4 % at 4x sub-steps).
    (False, 3e-2),
])
def test_elastic_plant_conserves_energy(rig, gains, rotors_follow, bound):
    r = dataclasses.replace(rig, gravity_W=np.zeros(3), C0=0.0, coulomb_N_m=0.0,
                            wire_damping_N_s_m=0.0)
    # Without gravity the home tensions are pure pretension (zero wrench),
    # so home is an equilibrium of the conservative system.
    T0 = home_tensions(r, gains)
    assert_allclose(wrench_of_tensions(r, r.home_pose, T0), np.zeros(6), rtol=0, atol=1e-9)
    tau = r.mu * T0
    probe = CablePlant(r, T0, "elastic")
    s0 = probe.CreateDefaultContext().get_discrete_state(0).get_value().copy()
    # Group 0 is the mechanism state in the E_* layout, at home at rest.
    assert s0.shape == (E_SIZE,)
    assert_allclose(s0[E_P:E_P + 3], r.home_pose[:3], rtol=0, atol=0)
    assert_allclose(s0[E_Q:E_Q + 4], [1, 0, 0, 0], rtol=0, atol=1e-15)
    V0 = np.array([0.02, -0.01, 0.015, 0.1, -0.2, 0.15])  # [v (m/s); w (rad/s)]
    s0[E_V:E_V + 3], s0[E_W:E_W + 3] = V0[:3], V0[3:]
    J = wire_jacobian(r, r.home_pose)
    theta_dot0 = -(J @ V0) / r.mu if rotors_follow else np.zeros(8)
    s0[E_THD:E_THD + 8] = theta_dot0

    plant, times, logs = run_plant(r, T0, "elastic", tau, 0.2, mechanism_state=s0)
    L_rest0 = plant.wire_rest_lengths_at_home
    # Sample 0 of the logs holds the outputs declared at construction (the
    # unperturbed state); the energy at t = 0 comes from s0 itself.
    E0 = _mechanism_energy(r, L_rest0, T0, tau, r.home_pose, V0, np.zeros(8), theta_dot0,
                           cable_lengths(r, r.home_pose), T0)
    E = np.array([_mechanism_energy(r, L_rest0, T0, tau, logs["pose"][k], logs["twist"][k],
                                    logs["motor_angle"][k], logs["motor_velocity"][k],
                                    logs["wire_lengths"][k], logs["tensions"][k])
                  for k in range(1, len(times))])
    kinetic0 = (0.5 * r.mass_kg * V0[:3] @ V0[:3]
                + 0.5 * V0[3:] @ r.inertia_P_kg_m2 @ V0[3:]
                + 0.5 * r.M0 * theta_dot0 @ theta_dot0)
    # The wires stay taut (the elastic energy formula assumes it) and the
    # motion is real: the rotors turn by more than 0.1 rad.
    assert logs["tensions"].min() > 0.0
    assert np.ptp(logs["motor_angle"][1:], axis=0).max() > 0.1
    assert_allclose(E, E0, rtol=0, atol=bound * kinetic0)


# ------------------------------------------------------------ 6. MotorDrives

def _drives_simulator(rig, initial_torque, command, rotor_angle):
    drives = MotorDrives(rig, initial_torque)
    context = drives.CreateDefaultContext()
    drives.torque_command_input.FixValue(context, np.asarray(command, float))
    drives.rotor_angle_input.FixValue(context, np.asarray(rotor_angle, float))
    simulator = Simulator(drives, context)
    simulator.Initialize()
    return drives, context, simulator


def test_motor_drives_saturate_at_peak_torque(rig):
    peak = rig.peak_torque_N_m
    command = 10 * peak * np.array([1, -1, 1, -1, 1, -1, 1, -1], float)
    drives, context, simulator = _drives_simulator(rig, np.zeros(8), command, np.zeros(8))
    assert_allclose(drives.saturate(command), peak * np.sign(command), rtol=0, atol=0)
    for k in range(1, 11):
        simulator.AdvanceTo(k * rig.period_s)
    # After 10 periods = 62 tau the loop has settled to exp(-62) ~ 1e-27.
    assert_allclose(drives.applied_torque_output.Eval(context), peak * np.sign(command),
                    rtol=1e-12, atol=0)


def test_motor_drives_torque_loop_period_mean(rig):
    h, tau_i = rig.period_s, rig.torque_tau_s
    c = np.linspace(-1.2, 1.5, 8)
    drives, context, simulator = _drives_simulator(rig, np.zeros(8), c, np.zeros(8))
    # Mean over [0, h] of c (1 - exp(-t / tau_i)).
    first = c * (1.0 - tau_i / h * (1.0 - np.exp(-h / tau_i)))
    assert_allclose(drives.applied_torque_output.Eval(context), first, rtol=1e-12, atol=0)
    assert np.all(np.abs(first) < 0.9 * np.abs(c))  # the lag is visible (0.84 c)
    for k in range(1, 6):
        simulator.AdvanceTo(k * h)
        # Period k: the loop starts at c (1 - exp(-k h / tau_i)).
        start = c * (1.0 - np.exp(-k * h / tau_i))
        expected = c + (start - c) * tau_i / h * (1.0 - np.exp(-h / tau_i))
        assert_allclose(drives.applied_torque_output.Eval(context), expected,
                        rtol=1e-10, atol=1e-15)
    assert_allclose(drives.applied_torque_output.Eval(context), c, rtol=1e-10, atol=0)


def test_motor_drives_encoder_quantisation_and_velocity(rig, rng):
    q = 2.0 * np.pi / rig.encoder_counts_per_rev
    h = rig.period_s
    a0 = rng.uniform(-20.0, 20.0, 8)
    drives, context, simulator = _drives_simulator(rig, np.zeros(8), np.zeros(8), a0)
    for angle in (a0, rng.uniform(-300.0, 300.0, 8), np.full(8, 0.49 * q), np.full(8, 0.51 * q)):
        drives.rotor_angle_input.FixValue(context, angle)
        out = drives.motor_angle_output.Eval(context)
        counts = out / q
        # An integer number of counts (|counts| < 5e7: float error ~1e-8).
        assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
        # Within half a count of the true angle (plus rounding of out).
        assert np.all(np.abs(out - angle) <= 0.5 * q * (1 + 1e-6))
    # Velocity = count difference over one period, against the counts the
    # drive stored at its last update.
    a1 = a0 + 0.0123456
    a2 = a1 - 0.0345678
    drives.rotor_angle_input.FixValue(context, a0)
    simulator.AdvanceTo(h)           # update at t = 0 stores counts(a0)
    drives.rotor_angle_input.FixValue(context, a1)
    assert_allclose(drives.motor_velocity_output.Eval(context),
                    (np.round(a1 / q) - np.round(a0 / q)) * q / h, rtol=1e-12, atol=0)
    simulator.AdvanceTo(2 * h)       # update at t = h stores counts(a1)
    drives.rotor_angle_input.FixValue(context, a2)
    v = drives.motor_velocity_output.Eval(context)
    assert_allclose(v, (np.round(a2 / q) - np.round(a1 / q)) * q / h, rtol=1e-12, atol=0)
    # ... which is the true speed to within one count per period.
    assert_allclose(v, (a2 - a1) / h, rtol=0, atol=q / h * (1 + 1e-6))


# ------------------------------------------------------------- 7. PoseSensor

def test_pose_sensor_ideal_is_pass_through(rig, rng):
    assert rig.sensor.latency_periods == 0 and rig.sensor.position_noise_m == 0
    sensor = PoseSensor(rig.sensor, rig.period_s)
    context = sensor.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 0
    for t in (0.0, 0.0123, 1.7):
        context.SetTime(t)
        pose, rate = rng.normal(size=6), rng.normal(size=6)
        sensor.pose_input.FixValue(context, pose)
        sensor.pose_rate_input.FixValue(context, rate)
        assert_array_equal(sensor.measured_state_output.Eval(context),
                           np.concatenate([pose, rate]))


def test_pose_sensor_latency_in_whole_periods(rig):
    h = rig.period_s
    latency = 3
    trajectory = load_trajectory(ROOT / "rigs/trajectories/six_dof_sine.yaml")
    builder = DiagramBuilder()
    source = builder.AddSystem(DesiredTrajectorySource(trajectory))
    split = builder.AddSystem(Demultiplexer([6, 6, 6]))
    sensor = builder.AddSystem(
        PoseSensor(dataclasses.replace(rig.sensor, latency_periods=latency), h))
    builder.Connect(source.desired_state_output, split.get_input_port(0))
    builder.Connect(split.get_output_port(0), sensor.pose_input)
    builder.Connect(split.get_output_port(1), sensor.pose_rate_input)
    logger = LogVectorOutput(sensor.measured_state_output, builder, h)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.05)
    log = logger.FindLog(simulator.get_context())
    times, y = log.sample_times(), log.data().T
    assert len(times) == 51
    checked = 0
    for k in range(latency, len(times)):
        X, Xd, _ = trajectory.evaluate((k - latency) * h)
        assert_allclose(y[k], np.concatenate([X, Xd]), rtol=0, atol=1e-12)
        # ... and not the sample one period later (the signal moves ~2e-4 per period).
        X1, _, _ = trajectory.evaluate((k - latency + 1) * h)
        assert np.abs(y[k, :6] - X1).max() > 1e-5
        checked += 1
    assert checked == 48


def _noise_sequence(rig, sensor_config, n):
    sensor = PoseSensor(sensor_config, rig.period_s)
    context = sensor.CreateDefaultContext()
    sensor.pose_input.FixValue(context, np.zeros(6))
    sensor.pose_rate_input.FixValue(context, np.zeros(6))
    out = np.empty((n, 12))
    for k in range(n):
        context.SetTime(k * rig.period_s)
        out[k] = sensor.measured_state_output.Eval(context)
    return out


def test_pose_sensor_noise_statistics_and_seed(rig):
    sigma_p, sigma_a = 2e-4, 1e-3
    config = SensorConfig(position_noise_m=sigma_p, attitude_noise_rad=sigma_a,
                          latency_periods=0, seed=7)
    n = 2000
    y = _noise_sequence(rig, config, n)
    sigma = np.array([sigma_p] * 3 + [sigma_a] * 3)
    # The sample std of n = 2000 normal draws has a relative standard error
    # 1 / sqrt(2 n) = 1.6 %, so 10 % is 6 standard errors.
    assert_allclose(y[:, :6].std(axis=0), sigma, rtol=0.10)
    # Zero mean: |mean| < 5 standard errors sigma / sqrt(n).
    assert_allclose(y[:, :6].mean(axis=0) / sigma, np.zeros(6), rtol=0, atol=5 / np.sqrt(n))
    # Rate noise is the difference of consecutive pose noises over the period.
    assert_allclose(y[1:, 6:], np.diff(y[:, :6], axis=0) / rig.period_s, rtol=1e-9,
                    atol=1e-12)
    # Reproducible: the same seed gives the same sequence (also when each
    # sample is evaluated again), another seed another one.
    assert_array_equal(_noise_sequence(rig, config, 50), y[:50])
    other = _noise_sequence(rig, dataclasses.replace(config, seed=8), 50)
    assert np.abs(other[:, :6] - y[:50, :6]).min() > 0.0


# ------------------------------------------------------------ 8. the observer

def test_observer_estimates_constant_external_force(rig0, gains, tmp_path):
    path = tmp_path / "rest_at_home.yaml"
    path.write_text(REST_TRAJECTORY_YAML)
    trajectory = load_trajectory(path)
    # The plant has no Coulomb friction, so the controller must not
    # compensate any either (its 0.008 N m compensation against a
    # frictionless drive is a model error that the observer, correctly,
    # reports as an oscillating disturbance), and it must not identify any: the
    # identification would take part of the force for friction at rest (tanh of
    # the tiny reference speeds), which is not what this test is about
    # (tests/test_friction_identification.py is).  Everything else as designed.
    g = dataclasses.replace(gains, friction_compensation_N_m=0.0,
                            friction_adaptation_rate_per_s=0.0)
    w_e = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    sd = build_simulation_diagram(rig0, g, trajectory, wire_model="bilateral_rigid",
                                  external_wrench=w_e)
    simulator = Simulator(sd.diagram)
    simulator.Initialize()
    simulator.AdvanceTo(2.0)
    context = simulator.get_context()
    times, logged = sd.logger.read(context)
    D_hat, X = logged["disturbance_estimate"], logged["pose"]
    assert_allclose(times[-1], 2.0, rtol=0, atol=1e-12)
    target = rig0.mu * w_e   # D = mu w_e at rest (N = 0, model exact)
    last = times >= 1.5 - 1e-9
    # Within 2 % of |mu w_e| over the last 0.5 s (measured: 0.24 % at most,
    # 0.14 % at 2 s; first within 2 % at 0.13 s.  The residual is the
    # encoder's velocity quantisation fed through the drive damping: with a
    # finer encoder it drops to 1e-9).
    assert_allclose(D_hat[last], np.tile(target, (np.count_nonzero(last), 1)), rtol=0,
                    atol=0.02 * np.linalg.norm(target))
    # The force did push the platform away (measured peak 1.1e-5 m), and the
    # loop brought it back (measured 3e-8 m, 4e-7 rad over the last 0.5 s).
    e = X - rig0.home_pose
    assert np.abs(e[:, :3]).max() > 1e-6
    assert np.abs(e[last, :3]).max() < 1e-5
    assert np.abs(e[last, 3:]).max() < 1e-5


# ------------------------------------------------------------ 9. torque maps

def _controller_step_at_home_at_rest(rig, gains, torque_map):
    """controller_step at the home pose at rest, arguments built as
    BacksteppingSmcController builds them from rig and gains."""
    g = gains
    X, zero6, zero8 = rig.home_pose.copy(), np.zeros(6), np.zeros(8)
    return law.controller_step(
        X, zero6, X.copy(), zero6, zero6, zero6, zero8,
        np.array([g.friction_compensation_N_m, 0.0]),
        rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2, rig.weight_wrench,
        rig.M0, rig.C0, rig.mu,
        *law_gain_arguments(rig, gains, torque_map))


def _commanded_tension_of_system(rig, gains):
    """commanded_tension of BacksteppingSmcController after its update at t = 0
    at the home pose at rest."""
    T0 = home_tensions(rig, gains)
    controller = BacksteppingSmcController(rig, gains, T0)
    context = controller.CreateDefaultContext()
    home = rig.home_pose
    controller.desired_state_input.FixValue(context, np.concatenate([home, np.zeros(12)]))
    controller.measured_state_input.FixValue(context, np.concatenate([home, np.zeros(6)]))
    controller.disturbance_estimate_input.FixValue(context, np.zeros(6))
    controller.motor_velocity_input.FixValue(context, np.zeros(8))
    controller.friction_parameters_input.FixValue(
        context, np.array([gains.friction_compensation_N_m, 0.0]))
    simulator = Simulator(controller, context)
    simulator.AdvanceTo(rig.period_s)
    return controller.commanded_tension_output.Eval(context)


def test_pseudo_inverse_asks_for_negative_tensions_at_home(rig, gains):
    tau, tau_model, s1, T, feasible, _ = _controller_step_at_home_at_rest(
        rig, gains, law.MAP_PINV)
    assert_allclose(s1, np.zeros(6), rtol=0, atol=0)
    # The minimum-norm torques hold the weight (-J^T T = -w_g) ...
    assert_allclose(wrench_of_tensions(rig, rig.home_pose, T), -rig.weight_wrench,
                    rtol=0, atol=1e-9)
    assert_allclose(T, tau / rig.mu, rtol=1e-12, atol=0)
    # ... but some wires would have to push (measured min -2.8 N).
    assert T.min() < -1.0
    # The Drake system reports the same tensions.
    g = dataclasses.replace(gains, torque_map="pseudo_inverse")
    assert_allclose(_commanded_tension_of_system(rig, g), T, rtol=1e-12, atol=1e-12)


def test_tension_distribution_keeps_tensions_in_bounds_at_home(rig, gains):
    assert gains.torque_map == "tension_distribution"
    tau, tau_model, s1, T, feasible, _ = _controller_step_at_home_at_rest(
        rig, gains, law.MAP_TENSION)
    assert feasible
    assert np.all(T >= rig.tension_min_N) and np.all(T <= rig.tension_max_N)
    assert_allclose(wrench_of_tensions(rig, rig.home_pose, T), -rig.weight_wrench,
                    rtol=0, atol=1e-9)
    # At rest the reference motion is zero: tau = mu T (no friction or
    # damping term), the tensions the plant is initialised with.
    assert_allclose(tau, rig.mu * T, rtol=1e-12, atol=1e-15)
    assert_allclose(T, home_tensions(rig, gains), rtol=1e-12, atol=0)
    assert_allclose(_commanded_tension_of_system(rig, gains), T, rtol=1e-12, atol=1e-12)


def test_the_update_calls_the_law_with_law_arguments(rig, gains):
    """BacksteppingSmcController's update gives what its law_kernel gives on its
    law_arguments (the arguments a benchmark calls the kernel with), bit for bit, at a
    moving state off home with a disturbance estimate, drive speeds and friction
    parameters of their own."""
    controller = BacksteppingSmcController(rig, gains, home_tensions(rig, gains))
    context = controller.CreateDefaultContext()
    offset = np.array([0.01, -0.005, 0.002, 0.02, 0.1, -0.03])   # m, rad off home
    rates = np.array([0.02, 0.0, -0.01, 0.0, 0.3, 0.05])           # m/s, rad/s
    desired = np.concatenate([rig.home_pose + offset, rates, 0.5 * rates])
    measured = np.concatenate([rig.home_pose + 0.9 * offset, 1.1 * rates])
    D_hat = np.array([0.01, -0.02, 0.03, 0.001, -0.002, 0.0005])
    theta_dot = np.linspace(-2.0, 2.0, law.NUM_DRIVES)
    friction = np.array([gains.friction_compensation_N_m, 1e-3])
    inputs = ((controller.desired_state_input, desired),
              (controller.measured_state_input, measured),
              (controller.disturbance_estimate_input, D_hat),
              (controller.motor_velocity_input, theta_dot),
              (controller.friction_parameters_input, friction))
    for port, value in inputs:
        port.FixValue(context, value)
    context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
    tau, tau_model, s1, T, feasible, regressor = controller.law_kernel(
        *controller.law_arguments(desired, measured, D_hat, theta_dot, friction))
    for port, expected in ((controller.motor_torque_command_output, tau),
                           (controller.model_torque_output, tau_model),
                           (controller.sliding_surface_output, s1),
                           (controller.commanded_tension_output, T),
                           (controller.tension_feasible_output, [float(feasible)]),
                           (controller.friction_regressor_output, regressor)):
        assert_array_equal(port.Eval(context), expected)
    assert np.any(tau != controller.motor_torque_command_output.Eval(
        controller.CreateDefaultContext()))   # the update did change the torque
