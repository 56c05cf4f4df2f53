"""The aerodynamic loads: the wrench at known attitudes against hand-computed values, the
pitch damping's sign, the seeded turbulence, the aero model file's errors, and the plant
carrying a wrench (a constant one, and the AeroLoads system's).

Frames of the hand computations (monogram notation, as wdpr_hil.model.aero_loads):
W the rig's world frame (z down on the shipped rig, the air moving along -x_W), B the
model's body axes (= the platform axes P: x nose, y right wing, z down), A the wind axes
(x_A along the model's velocity relative to the air).  R_WB = Rz(yaw) Ry(pitch) Rx(roll);
R_BA = [x_A y_A z_A] with x_A = (ca cb, sb, sa cb), y_A = (-ca sb, cb, -sa sb),
z_A = (-sa, 0, ca) in B.  f_A = q S (-C_D, C_Y, -C_L); f_W = R_WB R_BA f_A;
m_P_B = q S (b C_l, c C_m, b C_n) + p_PR x f_B; m_W = R_WB m_P_B.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from drake_systems.aero_loads import AeroLoads
from drake_systems.simulation_diagram import add_drives_and_plant
from wdpr_hil.config.aero import AeroLoading, aero_loading_for, load_aero_model, wind_on
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.loading import load_raw
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.design.wrench_feasibility import (max_margin_tensions, required_wrench,
                                                sample_kinematics)
from wdpr_hil.errors import ConfigError
from wdpr_hil.model.aero_loads import (ALPHA, BETA, COEFFICIENT_NAMES, COEFFICIENTS,
                                       DYNAMIC_PRESSURE, TURBULENCE, WRENCH)
from wdpr_hil.model.kinematics import wire_jacobian
from wdpr_hil.model.tension_distribution import distribute_tensions
from wdpr_hil.model.turbulence import gauss_markov_pole, gauss_markov_sequence

ROOT = Path(__file__).resolve().parents[1]
AERO_PATH = ROOT / "rigs" / "aero" / "wind_tunnel_model.yaml"
GAINS_PATH = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
PITCH_TRAJECTORY = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"
Q_PA = 150.0   # the bundled programs' dynamic pressure, Pa


@pytest.fixture(scope="module")
def tunnel(rig):
    """The shipped rig's tunnel section."""
    assert rig.tunnel is not None
    return rig.tunnel


def _coefficients(model, alpha_deg, beta_deg):
    """{name: value} of the tables at a grid point (no interpolation)."""
    i = int(np.flatnonzero(np.isclose(np.degrees(model.alpha_rad), alpha_deg))[0])
    j = int(np.flatnonzero(np.isclose(np.degrees(model.beta_rad), beta_deg))[0])
    return {name: model.coefficients[k, i, j] for k, name in enumerate(COEFFICIENT_NAMES)}


def _state(model, tunnel, pose, twist=np.zeros(6), q=Q_PA):
    return model.aero_states(pose, twist, q, tunnel)[0]


def _home_with(rig, roll=0.0, pitch=0.0, yaw=0.0):
    X = rig.home_pose.copy()
    X[3:] = np.radians([roll, pitch, yaw])
    return X


# ------------------------------------------------ the wrench at known attitudes

