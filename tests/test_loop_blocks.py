"""The blocks that make a control period cheap compute exactly what they replaced.

- the signal logger (one Multiplexer + one VectorLogSink) logs what one sink per port
  logs, sample for sample, and ``take`` hands over and forgets;
- the ideal pose sensor (a C++ Multiplexer) is the pass-through PoseSensor;
- the drive kernels are the numpy expressions of the drives, bit for bit (ties of the
  encoder rounding included);
- the trajectory source's calc is ``Trajectory.evaluate``, bit for bit, with and
  without fade-in;
- the plant's packed output kernel gives the signals of the per-signal kernels;
- the encoder angles a run derives from the logged true rotor angles (the block
  layout's) are what the drives' ``motor_angle`` port gives.

Bit-for-bit (``assert_array_equal``) where the claim is "the same operations": the
10-s pitch test is sensitive to one ulp (the tension distribution's ties on the
mirror-symmetric rig amplify it), so "close" would not protect its figures.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_systems.cable_plant import CablePlant
from drake_systems.motor_drives import MotorDrives
from drake_systems.pose_sensor import PoseSensor, add_pose_sensor, sensor_is_ideal
from drake_systems.signal_logger import add_signal_logger
from drake_systems.simulation_diagram import build_simulation_diagram, home_tensions
from drake_systems.trajectory_source import DesiredTrajectorySource
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.model import drive_electronics as de
from wdpr_hil.model.plant_dynamics import (E_TH, E_THD, E_V, E_W, elastic_outputs,
                                           elastic_pose_and_rates, elastic_wire_state)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gains():
    return load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml")


@pytest.fixture(scope="module")
def pitch():
    return load_trajectory(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml")


def test_signal_logger_logs_what_one_sink_per_port_logs(rig, gains):
    from drake_systems.simulation_diagram import add_drives_and_plant
    T0 = home_tensions(rig, gains)
    builder = DiagramBuilder()
    drives, plant, _ = add_drives_and_plant(builder, rig, T0)
    torque = builder.AddSystem(ConstantVectorSource(rig.mu * T0 * 1.01))
    builder.Connect(torque.get_output_port(), drives.torque_command_input)
    ports = {"pose": plant.pose_output, "tensions": plant.tensions_output,
             "applied_torque": drives.applied_torque_output,
             "motor_velocity": drives.motor_velocity_output}
    logger = add_signal_logger(builder, ports, rig.period_s)
    refs = {name: LogVectorOutput(port, builder, rig.period_s) for name, port in ports.items()}
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.2)
    context = simulator.get_context()
    times, logged = logger.read(context)
    assert len(times) == 201 and list(logged) == list(ports)
    for name, sink in refs.items():
        log = sink.FindLog(context)
        assert_array_equal(times, log.sample_times())
        assert_array_equal(logged[name], log.data().T)
    # the groups tile the muxed vector in the order added
    assert sum(c.stop - c.start for c in logger.layout.values()) == 6 + 8 + 8 + 8


def test_simulation_logs_every_group_but_the_derived_one(rig, gains, pitch):
    sd = build_simulation_diagram(rig, gains, pitch)
    assert "motor_angle" not in sd.logger.layout   # derived from the true angles
    assert len(sd.logger.layout) == 18


def test_signal_logger_take_hands_over_and_forgets(rig, gains, pitch):
    sd = build_simulation_diagram(rig, gains, pitch)
    simulator = Simulator(sd.diagram)
    context = simulator.get_context()
    simulator.AdvanceTo(0.1)
    t1, first = sd.logger.take(context)
    assert len(t1) == 101 and sd.logger.read(context)[0].size == 0
    simulator.AdvanceTo(0.25)
    t2, second = sd.logger.take(context)
    # nothing lost, nothing twice: the second part starts one period after the first
    assert len(t2) == 150
    np.testing.assert_allclose(t2[0] - t1[-1], rig.period_s, rtol=1e-12)
    # and it equals what one uninterrupted run logs
    sd2 = build_simulation_diagram(rig, gains, pitch)
    simulator2 = Simulator(sd2.diagram)
    simulator2.AdvanceTo(0.25)
    t_all, whole = sd2.logger.read(simulator2.get_context())
    assert_array_equal(np.concatenate([t1, t2]), t_all)
    for name in whole:
        assert_array_equal(np.vstack([first[name], second[name]]), whole[name])


def test_ideal_sensor_is_a_multiplexer_equal_to_the_python_sensor(rig, rng):
    ideal = dataclasses.replace(rig.sensor, mode="ideal")
    assert sensor_is_ideal(ideal)
    # the ideal mode ignores the vision noise fields
    assert sensor_is_ideal(dataclasses.replace(ideal, position_noise_m=1e-5))
    noisy = dataclasses.replace(rig.sensor, mode="vision", position_noise_m=1e-5)
    assert not sensor_is_ideal(noisy)
    assert not sensor_is_ideal(dataclasses.replace(ideal, latency_periods=1))
    for config, kind in ((ideal, "Multiplexer"), (noisy, "PoseSensor")):
        builder = DiagramBuilder()
        ports = add_pose_sensor(builder, config, rig.period_s, rig.home_pose)
        system = builder.GetMutableSystems()[0]
        assert type(system).__name__.startswith(kind)
        assert system.get_name() == "pose_sensor"
    builder = DiagramBuilder()
    pose, rate = rng.normal(size=6), rng.normal(size=6)
    ports = add_pose_sensor(builder, ideal, rig.period_s)
    for port, value in ((ports.pose_input, pose), (ports.pose_rate_input, rate)):
        builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(), port)
    builder.ExportOutput(ports.measured_state_output, "measured_state")
    diagram = builder.Build()
    mux_out = diagram.GetOutputPort("measured_state").Eval(diagram.CreateDefaultContext())
    python = PoseSensor(ideal, rig.period_s)
    context = python.CreateDefaultContext()
    python.pose_input.FixValue(context, pose)
    python.pose_rate_input.FixValue(context, rate)
    assert_array_equal(mux_out, python.measured_state_output.Eval(context))


def test_drive_kernels_are_the_numpy_expressions(rig, rng):
    q = 2.0 * np.pi / rig.encoder_counts_per_rev
    peak, h = rig.peak_torque_N_m, rig.period_s
    for _ in range(200):
        command = rng.normal(scale=2 * peak, size=8)
        start = rng.normal(scale=peak, size=8)
        # angles on exact half counts (rounding ties) and anywhere
        angle = np.where(rng.random(8) < 0.5, (rng.integers(-5000, 5000, 8) + 0.5) * q,
                         rng.normal(scale=3.0, size=8))
        previous = np.round(rng.normal(scale=1000, size=8))
        factor = rng.random()
        target = np.clip(command, -peak, peak)
        assert_array_equal(de.saturated_torque(command, peak), target)
        assert_array_equal(de.torque_loop_response(command, start, peak, factor),
                           target + (start - target) * factor)
        assert_array_equal(de.encoder_counts(angle, q), np.round(angle / q))
        assert_array_equal(de.encoder_velocity(angle, previous, q, h),
                           (np.round(angle / q) - previous) * q / h)


def test_drives_encoder_angle_is_the_motor_angle_port(rig, gains, rng):
    drives = MotorDrives(rig, rig.mu * home_tensions(rig, gains))
    context = drives.CreateDefaultContext()
    drives.torque_command_input.FixValue(context, np.zeros(8))
    angles = rng.normal(scale=2.0, size=(50, 8))
    from_port = []
    for a in angles:
        drives.rotor_angle_input.FixValue(context, a)
        from_port.append(drives.motor_angle_output.Eval(context))
    assert_array_equal(drives.encoder_angle(angles), np.array(from_port))


def test_run_signals_derive_the_encoder_angles(rig, gains, pitch):
    sd = build_simulation_diagram(rig, gains, pitch)
    simulator = Simulator(sd.diagram)
    simulator.AdvanceTo(0.3)
    _, data = sd.logger.take_raw(simulator.get_context())
    signals = sd.block_layout.signals(data)
    assert_array_equal(signals["motor_angle"],
                       sd.drives.encoder_angle(signals["motor_angle_true"]))
    # the encoder is coarser than the motion, so the derived angles are not the true ones
    assert np.any(signals["motor_angle"] != signals["motor_angle_true"])


@pytest.mark.parametrize("ramp_s", [0.0, 0.4])
def test_trajectory_source_is_trajectory_evaluate(ramp_s):
    trajectory = dataclasses.replace(
        load_trajectory(ROOT / "rigs" / "trajectories" / "six_dof_sine.yaml"), ramp_s=ramp_s)
    source = DesiredTrajectorySource(trajectory)
    context = source.CreateDefaultContext()
    for t in np.arange(0.0, 1.0, 0.0137):
        context.SetTime(t)
        assert_array_equal(source.desired_state_output.Eval(context),
                           np.concatenate(trajectory.evaluate(t)))


def test_plant_packed_outputs_are_the_per_signal_kernels(rig, gains, rng):
    plant = CablePlant(rig, home_tensions(rig, gains))
    s = plant._initial_mechanism_state()
    for _ in range(20):
        state = s + rng.normal(scale=1e-3, size=s.shape)
        state[3:7] /= np.linalg.norm(state[3:7])
        args = (rig.p_PA, rig.p_WB, plant.wire_rest_lengths_at_home, rig.mu, rig.wire_EA_N,
                rig.wire_extra_length_m, rig.wire_damping_N_s_m)
        packed = elastic_outputs(state, *args)
        X, Xd = elastic_pose_and_rates(state)
        L, T, _, _ = elastic_wire_state(state, *args)
        assert_array_equal(packed, np.concatenate(
            [X, Xd, state[E_V:E_W + 3], L, T, state[E_TH:E_TH + 8], state[E_THD:E_THD + 8]]))
