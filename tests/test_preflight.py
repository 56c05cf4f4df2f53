"""Pre-flight trajectory check: segment distances, the max-margin LP, the required
wrench and drive rates, the verdicts on the shipped trajectories, and the CLI."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from conftest import RIG_PATH, ROOT
from wdpr_hil.cli.app import main as cli_main
from wdpr_hil.model.kinematics import wire_jacobian, wrench_of_tensions
from wdpr_hil.model.nominal_model import inverse_dynamics_torque_residual
from wdpr_hil.json_values import json_safe
from wdpr_hil.design.preflight import (check_trajectory, dip_minima, intervals,
                                sample_times, wire_crossings)
from wdpr_hil.config.rig import load_rig
from wdpr_hil.design.segment_distance import segment_distance, signed_line_distance
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.design.wrench_feasibility import (controller_tensions, drive_torques,
                                         max_margin_tensions, motor_rates, required_wrench,
                                         sample_kinematics, static_wrench, wires_at_bounds)

PITCH = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"
SIX_DOF = ROOT / "rigs" / "trajectories" / "six_dof_sine.yaml"
T_REF = 10.0  # N, the shipped gains' tension_reference_N
CRITERIA = ["wrench_feasible", "tension_distribution", "drive_torque_peak", "drive_torque_rms",
            "drive_speed", "wire_length", "wire_wire_clearance", "wire_body_clearance",
            "jacobian_condition"]


@pytest.fixture(scope="module")
def pitch_result(rig):
    return check_trajectory(rig, load_trajectory(PITCH), T_REF)


@pytest.fixture(scope="module")
def six_dof_result(rig):
    return check_trajectory(rig, load_trajectory(SIX_DOF), T_REF)


def near_home_poses(rig, rng, n):
    """n random poses within 5 cm / 0.2 rad of the rig's home pose."""
    return rig.home_pose + rng.uniform(-1, 1, (n, 6)) * np.array([0.05] * 3 + [0.2] * 3)


# ------------------------------------------------------------ segment distance

def brute_force_distance(p1, q1, p2, q2, points=801):
    """Smallest distance over a dense grid of points of both segments."""
    s = np.linspace(0, 1, points)[:, None]
    a = p1 + s * (q1 - p1)
    b = p2 + s * (q2 - p2)
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)).min()