@pytest.mark.parametrize("pitch_deg", [0.0, 10.0])
def test_wrench_at_a_pitch_against_the_hand_computed_one(rig, tunnel, pitch_deg):
    """Air along -x_W, model pitched nose-up by theta: alpha = theta, beta = 0; the wind
    axes seen from W are W's own (x_A = R_WB R_BA e_x = Ry(theta) (ct, 0, st) = e_x), so
    lift is along -z_W (up), drag along -x_W (downstream)."""
    model = tunnel.aero_model
    assert_allclose(tunnel.flow_direction_W, [-1, 0, 0])   # the hand computation's flow
    st = _state(model, tunnel, _home_with(rig, pitch=pitch_deg))
    C = _coefficients(model, pitch_deg, 0.0)
    theta = math.radians(pitch_deg)
    qS = Q_PA * model.area_m2
    assert st[ALPHA] == pytest.approx(theta, abs=1e-12)
    assert st[BETA] == pytest.approx(0.0, abs=1e-12)
    assert st[DYNAMIC_PRESSURE] == Q_PA
    assert_allclose(st[COEFFICIENTS], [C[n] for n in COEFFICIENT_NAMES], atol=1e-12)
    # force: f_W = q S (-C_D, 0, -C_L)
    assert_allclose(st[WRENCH][:3], qS * np.array([-C["C_D"], 0.0, -C["C_L"]]), atol=1e-12)
    # moment: in B, f_B = R_BA f_A = q S (-C_D ca + C_L sa, 0, -C_D sa - C_L ca);
    # p_PR x f_B = (0, x_R * -f_Bz... ) with p_PR = (x_R, 0, 0): (0, -x_R f_Bz, 0)
    ca, sa = math.cos(theta), math.sin(theta)
    f_B = qS * np.array([-C["C_D"] * ca + C["C_L"] * sa, 0.0, -C["C_D"] * sa - C["C_L"] * ca])
    p_PR = model.p_PR
    assert_allclose(p_PR[1:], 0.0)
    m_B = np.array([0.0, qS * model.chord_m * C["C_m"] - p_PR[0] * f_B[2], 0.0])
    R_WB = np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])   # Ry(theta)
    assert_allclose(st[WRENCH][3:], R_WB @ m_B, atol=1e-12)
    if pitch_deg == 0.0:   # the numbers themselves: q S = 1.92 N, only drag at alpha 0
        assert qS == pytest.approx(1.92)
        assert C["C_L"] == 0.0 and C["C_m"] == 0.0
        assert st[WRENCH][0] == pytest.approx(-1.92 * C["C_D"])
    else:   # nose-up pitch: lift up (-z_W), the moment about R nose-down (the tail's)
        assert st[WRENCH][2] < 0 and C["C_m"] < 0


def test_wrench_in_sideslip_against_the_hand_computed_one(rig, tunnel):
    """Yawed nose-left by 5 deg (yaw = -5 deg): the air comes from the right, beta = +5
    deg.  R_WB = Rz(-beta) turns the wind axes onto W again (R_WB R_BA = I at alpha = 0),
    so f_W = q S (-C_D, C_Y, 0); the yawing moment is about z_B = z_W."""
    model = tunnel.aero_model
    beta = math.radians(5.0)
    st = _state(model, tunnel, _home_with(rig, yaw=-5.0))
    C = _coefficients(model, 0.0, 5.0)
    qS = Q_PA * model.area_m2
    assert st[ALPHA] == pytest.approx(0.0, abs=1e-12)
    assert st[BETA] == pytest.approx(beta, abs=1e-12)
    assert_allclose(st[WRENCH][:3], qS * np.array([-C["C_D"], C["C_Y"], 0.0]), atol=1e-12)
    cb, sb = math.cos(beta), math.sin(beta)
    # f_B = q S (-C_D x_A + C_Y y_A) at alpha 0: x_A = (cb, sb, 0), y_A = (-sb, cb, 0)
    f_B = qS * (-C["C_D"] * np.array([cb, sb, 0.0]) + C["C_Y"] * np.array([-sb, cb, 0.0]))
    m_B = (qS * np.array([model.span_m * C["C_l"], model.chord_m * C["C_m"],
                          model.span_m * C["C_n"]]) + np.cross(model.p_PR, f_B))
    R_WB = np.array([[cb, sb, 0], [-sb, cb, 0], [0, 0, 1]])   # Rz(-beta)
    assert_allclose(st[WRENCH][3:], R_WB @ m_B, atol=1e-12)
    # a side force and a yawing moment there are, and the mirror image flips both
    mirror = _state(model, tunnel, _home_with(rig, yaw=5.0))
    assert st[WRENCH][1] != 0 and st[WRENCH][5] != 0
    assert_allclose(mirror[WRENCH][[1, 5]], -st[WRENCH][[1, 5]], atol=1e-12)


