"""Tests of the offline Jacobian tables (wdpr_hil/model/jacobian_tables.py) and of
their use by the controller (control_law tabulated kernels, Drake systems).

Error measure: "relative error" of a matrix M is max|M_table - M_online| /
max|M_online| (entry-wise max norm), as in the module.

Tolerances and what they rest on (measured on the shipped rig, pitch test)
--------------------------------------------------------------------------
* At the nodes the table holds the online values; the lookup reproduces them
  to 2e-17 (J) and 1e-16 ((J^T)^+) relative -- the cell index of a node may
  round to the cell below, giving t = 1 - 1e-16.  Bound: 1e-12.
* Between the nodes, the automatic grid (257 points over pitch, spacing
  4.48e-3 rad) gives relative errors 4.8e-13 (J), 8.9e-12 ((J^T)^+) and
  1.7e-9 (dJ/dq, the derivative of the cubic Hermite interpolant, O(h^3)).
  Bound: DEFAULT_TOLERANCE = 1e-11 for J and (J^T)^+, 1e-8 for dJ/dq.
* Halving the spacing divides the Hermite error of J by 2^4 = 16 (measured
  15.3-15.7), of dJ/dq by 2^3 = 8 (measured 7.8-8.1); multilinear by 4.
  Asserted ratios: [12, 20], [6, 10], [3.5, 4.5].
* dJ/dq against central differences of J: step 1e-5, truncation ~eps^2 / 6
  |d^3 J| < 1e-10, rounding 1e-11 (see tests/test_kinematics.py): ATOL 1e-8.
* Tabulated vs online controller_step on sampled pitch-test states:
  measured 9e-12 (pseudo-inverse map) and 1e-12 (tension distribution)
  relative; asserted 1e-9.
* Closed loop (judged after the start transient, whose tension-distribution
  tie rounding decides): see test_closed_loop_torques_with_and_without_table.
"""

import argparse
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator

from drake_systems.controller import (BacksteppingSmcController,
                                      NonlinearDisturbanceObserver)
from drake_systems.simulation_diagram import home_tensions
from wdpr_hil.model import control_law as law
from wdpr_hil.cli import tables as tables_cli
from wdpr_hil.model import jacobian_tables as JT
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.gains import load_gains
from wdpr_hil.model.kinematics import wire_jacobian, wire_jacobian_dot
from wdpr_hil.model.nominal_model import (jacobian_and_rate, model_matrices,
                                    model_matrices_from_jacobian)
from wdpr_hil.config.rig import load_rig
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.config.trajectory import load_trajectory

ROOT = Path(__file__).resolve().parents[1]
PITCH_PATH = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"
GAINS_PATH = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
ACCEPTANCE_PATH = ROOT / "rigs" / "acceptance" / "paper_section6.yaml"
PITCH = JT.COORDINATES.index("pitch")

NODE_RTOL = 1e-12
BETWEEN_RTOL = JT.DEFAULT_TOLERANCE[JT.INTERP_HERMITE]
DJ_DQ_RTOL = 1e-8
FD_EPS = 1e-5
FD_ATOL = 1e-8
STEP_RTOL = 1e-9

TWO_AXIS_YAML = """\
# Pitch and heave together (two gridded axes, multilinear table).
name: pitch_heave
offset: [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]
amplitude: [0.0, 0.0, 0.02, 0.0, 0.2, 0.0]
omega_rad_s: [1.0, 1.0, 2.0, 1.0, 1.0, 1.0]
phase_rad: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
ramp_s: 0.0
duration_s: 6.3
"""


@pytest.fixture(scope="module")
def pitch():
    return load_trajectory(PITCH_PATH)


@pytest.fixture(scope="module")
def gains():
    return load_gains(GAINS_PATH)


@pytest.fixture(scope="module")
def table(rig, pitch):
    """The automatic table of the pitch test."""
    return JT.build_jacobian_table(rig, pitch)


def relative_error(approx, exact):
    return np.abs(approx - exact).max() / np.abs(exact).max()