def test_segment_distance_matches_dense_sampling_on_random_segments(rng):
    ends = rng.normal(size=(40, 4, 3))
    d, s, t = segment_distance(ends[:, 0], ends[:, 1], ends[:, 2], ends[:, 3])
    for k, (p1, q1, p2, q2) in enumerate(ends):
        brute = brute_force_distance(p1, q1, p2, q2)
        grid = (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / 800
        assert d[k] <= brute + 1e-12
        assert brute - d[k] <= grid
        # the parameters give the distance
        gap = (p1 + s[k] * (q1 - p1)) - (p2 + t[k] * (q2 - p2))
        assert_allclose(np.linalg.norm(gap), d[k], rtol=1e-12, atol=1e-15)
    assert np.all((s >= 0) & (s <= 1) & (t >= 0) & (t <= 1))


@pytest.mark.parametrize("p1, q1, p2, q2, expected", [
    # parallel, overlapping: the separation
    ([0, 0, 0], [1, 0, 0], [0.5, 0.3, 0], [1.5, 0.3, 0], 0.3),
    # parallel, opposite directions, overlapping
    ([0, 0, 0], [1, 0, 0], [2, 0, 0.4], [0.2, 0, 0.4], 0.4),
    # collinear, disjoint: the gap between the ends
    ([0, 0, 0], [1, 0, 0], [1.25, 0, 0], [3, 0, 0], 0.25),
    # parallel, disjoint along the axis
    ([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0], math.sqrt(2)),
    # crossing: zero
    ([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], 0.0),
    # skew, closest points inside both
    ([-1, 0, 0], [1, 0, 0], [0, -1, 0.7], [0, 1, 0.7], 0.7),
    # end touching the other segment's interior (T shape)
    ([0, 0, 0], [2, 0, 0], [1, 0, 0], [1, 3, 0], 0.0),
    # both points
    ([0, 0, 0], [0, 0, 0], [3, 4, 0], [3, 4, 0], 5.0),
    # a point against a segment, projection inside and beyond the end
    ([0.5, 2, 0], [0.5, 2, 0], [0, 0, 0], [1, 0, 0], 2.0),
    ([3, 0, 0], [3, 0, 0], [0, 0, 0], [1, 0, 0], 2.0),
    ([0, 0, 0], [1, 0, 0], [-2, 0, 0], [-2, 0, 0], 2.0),
    # a micrometre segment against a metre one
    ([0.5, 0.1, 0], [0.5, 0.1, 1e-6], [0, 0, 0], [1, 0, 0], 0.1),
])
def test_segment_distance_special_cases(p1, q1, p2, q2, expected):
    d, s, t = segment_distance(p1, q1, p2, q2)
    assert_allclose(d, expected, rtol=1e-12, atol=1e-12)
    # symmetric in the two segments and in the direction of each
    assert_allclose(segment_distance(p2, q2, p1, q1)[0], expected, rtol=1e-12, atol=1e-12)
    assert_allclose(segment_distance(q1, p1, q2, p2)[0], expected, rtol=1e-12, atol=1e-12)


def test_segment_distance_is_scale_invariant(rng):
    ends = rng.normal(size=(20, 4, 3))
    d1, _, _ = segment_distance(*ends.transpose(1, 0, 2))
    for scale in (1e-6, 1e6):
        d, _, _ = segment_distance(*(scale * ends).transpose(1, 0, 2))
        assert_allclose(d, scale * d1, rtol=1e-9)
    # nearly parallel (1e-9 rad): still the brute-force distance
    p1, q1 = np.zeros(3), np.array([1.0, 0, 0])
    p2, q2 = np.array([0.3, 0.2, 0]), np.array([1.3, 0.2 + 1e-9, 0])
    assert_allclose(segment_distance(p1, q1, p2, q2)[0], 0.2, rtol=1e-8)


def test_wire_crossings_detects_a_segment_passing_through_another():
    # wire 1 along x at z = 0; wire 2 along y, at z = +1 mm then -1 mm
    start = np.array([[[-1, 0, 0], [0, -1, 1e-3]], [[-1, 0, 0], [0, -1, -1e-3]]], dtype=float)
    end = np.array([[[1, 0, 0], [0, 1, 1e-3]], [[1, 0, 0], [0, 1, -1e-3]]], dtype=float)
    pairs = (np.array([0]), np.array([1]))
    _, s, t = segment_distance(start[:, [0]], end[:, [0]], start[:, [1]], end[:, [1]])
    assert wire_crossings(start, end, pairs, s, t, 5e-3).tolist() == [[True]]
    # the same move beside the end of wire 1 (closest points at its end) is no crossing
    shifted = start + np.array([2.5, 0, 0]) * np.array([[[0], [1]]])
    shifted_end = end + np.array([2.5, 0, 0]) * np.array([[[0], [1]]])
    _, s, t = segment_distance(shifted[:, [0]], shifted_end[:, [0]], shifted[:, [1]],
                               shifted_end[:, [1]])
    assert wire_crossings(shifted, shifted_end, pairs, s, t, 5e-3).tolist() == [[False]]


def test_wires_passing_through_parallel_far_apart_do_not_cross():
    """Two wires 1 m apart turning through parallel (+-0.01 rad) flip the sign of the
    lines' signed distance (the common normal reverses) but never meet."""
    def wire_pair(angle):
        direction = np.array([np.cos(angle), np.sin(angle), 0.0])
        return (np.array([[-1.0, 0, 0], -direction + [0, 0, 1.0]]),
                np.array([[1.0, 0, 0], direction + [0, 0, 1.0]]))
    (s0, e0), (s1, e1) = wire_pair(0.01), wire_pair(-0.01)
    start, end = np.array([s0, s1]), np.array([e0, e1])
    pairs = (np.array([0]), np.array([1]))
    d, s, t = segment_distance(start[:, [0]], end[:, [0]], start[:, [1]], end[:, [1]])
    sd = signed_line_distance(start[:, 0], end[:, 0], start[:, 1], end[:, 1])
    assert np.sign(sd[0]) != np.sign(sd[1])        # the sign flips ...
    assert_allclose(d[:, 0], 1.0, rtol=1e-9)         # ... 1 m apart throughout
    assert wire_crossings(start, end, pairs, s, t, 5e-3).tolist() == [[False]]


# ------------------------------------------------------------ the max-margin LP

def test_lp_tensions_give_the_wrench_within_the_bounds_with_the_margin(rig, rng):
    X = near_home_poses(rig, rng, 30)
    J = np.array([wire_jacobian(rig, x) for x in X])
    T0 = rng.uniform(rig.tension_min_N + 1, rig.tension_max_N - 1, (30, 8))
    w = np.array([wrench_of_tensions(rig, x, t0) for x, t0 in zip(X, T0)])
    sol = max_margin_tensions(J, w, rig.tension_min_N, rig.tension_max_N)
    assert sol.solved.all() and sol.feasible.all()
    s, T = sol.margin_N, sol.tensions_N
    # feasible by construction with T0: the best margin is at least T0's
    own = np.minimum(T0 - rig.tension_min_N, rig.tension_max_N - T0).min(axis=1)
    assert np.all(s >= own - 1e-7)
    assert np.all(s <= (rig.tension_max_N - rig.tension_min_N) / 2 + 1e-9)
    assert_allclose(np.einsum("nij,ni->nj", -J, T), w, atol=1e-6)
    assert_allclose([wrench_of_tensions(rig, x, t) for x, t in zip(X, T)], w, atol=1e-6)
    assert np.all(T >= rig.tension_min_N + s[:, None] - 1e-7)
    assert np.all(T <= rig.tension_max_N - s[:, None] + 1e-7)
    # blocks of samples give each sample's own optimum
    single = max_margin_tensions(J, w, rig.tension_min_N, rig.tension_max_N, block_samples=1)
    assert_allclose(single.margin_N, s, atol=1e-7)


def test_lp_becomes_infeasible_as_the_wrench_is_scaled_up(rig):
    J = wire_jacobian(rig, rig.home_pose)[None]
    w0 = static_wrench(rig, np.zeros(6))
    margins = []
    for scale in 2.0 ** np.arange(8):
        sol = max_margin_tensions(J, scale * w0[None], rig.tension_min_N, rig.tension_max_N)
        margins.append(sol.margin_N[0])
        if not sol.feasible[0]:
            break
    assert margins[0] > 0 and margins[-1] < 0
    # the optimal margin is concave in the scale; with s*(0) = (T_max - T_min) / 2 the
    # highest possible, it only decreases from there
    assert np.all(np.diff(margins) < 0)


def test_lp_solver_failure_is_infeasible_with_a_reason(rig):
    J = np.array([wire_jacobian(rig, rig.home_pose)] * 3)
    J[1] = 0.0  # no wire acts: no tensions give the weight
    w = np.tile(static_wrench(rig, np.zeros(6)), (3, 1))
    sol = max_margin_tensions(J, w, rig.tension_min_N, rig.tension_max_N)
    assert sol.solved.tolist() == [True, False, True]
    assert sol.feasible.tolist() == [True, False, True]
    assert math.isnan(sol.margin_N[1]) and "LP solver failed" in sol.messages[1]
    assert sol.messages[0] == "" and sol.margin_N[0] > 0


def test_wires_at_bounds_names_the_active_wires():
    T = np.array([3.0, 10.0, 3.0, 20.0, 62.0, 30.0, 40.0, 50.0])
    assert wires_at_bounds(T, -2.0, 5.0, 60.0) == ([0, 2], [4])


# ------------------------------------------------------------ required wrench and drives

def test_required_wrench_at_rest_is_minus_gravity_and_load(rig, rng):
    X = near_home_poses(rig, rng, 5)
    zero = np.zeros_like(X)
    w, inertial = required_wrench(rig, X, zero, zero, np.zeros(6))
    assert_allclose(inertial, 0.0, atol=1e-15)
    assert_allclose(w, np.tile(-rig.weight_wrench, (5, 1)), atol=1e-12)
    aero = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3])
    w, _ = required_wrench(rig, X, zero, zero, aero)
    assert_allclose(w, np.tile(-rig.weight_wrench - aero, (5, 1)), atol=1e-12)
    # a pure translational acceleration needs m a
    acc = np.zeros_like(X)
    acc[:, 0] = 2.0
    _, inertial = required_wrench(rig, X, zero, acc, np.zeros(6))
    assert_allclose(inertial[:, 0], rig.mass_kg * 2.0, rtol=1e-14)
    assert_allclose(inertial[:, 1:], 0.0, atol=1e-14)