def test_no_wind_no_load_and_interpolation_between_grid_points(rig, tunnel):
    model = tunnel.aero_model
    assert not np.any(_state(model, tunnel, _home_with(rig, pitch=10.0), q=0.0))
    # half-way between two alpha grid points: the mean of their coefficients
    grid = np.degrees(model.alpha_rad)
    k = int(np.flatnonzero(np.isclose(grid, 10.0))[0])
    mid = 0.5 * (grid[k] + grid[k + 1])
    st = _state(model, tunnel, _home_with(rig, pitch=mid))
    expected = 0.5 * (model.coefficients[:, k, :] + model.coefficients[:, k + 1, :])
    j = int(np.flatnonzero(np.isclose(np.degrees(model.beta_rad), 0.0))[0])
    assert_allclose(st[COEFFICIENTS], expected[:, j], atol=1e-12)


def test_pitch_damping_opposes_the_pitch_rate(rig, tunnel):
    """A nose-up pitch rate q_r (w_WP_W = (0, q_r, 0) at home: B = W) adds
    C_mq q S c (c / 2V) q_r to the pitching moment, V = sqrt(2 q / rho); C_mq < 0 damps."""
    model = tunnel.aero_model
    C_mq = model.damping_per_rad[1]
    assert C_mq < 0
    X = _home_with(rig, pitch=0.0)
    q_r = 0.5
    still = _state(model, tunnel, X)
    turning = _state(model, tunnel, X, twist=np.array([0, 0, 0, 0, q_r, 0.0]))
    V = math.sqrt(2 * Q_PA / tunnel.air_density_kg_m3)
    c = model.chord_m
    expected = C_mq * Q_PA * model.area_m2 * c * (c / (2 * V)) * q_r
    assert turning[WRENCH][4] - still[WRENCH][4] == pytest.approx(expected, rel=1e-12)
    assert (turning[WRENCH][4] - still[WRENCH][4]) * q_r < 0
    assert turning[ALPHA] == still[ALPHA]    # a rotation about P moves no air past it


# ------------------------------------------------------------- turbulence

def test_the_balance_reads_back_the_coefficients_of_a_wrench(rig, tunnel):
    """read_states inverts aero_states: the wrench of random attitudes, twists and q
    gives back its angles and coefficients (damping included).  Both directions are a
    few rotations and divisions by q S (c, b) = O(1): agreement to 1e-12 absolute."""
    rng = np.random.default_rng(20)
    n = 50
    X = np.tile(rig.home_pose, (n, 1))
    X[:, 3:] += rng.uniform(-0.3, 0.3, (n, 3))
    twist = rng.uniform(-0.05, 0.05, (n, 6))
    q = rng.uniform(20.0, 300.0, n)
    model = tunnel.aero_model
    applied = model.aero_states(X, twist, q, tunnel)
    read = model.read_states(X, twist, q, applied[:, :6], tunnel)
    assert_allclose(read, applied, rtol=0, atol=1e-12)
    # no wind: the wrench only, the angles and coefficients undefined
    still = model.read_states(X[:1], twist[:1], 0.0, applied[:1, :6], tunnel)[0]
    assert_allclose(still[:6], applied[0, :6], rtol=0)
    assert still[DYNAMIC_PRESSURE] == 0.0
    assert np.isnan(still[[ALPHA, BETA]]).all() and np.isnan(still[COEFFICIENTS]).all()


def test_turbulence_seed_reproduces_and_another_differs():
    a = gauss_markov_sequence(5000, 1e-3, 16.0, seed=7)
    assert_allclose(gauss_markov_sequence(5000, 1e-3, 16.0, seed=7), a, rtol=0, atol=0)
    b = gauss_markov_sequence(5000, 1e-3, 16.0, seed=8)
    assert np.max(np.abs(a - b)) > 1.0
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.1


