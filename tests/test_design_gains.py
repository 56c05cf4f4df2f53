"""``wdpr-hil design-gains``: the shipped gain set is its output, and gains it derives for
rig variants nobody tuned to (tests/rigs/: heavier and more frictional, pulleys moved,
and one built like the issue's held-back rig) pass every Section 6 criterion on the
pitch test and on a second trajectory (yaw plus heave)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hil_support import ROOT
from wdpr_hil.cli import app as cli
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.design_targets import load_design_targets
from wdpr_hil.config.gains import load_gains
from wdpr_hil.config.loading import ConfigError
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.trajectory import load_trajectory
from wdpr_hil.design.controller_gains import joint_speed_loop, loop_delay_s
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.runs.summary import summarize

RIGS = ROOT / "rigs"
VARIANTS = ["heavy_frictional", "moved_pulleys", "unseen_like"]
TRAJECTORIES = ["pitch_sine", "yaw_heave"]
ACCEPTANCE = RIGS / "acceptance" / "paper_section6.yaml"
# cvxpy's interior-point solution of the observer LMI agrees across BLAS builds to about
# 1e-9 relative (its tolerance); every other field is closed-form arithmetic.
P_RTOL = 1e-6
CLOSED_FORM_RTOL = 1e-12


def _design(tmp_path, rig_path, trajectory, *extra):
    out = tmp_path / f"{rig_path.stem}_{trajectory}.yaml"
    assert cli.main(["design-gains", "--rig", str(rig_path), "--trajectory", trajectory,
                     "--out", str(out), *extra]) == 0
    return out


def test_the_shipped_gain_set_is_what_design_gains_writes(tmp_path):
    out = _design(tmp_path, RIGS / "wind_tunnel_8w.yaml", "pitch_sine",
                  "--name", "designed_sampled")
    written, shipped = load_gains(out), load_gains(RIGS / "gains" / "designed_sampled.yaml")
    assert_allclose(written.P, shipped.P, rtol=P_RTOL, atol=P_RTOL * np.abs(shipped.P).max())
    for name, value in vars(written.config).items():
        if name == "P":
            continue
        other = getattr(shipped.config, name)
        if isinstance(value, (str, bool)):
            assert value == other, name
        else:
            assert_allclose(value, other, rtol=CLOSED_FORM_RTOL, err_msg=name)


def test_a_program_that_runs_the_wind_gets_no_friction_identification(tmp_path):
    """The wind's load changes along every move as the identification's regressor does, so
    design-gains switches the identification off for a program that runs the tunnel (the
    targets' friction_identification_with_wind), and leaves the rest of the design as for
    the same rig's wind-off motion."""
    rig = RIGS / "wind_tunnel_8w.yaml"
    windy = load_gains(_design(tmp_path, rig, "alpha_sweep_pitch_pause"))
    calm = load_gains(_design(tmp_path, rig, "pitch_sine"))
    assert windy.friction_adaptation_rate_per_s == 0.0
    assert calm.friction_adaptation_rate_per_s > 0.0
    assert windy.friction_compensation_N_m == calm.friction_compensation_N_m > 0.0
    assert_allclose(windy.joint_speed_gain_N_m_s_per_rad, calm.joint_speed_gain_N_m_s_per_rad,
                    rtol=CLOSED_FORM_RTOL)
    targets = tmp_path / "with_wind.yaml"
    targets.write_text((RIGS / "design" / "sampled_loop.yaml").read_text().replace(
        "friction_identification_with_wind: false", "friction_identification_with_wind: true"))
    both = load_gains(_design(tmp_path, rig, "alpha_sweep_pitch_pause", "--targets",
                              str(targets), "--name", "with_wind"))
    assert_allclose(both.friction_adaptation_rate_per_s, calm.friction_adaptation_rate_per_s,
                    rtol=CLOSED_FORM_RTOL)


def test_joint_speed_gain_sets_the_phase_margin():
    """K_v / M0 is the crossover of K_v / (M0 s) e^(-s tau_d): its phase there is
    -pi/2 - w_c tau_d, so the margin is pi/2 - w_c tau_d."""
    rig = load_rig(RIGS / "wind_tunnel_8w.yaml")
    K_v, loop = joint_speed_loop(rig, rig.period_s, 40.0)
    w_c = K_v / rig.M0
    assert_allclose(w_c, loop["crossover_rad_s"], rtol=1e-12)
    tau_d = loop_delay_s(rig, rig.period_s)
    assert_allclose(np.degrees(np.pi / 2 - w_c * tau_d), 40.0, rtol=1e-12)
    # |L(j w_c)| = 1 (the crossover), and the phase reaches -pi at w_180 = pi / (2 tau_d)
    L = K_v / (rig.M0 * 1j * w_c) * np.exp(-1j * w_c * tau_d)
    assert_allclose(abs(L), 1.0, rtol=1e-12)
    assert_allclose(loop["gain_margin"] * w_c, np.pi / 2 / tau_d, rtol=1e-12)


@pytest.mark.parametrize("targets, line, bad_line, field", [
    ("sampled_loop", "kappa_share: 0.5", "kappa_share: 1.5", "kappa_share"),
    # a fractional feedback age
    ("sampled_loop_paced", "feedback_age_periods: 1", "feedback_age_periods: 1.5",
     "feedback_age_periods")])
def test_design_targets_errors_name_the_file_and_field(tmp_path, targets, line, bad_line,
                                                       field):
    text = (RIGS / "design" / f"{targets}.yaml").read_text()
    assert line in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(line, bad_line))
    with pytest.raises(ConfigError, match=rf"bad\.yaml.*{field}"):
        load_design_targets(bad)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("trajectory", TRAJECTORIES)