@pytest.mark.parametrize("path", [PITCH, SIX_DOF])
def test_drive_torques_satisfy_the_nominal_model(rig, path):
    """Without Coulomb friction, the torques of the controller's tensions and the
    motor rates make the residual of the model's eq. (16) vanish."""
    times = np.linspace(0, 6, 25)
    X, Xd, Xdd = load_trajectory(path).sample(times)
    kin = sample_kinematics(rig, X, Xd)
    w, _ = required_wrench(rig, X, Xd, Xdd, np.zeros(6))
    T, ok = controller_tensions(kin.J, w, T_REF, rig.tension_min_N, rig.tension_max_N)
    assert ok.sum() >= 10
    theta_dot, theta_ddot = motor_rates(kin, Xd, Xdd, rig.mu)
    tau = drive_torques(rig, T, theta_dot, theta_ddot, coulomb=False)
    for k in np.flatnonzero(ok):
        residual = inverse_dynamics_torque_residual(rig, X[k], Xd[k], Xdd[k], tau[k])
        assert_allclose(residual, 0.0, atol=1e-10)
    with_friction = drive_torques(rig, T, theta_dot, theta_ddot)
    assert_allclose(with_friction - tau, rig.coulomb_N_m * np.sign(theta_dot), atol=1e-15)


