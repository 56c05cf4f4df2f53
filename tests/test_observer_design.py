"""Tests of wdpr_hil.design.observer_lmi: eq. (38), the sampling constraint, Y (eq. 50).

The independent checks rebuild A, B and the matrices from
``wdpr_hil.model.nominal_model`` and ``wdpr_hil.model.control_law`` directly instead of
reusing the module's helpers.
"""

import re
import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.cli import design_observer as design_observer_cli
from wdpr_hil.design import observer_lmi as od
from wdpr_hil.model.control_law import OBS_BACKWARD, OBS_FORWARD, observer_gains
from wdpr_hil.config.gains import load_gains
from wdpr_hil.model.nominal_model import effective_damping, effective_inertia
from wdpr_hil.config.trajectory import load_trajectory

ROOT = Path(__file__).resolve().parents[1]
TABLE2 = ROOT / "rigs" / "gains" / "paper_table2.yaml"
DESIGNED = ROOT / "rigs" / "gains" / "designed_sampled.yaml"
PITCH = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"
SIX_DOF = ROOT / "rigs" / "trajectories" / "six_dof_sine.yaml"
BANDWIDTH = 30.0  # rad/s


@pytest.fixture(scope="module")
def pitch():
    return load_trajectory(PITCH)


@pytest.fixture(scope="module")
def table2():
    return load_gains(TABLE2)


@pytest.fixture(scope="module")
def eta_pitch(rig, pitch):
    return od.measure_eta(rig, pitch)


@pytest.fixture(scope="module")
def design(rig, pitch, table2, eta_pitch):
    return od.design_observer_P(rig, pitch, table2.Pi, eta_pitch["eta"], rig.period_s,
                                BANDWIDTH)


def _A_along(rig, trajectory, times):
    X, _, _ = trajectory.sample(times)
    return np.array([effective_inertia(rig, x) for x in X])


def test_design_status_and_eq38_independent(design, table2, eta_pitch):
    assert design["status"] == "optimal"
    P = design["P"]
    assert P.shape == (6, 6)
    assert_allclose(P, P.T, rtol=0, atol=1e-15)
    # eq. (38) rebuilt here: P^T + P - P^T Pi P - eta I >= 0
    M = P.T + P - P.T @ np.diag(table2.Pi) @ P - eta_pitch["eta"] * np.eye(6)
    lam = np.linalg.eigvalsh(0.5 * (M + M.T))[0]
    print(f"designed P: eq. (38) min eigenvalue {lam:.4g}")
    assert lam >= -1e-7
    assert_allclose(design["min_eigenvalue_of_lmi"], lam, rtol=1e-9, atol=1e-15)
    assert np.linalg.eigvalsh(P)[0] > 0


def test_bandwidth_constraint_holds_between_design_samples(rig, pitch, design):
    # a grid that does not coincide with the design's 10 ms samples
    times = np.arange(0.0013, pitch.duration_s, 0.0031)
    A = _A_along(rig, pitch, times)
    P = design["P"]
    rho = np.array([np.max(np.abs(np.linalg.eigvals(P @ np.linalg.inv(a)))) for a in A])
    print(f"max spectral radius of P A^-1: {rho.max():.6g} rad/s (bound {BANDWIDTH})")
    assert rho.max() <= BANDWIDTH * (1 + 1e-6)
    # and the bound is used, not trivially met
    assert rho.max() >= 0.9 * BANDWIDTH
    assert design["bandwidth_rad_s"] <= BANDWIDTH * (1 + 1e-6)


def test_sampled_error_maps_of_the_design(rig, pitch, design):
    """The error map of control_law's discretisations is I - Phi."""
    times = np.arange(0.0, pitch.duration_s, 0.05)
    A = _A_along(rig, pitch, times)
    h = rig.period_s
    rho_b = rho_f = 0.0
    for a in A:
        Phi_b, _ = observer_gains(a, design["P"], h, OBS_BACKWARD)
        Phi_f, _ = observer_gains(a, design["P"], h, OBS_FORWARD)
        rho_b = max(rho_b, np.max(np.abs(np.linalg.eigvals(np.eye(6) - Phi_b))))
        rho_f = max(rho_f, np.max(np.abs(np.linalg.eigvals(np.eye(6) - Phi_f))))
    print(f"designed P at {h * 1e3:g} ms: backward rho {rho_b:.6g}, forward rho {rho_f:.6g}")
    assert rho_b < 1.0
    assert rho_f < 1.0
    assert design["backward_euler_spectral_radius"] < 1.0
    assert design["forward_euler_spectral_radius"] < 1.0
    assert design["contraction_certificate"] is True
    # fixed-norm certificate of the "inertia" constraint: Z < (2/h) sym(A)
    for a in A:
        S = 0.5 * (a + a.T)
        assert np.linalg.eigvalsh(2.0 / h * S - design["P"])[0] > 0


