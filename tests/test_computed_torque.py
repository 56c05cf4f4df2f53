"""The computed-torque PD baseline: its kernel, its Drake system, its gain files.

Tolerances and what they rest on
--------------------------------
* The wrench the law asks for, -J^T T + w_g, against M a + N built independently: the
  force m a, the moment d(I_W w)/dt by central differences along the motion (step
  h = 1e-5 s; R and w composed from scipy's elementary rotations).  Truncation
  h^2 / 6 |d^3 L/dt^3| and rounding eps |L| / h: measured below 9e-9 (moment) and
  7e-14 (force) of each block's scale over 500 draws, where N is 1e-3 to 8 times the
  moment's scale (leaving it out shows): tolerance 1e-6 of each block's scale.
* The torques against the inverse dynamics of eq. (16) (``A a + B X_dot + c_g + mu N +
  J^T tau``, the model's other code path, A and B): rounding of a few products of terms
  up to 10 N m (|c_g| ~ mu m g): atol 1e-12 N m, measured 2e-16.
* Closed loop on the model's own assumptions (rigid bilateral wires, no Coulomb
  friction, ideal sensor), 1.5 s of the pitch test: after the 0.25-s start (the
  trajectory starts at 0.52 rad/s from rest: 0.31 deg) the pitch error stays at
  0.0029 deg and the position error at 2e-6 m (the one period of computation latency
  against the feedforward); asserted 0.01 deg and 1e-5 m.
"""

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from scipy.spatial.transform import Rotation

from drake_systems.computed_torque import ComputedTorqueController
from drake_systems.controller import BacksteppingSmcController, build_controller_subsystem
from drake_systems.simulation_diagram import home_tensions
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import DRIVE_SIDE_ADDITIONS, load_gains, observer_ablation_pairs
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.errors import ConfigError
from wdpr_hil.model import computed_torque as ctc
from wdpr_hil.model import jacobian_tables as JT
from wdpr_hil.model.kinematics import wire_jacobian
from wdpr_hil.model.nominal_model import inverse_dynamics_torque_residual
from wdpr_hil.runs.simulation import run_simulation

ROOT = Path(__file__).resolve().parents[1]
GAINS = ROOT / "rigs" / "gains"
CTC_PATH = GAINS / "computed_torque_pd.yaml"
PITCH_PATH = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"
ACCEPTANCE_PATH = ROOT / "rigs" / "acceptance" / "paper_section6.yaml"
PITCH = 4
WRENCH_RTOL = 1e-6        # finite differences of the angular momentum (module docstring)
TORQUE_ATOL = 1e-12       # N m, rounding of eq. (16)'s terms (module docstring)


@pytest.fixture(scope="module")
def gains():
    return load_gains(CTC_PATH)


def random_state(rig, rng):
    """A pose near home, its rate, a desired state near it (m, rad, per s, per s^2); the
    Euler rates of about 1 rad/s make the Coriolis and Euler-rate terms N about half of
    the rotational inertial wrench (so that leaving them out would show)."""
    X = rig.home_pose + rng.normal(0.0, [0.01] * 3 + [0.05] * 3)
    Xd = rng.normal(0.0, [0.1] * 3 + [1.0] * 3)
    desired = (X + rng.normal(0.0, 1e-4, 6), Xd + rng.normal(0.0, 1e-3, 6),
               rng.normal(0.0, 0.5, 6))
    return X, Xd, desired


def step(rig, gains, X, Xd, desired):
    return ctc.computed_torque_step(
        X, Xd, *desired, rig.p_PA, rig.p_WB, rig.mass_kg, rig.inertia_P_kg_m2,
        rig.weight_wrench, rig.M0, rig.C0, rig.mu, gains.ctc_K_p, gains.ctc_K_d,
        gains.tension_reference_N, rig.tension_min_N, rig.tension_max_N)


def rotation(rpy):
    """R_WP = Rz(yaw) Ry(pitch) Rx(roll), from scipy (not the package's kinematics)."""
    return Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()