def test_turbulence_rms_and_bandwidth_over_a_long_sample():
    """200 s at 1 kHz of the unit sequence (bandwidth 16 Hz): RMS 1 and lag-1
    correlation a = exp(-2 pi f h).

    Tolerances: for a Gauss-Markov (AR(1)) sequence of N samples the sample variance has a
    standard deviation sqrt(2 (1 + a^2) / ((1 - a^2) N)) = 0.010 (so the RMS 0.005), and
    the lag-1 correlation sqrt((1 - a^2) / N) = 0.00095 (Bartlett), i.e. 0.17 Hz on the
    bandwidth f = -ln(r_1) / (2 pi h).  The bounds 0.03 and 1 Hz are 6 of those
    standard deviations: a sound sequence fails them with odds below 1e-8.
    """
    h, f, N = 1e-3, 16.0, 200_000
    n = gauss_markov_sequence(N, h, f, seed=20261222)
    a, _ = gauss_markov_pole(h, f)
    assert abs(np.mean(n)) < 6 * math.sqrt((1 + a) / ((1 - a) * N))
    assert np.sqrt(np.mean(n ** 2)) == pytest.approx(1.0, abs=0.03)
    r1 = np.dot(n[1:] - n.mean(), n[:-1] - n.mean()) / np.dot(n - n.mean(), n - n.mean())
    assert r1 == pytest.approx(a, abs=6e-3)
    assert -math.log(r1) / (2 * math.pi * h) == pytest.approx(f, abs=1.0)


def _run_aero_system(rig, tunnel, seed, periods, q=Q_PA, pose=None):
    """AeroLoads under a constant input (q, pose at rest; default home) for ``periods``
    periods: the aero states logged at t_0 .. t_{periods-1}."""
    pose = rig.home_pose if pose is None else pose
    builder = DiagramBuilder()
    aero = builder.AddSystem(AeroLoads(tunnel.aero_model, tunnel, rig.period_s, seed))
    source = builder.AddSystem(ConstantVectorSource(np.concatenate([[q], pose, np.zeros(6)])))
    builder.Connect(source.get_output_port(), aero.q_pose_twist_input)
    log = LogVectorOutput(aero.aero_state_output, builder, rig.period_s)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo((periods - 0.5) * rig.period_s)
    return log.FindLog(simulator.get_context()).data().T


def test_turbulence_of_the_system_is_the_seeded_sequence(rig, tunnel):
    """The system's q_eff = q (1 + I n_k)^2 with n_k the batch sequence of its seed, one
    sample per control period (its Context's discrete state)."""
    periods = 400
    st = _run_aero_system(rig, tunnel, seed=11, periods=periods)
    n = gauss_markov_sequence(periods, rig.period_s, tunnel.turbulence_bandwidth_Hz, 11)
    I = tunnel.turbulence_intensity
    assert I > 0
    assert_allclose(st[:, DYNAMIC_PRESSURE], Q_PA * (1 + I * n) ** 2, rtol=1e-12)
    assert_allclose(st[:, TURBULENCE], n, rtol=1e-12)
    assert_allclose(_run_aero_system(rig, tunnel, 11, periods), st, rtol=0, atol=0)
    other = _run_aero_system(rig, tunnel, 12, periods)
    assert np.max(np.abs(other[:, DYNAMIC_PRESSURE] - st[:, DYNAMIC_PRESSURE])) > I * Q_PA
    # the drag follows q_eff
    qS_CD = st[:, DYNAMIC_PRESSURE] * tunnel.aero_model.area_m2 * st[:, COEFFICIENTS][:, 1]
    assert_allclose(st[:, 0], -qS_CD, rtol=1e-12)


def test_the_system_gives_the_kernels_load(rig, tunnel):
    """Without turbulence the system's output is the model's aero state at its input
    (here constant: the one-period lag of the module docstring does not show)."""
    calm = dataclasses.replace(tunnel, turbulence_intensity=0.0)
    pose = _home_with(rig, pitch=7.0, yaw=-3.0)
    st = _run_aero_system(rig, calm, seed=1, periods=5, pose=pose)
    assert_allclose(st[:, :15], np.tile(_state(calm.aero_model, calm, pose), (5, 1)),
                    rtol=1e-12)
    assert not np.any(st[:, 15])    # no turbulence sample