def cell_points(table, fraction=0.5):
    """Poses at ``fraction`` of the way through each pitch cell."""
    nodes = table.grid(0)
    X = np.tile(table.fixed_pose, (len(nodes) - 1, 1))
    X[:, PITCH] = nodes[:-1] + fraction * (nodes[1:] - nodes[:-1])
    return X


def midpoints(table):
    """Poses at the midpoints of the pitch cells (where the Hermite error of the
    values, ~ t^2 (1 - t)^2, is largest)."""
    return cell_points(table, 0.5)


# Where the Hermite error of the derivative, ~ d/dt t^2 (1 - t)^2, is largest
# (at the midpoint it vanishes to leading order: the error there is O(h^4)).
DERIVATIVE_WORST_FRACTION = (3.0 - np.sqrt(3.0)) / 6.0


def random_poses(table, rng, n=300):
    X = np.tile(table.fixed_pose, (n, 1))
    X[:, PITCH] = rng.uniform(table.grid_min[0], table.grid_max[0], n)
    return X


def max_errors(table, rig, poses):
    """Max relative errors of J, (J^T)^+ and dJ/dq (unit pitch rate) at poses."""
    unit = np.zeros(6)
    unit[PITCH] = 1.0
    e = np.zeros(3)
    for X in poses:
        J, Jd, P = table.lookup(X, unit)
        J_online = wire_jacobian(rig, X)
        e = np.maximum(e, [relative_error(J, J_online),
                           relative_error(P, np.linalg.pinv(J_online.T)),
                           relative_error(Jd, wire_jacobian_dot(rig, X, unit))])
    return e


# ------------------------------------------------------------------ the grid

def test_pitch_table_grids_pitch_only_with_margin(table, rig, pitch):
    assert_array_equal(table.axes, [PITCH])
    assert table.axis_names == ("pitch",)
    assert table.interpolation == JT.INTERP_HERMITE
    amplitude = pitch.amplitude[PITCH]
    margin_rad = JT.DEFAULT_MARGIN[1]
    # Sampled range (1 ms steps) is within 1e-6 rad of the amplitude.
    assert_allclose([table.grid_min[0], table.grid_max[0]],
                    [-amplitude - margin_rad, amplitude + margin_rad], rtol=0, atol=1e-6)
    held = [c for c in range(6) if c != PITCH]
    assert_allclose(table.fixed_pose[held], pitch.offset[held], rtol=0, atol=1e-15)
    m = np.array([JT.DEFAULT_MARGIN[0]] * 3 + [JT.DEFAULT_MARGIN[1]] * 3)
    assert_allclose(table.lower[held], pitch.offset[held] - m[held], rtol=0, atol=1e-15)
    assert_allclose(table.upper[held], pitch.offset[held] + m[held], rtol=0, atol=1e-15)
    # The automatic spacing met its tolerance and was not refined beyond it.
    assert max(table.errors["J"], table.errors["JT_pinv"]) <= BETWEEN_RTOL
    coarser = JT.build_jacobian_table(rig, pitch, points_per_axis=(table.n_points[0] + 1) // 2)
    assert max(coarser.errors["J"], coarser.errors["JT_pinv"]) > BETWEEN_RTOL


def test_points_and_spacing_options(rig, pitch):
    t = JT.build_jacobian_table(rig, pitch, points_per_axis=40)
    assert t.n_points[0] == 40
    t = JT.build_jacobian_table(rig, pitch, spacing=0.01)
    assert t.grid_step[0] <= 0.01
    assert (t.n_points[0] - 2) * 0.01 < t.grid_max[0] - t.grid_min[0]
    with pytest.raises(JT.JacobianTableError, match="not both"):
        JT.build_jacobian_table(rig, pitch, points_per_axis=10, spacing=0.01)
    with pytest.raises(JT.JacobianTableError, match=">= 2"):
        JT.build_jacobian_table(rig, pitch, points_per_axis=1)


# -------------------------------------------------------- values and errors

def test_values_at_nodes_equal_online(table, rig):
    for k, X in enumerate(table.node_poses()):
        J_online = wire_jacobian(rig, X)
        P_online = np.linalg.pinv(J_online.T)
        assert_array_equal(table.J[k], J_online)
        assert_allclose(table.JT_pinv[k], P_online, rtol=0, atol=1e-15)
        J, _, P = table.lookup(X)
        assert_allclose(J, J_online, rtol=0, atol=NODE_RTOL * np.abs(J_online).max())
        assert_allclose(P, P_online, rtol=0, atol=NODE_RTOL * np.abs(P_online).max())
    assert table.errors["nodes_J"] <= NODE_RTOL
    assert table.errors["nodes_JT_pinv"] <= NODE_RTOL


def test_interpolation_error_between_nodes_below_bound(table, rig, rng):
    for poses in (midpoints(table), cell_points(table, DERIVATIVE_WORST_FRACTION),
                  random_poses(table, rng)):
        e_J, e_P, e_dJ = max_errors(table, rig, poses)
        assert e_J <= BETWEEN_RTOL, e_J
        assert e_P <= BETWEEN_RTOL, e_P
        assert e_dJ <= DJ_DQ_RTOL, e_dJ


@pytest.mark.parametrize("interpolation, ratio_values, ratio_dJ", [
    # cubic Hermite: J and (J^T)^+ ~ h^4 (ratio 16), J_dot from its derivative ~ h^3 (8)
    ("cubic_hermite", (12.0, 20.0), (6.0, 10.0)),
    # multilinear: values and the linearly interpolated dJ/dq ~ h^2 (ratio 4)
    ("multilinear", (3.5, 4.5), (3.5, 4.5)),
])
def test_error_shrinks_with_refinement_as_order_predicts(rig, pitch, interpolation,
                                                         ratio_values, ratio_dJ):
    errors = []
    for n in (17, 33, 65):   # each halves the spacing
        t = JT.build_jacobian_table(rig, pitch, points_per_axis=n, interpolation=interpolation)
        values = max_errors(t, rig, midpoints(t))
        derivative = max_errors(t, rig, cell_points(t, DERIVATIVE_WORST_FRACTION))
        errors.append([values[0], values[1], derivative[2]])
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]
    for column, (lo, hi) in ((0, ratio_values), (1, ratio_values), (2, ratio_dJ)):
        assert np.all((ratios[:, column] >= lo) & (ratios[:, column] <= hi)), ratios


