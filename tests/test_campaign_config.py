"""Campaign files, the per-run draws and the plant they make (no simulation here)."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from conftest import ROOT
from wdpr_hil.config.campaign import (InvalidDraw, draw_parameters, load_campaign, plant_for,
                                      run_seed)
from wdpr_hil.config.loading import ConfigError
from wdpr_hil.model.period_jitter import PeriodJitter

CAMPAIGN_PATH = ROOT / "rigs" / "campaigns" / "wind_tunnel_8w_uncertainty.yaml"


@pytest.fixture(scope="module")
def campaign():
    return load_campaign(CAMPAIGN_PATH)


def campaign_variant(tmp_path, replace):
    """A copy of the shipped campaign file with text replaced ({old: new})."""
    text = CAMPAIGN_PATH.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "campaign.yaml"
    path.write_text(text)
    return path


def test_shipped_campaign_loads_with_drake_distributions(campaign):
    d = campaign.distributions()
    assert d["mass_scale"] == "Uniform(min=0.97, max=1.03)"
    assert d["aero_wrench_W"].startswith("[Gaussian(mean=0.2, stddev=0.05), 0,")
    assert campaign.seed == 20261215 and len(campaign.sha256) == 64


@pytest.mark.parametrize("old, new, field, words", [
    ("mass_scale: !Uniform {min: 0.97, max: 1.03}", "mass_scale: !Gauss {mean: 1.0}",
     "mass_scale", "unknown type tag !Gauss"),
    ("mass_scale: !Uniform {min: 0.97, max: 1.03}",
     "mass_scale: !Gaussian {mean: 1.0, stdev: 0.1}", "mass_scale.stdev", "unknown field"),
    ("mass_scale: !Uniform {min: 0.97, max: 1.03}", "mass_scale: !Uniform {min: 0.97}",
     "mass_scale.max", "missing"),
    ("mass_scale: !Uniform {min: 0.97, max: 1.03}", "mass_scale: !Uniform {min: 1.1, max: 1.0}",
     "mass_scale", "min <= max"),
    ("inertia_scale: !Uniform {min: 0.7, max: 1.3}", "inertia_scale: !Uniform {min: 0.0, max: 1.3}",
     "inertia_scale", "must be > 0"),
    ("period_jitter_s: !Uniform {min: 0.0, max: 2.0e-5}",
     "period_jitter_s: !Gaussian {mean: -1.0e-5, stddev: 1.0e-6}", "period_jitter_s",
     "mean at -1e-05"),
    ("position_noise_m: !Uniform {min: 0.0, max: 1.0e-5}", "position_noise_m: small",
     "position_noise_m", "expected a number or a tagged distribution"),
    ("  - !Gaussian {mean: 0.2, stddev: 0.05}\n", "", "aero_wrench_W", "expected 6 components"),
    ("viscous_friction_scale", "viscous_friction_factor", "viscous_friction_factor",
     "unknown field"),
])
def test_bad_campaign_files_name_the_file_and_field(tmp_path, old, new, field, words):
    path = campaign_variant(tmp_path, {old: new})
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    assert err.value.field == field
    assert str(path) in str(err.value) and words in str(err.value)


def test_draws_depend_on_seed_and_index_alone(campaign, rig):
    forward = [draw_parameters(campaign, rig, k) for k in range(6)]
    backward = [draw_parameters(campaign, rig, k) for k in reversed(range(6))][::-1]
    assert forward == backward
    assert len({p["mass_kg"] for p in forward}) == 6       # runs differ
    assert draw_parameters(campaign, rig, 3, seed=campaign.seed + 1) != forward[3]
    assert run_seed(1, 2) != run_seed(2, 1) and run_seed(1, 2, 3) != run_seed(1, 2, 4)


def test_changing_one_distribution_leaves_the_other_draws_alone(tmp_path, campaign, rig):
    """Each parameter has its own random stream: a run drawn again after an edit of
    one field of the file differs in that field only."""
    edited = load_campaign(campaign_variant(tmp_path, {
        "wire_stiffness_scale: !Uniform {min: 0.7, max: 1.3}": "wire_stiffness_scale: 1.0"}))
    for k in range(5):
        before, after = draw_parameters(campaign, rig, k), draw_parameters(edited, rig, k)
        assert after["wire_axial_stiffness_N"] == rig.wire_EA_N
        assert {n: v for n, v in before.items() if n != "wire_axial_stiffness_N"} == \
            {n: v for n, v in after.items() if n != "wire_axial_stiffness_N"}


def test_draws_follow_the_declared_distributions(campaign, rig):
    draws = [draw_parameters(campaign, rig, k) for k in range(2000)]
    mass_scale = np.array([p["mass_kg"] for p in draws]) / rig.mass_kg
    assert mass_scale.min() >= 0.97 and mass_scale.max() <= 1.03
    # uniform on [0.97, 1.03]: mean 1, std 0.06 / sqrt(12); tolerances ~4 standard errors
    assert_allclose(mass_scale.mean(), 1.0, atol=4 * 0.0173 / np.sqrt(2000))
    assert_allclose(mass_scale.std(), 0.06 / np.sqrt(12), rtol=0.06)
    drag = np.array([p["aero_wrench_W"][0] for p in draws])
    assert_allclose(drag.mean(), 0.2, atol=4 * 0.05 / np.sqrt(2000))
    assert_allclose(drag.std(), 0.05, rtol=0.07)
    assert all(p["aero_wrench_W"][1] == 0.0 for p in draws)     # a plain number is fixed
    inertia = np.array([p["inertia_diag_kg_m2"] for p in draws])
    ratio = inertia / np.diag(rig.inertia_P_kg_m2)
    assert_allclose(ratio[:, 0], ratio[:, 2], rtol=1e-12)       # one factor for all three



def test_shipped_campaign_draws_the_aero_coefficients_and_q(tmp_path, campaign, rig):
    """The shipped file draws the aero model's coefficient scale and the program's q scale
    (a wind-on program's load, ``campaign --trajectory alpha_sweep_pitch_pause``); they are
    drawn after every other stream, so a file without them draws the rest as before."""
    d = campaign.distributions()
    assert d["aero_coefficient_scale"] == "Uniform(min=0.8, max=1.2)"
    assert d["dynamic_pressure_scale"] == "Uniform(min=0.97, max=1.03)"
    text = CAMPAIGN_PATH.read_text()
    older = text[:text.index("# Factor on every coefficient")]
    path = tmp_path / "older.yaml"
    path.write_text(older)
    without = load_campaign(path)
    draws = [draw_parameters(campaign, rig, k) for k in range(200)]
    for k, p in enumerate(draws[:5]):
        before = draw_parameters(without, rig, k)
        assert before["aero_coefficient_scale"] == before["dynamic_pressure_scale"] == 1.0
        assert {n: v for n, v in p.items() if n not in _AERO_DRAWS} == \
            {n: v for n, v in before.items() if n not in _AERO_DRAWS}
        variation = plant_for(rig, p)
        assert variation.aero_coefficient_scale == p["aero_coefficient_scale"]
        assert variation.dynamic_pressure_scale == p["dynamic_pressure_scale"]
    scale = np.array([p["aero_coefficient_scale"] for p in draws])
    q = np.array([p["dynamic_pressure_scale"] for p in draws])
    assert 0.8 <= scale.min() and scale.max() <= 1.2 and scale.std() > 0.08
    assert 0.97 <= q.min() and q.max() <= 1.03 and q.std() > 0.012
    assert abs(np.corrcoef(scale, q)[0, 1]) < 0.25      # two streams, independent draws


_AERO_DRAWS = ("aero_coefficient_scale", "dynamic_pressure_scale")

def test_plant_for_perturbs_the_plant_only(campaign, rig):
    p = draw_parameters(campaign, rig, 5)
    v = plant_for(rig, p)
    assert v.plant_rig.mass_kg == p["mass_kg"] and v.plant_rig.wire_EA_N == p["wire_axial_stiffness_N"]
    assert_allclose(np.diag(v.plant_rig.inertia_P_kg_m2), p["inertia_diag_kg_m2"], rtol=0)
    assert v.plant_rig.coulomb_N_m == p["coulomb_friction_N_m"]
    assert v.plant_rig.C0 == p["viscous_friction_N_m_s_per_rad"]
    assert v.plant_rig.sensor.mode == p["sensor_mode"] == "encoders"
    assert v.plant_rig.sensor.seed == p["noise_seed"]
    assert v.period_jitter == PeriodJitter(std_s=p["period_jitter_s"], seed=p["jitter_seed"])
    assert p["jitter_seed"] != p["noise_seed"]     # independent noise and jitter
    assert_allclose(v.external_wrench, p["aero_wrench_W"], rtol=0)
    # the geometry, transmission and period are the nominal rig's
    assert v.plant_rig.p_PA is rig.p_PA and v.plant_rig.mu == rig.mu
    assert v.plant_rig.period_s == rig.period_s


@pytest.mark.parametrize("name, value", [("mass_kg", -0.1), ("wire_axial_stiffness_N", 0.0),
                                         ("coulomb_friction_N_m", -1e-3),
                                         ("period_jitter_s", -1e-6)])
def test_unphysical_draws_are_refused_by_name(campaign, rig, name, value):
    p = dict(draw_parameters(campaign, rig, 0), **{name: value})
    with pytest.raises(InvalidDraw, match=name):
        plant_for(rig, p)


def test_vision_noise_applies_in_vision_mode_only(campaign, rig, tmp_path):
    """The shipped campaign measures with the encoders: its vision noise is drawn (every
    stream stays where it is) but neither applied nor recorded; in vision mode the same
    run draws the same numbers and applies them."""
    assert campaign.config.sensor_mode == "encoders"
    vision = load_campaign(campaign_variant(tmp_path, {"sensor_mode: encoders":
                                                       "sensor_mode: vision"}))
    for k in range(4):
        p, pv = draw_parameters(campaign, rig, k), draw_parameters(vision, rig, k)
        assert p["sensor_mode"] == "encoders" and pv["sensor_mode"] == "vision"
        assert "position_noise_m" not in p and "attitude_noise_rad" not in p
        assert {n: v for n, v in pv.items() if n not in ("position_noise_m",
                "attitude_noise_rad", "sensor_mode")} == {
            n: v for n, v in p.items() if n != "sensor_mode"}
        assert 0.0 <= pv["position_noise_m"] <= 1e-5
        plant, plant_v = plant_for(rig, p).plant_rig, plant_for(rig, pv).plant_rig
        assert plant.sensor.mode == "encoders"
        assert plant.sensor.position_noise_m == 0.0 and plant.sensor.attitude_noise_rad == 0.0
        assert plant_v.sensor.mode == "vision"
        assert plant_v.sensor.position_noise_m == pv["position_noise_m"]
        assert plant_v.sensor.attitude_noise_rad == pv["attitude_noise_rad"]
    assert "position_noise_m" not in campaign.distributions()
    assert vision.distributions()["position_noise_m"] == "Uniform(min=0.0, max=1e-05)"
    assert campaign.distributions()["sensor_mode"] == "encoders"


def test_an_unknown_sensor_mode_is_refused_by_name(tmp_path):
    path = campaign_variant(tmp_path, {"sensor_mode: encoders": "sensor_mode: laser"})
    with pytest.raises(ConfigError, match="sensor_mode") as err:
        load_campaign(path)
    assert str(path) in str(err.value) and "encoders" in str(err.value)


def test_the_plant_rig_drives_the_plant_and_the_nominal_rig_the_controller(campaign, rig):
    """At t = 0 the plant hangs on the tensions of its drawn weight while the
    controller's commanded tensions are those of its nominal model; a plant with
    another geometry is refused."""
    from drake_systems.simulation_diagram import build_simulation_diagram, home_tensions
    from wdpr_hil.config.gains import load_gains
    from wdpr_hil.config.trajectory import load_trajectory
    gains = load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml")
    trajectory = load_trajectory(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml")
    heavy = dataclasses.replace(rig, mass_kg=1.5 * rig.mass_kg)
    sd = build_simulation_diagram(rig, gains, trajectory, plant_rig=heavy)
    context = sd.diagram.CreateDefaultContext()
    plant_tensions = sd.plant.tensions_output.Eval(sd.plant.GetMyContextFromRoot(context))
    commanded = sd.controller.GetOutputPort("commanded_tension").Eval(
        sd.controller.GetMyContextFromRoot(context))
    assert_allclose(plant_tensions, home_tensions(heavy, gains), rtol=1e-12)
    assert_allclose(commanded, home_tensions(rig, gains), rtol=1e-12)
    assert not np.allclose(home_tensions(heavy, gains), home_tensions(rig, gains), rtol=1e-3)
    moved = dataclasses.replace(rig, p_WB=rig.p_WB + 0.01)
    with pytest.raises(ValueError, match="geometry"):
        build_simulation_diagram(rig, gains, trajectory, plant_rig=moved)