def test_the_packed_kernel_is_the_kernel(rig, tunnel):
    """aero_period_packed (the system's call: one packed array) gives what
    aero_period_into gives with the arguments apart, at a pitched, yawed, moving pose
    with turbulence and a coefficient scale (the same compiled code on the same CPU:
    equal to the bit)."""
    from drake_systems.aero_loads import aero_parameters
    from wdpr_hil.model.aero_loads import (aero_period_into, aero_period_packed,
                                           pack_period_arguments)
    model = tunnel.aero_model
    assert tunnel.turbulence_intensity > 0
    params = aero_parameters(model, tunnel, rig.period_s, 5, coefficient_scale=1.1)
    tables = (model.alpha_rad, model.beta_rad, model.coefficients)
    packed = pack_period_arguments(params, *tables)
    u = np.concatenate([[Q_PA], _home_with(rig, pitch=7.0, yaw=-3.0),
                        [0.01, -0.02, 0.03, 0.1, -0.2, 0.05]])
    for first, t in ((True, 0.0), (False, 0.25)):
        state = np.zeros(TURBULENCE + 1)
        state[TURBULENCE] = 0.3
        expected = np.empty_like(state)
        aero_period_into(u, t, state, params, *tables, first, expected)
        aero_period_packed(u, t, state, packed, first)
        assert np.any(expected[WRENCH])
        np.testing.assert_array_equal(state, expected)
    with pytest.raises(ValueError, match="shape"):
        pack_period_arguments(params, model.alpha_rad[:-1], model.beta_rad,
                              model.coefficients)