def angular_velocity(rpy, rpy_dot):
    """w in W of ZYX Euler rates, composed from the three elementary rotations: the yaw
    rate about z of W, the pitch rate about y after the yaw, the roll rate about x after
    both (scipy's rotations, not the package's H)."""
    roll, pitch, yaw = rpy
    after_yaw = Rotation.from_euler("Z", yaw)
    after_pitch = after_yaw * Rotation.from_euler("Y", pitch)
    return (rpy_dot[2] * np.array([0.0, 0.0, 1.0])
            + rpy_dot[1] * after_yaw.apply([0.0, 1.0, 0.0])
            + rpy_dot[0] * after_pitch.apply([1.0, 0.0, 0.0]))


def inertial_wrench_by_differences(rig, X, Xd, a, h=1e-5):
    """[m a; d(I_W w)/dt] along X(t) = X + Xd t + a t^2 / 2 (N, N m about P)."""
    def momentum(t):
        rpy, rate = X[3:] + Xd[3:] * t + 0.5 * a[3:] * t * t, Xd[3:] + a[3:] * t
        R = rotation(rpy)
        return R @ rig.inertia_P_kg_m2 @ R.T @ angular_velocity(rpy, rate)
    return np.concatenate([rig.mass_kg * a[:3], (momentum(h) - momentum(-h)) / (2 * h)])


def test_commanded_acceleration_is_the_pd_law(rig, gains, rng):
    X, Xd, (Xdes, Xdes_d, Xdes_dd) = random_state(rig, rng)
    a = ctc.commanded_acceleration(X, Xd, Xdes, Xdes_d, Xdes_dd, gains.ctc_K_p, gains.ctc_K_d)
    expected = Xdes_dd + gains.ctc_K_d * (Xdes_d - Xd) + gains.ctc_K_p * (Xdes - X)
    assert_allclose(a, expected, rtol=1e-14, atol=0)  # the same sums, another order


def test_wires_give_the_inertial_wrench_and_the_torques_invert_the_model(rig, gains, rng):
    """-J^T T = M a + N - w_g (against finite differences of the momentum), and the
    torques are the model's inverse dynamics for the commanded acceleration."""
    for _ in range(20):
        X, Xd, desired = random_state(rig, rng)
        tau, s, T, feasible = step(rig, gains, X, Xd, desired)
        assert feasible
        assert np.all(T >= rig.tension_min_N) and np.all(T <= rig.tension_max_N)
        a = ctc.commanded_acceleration(X, Xd, *desired, gains.ctc_K_p, gains.ctc_K_d)
        inertial = -wire_jacobian(rig, X).T @ T + rig.weight_wrench
        expected = inertial_wrench_by_differences(rig, X, Xd, a)
        for block in (slice(0, 3), slice(3, 6)):     # force, moment: each to its scale
            assert_allclose(inertial[block], expected[block], rtol=0,
                            atol=WRENCH_RTOL * np.abs(expected[block]).max())
        assert_allclose(inverse_dynamics_torque_residual(rig, X, Xd, a, tau), 0.0, rtol=0,
                        atol=TORQUE_ATOL)
        Xdes, Xdes_d, _ = desired
        assert_allclose(s, (Xd - Xdes_d) + gains.ctc_K_p / gains.ctc_K_d * (X - Xdes),
                        rtol=1e-14, atol=1e-16)


def test_the_system_has_the_backstepping_controllers_ports(rig, gains):
    T0 = home_tensions(rig, gains)
    designed = load_gains(GAINS / "designed_sampled.yaml")
    ours, theirs = (ComputedTorqueController(rig, gains, T0),
                    BacksteppingSmcController(rig, designed, T0))
    assert ports(ours) == ports(theirs)
    inputs, outputs = ports(ours)
    for name, _ in inputs:
        assert getattr(ours, f"{name}_input").get_name() == name
    for name, _ in outputs:
        assert getattr(ours, f"{name}_output").get_name() == name
    subsystem = build_controller_subsystem(rig, gains, T0)
    assert subsystem.HasSubsystemNamed("computed_torque")
    assert not subsystem.HasSubsystemNamed("backstepping_smc")
    assert ports(subsystem) == ports(build_controller_subsystem(rig, designed, T0))


def ports(system):
    """([(input name, size)], [(output name, size)]) of a system, in port order."""
    return ([(system.get_input_port(i).get_name(), system.get_input_port(i).size())
             for i in range(system.num_input_ports())],
            [(system.get_output_port(i).get_name(), system.get_output_port(i).size())
             for i in range(system.num_output_ports())])