def test_check_lmi_table2_closed_form(table2, eta_pitch):
    p = table2.P[0, 0]
    assert_allclose(table2.P, p * np.eye(6), rtol=0, atol=0)
    for eta in (table2.eta, eta_pitch["eta"]):
        closed = np.min(2 * p - table2.Pi * p**2 - eta)
        r = od.check_lmi(table2.P, table2.Pi, eta)
        print(f"Table 2 P with eta={eta:.4g}: closed form {closed:.6g}, check_lmi {r}")
        assert_allclose(r["min_eigenvalue"], closed, rtol=1e-12)
        assert r["satisfied"] == bool(closed >= 0)
    # a P = p I that violates eq. (38) on the Pi = 0.15 axis
    p_bad = 13.0
    closed = np.min(2 * p_bad - table2.Pi * p_bad**2 - table2.eta)
    assert closed < 0
    r = od.check_lmi(p_bad * np.eye(6), table2.Pi, table2.eta)
    assert r["satisfied"] is False
    assert_allclose(r["min_eigenvalue"], closed, rtol=1e-12)


def test_table2_forward_euler_diverges_at_1ms(rig, pitch, table2):
    assert rig.period_s == pytest.approx(1e-3)
    times = np.arange(0.0, pitch.duration_s, 0.05)
    A = _A_along(rig, pitch, times)
    rho = max(np.max(np.abs(np.linalg.eigvals(
        np.eye(6) - observer_gains(a, table2.P, rig.period_s, OBS_FORWARD)[0]))) for a in A)
    radii = od.sampled_observer_radii(A, table2.P, rig.period_s)
    print(f"Table 2 P, forward Euler at 1 ms: spectral radius {rho:.4g} "
          f"(module: {radii['forward_euler_spectral_radius']:.4g}); "
          f"bandwidth {radii['bandwidth_rad_s']:.4g} rad/s")
    assert rho > 1.0
    assert_allclose(radii["forward_euler_spectral_radius"], rho, rtol=1e-9)
    assert radii["backward_euler_spectral_radius"] < 1.0


def test_measure_eta_consistent_with_finer_dt(rig, pitch, eta_pitch):
    # one period of sin t covers every pose of the trajectory
    fine = od.measure_eta(rig, pitch, duration_s=2 * np.pi, dt=0.0025)
    print(f"eta dt=10 ms {eta_pitch['eta']:.6g}, dt=2.5 ms {fine['eta']:.6g}")
    assert_allclose(fine["eta"], eta_pitch["eta"], rtol=0.05)
    assert_allclose(fine["eta_full_norm"], eta_pitch["eta_full_norm"], rtol=0.05)
    assert eta_pitch["eta"] <= eta_pitch["eta_full_norm"] * (1 + 1e-12)
    assert eta_pitch["eta"] > 0
    assert eta_pitch["A_min_eig_sym"] > 0
    # central difference at t_at_max against a much smaller step
    t0, d = eta_pitch["t_at_max"], 1e-5
    Ap, Am = _A_along(rig, pitch, [t0 + d, t0 - d])
    Ad = (Ap - Am) / (2 * d)
    assert_allclose(np.linalg.norm(0.5 * (Ad + Ad.T), 2), eta_pitch["eta"], rtol=0.01)


def test_write_P_into_gains_round_trip(tmp_path, design, table2):
    src = tmp_path / "gains.yaml"
    shutil.copy(TABLE2, src)
    out = tmp_path / "out.yaml"
    od.write_P_into_gains(src, design["P"], 0.00123, out)
    g = load_gains(out)
    assert_allclose(g.P, design["P"], rtol=0, atol=1e-9)
    assert g.eta == 0.00123
    assert_allclose(g.Pi, table2.Pi)
    assert_allclose(g.K_P, table2.K_P)
    before = src.read_text().splitlines()
    after = out.read_text().splitlines()
    assert [l for l in before if l.lstrip().startswith("#")] == \
           [l for l in after if l.lstrip().startswith("#")]
    # every line that is not a P row or the eta line is unchanged, in order
    keep = lambda lines: [l for l in lines if not l.startswith("eta:")
                          and not l.lstrip().startswith("- [")]
    assert keep(before) == keep(after)
    # in place (out = gains), as the CLI's default
    od.write_P_into_gains(out, table2.P, table2.eta, out)
    g2 = load_gains(out)
    assert_allclose(g2.P, table2.P, rtol=0, atol=1e-12)
    assert g2.eta == table2.eta
    assert keep(out.read_text().splitlines()) == keep(before)