def test_a_campaigns_drawn_scales_and_seed_reach_the_system(rig):
    """A drawn plant's coefficient scale multiplies the wrench and the coefficients, its
    q scale the dynamic pressure, its turbulence seed replaces the rig file's."""
    from drake_systems.aero_loads import AERO_WRENCH_NAME, add_aero_loads
    from wdpr_hil.config.campaign import PlantVariation
    from wdpr_hil.model.period_jitter import PeriodJitter
    calm = dataclasses.replace(rig.tunnel, turbulence_intensity=0.0)
    nominal = AeroLoading(tunnel=calm, motion=_ConstantWind(Q_PA))
    drawn = PlantVariation(plant_rig=rig, external_wrench=np.zeros(6),
                           period_jitter=PeriodJitter(), aero_coefficient_scale=1.5,
                           dynamic_pressure_scale=0.8, turbulence_seed=99)
    loading = drawn.aero_loading(nominal)
    assert loading.seed == 99 and drawn.aero_loading(None) is None
    pose = _home_with(rig, pitch=6.0)
    builder = DiagramBuilder()
    pose_source = builder.AddSystem(ConstantVectorSource(pose))
    twist_source = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    system, wrench = add_aero_loads(builder, loading, rig.period_s,
                                    pose_source.get_output_port(),
                                    twist_source.get_output_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.ExecuteInitializationEvents(context)
    st = system.aero_state_output.Eval(system.GetMyContextFromRoot(context))
    base = _state(calm.aero_model, calm, pose, q=0.8 * Q_PA)
    assert st[DYNAMIC_PRESSURE] == pytest.approx(0.8 * Q_PA)
    assert_allclose(st[WRENCH], 1.5 * base[WRENCH], rtol=1e-12)
    assert_allclose(st[COEFFICIENTS], 1.5 * base[COEFFICIENTS], rtol=1e-12)
    pick = diagram.GetSubsystemByName(AERO_WRENCH_NAME)
    assert_allclose(wrench.Eval(pick.GetMyContextFromRoot(context)), st[WRENCH], rtol=0)


# ---------------------------------------------------------- the model file

def _write_variant(tmp_path, edit):
    import yaml
    raw = load_raw(AERO_PATH)
    edit(raw)
    path = tmp_path / "bad_aero.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize("edit, field", [
    (lambda r: r["tables"]["C_m"].pop(), "tables.C_m"),
    (lambda r: r["reference"].pop("chord_m"), "reference.chord_m"),
    (lambda r: r["reference"].__setitem__("area_m2", -0.01), "reference.area_m2"),
    (lambda r: r["tables"]["alpha_deg"].reverse(), "tables.alpha_deg"),
])
def test_a_bad_aero_file_names_file_and_field(tmp_path, edit, field):
    path = _write_variant(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_aero_model(path)
    assert info.value.field == field
    assert str(path) in str(info.value)


def test_the_bundled_model_and_the_wind_off_runs(rig):
    model = load_aero_model(AERO_PATH)
    assert model.coefficients.shape == (6, model.alpha_rad.size, model.beta_rad.size)
    sine = load_trajectory(PITCH_TRAJECTORY)
    assert not wind_on(sine) and aero_loading_for(rig, sine) is None
    windless = dataclasses.replace(rig, tunnel=None)
    program = _ConstantWind(Q_PA)
    assert wind_on(program) and aero_loading_for(windless, program) is None
    assert aero_loading_for(rig, program).seed == rig.tunnel.turbulence_seed


# --------------------------------------------- the plant carrying a wrench

@dataclasses.dataclass
class _ConstantWind:
    """A desired motion of which only the tunnel's q is used: constant ``q_Pa``."""

    q_Pa: float

    @property
    def dynamic_pressure_Pa(self):
        return PiecewisePolynomial(np.full((1, 1), self.q_Pa))


def _holding_tensions(rig, wrench_W):
    """Tensions that hold the platform at rest at home against its weight and
    ``wrench_W`` (as drake_systems.simulation_diagram.home_tensions for the weight)."""
    J = wire_jacobian(rig, rig.home_pose)
    T_ref = load_gains(GAINS_PATH).tension_reference_N
    T, ok = distribute_tensions(J, -(rig.weight_wrench + wrench_W), T_ref,
                                rig.tension_min_N, rig.tension_max_N)
    assert ok
    return T


def _pose_drift(rig, tensions, wrench_W=None, aero=None, duration_s=0.15):
    """Largest |X - home| (m, rad) of drives + plant under the constant torque mu T over
    ``duration_s``, the platform carrying ``wrench_W`` or ``aero``'s load."""
    builder = DiagramBuilder()
    drives, plant, aero_system = add_drives_and_plant(builder, rig, tensions, "elastic",
                                                      wrench_W, aero=aero)
    torque = builder.AddSystem(ConstantVectorSource(rig.mu * tensions))
    builder.Connect(torque.get_output_port(), drives.torque_command_input)
    log = LogVectorOutput(plant.pose_output, builder, rig.period_s)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration_s)
    X = log.FindLog(simulator.get_context()).data().T
    return X - rig.home_pose, aero_system


def test_the_plant_settles_against_a_constant_wrench(rig):
    """Torques that balance the weight and a wrench w hold the platform at home only
    when w is applied.  Without it the same torques pull the platform off against w's
    force (tens of um in 0.15 s: the drives' Coulomb friction holds the drums, so the
    wires' stiffness takes up most of the difference)."""
    w = np.array([-1.5, 0.4, -0.8, 0.0, -0.05, 0.02])   # N, N m: drag, side force, lift
    T = _holding_tensions(rig, w)
    held, _ = _pose_drift(rig, T, w)
    assert np.max(np.abs(held[:, :3])) < 2e-6 and np.max(np.abs(held[:, 3:])) < 2e-5
    free, _ = _pose_drift(rig, T, None)
    assert np.linalg.norm(free[-1, :3]) > 5 * np.max(np.abs(held[:, :3]))
    assert np.dot(free[-1, :3], w[:3]) < 0