def test_motor_acceleration_is_the_derivative_of_the_motor_speed(rig):
    trajectory = load_trajectory(SIX_DOF)
    h = 1e-5
    for t in (0.3, 1.9, 4.0):
        X, Xd, Xdd = trajectory.sample([t - h, t, t + h])
        theta_dot, theta_ddot = motor_rates(sample_kinematics(rig, X, Xd), Xd, Xdd, rig.mu)
        fd = (theta_dot[2] - theta_dot[0]) / (2 * h)
        assert_allclose(theta_ddot[1], fd, rtol=1e-6, atol=1e-5)
        # and the motor speed is minus the wire speed over mu (finite difference of L)
        L_dot = (kin_lengths(rig, X[2]) - kin_lengths(rig, X[0])) / (2 * h)
        assert_allclose(theta_dot[1], -L_dot / rig.mu, rtol=1e-6, atol=1e-6)


def kin_lengths(rig, X):
    return sample_kinematics(rig, X[None], np.zeros((1, 6))).L[0]


# ------------------------------------------------------------ helpers of the report

def test_sample_times_include_both_ends():
    assert_allclose(sample_times(10.0, 0.01)[[0, -1]], [0.0, 10.0])
    assert sample_times(10.0, 0.01).size == 1001
    t = sample_times(1.005, 0.01)
    assert t[-1] == 1.005 and np.diff(t).max() <= 0.01 + 1e-15
    with pytest.raises(ValueError):
        sample_times(0.0, 0.01)


