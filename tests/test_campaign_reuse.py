"""A campaign's worker builds its Diagram once and runs each drawn plant from a Context of
its own: the records are those of a Diagram built for the draw alone, whatever ran
before on the worker, and nothing of a draw leaks into the next run.

Short runs (1 s): the equality of the records, not the controller, is tested.  The
comparisons are exact: a reused Diagram runs the very floating-point operations of a
fresh one, in the same order (its parameters go through the Context as float64 values,
exactly), so any difference at all is a leak or a parameter left unset.
"""

import dataclasses

import numpy as np
import pytest

from conftest import ROOT
from test_campaign_config import CAMPAIGN_PATH, campaign_variant
from wdpr_hil.config.acceptance import load_acceptance
from wdpr_hil.config.aero import aero_loading_for
from wdpr_hil.config.campaign import draw_parameters, load_campaign, plant_for
from wdpr_hil.config.desired_motion import load_desired_motion
from wdpr_hil.config.gains import load_gains
from wdpr_hil.design.preflight import check_trajectory, sample_trajectory
from wdpr_hil.model.period_jitter import PeriodJitter
from wdpr_hil.runs.campaign import CampaignInputs, WorkerCache, run_member
from wdpr_hil.runs.simulation import run_simulation
from wdpr_hil.runs.summary import MotorSpeedMemo, summarize, theoretical_motor_velocity

RUN_S = 1.0
PROGRAM = ROOT / "rigs" / "programs" / "alpha_sweep_pitch_pause.yaml"   # the wind on
PITCH = ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"              # a constant wrench
# What differs between two runs of the same draw: the wall times and the worker.
UNTIMED = ("wall_time_s", "loop_wall_time_s", "worker")


def inputs_for(rig, trajectory_path, campaign):
    return CampaignInputs(
        rig=rig, gains=load_gains(ROOT / "rigs" / "gains" / "designed_sampled.yaml"),
        trajectory=load_desired_motion(trajectory_path, rig),
        acceptance=load_acceptance(ROOT / "rigs" / "acceptance" / "paper_section6.yaml"),
        seed=campaign.seed, duration_s=RUN_S, wire_model=rig.wire_model,
        reproduce_prefix="wdpr-hil simulate", gain_set="designed_sampled")


def untimed(record):
    return {k: v for k, v in record.items() if k not in UNTIMED}


@pytest.fixture(scope="module")
def vision_campaign(tmp_path_factory):
    """The shipped campaign measured by vision: the drawn noise is the sensor's parameter."""
    return load_campaign(campaign_variant(tmp_path_factory.mktemp("vision"),
                                          {"sensor_mode: encoders": "sensor_mode: vision"}))


@pytest.mark.parametrize("trajectory_path, mode", [(PROGRAM, "encoders"), (PITCH, "encoders"),
                                                   (PITCH, "vision")])
def test_a_reused_worker_gives_the_records_of_a_fresh_one(rig, vision_campaign,
                                                          trajectory_path, mode):
    """Run 2 twice on one worker cache, other draws before, between and after, and once
    on a new cache: the same records; and the same criteria as a Diagram built for run
    2 alone by run_simulation (what `simulate --campaign-run 2` runs)."""
    campaign = vision_campaign if mode == "vision" else load_campaign(CAMPAIGN_PATH)
    inputs = inputs_for(rig, trajectory_path, campaign)
    drawn = {k: draw_parameters(campaign, rig, k) for k in range(4)}
    assert len({p["mass_kg"] for p in drawn.values()}) == 4     # four other plants
    cache = WorkerCache()
    records = {}
    for k in (0, 2, 1, 3, 2, 0):
        records.setdefault(k, []).append(run_member(inputs, k, drawn[k], cache=cache))
    assert cache.builds == 1         # one Diagram for every plant
    fresh = run_member(inputs, 2, drawn[2], cache=WorkerCache())
    assert fresh["status"] == "completed" and fresh["criteria"], fresh["error"]
    for k, runs in records.items():
        assert all(untimed(r) == untimed(runs[0]) for r in runs), k
    assert untimed(records[2][0]) == untimed(fresh)
    assert untimed(records[0][0]) != untimed(fresh)     # the draws do show in the records
    assert 0 < fresh["loop_wall_time_s"] < fresh["wall_time_s"]

    variation = plant_for(rig, drawn[2])
    aero = variation.aero_loading(aero_loading_for(rig, inputs.trajectory))
    assert (aero is not None) == (trajectory_path == PROGRAM)
    assert variation.period_jitter.active
    if mode == "vision":
        assert variation.plant_rig.sensor.position_noise_m > 0
    result = run_simulation(rig, inputs.gains, inputs.trajectory, RUN_S, inputs.acceptance,
                            rig.wire_model, external_wrench=None if aero is not None
                            else variation.external_wrench, aero=aero, progress=None,
                            plant_rig=variation.plant_rig,
                            period_jitter=variation.period_jitter)
    summary = summarize(result, rig, inputs.gains, inputs.trajectory, inputs.acceptance,
                        RUN_S, rig.wire_model)
    assert summary["criteria"] == fresh["criteria"]
    assert summary["pose_error_max"] == fresh["figures"]["pose_error_max"]