def test_the_plant_carries_the_aero_systems_load(rig):
    """Through add_drives_and_plant: the aero load at home (alpha = beta = 0: drag only)
    held by the tensions that balance it, without turbulence."""
    tunnel = dataclasses.replace(rig.tunnel, turbulence_intensity=0.0)
    aero = AeroLoading(tunnel=tunnel, motion=_ConstantWind(Q_PA))
    w = tunnel.aero_model.aero_states(rig.home_pose, np.zeros(6), Q_PA, tunnel)[0][WRENCH]
    assert w[0] < 0 and np.allclose(w[1:], 0)
    T = _holding_tensions(rig, w)
    held, system = _pose_drift(rig, T, aero=aero, duration_s=0.1)
    assert system is not None
    assert np.max(np.abs(held[:, :3])) < 2e-6 and np.max(np.abs(held[:, 3:])) < 2e-5
    with pytest.raises(ValueError, match="not both"):
        _pose_drift(rig, T, w, aero=aero)


# ------------------------------------------ the bundled programs on the shipped rig

PROGRAMS = sorted((ROOT / "rigs" / "programs").glob("*.yaml"))
GUST_SIGMAS = 4.0   # q (1 + 4 I)^2: a 4-sigma gust of the tunnel's turbulence


@pytest.mark.parametrize("program_path", PROGRAMS, ids=lambda p: p.stem)
def test_the_bundled_programs_loads_stay_within_what_the_rig_carries(rig, program_path):
    """Along every bundled program (every 50 ms, with a 4-sigma gust on q), the wires can
    carry the weight, the inertia and the aero load with every tension at least
    ``tunnel.tension_margin_N`` inside [T_min, T_max] (the static LP of
    wdpr_hil.design.wrench_feasibility), and the loads are what the model file's header
    says they are at 150 Pa."""
    program = load_desired_motion(program_path, rig)
    tunnel = rig.tunnel
    times = np.arange(0.0, program.duration_s, 0.05)
    X, X_dot, X_ddot = program.sample(times)
    kin = sample_kinematics(rig, X, X_dot)
    twist = np.einsum("nij,nj->ni", kin.G, X_dot)
    gust = (1 + GUST_SIGMAS * tunnel.turbulence_intensity) ** 2
    q = np.asarray(program.dynamic_pressure_Pa.vector_values(times))[0]
    assert q.max() == pytest.approx(Q_PA)
    aero = tunnel.aero_model.aero_states(X, twist, q * gust, tunnel)
    w, _ = required_wrench(rig, X, X_dot, X_ddot, np.zeros(6))
    margins = max_margin_tensions(kin.J, w - aero[:, WRENCH], rig.tension_min_N,
                                  rig.tension_max_N)
    assert np.all(margins.solved)
    assert margins.margin_N.min() >= tunnel.tension_margin_N
    # the header's figures at 150 Pa (without the gust): lift <= 1.09 N, drag <= 0.39 N
    lift_up = -aero[:, 2] / gust
    assert lift_up.max() <= 1.10 and -lift_up.min() <= 0.99
    assert -aero[:, 0].min() / gust <= 0.39 and np.abs(aero[:, 1]).max() / gust <= 0.06


def test_the_bundled_tables_are_the_headers_estimates():
    """scripts/aero_model_tables.py recomputes the file's tables from the estimates its
    header names (rounded to 4 decimals as the file has them)."""
    import runpy
    script = runpy.run_path(str(ROOT / "scripts" / "aero_model_tables.py"))
    model = load_aero_model(AERO_PATH)
    tables = np.round(script["coefficient_tables"](model), 4)
    assert_allclose(model.coefficients, tables, rtol=0, atol=1e-12)


@pytest.mark.parametrize("edit, field", [
    ("flow_direction_W: [-1.0, 0.0, 0.0]", "tunnel.flow_direction_W"),
    ("air_density_kg_m3: 1.2", "tunnel.air_density_kg_m3"),
    ("aero_model: wind_tunnel_model", "tunnel.aero_model"),
])
def test_a_bad_tunnel_section_names_file_and_field(tmp_path, rig_path, edit, field):
    bad = {"flow_direction_W: [-1.0, 0.0, 0.0]": "flow_direction_W: [-1.0, 0.5, 0.0]",
           "air_density_kg_m3: 1.2": "air_density_kg_m3: -1.2",
           "aero_model: wind_tunnel_model": "aero_model: no_such_model"}[edit]
    text = rig_path.read_text()
    assert text.count(edit) == 1
    path = tmp_path / "rig.yaml"
    path.write_text(text.replace(edit, bad))
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    assert info.value.field == field and str(path) in str(info.value)