def test_write_P_keeps_trailing_comment_on_eta(tmp_path):
    text = re.sub(r"^eta: .*$", "eta: 0.001  # old value", DESIGNED.read_text(), flags=re.M)
    assert "eta: 0.001  # old value\n" in text
    src = tmp_path / "g.yaml"
    src.write_text(text)
    od.write_P_into_gains(src, 0.01 * np.eye(6), 0.5, src)
    # the comment is kept at its column (ruamel.yaml's round trip)
    assert re.search(r"^eta: 0\.5 +# old value\n", src.read_text(), re.M)
    assert_allclose(load_gains(src).P, 0.01 * np.eye(6), rtol=0, atol=1e-12)


def _Y_at(rig, gains, trajectory, t, dt):
    X, Xd, _ = trajectory.sample([t])
    Ap, Am = _A_along(rig, trajectory, [t + dt, t - dt])
    Adot = (Ap - Am) / (2 * dt)
    S = effective_damping(rig, X[0], Xd[0]) - 0.5 * Adot + np.diag(gains.K_P)
    k, G, I6 = np.diag(gains.kappa), np.diag(gains.Gamma), np.eye(6)
    Y = np.block([[G + k.T @ S @ k, S @ k - 0.5 * I6], [S @ k - 0.5 * I6, S]])
    return np.linalg.eigvalsh(0.5 * (Y + Y.T))[0]


@pytest.mark.parametrize("gains_path", [TABLE2, DESIGNED])
def test_check_Y_matches_independent_computation(rig, pitch, gains_path):
    gains = load_gains(gains_path)
    dt = 0.01
    r = od.check_Y(rig, gains, pitch, dt=dt)
    t = r["t_at_min"]
    assert 0 < t < pitch.duration_s  # interior: central differences there
    lam = _Y_at(rig, gains, pitch, t, dt)
    print(f"{gains.name}: check_Y {r}, independent {lam:.6g}")
    assert_allclose(r["min_eigenvalue"], lam, rtol=1e-9, atol=1e-12)
    assert r["positive_definite"] == bool(lam > 0)
    # the minimum really is a minimum on a few other instants
    for t_other in (0.37, 2.9, 6.1):
        assert _Y_at(rig, gains, pitch, t_other, dt) >= r["min_eigenvalue"] - 1e-6


def test_infeasible_design_reports_status(rig, table2):
    six = load_trajectory(SIX_DOF)
    eta = od.measure_eta(rig, six)
    assert eta["A_min_eig_sym"] < 0  # sym(A) indefinite: "auto" falls back to "norm"
    r = od.design_observer_P(rig, six, table2.Pi, eta["eta"], rig.period_s, BANDWIDTH)
    print(f"six_dof_sine at {BANDWIDTH} rad/s: {r['status']}, "
          f"needs >= {r.get('bandwidth_needed_rad_s_at_least')}")
    assert r["P"] is None
    assert r["constraint"] == "norm"
    assert "infeasible" in r["status"]
    assert r["bandwidth_needed_rad_s_at_least"] > BANDWIDTH


def test_cli_json_writes_gain_file(tmp_path, rig_path, capsys):
    gains = tmp_path / "g.yaml"
    shutil.copy(DESIGNED, gains)
    parser = design_observer_cli.add_design_observer_arguments(argparse.ArgumentParser())
    args = parser.parse_args(["--rig", str(rig_path), "--gains", str(gains),
                              "--trajectory", str(PITCH), "--bandwidth-max", "30",
                              "--json"])
    assert args.out is None
    rc = design_observer_cli.design_observer_main(args)
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["written"] == str(gains)
    g = load_gains(gains)
    assert_allclose(g.P, np.array(out["design"]["P"]), rtol=0, atol=1e-9)
    assert g.eta == pytest.approx(out["eta_design"], rel=1e-15)
    assert out["file"]["lmi_with_file_eta"]["satisfied"] is True
    assert out["design"]["bandwidth_rad_s"] <= 30 * (1 + 1e-6)


def test_cli_requires_bandwidth_max(rig_path):
    parser = design_observer_cli.add_design_observer_arguments(argparse.ArgumentParser())
    with pytest.raises(SystemExit):
        parser.parse_args(["--rig", str(rig_path), "--gains", str(DESIGNED), "--trajectory", "pitch_sine"])