def test_dip_minima_takes_one_instant_per_dip():
    t = np.linspace(0, 4 * np.pi, 2001)
    values = np.cos(t) + 0.3 * np.cos(t / 2) + 1e-4 * np.sin(500 * t)  # two dips, ripple
    chosen = dip_minima(values, separation=0.05, count=5)
    assert len(chosen) == 2
    assert values[chosen[0]] <= values[chosen[1]]
    assert all(abs(t[k] - c) < 0.3 for k, c in zip(sorted(chosen), (np.pi, 3 * np.pi)))


def test_intervals_of_a_mask():
    times = np.arange(8) * 0.5
    mask = np.array([1, 1, 0, 0, 1, 0, 1, 1], dtype=bool)
    assert intervals(times, mask) == [
        {"t_start_s": 0.0, "t_end_s": 0.5, "samples": 2},
        {"t_start_s": 2.0, "t_end_s": 2.0, "samples": 1},
        {"t_start_s": 3.0, "t_end_s": 3.5, "samples": 2}]


def test_jsonable_turns_non_finite_numbers_into_none():
    out = json_safe({"a": np.nan, "b": np.array([1.0, np.inf]), "c": np.int64(3),
                     "d": np.bool_(True), "e": (np.float64(2.5),)})
    assert out == {"a": None, "b": [1.0, None], "c": 3, "d": True, "e": [2.5]}
    json.dumps(out, allow_nan=False)


# ------------------------------------------------------------ the shipped trajectories

def test_pitch_sine_passes_every_criterion(pitch_result):
    r = pitch_result
    assert [c["id"] for c in r.criteria] == CRITERIA
    assert r.passed, r.text()
    wr = r.details["wrench"]
    assert wr["infeasible_fraction"] == 0.0 and wr["intervals"] == []
    assert wr["margin_min_N"] > 0 and wr["worst_instants"]
    assert all(d["cause"] == "feasible" for d in wr["worst_instants"])
    assert r.summary_entry() == {"pass": True, "failed": [], "wrench_infeasible_fraction": 0.0,
                                 "tension_margin_min_N": wr["margin_min_N"]}
    assert r.text()[-1] == "  PASS"
    assert r.inputs["samples"] == 1001 and r.inputs["rig_sha256"] == load_rig(RIG_PATH).sha256


def test_six_dof_sine_fails_wrench_feasibility_and_says_where_and_why(six_dof_result):
    r = six_dof_result
    assert not r.passed and "wrench_feasible" in r.failed
    wr = r.details["wrench"]
    assert 0 < wr["infeasible_fraction"] < 1 and wr["margin_min_N"] < 0
    assert wr["intervals"]
    for span in wr["intervals"]:
        assert 0 <= span["t_start_s"] <= span["t_end_s"] <= 10.0
    # all axes are in phase (sin t): the infeasible parts are around the extremes
    centres = [(s["t_start_s"] + s["t_end_s"]) / 2 for s in wr["intervals"]]
    assert_allclose(centres, [np.pi / 2, 3 * np.pi / 2, 5 * np.pi / 2], atol=0.1)
    worst = wr["worst_instants"][0]
    assert worst["cause"] == "static_workspace" and worst["static_margin_N"] < 0
    assert worst["wires_at_lower_bound"] and worst["t_s"] == wr["t_margin_min_s"]
    assert set(worst["axes_near_extreme"]) == {"-x", "-y", "-z", "-roll", "-pitch", "-yaw"}
    text = "\n".join(r.text())
    assert "outside the static wrench-feasible workspace" in text
    first = wr["intervals"][0]
    assert f"{first['t_start_s']:.2f}-{first['t_end_s']:.2f} s" in text
    assert "would have to push" in text
    # the controller's distribution cannot do better than the LP
    assert (r.details["drives"]["distribution_infeasible_fraction"]
            >= wr["infeasible_fraction"])
    json.dumps(r.to_dict(include_series=True), allow_nan=False)
    entry = r.summary_entry()
    assert entry["pass"] is False and entry["failed"] == r.failed
    assert entry["wrench_infeasible_fraction"] == wr["infeasible_fraction"]