def test_dJ_dq_tables_match_central_differences(table, rig):
    unit = np.zeros(6)
    unit[PITCH] = 1.0
    poses = table.node_poses()
    for k in range(0, len(poses), 8):
        X = poses[k]
        fd_J = (wire_jacobian(rig, X + FD_EPS * unit)
                - wire_jacobian(rig, X - FD_EPS * unit)) / (2 * FD_EPS)
        assert_allclose(table.dJ[k, 0], fd_J, rtol=0, atol=FD_ATOL)
        fd_P = (np.linalg.pinv(wire_jacobian(rig, X + FD_EPS * unit).T)
                - np.linalg.pinv(wire_jacobian(rig, X - FD_EPS * unit).T)) / (2 * FD_EPS)
        assert_allclose(table.dJT_pinv[k, 0], fd_P, rtol=0, atol=FD_ATOL)


def test_J_dot_from_table_along_the_trajectory(table, rig, pitch):
    for t in np.linspace(0.0, pitch.duration_s, 101):
        X, Xd, _ = pitch.evaluate(t)
        _, Jd, _ = table.lookup(X, Xd)
        Jd_online = wire_jacobian_dot(rig, X, Xd)
        assert_allclose(Jd, Jd_online, rtol=0, atol=DJ_DQ_RTOL * np.abs(Jd_online).max()
                        + 1e-15, err_msg=f"J_dot at t = {t}")


def test_held_coordinates_contribute_no_J_dot(table, rig):
    X = table.fixed_pose.copy()
    _, Jd, _ = table.lookup(X, np.array([0.1, 0.1, 0.1, 0.1, 0.0, 0.1]))
    assert_array_equal(Jd, np.zeros_like(Jd))