def test_the_system_computes_the_kernel_and_ignores_the_observer(rig, gains, rng):
    """After its update at t = 0 the system outputs the kernel's results, whatever the
    disturbance estimate and the motor speeds (the baseline uses neither)."""
    X, Xd, desired = random_state(rig, rng)
    tau, s, T, _ = step(rig, gains, X, Xd, desired)
    T0 = home_tensions(rig, gains)
    for D_hat, speeds in ((np.zeros(6), np.zeros(8)), (np.full(6, 0.3), np.full(8, 5.0))):
        controller = ComputedTorqueController(rig, gains, T0)
        context = controller.CreateDefaultContext()
        controller.desired_state_input.FixValue(context, np.concatenate(desired))
        controller.measured_state_input.FixValue(context, np.concatenate([X, Xd]))
        controller.disturbance_estimate_input.FixValue(context, D_hat)
        controller.motor_velocity_input.FixValue(context, speeds)
        assert_allclose(controller.motor_torque_command_output.Eval(context), rig.mu * T0)
        Simulator(controller, context).AdvanceTo(0.5 * rig.period_s)
        for port, value in ((controller.motor_torque_command_output, tau),
                            (controller.model_torque_output, tau),
                            (controller.sliding_surface_output, s),
                            (controller.commanded_tension_output, T),
                            (controller.tension_feasible_output, [1.0]),
                            (controller.friction_estimate_output, np.zeros(8))):
            assert_allclose(port.Eval(context), value, rtol=0, atol=0)  # the same kernel


def test_tabulated_kernel_matches_the_geometric_one(rig, gains):
    """With the pitch test's Jacobian table the law gives the geometric law's torques
    (J, J_dot interpolated to 1e-11 and 1e-8 relative, see test_jacobian_tables.py):
    rtol 1e-8 of the torque scale; a pose off the table is refused."""
    table = JT.build_jacobian_table(rig, load_trajectory(PITCH_PATH))
    T0 = home_tensions(rig, gains)
    args = (gains.ctc_K_p, gains.ctc_K_d, gains.tension_reference_N, rig.tension_min_N,
            rig.tension_max_N)
    for pitch in np.linspace(-0.5, 0.5, 7):
        X = table.fixed_pose.copy()
        X[PITCH] = pitch
        Xd = np.zeros(6)
        Xd[PITCH] = 0.4
        desired = (X + 1e-3, np.zeros(6), np.full(6, 0.2))
        tau, *_ = step(rig, gains, X, Xd, desired)
        tau_t, _, _, _, in_range = ctc.computed_torque_step_tabulated(
            X, Xd, *desired, *table.kernel_args(), rig.mass_kg, rig.inertia_P_kg_m2,
            rig.weight_wrench, rig.M0, rig.C0, rig.mu, *args)
        assert in_range
        assert_allclose(tau_t, tau, rtol=0, atol=1e-8 * np.abs(tau).max())
    controller = ComputedTorqueController(rig, gains, T0, jacobian_table=table)
    context = controller.CreateDefaultContext()
    X = rig.home_pose.copy()
    X[PITCH] = 0.7
    controller.desired_state_input.FixValue(context, np.concatenate([X, np.zeros(12)]))
    controller.measured_state_input.FixValue(context, np.concatenate([X, np.zeros(6)]))
    with pytest.raises(RuntimeError, match=r"pitch = 0\.7 rad is outside"):
        Simulator(controller, context).AdvanceTo(rig.period_s)


def test_tracks_on_the_models_own_assumptions(rig, gains):
    """Rigid bilateral wires, no Coulomb friction, ideal sensor: the model is exact but
    for the sampling, and the PD's error dies out; the observer, off, stays at zero."""
    plant = dataclasses.replace(rig, coulomb_N_m=0.0,
                                sensor=dataclasses.replace(rig.sensor, mode="ideal"))
    result = run_simulation(plant, gains, load_trajectory(PITCH_PATH), 1.5,
                            load_acceptance(ACCEPTANCE_PATH), "bilateral_rigid", progress=None)
    assert result.stop_reason == "completed"
    t, s = result.times, result.signals
    e = s["pose"] - s["desired_state"][:, :6]
    start, after = t < 0.25, t >= 0.25
    assert np.degrees(np.abs(e[start, PITCH]).max()) > 0.1      # the start transient
    assert np.degrees(np.abs(e[after, 3:]).max()) < 0.01
    assert np.abs(e[after, :3]).max() < 1e-5
    assert np.all(s["tension_feasible"] == 1.0)
    assert np.all(s["disturbance_estimate"] == 0.0)
    assert_allclose(s["model_torque"], s["torque_command"], rtol=0, atol=0)