def test_an_aerodynamic_load_is_part_of_the_required_wrench(rig):
    lift = [0.0, 0.0, -80.0, 0.0, 0.0, 0.0]  # N upwards (z points down)
    r = check_trajectory(rig, load_trajectory(PITCH), T_REF, duration_s=4.0, aero_wrench_W=lift)
    assert "wrench_feasible" in r.failed
    assert r.inputs["aero_wrench_W"].tolist() == lift and r.inputs["duration_s"] == 4.0
    assert "the weight and the aerodynamic load" in "\n".join(r.text())
    with pytest.raises(ValueError):
        check_trajectory(rig, load_trajectory(PITCH), T_REF, aero_wrench_W=[1.0, 2.0])


def mirror_wires(rig):
    """(8,) int: the wire (0-based) that is each wire's mirror image in the plane y = 0
    (attachment and pulley points with y negated, exactly as in the rig file)."""
    flip = np.array([1.0, -1.0, 1.0])
    mirror = [[j for j in range(len(rig.p_PA))
               if np.array_equal(rig.p_PA[j], flip * rig.p_PA[i])
               and np.array_equal(rig.p_WB[j], flip * rig.p_WB[i])] for i in range(len(rig.p_PA))]
    assert all(len(m) == 1 for m in mirror), "the rig is not mirror-symmetric about y = 0"
    return np.array([m[0] for m in mirror])


def with_mirror_pair(text, rig):
    """``text`` and, when it names a pair ("Wires 5 and 6 ..."), the same text naming the
    pair's mirror image: a motion that keeps the rig's symmetry brings both pairs equally
    close, and rounding alone picks the one reported."""
    m = re.match(r"Wires (\d+) and (\d+)", text)
    if m is None:
        return {text}
    mirror = mirror_wires(rig)
    a, b = sorted(int(mirror[int(w) - 1]) + 1 for w in m.groups())
    return {text, f"Wires {a} and {b}" + text[m.end():]}


@pytest.mark.parametrize("field, value, criterion, says", [
    ("max_jacobian_condition_number", 19.0, "jacobian_condition", "cond(J) reaches 20.14"),
    # pitch_sine keeps the rig's y = 0 symmetry: wires 5, 6 and their mirror images 8, 7
    # come equally close (the two sampled distances measured 1 ulp apart)
    ("clearance_m", 0.015, "wire_wire_clearance", "Wires 5 and 6 come within 13.91 mm"),
])
def test_a_tighter_rig_limit_fails_its_criterion(tmp_path, pitch_result, field, value,
                                                 criterion, says):
    """pitch_sine passes with the shipped limits (cond(J) <= 20.14, wires >= 13.9 mm
    apart); a rig file with the limit below that fails exactly that criterion."""
    from hil_support import rig_file_variant

    assert pitch_result.passed
    rig = load_rig(rig_file_variant(tmp_path, preflight={field: value}))
    r = check_trajectory(rig, load_trajectory(PITCH), T_REF, duration_s=3.2)
    assert r.failed == [criterion]
    accepted = with_mirror_pair(says, rig)
    assert any(r.explanation[0].startswith(s) for s in accepted), (r.explanation[0], accepted)


def test_mirror_pairs_of_the_shipped_rig(rig):
    """The helper above: wires 1-2, 3-4, 5-8 and 6-7 are mirror images (rig file)."""
    assert (mirror_wires(rig) + 1).tolist() == [2, 1, 4, 3, 8, 7, 6, 5]
    assert with_mirror_pair("Wires 5 and 6 come within 13.91 mm", rig) == {
        "Wires 5 and 6 come within 13.91 mm", "Wires 7 and 8 come within 13.91 mm"}
    assert with_mirror_pair("cond(J) reaches 20.14", rig) == {"cond(J) reaches 20.14"}