def test_off_manifold_error_is_first_order_in_the_deviation(table, rig):
    # Measured at 1e-4 m / 1e-4 rad: x 1.4e-4, y 1.5e-4, z 1.1e-4, roll 8.5e-6,
    # yaw 2.4e-5 relative (J changes at first order; the table does not).
    small = JT.off_manifold_jacobian_error(table, rig, (1e-4, 1e-4))
    large = JT.off_manifold_jacobian_error(table, rig, (1e-3, 1e-3))
    assert set(small) == {"x", "y", "z", "roll", "yaw"}
    for name in small:
        assert 1e-6 < small[name] < 3e-4, (name, small[name])
        assert_allclose(large[name] / small[name], 10.0, rtol=0.05)


def test_two_axis_table_is_multilinear(rig, tmp_path):
    path = tmp_path / "pitch_heave.yaml"
    path.write_text(TWO_AXIS_YAML)
    trajectory = load_trajectory(path)
    errors = []
    for n in (9, 17):
        t = JT.build_jacobian_table(rig, trajectory, points_per_axis=n)
        assert_array_equal(t.axes, [JT.COORDINATES.index("z"), PITCH])
        assert t.interpolation == JT.INTERP_MULTILINEAR
        assert t.errors["nodes_J"] <= NODE_RTOL
        errors.append(t.errors["J"])
        # node values and J_dot along both axes at a node
        X = t.node_poses()[n * 3 + 5]
        Xd = np.array([0.0, 0.0, 0.04, 0.0, 0.2, 0.0])
        J, Jd, P = t.lookup(X, Xd)
        assert_allclose(J, wire_jacobian(rig, X), rtol=0, atol=1e-12)
        assert_allclose(Jd, wire_jacobian_dot(rig, X, Xd), rtol=0, atol=1e-12)
    # measured 4.0e-4 and 1.0e-4: second order
    assert 3.5 <= errors[0] / errors[1] <= 4.5
    auto = JT.build_jacobian_table(rig, trajectory)
    assert auto.errors["J"] <= JT.DEFAULT_TOLERANCE[JT.INTERP_MULTILINEAR]
    with pytest.raises(JT.JacobianTableError, match="one gridded axis"):
        JT.build_jacobian_table(rig, trajectory, interpolation="cubic_hermite")


# ----------------------------------------------------------- range checks

def test_out_of_range_lookup_is_flagged_and_clamped(table):
    args = table.kernel_args()
    zero = np.zeros(6)
    X = table.fixed_pose.copy()
    X[PITCH] = table.grid_max[0] + 0.01
    J, _, P, in_range = JT.jacobian_table_lookup(X, zero, *args)
    assert not in_range
    assert_allclose(J, table.J[-1], rtol=0, atol=1e-15)   # clamped to the last node
    expected = (f"pitch = {X[PITCH]:.6g} rad is outside the Jacobian table's grid range "
                f"[{table.grid_min[0]:.6g}, {table.grid_max[0]:.6g}] rad")
    with pytest.raises(JT.JacobianTableError, match=re.escape(expected)):
        table.lookup(X)
    X = table.fixed_pose.copy()
    X[0] = 0.02   # held x beyond its margin
    assert not JT.jacobian_table_lookup(X, zero, *args)[3]
    with pytest.raises(JT.JacobianTableError, match=r"x = 0\.02 m .*held"):
        table.lookup(X)
    X = table.fixed_pose.copy()
    X[PITCH] = np.nan
    J, Jd, P, in_range = JT.jacobian_table_lookup(X, zero, *args)
    assert not in_range and np.all(np.isfinite(J)) and np.all(np.isfinite(P))
    X = table.fixed_pose.copy()
    X[PITCH] = table.grid_max[0]
    assert JT.jacobian_table_lookup(X, zero, *args)[3]
    assert table.out_of_range_message(X) is None