def test_designed_gains_pass_on_rigs_nobody_tuned_to(tmp_path, variant, trajectory):
    rig_path = ROOT / "tests" / "rigs" / f"{variant}.yaml"
    gains = load_gains(_design(tmp_path, rig_path, trajectory))
    rig, traj = load_rig(rig_path), load_trajectory(RIGS / "trajectories" / f"{trajectory}.yaml")
    acceptance = load_acceptance(ACCEPTANCE)
    result = run_simulation(rig, gains, traj, traj.duration_s, acceptance, progress=None)
    summary = summarize(result, rig, gains, traj, acceptance, traj.duration_s, "elastic")
    failed = [c for c in summary["criteria"] if not c["pass"]]
    assert not failed, failed


def _loop_damping(gains_path, period_s, age):
    from wdpr_hil.design.sampled_loop import loop_modes
    rig = load_rig(RIGS / "wind_tunnel_8w.yaml")
    return loop_modes(rig, load_gains(gains_path), period_s, age)


def test_the_sampled_loop_model_finds_what_rang_in_simulation():
    """The linearised sampled loop (wdpr_hil/design/sampled_loop.py) against the runs of
    docs/controller_design.md, "Slow and late feedback": the 1-ms set is damped with fresh
    feedback and rings one period late (model 586 rad/s; simulated with two periods: 459); the
    1-ms set run at 2 ms rings with fresh feedback (model 491 rad/s; the 1-ms rule at 2 ms
    rang at 500 in simulation)."""
    one = RIGS / "gains" / "designed_sampled.yaml"
    assert _loop_damping(one, 1e-3, 0)["min_damping_ratio"] > 0.05
    late = _loop_damping(one, 1e-3, 1)
    assert late["min_damping_ratio"] < 0 and late["spectral_radius"] > 1
    # the 1-ms set at 2 ms: a mode between the drive mode and the platform's
    rule_at_2ms = _loop_damping(one, 2e-3, 0)
    assert rule_at_2ms["spectral_radius"] > 1
    assert 195 < rule_at_2ms["least_damped_rad_s"] < 750


@pytest.mark.parametrize("period_ms", [2, 5])
def test_the_paced_sets_are_what_design_gains_writes_and_their_loop_is_damped(tmp_path,
                                                                              period_ms):
    """designed_sampled_2ms / _5ms are design-gains' output with the sampled_loop_paced
    targets, and their linearised sampled loop is stable with fresh feedback and with
    feedback one period old (damping ratio above 0.02: the LMI's P at 5 ms, wider than the
    bandwidth bound the search assumed, leaves 0.024 with fresh feedback)."""
    shipped = RIGS / "gains" / f"designed_sampled_{period_ms}ms.yaml"
    out = _design(tmp_path, RIGS / "wind_tunnel_8w.yaml", "pitch_sine", "--period",
                  repr(period_ms * 1e-3), "--targets", "sampled_loop_paced",
                  "--name", f"designed_sampled_{period_ms}ms")
    written, expected = load_gains(out), load_gains(shipped)
    assert_allclose(written.P, expected.P, rtol=P_RTOL, atol=P_RTOL * np.abs(expected.P).max())
    for name in ("Gamma", "kappa", "K_P", "joint_speed_gain_N_m_s_per_rad"):
        # vartheta and K_v come from a bisection on eigenvalues: 1e-9 covers BLAS paths
        assert_allclose(getattr(written, name), getattr(expected, name), rtol=1e-9,
                        atol=1e-12, err_msg=name)
    for age in (0, 1):
        modes = _loop_damping(shipped, period_ms * 1e-3, age)
        assert modes["spectral_radius"] < 1
        assert modes["min_damping_ratio"] > 0.02, (age, modes)