def test_every_failed_limit_is_explained(tmp_path):
    from hil_support import rig_file_variant

    path = rig_file_variant(tmp_path, drives={"rated_torque_N_m": 0.05, "peak_torque_N_m": 0.1,
                                              "max_speed_rad_s": 5.0},
                            wires={"length_min_m": 0.7, "length_max_m": 0.8},
                            preflight={"clearance_m": 0.02, "max_jacobian_condition_number": 19.0})
    r = check_trajectory(load_rig(path), load_trajectory(PITCH), T_REF, duration_s=5.0)
    assert r.failed == CRITERIA[2:]
    dr, ww = r.details["drives"], r.details["interference"]["wire_wire"]
    starts = [f"Drive {dr['torque_peak_drive']} needs |tau| = ",
              f"Drive {dr['torque_rms_drive']} needs an RMS torque of ",
              f"Drive {dr['speed_max_drive']} must turn at ", "The wires span ",
              f"Wires {ww['wires'][0]} and {ww['wires'][1]} come within ",
              f"Wire {r.details['interference']['wire_body']['wire']} comes within ",
              "cond(J) reaches "]
    assert len(r.explanation) == len(starts)
    for line, start in zip(r.explanation, starts):
        assert line.startswith(start), line
    json.dumps(r.to_dict(), allow_nan=False)


def test_six_dof_sine_wires_cross(six_dof_result):
    ww = six_dof_result.details["interference"]["wire_wire"]
    assert ww["crossings"] and ww["min_m"] == 0.0
    assert {tuple(c["wires"]) for c in ww["crossings"]} <= {(5, 6), (2, 3)}


# ------------------------------------------------------------ the command line

def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "wdpr_hil.cli.app", "check-trajectory", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_cli_passes_pitch_sine():
    done = run_cli("--trajectory", "rigs/trajectories/pitch_sine.yaml")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "PASS  wrench_feasible" in done.stdout and done.stdout.rstrip().endswith("PASS")


def test_cli_json_of_six_dof_sine_fails_with_exit_code_6(six_dof_result):
    done = run_cli("--trajectory", "rigs/trajectories/six_dof_sine.yaml", "--json")
    assert done.returncode == 6, done.stderr
    doc = json.loads(done.stdout)
    assert doc["pass"] is False and doc["failed"] == six_dof_result.failed
    assert doc["inputs"]["trajectory"] == "rigs/trajectories/six_dof_sine.yaml"
    assert doc["details"]["wrench"]["intervals"]


def test_cli_text_options_and_errors(capsys):
    assert cli_main(["check-trajectory", "--trajectory", str(SIX_DOF), "--duration", "2"]) == 6
    out = capsys.readouterr().out
    assert "FAIL  wrench_feasible" in out and "0 .. 2 s" in out
    assert cli_main(["check-trajectory", "--trajectory", str(PITCH), "--duration", "2",
                     "--aero-wrench", "0", "0", "-80", "0", "0", "0"]) == 6
    assert "FAIL  wrench_feasible" in capsys.readouterr().out
    for argv, says in ((["--trajectory", "rigs/trajectories/missing.yaml"],
                        "argument --trajectory: rigs/trajectories/missing.yaml: no such file"),
                       (["--trajectory", str(PITCH), "--duration", "-1"],
                        "argument --duration: must be a number > 0, got -1")):
        with pytest.raises(SystemExit) as refused:  # argparse's own exit code 2
            cli_main(["check-trajectory", *argv])
        assert refused.value.code == 2
        assert says in capsys.readouterr().err


def test_command_module_imports_nothing_heavy():
    code = ("import sys, wdpr_hil.cli.check_trajectory; "
            "print(sorted(m for m in ('scipy', 'numba', 'pydrake', 'wdpr_hil.design.preflight') "
            "if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert done.stdout.strip() == "[]", done.stderr