def test_controller_system_raises_naming_the_coordinate(table, rig, gains):
    T0 = home_tensions(rig, gains)
    controller = BacksteppingSmcController(rig, gains, T0, jacobian_table=table)
    context = controller.CreateDefaultContext()
    X = rig.home_pose.copy()
    X[PITCH] = 0.7
    controller.desired_state_input.FixValue(context, np.concatenate([X, np.zeros(12)]))
    controller.measured_state_input.FixValue(context, np.concatenate([X, np.zeros(6)]))
    controller.disturbance_estimate_input.FixValue(context, np.zeros(6))
    controller.motor_velocity_input.FixValue(context, np.zeros(8))
    controller.friction_parameters_input.FixValue(context, np.zeros(2))
    with pytest.raises(RuntimeError, match=r"pitch = 0\.7 rad is outside"):
        Simulator(controller, context).AdvanceTo(rig.period_s)
    observer = NonlinearDisturbanceObserver(rig, gains, jacobian_table=table)
    context = observer.CreateDefaultContext()
    observer.measured_state_input.FixValue(context, np.concatenate([X, np.zeros(6)]))
    observer.motor_torque_input.FixValue(context, rig.mu * T0)
    observer.friction_regressor_input.FixValue(context, np.zeros(24))
    with pytest.raises(RuntimeError, match=r"pitch = 0\.7 rad is outside"):
        Simulator(observer, context).AdvanceTo(rig.period_s)


# ---------------------------------------------------------------- files

def test_save_and_load_round_trip(table, rig, tmp_path):
    path = table.save(tmp_path / "t" / "pitch.npz")
    loaded = JT.load_jacobian_table(path, rig)
    for name in ("axes", "grid_min", "grid_step", "n_points", "lower", "upper", "fixed_pose",
                 "margin", "J", "dJ", "JT_pinv", "dJT_pinv"):
        assert_array_equal(getattr(loaded, name), getattr(table, name), err_msg=name)
    assert loaded.interpolation == table.interpolation
    assert loaded.rig_sha256 == rig.sha256
    assert loaded.rig_name == rig.name and loaded.rig_path == str(rig.path)
    assert loaded.trajectory_name == "pitch_sine"
    assert loaded.trajectory_path == str(PITCH_PATH)
    assert loaded.created_utc == table.created_utc and loaded.created_utc.endswith("+00:00")
    assert loaded.software_version.startswith("wdpr-hil ")
    assert loaded.errors == table.errors
    X = table.fixed_pose.copy()
    X[PITCH] = 0.123
    for a, b in zip(loaded.lookup(X, np.ones(6)), table.lookup(X, np.ones(6))):
        assert_array_equal(a, b)


def _modified_rig(rig_path, tmp_path):
    """A copy of the shipped rig with another mass (so another sha256)."""
    text = Path(rig_path).read_text()
    assert "mass_kg: 1.028" in text
    dbc = (Path(rig_path).parent / "can" / "imac_torque_mode.dbc").resolve()
    text = text.replace("mass_kg: 1.028", "mass_kg: 1.1").replace(
        "dbc: can/imac_torque_mode.dbc", f"dbc: {dbc}")
    path = tmp_path / "heavier_rig.yaml"
    path.write_text(text)
    return load_rig(path)


def test_table_for_another_rig_is_refused(table, rig, rig_path, tmp_path, gains):
    other = _modified_rig(rig_path, tmp_path)
    assert other.sha256 != rig.sha256
    path = table.save(tmp_path / "pitch.npz")
    with pytest.raises(JT.JacobianTableError) as err:
        JT.load_jacobian_table(path, other)
    message = str(err.value)
    assert rig.sha256 in message and other.sha256 in message
    assert str(other.path) in message and str(rig.path) in message
    with pytest.raises(JT.JacobianTableError, match=other.sha256):
        BacksteppingSmcController(other, gains, home_tensions(other, gains),
                                  jacobian_table=table)


def test_corrupt_or_foreign_files_are_refused(rig, tmp_path, table):
    path = tmp_path / "not_a_table.npz"
    np.savez(path, J=np.zeros(3))
    with pytest.raises(JT.JacobianTableError, match="not a Jacobian table"):
        JT.load_jacobian_table(path, rig)
    with pytest.raises(JT.JacobianTableError, match="not a readable"):
        JT.load_jacobian_table(tmp_path / "missing.npz", rig)
    tampered = dataclasses.replace(table, J=table.J + 1e-6)
    with pytest.raises(JT.JacobianTableError, match="does not match"):
        JT.load_jacobian_table(tampered.save(tmp_path / "tampered.npz"), rig)