# ------------------------------------------------------------------ gain files
def edited(tmp_path, path, old, new):
    text = path.read_text()
    assert old in text
    out = tmp_path / path.name
    out.write_text(text.replace(old, new))
    return out


@pytest.mark.parametrize("old, new, field", [
    ("controller: computed_torque", "controller: pid", "controller"),
    ("ctc_K_d: [80.0, 80.0, 80.0, 80.0, 80.0, 80.0]", "ctc_K_d: [80.0, 80.0, 0.0, 80.0, 80.0, 80.0]",
     "ctc_K_d"),
    ("ctc_K_p: [1200.0, 1200.0, 1200.0, 1200.0, 1200.0, 1200.0]", "ctc_K_p: []", "ctc_K_p"),
    ('torque_map: "tension_distribution"', "torque_map: pseudo_inverse", "torque_map"),
    ("drive_damping_N_m_s_per_rad: 0.0", "drive_damping_N_m_s_per_rad: 0.025",
     "drive_damping_N_m_s_per_rad"),
    ("friction_compensation_N_m: 0.0", "friction_compensation_N_m: 0.005",
     "friction_compensation_N_m"),
    ("joint_speed_gain_N_m_s_per_rad: 0.0", "joint_speed_gain_N_m_s_per_rad: 0.01",
     "joint_speed_gain_N_m_s_per_rad"),
    ("identify_viscous_friction: false", "identify_viscous_friction: true",
     "identify_viscous_friction"),
])
def test_bad_computed_torque_files_name_the_field(tmp_path, old, new, field):
    path = edited(tmp_path, CTC_PATH, old, new)
    if field == "friction_compensation_N_m":  # keep the bound check out of the way
        path = edited(tmp_path, path, "friction_compensation_max_N_m: 0.0",
                      "friction_compensation_max_N_m: 0.01")
    with pytest.raises(ConfigError) as err:
        load_gains(path)
    assert err.value.field == field and str(path) in str(err.value)


def test_backstepping_files_need_no_computed_torque_gains():
    designed = load_gains(GAINS / "designed_sampled.yaml")
    assert designed.controller == "backstepping_smc"
    assert designed.ctc_K_p.shape == (0,) and designed.ctc_K_d.shape == (0,)


def test_the_ablation_sets_differ_as_their_headers_say():
    """paper_ndo_bsmc is designed_sampled with every drive-side addition off;
    paper_bsmc_no_observer is paper_ndo_bsmc without the observer, and only that, as
    designed_sampled_no_observer is designed_sampled without it; the four are what
    scripts/ablation_gain_sets.py writes from designed_sampled now (run it again when
    designed_sampled changes)."""
    sets = {name: load_gains(GAINS / f"{name}.yaml") for name in (
        "paper_ndo_bsmc", "paper_bsmc_no_observer", "computed_torque_pd", "designed_sampled",
        "designed_sampled_no_observer")}
    paper, designed = sets["paper_ndo_bsmc"].config, sets["designed_sampled"].config
    differ = {f.name for f in dataclasses.fields(paper)
              if getattr(paper, f.name) != getattr(designed, f.name)}
    bounds = {"friction_compensation_max_N_m", "viscous_correction_max_N_m_s_per_rad"}
    assert differ - {"name"} <= set(DRIVE_SIDE_ADDITIONS) | bounds
    for name in DRIVE_SIDE_ADDITIONS + tuple(bounds):
        assert not getattr(paper, name), name
    assert observer_ablation_pairs(sets) == [("paper_ndo_bsmc", "paper_bsmc_no_observer"),
                                             ("designed_sampled", "designed_sampled_no_observer")]
    ctc_set = sets["computed_torque_pd"]
    assert ctc_set.controller == "computed_torque" and not ctc_set.observer_enabled
    assert ctc_set.tension_reference_N == sets["paper_ndo_bsmc"].tension_reference_N
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "ablation_gain_sets.py"),
                           "--check"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