def test_a_built_diagram_takes_another_plant_from_its_context(rig):
    """The Context of a Diagram built for one plant, given another plant of the same
    structure, starts as a Diagram built for that one does (every discrete state and
    parameter); another structure is refused."""
    from drake_systems.simulation_diagram import build_simulation_diagram
    campaign = load_campaign(CAMPAIGN_PATH)
    inputs = inputs_for(rig, PROGRAM, campaign)
    first, second = (plant_for(rig, draw_parameters(campaign, rig, k)) for k in (0, 1))
    nominal = aero_loading_for(rig, inputs.trajectory)

    def built(variation):
        return build_simulation_diagram(rig, inputs.gains, inputs.trajectory,
                                        plant_rig=variation.plant_rig,
                                        period_jitter=variation.period_jitter,
                                        aero=variation.aero_loading(nominal))

    sd = built(first)
    context = sd.create_context(second.plant_rig, None, second.period_jitter,
                                second.aero_loading(nominal))
    expected = built(second).diagram.CreateDefaultContext()
    assert context.num_discrete_state_groups() == expected.num_discrete_state_groups()
    for i in range(expected.num_discrete_state_groups()):
        np.testing.assert_array_equal(context.get_discrete_state(i).value(),
                                      expected.get_discrete_state(i).value())
    assert context.num_numeric_parameter_groups() == expected.num_numeric_parameter_groups()
    for i in range(expected.num_numeric_parameter_groups()):
        np.testing.assert_array_equal(context.get_numeric_parameter(i).value(),
                                      expected.get_numeric_parameter(i).value())
    default = sd.diagram.CreateDefaultContext()     # the Diagram itself kept the first
    assert not np.array_equal(default.get_numeric_parameter(0).value(),
                              context.get_numeric_parameter(0).value())

    moved = dataclasses.replace(second.plant_rig, M0=2 * rig.M0)
    with pytest.raises(ValueError, match="M0"):
        sd.create_context(moved, None, second.period_jitter, second.aero_loading(nominal))
    with pytest.raises(ValueError, match="jitter"):
        sd.create_context(second.plant_rig, None, PeriodJitter(), second.aero_loading(nominal))
    with pytest.raises(ValueError, match="aerodynamic"):
        sd.create_context(second.plant_rig, np.zeros(6), second.period_jitter, None)


def test_the_check_of_shared_samples_is_the_check(rig):
    """The pre-flight check of a drawn plant from the worker's samples of the trajectory is
    the check computed from scratch; samples of another trajectory are refused."""
    campaign = load_campaign(CAMPAIGN_PATH)
    program = load_desired_motion(PROGRAM, rig)
    samples = sample_trajectory(rig, program, 6.0)
    for k in range(3):
        v = plant_for(rig, draw_parameters(campaign, rig, k))
        kwargs = dict(duration_s=6.0, aero_wrench_W=v.external_wrench,
                      aero_coefficient_scale=v.aero_coefficient_scale,
                      dynamic_pressure_scale=v.dynamic_pressure_scale)
        alone = check_trajectory(v.plant_rig, program, 10.0, **kwargs)
        shared = check_trajectory(v.plant_rig, program, 10.0, samples=samples, **kwargs)
        assert shared.to_dict(include_series=True) == alone.to_dict(include_series=True)
    with pytest.raises(ValueError, match="another trajectory"):
        check_trajectory(rig, load_desired_motion(PITCH, rig), 10.0, duration_s=6.0,
                         samples=samples)


def test_the_motor_speed_memo_is_the_function(rig):
    """The summary's theoretical motor speeds from the memo are exactly the function's, for
    the run it was computed of, a run that stopped early and another motion."""
    program = load_desired_motion(PROGRAM, rig)
    times = np.arange(0.0, 2.0, rig.period_s)
    desired = np.hstack(program.sample(times))
    memo = MotorSpeedMemo()
    for d in (desired, desired[:700], desired, desired[::-1].copy(), desired[:5]):
        np.testing.assert_array_equal(memo(rig, d), theoretical_motor_velocity(rig, d))