def test_tables_build_cli(rig_path, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    tables_cli.add_tables_arguments(parser)
    out = tmp_path / "cli.npz"
    args = parser.parse_args(["build", "--rig", str(rig_path), "--trajectory", str(PITCH_PATH),
                              "--out", str(out), "--points", "65"])
    assert args.handler is tables_cli.tables_main
    assert tables_cli.tables_main(args) == 0
    text = capsys.readouterr().out
    assert "pitch" in text and "65 points" in text and "interpolation error" in text
    assert str(out) in text
    loaded = JT.load_jacobian_table(out, load_rig(rig_path))
    assert loaded.n_points[0] == 65
    args = parser.parse_args(["build", "--rig", "wind_tunnel_8w", "--trajectory", "pitch_sine"])
    assert args.out is None and args.points is None
    assert Path(args.rig) == Path(rig_path).resolve() or Path(args.rig).samefile(rig_path)


def test_default_table_path_is_in_the_user_cache(rig, pitch, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert (tables_cli.default_table_path(rig, pitch)
            == tmp_path / "wdpr-hil" / "tables" / "wind_tunnel_8w__pitch_sine.npz")


# ------------------------------------------------------- use in the controller

def _law_args(rig, gains, torque_map):
    from drake_systems.controller import law_gain_arguments
    return law_gain_arguments(rig, gains, torque_map)


def _sampled_states(pitch, rng, n=120):
    """(X, Xd, desired (3 x 6)) near the pitch trajectory: pitch errors of
    1e-3 rad, pitch-rate errors of 1e-2 rad/s (held coordinates on the table)."""
    for t in np.linspace(0.0, pitch.duration_s, n):
        Xdes = pitch.evaluate(t)
        X, Xd = Xdes[0].copy(), Xdes[1].copy()
        X[PITCH] += rng.normal(0.0, 1e-3)
        Xd[PITCH] += rng.normal(0.0, 1e-2)
        yield X, Xd, Xdes


def test_model_matrices_from_jacobian_is_model_matrices(rig, rng):
    model = (rig.mass_kg, rig.inertia_P_kg_m2, rig.M0, rig.C0, rig.mu)
    for _ in range(20):
        X = rig.home_pose + np.concatenate([rng.uniform(-0.05, 0.05, 3),
                                            rng.uniform(-0.4, 0.4, 3)])
        Xd = rng.uniform(-0.5, 0.5, 6)
        J, Jd, _ = jacobian_and_rate(rig.p_PA, rig.p_WB, X, Xd)
        for a, b in zip(model_matrices_from_jacobian(J, Jd, *model, X, Xd),
                        model_matrices(rig.p_PA, rig.p_WB, *model, X, Xd)):
            assert_array_equal(a, b)


@pytest.mark.parametrize("torque_map", [law.MAP_PINV, law.MAP_TENSION])
def test_tabulated_controller_step_matches_online(table, rig, gains, pitch, rng, torque_map):
    model = (rig.mass_kg, rig.inertia_P_kg_m2, rig.weight_wrench, rig.M0, rig.C0, rig.mu)
    args = _law_args(rig, gains, torque_map)
    for X, Xd, (Xdes, Xdes_d, Xdes_dd) in _sampled_states(pitch, rng):
        D_hat, theta_dot = rng.normal(0.0, 1e-3, 6), rng.normal(0.0, 1.0, 8)
        friction = np.array([gains.friction_compensation_N_m, rng.normal(0.0, 1e-3)])
        common = (X, Xd, Xdes, Xdes_d, Xdes_dd, D_hat, theta_dot, friction)
        online = law.controller_step(*common, rig.p_PA, rig.p_WB, *model, *args)
        tabulated = law.controller_step_tabulated(*common, *table.kernel_args(), *model, *args)
        assert tabulated[6], "state on the table"
        assert tabulated[4] == online[4]
        for k in (0, 1, 2, 3, 5):
            scale = max(np.abs(online[k]).max(), 1e-300)
            assert_allclose(tabulated[k], online[k], rtol=0, atol=STEP_RTOL * scale,
                            err_msg=f"result {k} at X = {X}")


def test_tabulated_observer_step_matches_online(table, rig, gains, pitch, rng):
    model = (rig.mass_kg, rig.inertia_P_kg_m2, rig.weight_wrench, rig.M0, rig.C0, rig.mu)
    P = np.asarray(gains.P, dtype=float)
    for X, Xd, _ in _sampled_states(pitch, rng, n=40):
        z, tau = rng.normal(0.0, 1e-3, 6), rig.mu * rng.uniform(5.0, 20.0, 8)
        for kind in (law.OBS_FORWARD, law.OBS_BACKWARD):
            online = law.observer_step(z, X, Xd, tau, rig.p_PA, rig.p_WB, *model, P,
                                       rig.period_s, kind)
            tabulated = law.observer_step_tabulated(z, X, Xd, tau, *table.kernel_args(), *model,
                                                    P, rig.period_s, kind)
            assert tabulated[4]
            for a, b in zip(tabulated[:4], online):
                assert_allclose(a, b, rtol=0, atol=STEP_RTOL * np.abs(b).max())


CLOSED_LOOP_S = 0.5
FINE_ENCODER_COUNTS = 2**44
# The tension distribution fixes wires at a bound only in the abrupt start (measured with
# the joint-speed feedback of the designed set: until 0.058 s, the drives catching up
# with the reference speed); after this time it is the closed-form solution, continuous
# in its inputs.
BOUND_DECISIONS_END_S = 0.1
# The two runs are compared from here on (see the test's docstring).
JUDGED_FROM_S = 0.3
# A relative J error e_J moves the torques by about e_J |tau| per sample and the stable
# loop keeps the accumulated difference of the same order: measured dtau / (e_J |tau|)
# up to 2.2 in any 50-ms window of the run, 0.94 from JUDGED_FROM_S on.
TORQUE_PER_J_ERROR = 5.0
# Encoder count flips a run may show against the other (measured: 2 with the true pose
# fed back; 5.9 quanta since the pose, and from it the friction identification, are
# measured from the same encoders, so that a flip moves them too; see the test).
COUNT_FLIPS = 8
# 1e-5 m / rad is 2 % of the 0.5-mm position bound and 1.1 % of the 0.05-deg pitch bound:
# a table whose loop moves the pose less than that leaves every criterion as it was.
POSE_ATOL = 1e-5


def _closed_loop_pair(rig, gains, pitch, table):
    acceptance = load_acceptance(ACCEPTANCE_PATH)
    online = run_simulation(rig, gains, pitch, CLOSED_LOOP_S, acceptance, progress=None)
    tabulated = run_simulation(rig, gains, pitch, CLOSED_LOOP_S, acceptance, progress=None,
                               jacobian_table=table)
    assert online.stop_reason == "completed" and tabulated.stop_reason == "completed"
    return online, tabulated


def _J_error_along_run(table, rig, measured_states):
    """Max relative error of the table's J at the measured poses of a run,
    and the part due to interpolation alone (held coordinates reset)."""
    total = on_manifold = 0.0
    for X in measured_states[:, :6]:
        total = max(total, relative_error(table.lookup(X)[0], wire_jacobian(rig, X)))
        Y = table.fixed_pose.copy()
        Y[PITCH] = X[PITCH]
        on_manifold = max(on_manifold, relative_error(table.lookup(Y)[0], wire_jacobian(rig, Y)))
    return total, on_manifold


def _times_with_a_wire_at_a_bound(run, rig):
    """Sample times (s) at which the controller's tension distribution held a wire at
    T_min or T_max (where it chose which wire to fix)."""
    T = run.signals["commanded_tension"]
    at_bound = np.any((T <= rig.tension_min_N) | (T >= rig.tension_max_N), axis=1)
    return run.times[at_bound]


def test_closed_loop_torques_with_and_without_table(table, rig, gains, pitch):
    """The pitch test's first 0.5 s with the designed gains, elastic plant, online J
    against the table's, judged from JUDGED_FROM_S = 0.3 s on.

    Why not from t = 0.  The abrupt start (0.52 rad/s at t = 0) drives the tension
    distribution to its bounds in samples 1-8 and makes it infeasible in samples 6
    and 7.  The rig and the pitch motion are symmetric about the y = 0 plane, so in
    sample 6 wires 5 and 8 (mirror images) violate T_min by the same amount, and
    rounding alone decides which of them the distribution fixes at T_min: the two
    choices give torques 9.3e-3 N m apart (drives 3 and 4).  Which way it goes changes
    with a table perturbed by 1e-12 relative (a tenth of its own tolerance; about half
    of such perturbations flip it) and with the floating-point path (it flipped on an
    AMD EPYC, and on an Intel Xeon with OPENBLAS_CORETYPE=Haswell, Zen or Sandybridge).  That
    decision is a property of the loop, not of the table, and no tolerance on the
    first milliseconds could tell a right table from a wrong one.  The stable loop
    forgets it: with the tie gone the other way (perturbed tables), the tabulated run's
    torques differ from the online run's by at most 1.2e-5 N m from 0.1 s on
    (5.6e-6 otherwise) and 2.6e-7 from 0.3 s on (2.4e-7 otherwise): the decision's own
    share is 2e-8 N m there.  The test checks the premise: the distribution holds no
    wire at a bound after BOUND_DECISIONS_END_S in either run.

    Tolerance from 0.3 s on.  On the measured poses the table's J differs from the
    online J by e_J: the interpolation error (<= 1e-11) plus the off-manifold error of
    the held coordinates (5.3e-4 at the abrupt start, where z strays; 2.1e-6
    from 0.3 s on).  The torques then differ by about e_J |tau|; asserted
    TORQUE_PER_J_ERROR e_J max|tau| with e_J and |tau| over the judged part: with an
    ideal encoder (2^44 counts) 1.4e-6 N m against 2.6e-7 measured (2.4e-7 when the
    start's tie goes the other way).  With the shipped 20-bit encoder a state
    difference of 1e-7 rad flips encoder counts now and then; one count changes a
    drive's speed estimate by 2 pi / (counts h) and its torque by the drive-side speed
    gains (drive damping plus joint-speed gain) times that (6.8e-5 N m with the designed
    set): measured 4.0e-4 N m (5.9 quanta: the flip also moves the encoder-measured pose
    and, through it, the friction identification); asserted COUNT_FLIPS quanta more.  The poses differ by 3.6e-8 (ideal encoder) and 3.7e-7 m / rad (20 bits)
    from 0.3 s on; asserted POSE_ATOL.
    """
    for counts in (FINE_ENCODER_COUNTS, rig.encoder_counts_per_rev):
        r = dataclasses.replace(rig, encoder_counts_per_rev=counts)
        online, tabulated = _closed_loop_pair(r, gains, pitch, table)
        for run in (online, tabulated):
            late = _times_with_a_wire_at_a_bound(run, r)
            late = late[late >= BOUND_DECISIONS_END_S]
            assert late.size == 0, f"tension distribution at a bound at t = {late} s"
        judged = online.times >= JUDGED_FROM_S - 1e-9
        assert_array_equal(tabulated.times, online.times)
        e_J, e_interp = _J_error_along_run(table, r, tabulated.signals["measured_state"])
        assert e_interp <= BETWEEN_RTOL
        assert e_J < 1e-3  # measured 5.3e-4 (the abrupt start, see the docstring)
        e_J_judged, _ = _J_error_along_run(table, r,
                                           tabulated.signals["measured_state"][judged])
        tau = online.signals["torque_command"][judged]
        tau_tab = tabulated.signals["torque_command"][judged]
        # one count moves the speed feedback of both drive-side terms
        speed_gain = gains.drive_damping_N_m_s_per_rad + gains.joint_speed_gain_N_m_s_per_rad
        quantum = speed_gain * 2 * np.pi / (counts * r.period_s)
        tolerance = TORQUE_PER_J_ERROR * e_J_judged * np.abs(tau).max() + COUNT_FLIPS * quantum
        assert_allclose(tau_tab, tau, rtol=0, atol=tolerance, err_msg=f"{counts} counts")
        assert_allclose(tabulated.signals["pose"][judged], online.signals["pose"][judged],
                        rtol=0, atol=POSE_ATOL, err_msg=f"{counts} counts")