# ------------------------------------------- the load in the logs (sim and emulator)

def test_a_simulation_logs_the_applied_load(rig):
    """A closed-loop run with the wind on logs /aero/applied (AERO_FIELDS) every period:
    what the plant applied, which follows from its own coefficients."""
    from wdpr_hil.config.acceptance import load_acceptance
    from wdpr_hil.log.channels import AERO_FIELDS, AERO_TOPIC
    from wdpr_hil.runs.outputs import signal_groups
    from wdpr_hil.runs.simulation import run_simulation
    gains = load_gains(GAINS_PATH)
    acceptance = load_acceptance(ROOT / "rigs" / "acceptance" / "paper_section6.yaml")
    aero = AeroLoading(tunnel=rig.tunnel, motion=_ConstantWind(Q_PA))
    result = run_simulation(rig, gains, load_trajectory(PITCH_TRAJECTORY), 0.1, acceptance,
                            progress=None, aero=aero)
    assert result.stop_reason == "completed"
    (group,) = [g for g in signal_groups(result, rig) if g.topic == AERO_TOPIC]
    assert group.field_names == AERO_FIELDS and group.values.shape == (len(result.times), 16)
    st = group.values
    assert np.all(st[:, DYNAMIC_PRESSURE] > 0.9 * Q_PA)
    lift = st[:, DYNAMIC_PRESSURE] * rig.tunnel.aero_model.area_m2 * st[:, COEFFICIENTS][:, 0]
    drag = st[:, DYNAMIC_PRESSURE] * rig.tunnel.aero_model.area_m2 * st[:, COEFFICIENTS][:, 1]
    # pitch near 0 in the first 0.1 s: f_W ~ (-D, ., -L) to first order in alpha
    assert_allclose(st[:, 0], -drag, atol=0.02 * np.abs(drag).max() + 1e-3)
    assert_allclose(st[:, 2], -lift, atol=0.02 * np.abs(drag).max() + 1e-3)


def test_the_emulated_rig_applies_and_logs_the_load(rig):
    """The rig emulator's mechanism carries the load of the program it is given (the
    harness is not told it) and writes it to its log as /aero/applied."""
    from wdpr_hil.cli.emulate_rig import _aero_of_emulated_rig
    from wdpr_hil.log.channels import AERO_DESCRIPTION, AERO_FIELDS, AERO_TOPIC
    from wdpr_hil.runs.rig_emulator import RigMechanism
    import argparse
    loading = _aero_of_emulated_rig(argparse.Namespace(trajectory=PROGRAMS[0]), rig)
    assert loading is not None and loading.motion.path == str(PROGRAMS[0])
    assert _aero_of_emulated_rig(argparse.Namespace(trajectory=PITCH_TRAJECTORY), rig) is None
    calm = dataclasses.replace(rig.tunnel, turbulence_intensity=0.0)
    aero = AeroLoading(tunnel=calm, motion=_ConstantWind(Q_PA))
    expected = calm.aero_model.aero_states(rig.home_pose, np.zeros(6), Q_PA, calm)[0]
    T = _holding_tensions(rig, expected[WRENCH])
    mechanism = RigMechanism(rig, T, aero=aero)
    assert mechanism.log_groups == [(AERO_TOPIC, AERO_FIELDS, AERO_DESCRIPTION)]
    for _ in range(50):
        mechanism.advance(rig.mu * T)
    assert np.max(np.abs(mechanism.state()["pose"][:3] - rig.home_pose[:3])) < 2e-6

    class Log:
        def __init__(self):
            self.rows = {}

        def write(self, topic, t, values):
            self.rows[topic] = np.asarray(values, float)

    log = Log()
    mechanism.write_log(log, 0.05, rig.mu * T, True)
    assert_allclose(log.rows[AERO_TOPIC][:15], expected, atol=1e-6)
