"""Wind-tunnel test programs (``rigs/programs/*.yaml``): compilation into a C2 piecewise
polynomial within the rig's ``motion_limits``, the errors a bad program gives, Drake's
``TrajectorySource`` against the segments' analytic values, pickling, the sine files
beside them, and every ``--trajectory`` command taking a program.

Only the short test program (tests/programs/short_program.yaml) is simulated, for less
than 2 s; the bundled programs (22-49 s) are compiled and sampled, never simulated here.
"""

import dataclasses
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from drake_systems.simulation_diagram import desired_state_source
from drake_systems.trajectory_source import DesiredTrajectorySource
from wdpr_hil import defaults
from wdpr_hil.cli import app
from wdpr_hil.config.desired_motion import desired_motion_kind, load_desired_motion
from wdpr_hil.config.loading import ConfigError, load_raw
from wdpr_hil.config.motion_program import MotionProgram
from wdpr_hil.config.program_file import (ATTITUDE_AXES, SEGMENT_KINDS, Hold, Move,
                                          Oscillate, Sweep, Wind, read_program)
from wdpr_hil.config.rig import load_rig
from wdpr_hil.config.trajectory import Trajectory, load_trajectory

ROOT = Path(__file__).resolve().parents[1]
BUNDLED_PROGRAMS = sorted((ROOT / "rigs" / "programs").glob("*.yaml"))
SINE_FILES = sorted((ROOT / "rigs" / "trajectories").glob("*.yaml"))
TEST_PROGRAMS = ROOT / "tests" / "programs"
SHORT = TEST_PROGRAMS / "short_program.yaml"
# The shipped rig and every rig of tests/rigs/ whose file has a motion_limits section.
RIG_FILES = [ROOT / "rigs" / "wind_tunnel_8w.yaml"] + [
    p for p in sorted((ROOT / "tests" / "rigs").glob("*.yaml")) if "motion_limits" in load_raw(p)]

# --- tolerances ---------------------------------------------------------------------
# A jump at a join, as a fraction of the scale of that derivative (the pose range
# pose_max - pose_min for the value, rate_max for the first derivative,
# acceleration_max for the second).  float64 evaluation of the quintic pieces (none
# shorter than ~20 ms) rounds at ~1e-13 of these scales; a wrong coefficient or a
# missing blend jumps by the order of the limit itself.
JOIN_RTOL = 1e-10
# Sampled peaks against the limits, relative: the S-curves reach their rate,
# acceleration and jerk limits exactly by construction, so a sample may exceed one by
# rounding only (~1e-16 relative); any real excess is far above 1e-9.
LIMIT_RTOL = 1e-9
# A pose compared with the value the file gives (degrees converted to rad, summed
# durations), m and rad: a few ulps of O(1) numbers, 1e-8 of the paper's 0.05-deg bound.
POSE_ATOL = 1e-12
# Position along a sweep's cruise, rad: rounding, plus the compiler leaving out
# constant-acceleration phases shorter than 1e-9 s (motion_profiles.SLIVER_S), which moves
# the pose by at most rate_max x 1e-9 s = 1e-9 rad on the shipped rig.
SWEEP_POSITION_ATOL = 1e-9
# Run time of the simulation smoke test, s (the brief's limit: 2 s).
SMOKE_DURATION_S = 1.5


@pytest.fixture(scope="module")
def rigs():
    """The rigs with motion_limits, loaded once, by file."""
    return {p: load_rig(p) for p in RIG_FILES}


_COMPILED = {}


def compiled(path, rig):
    """The program ``path`` compiled for ``rig`` (cached over the module)."""
    key = (str(path), rig.path)
    if key not in _COMPILED:
        _COMPILED[key] = load_desired_motion(path, rig)
    return _COMPILED[key]


def _scales(limits):
    """(3, 6): the scale of value, first and second derivative for JOIN_RTOL."""
    return np.array([limits.pose_max - limits.pose_min, limits.rate_max,
                     limits.acceleration_max])


def _join_jumps(trajectory, highest=2):
    """(highest + 1, rows) largest |left limit - right limit| over the interior breaks
    of a Drake PiecewisePolynomial, of the value and its derivatives up to ``highest``:
    each segment's polynomial evaluated at its own end (local time h) against the next
    one's at its start (local time 0)."""
    breaks = np.asarray(trajectory.get_segment_times())
    rows = trajectory.rows()
    jumps = np.zeros((highest + 1, rows))
    for k in range(trajectory.get_number_of_segments() - 1):
        h = breaks[k + 1] - breaks[k]
        for r in range(rows):
            left, right = trajectory.getPolynomial(k, r, 0), trajectory.getPolynomial(k + 1, r, 0)
            for d in range(highest + 1):
                jumps[d, r] = max(jumps[d, r], abs(left.EvaluateUnivariate(h, d)
                                                   - right.EvaluateUnivariate(0.0, d)))
    return jumps


# ================================================================ compilation

@pytest.mark.parametrize("program_path", BUNDLED_PROGRAMS + [SHORT], ids=lambda p: p.stem)
@pytest.mark.parametrize("rig_path", RIG_FILES, ids=lambda p: p.stem)
def test_a_program_compiles_to_a_c2_polynomial_from_home_to_home_within_the_limits(
        rigs, rig_path, program_path):
    rig = rigs[rig_path]
    limits = rig.motion_limits
    program = compiled(program_path, rig)
    assert isinstance(program, MotionProgram)
    pose = program.pose
    assert pose.rows() == 6 and pose.start_time() == 0.0
    assert program.duration_s == pytest.approx(pose.end_time(), rel=1e-12)

    # C2 at every join: value, first and second derivative continuous
    scales = _scales(limits)
    jumps = _join_jumps(pose)
    for d in range(3):
        assert np.all(jumps[d] <= JOIN_RTOL * scales[d]), (d, jumps[d])
    q = program.dynamic_pressure_Pa
    q_peak = max([s.dynamic_pressure_Pa for s in read_program(program_path).segments
                  if isinstance(s, Wind)], default=0.0)
    q_peak = q_peak if q_peak > 0 else 1.0   # Pa: q is 0 throughout, any scale will do
    assert np.all(_join_jumps(q) <= JOIN_RTOL * q_peak)

    # starts and ends at home, at rest, with the wind off
    for t in (0.0, program.duration_s):
        X, Xd, Xdd = program.evaluate(t)
        assert_allclose(X, rig.home_pose, rtol=0, atol=POSE_ATOL)
        assert np.all(np.abs(Xd) <= JOIN_RTOL * scales[1]), Xd
        assert np.all(np.abs(Xdd) <= JOIN_RTOL * scales[2]), Xdd
        assert_allclose(q.value(t), 0.0, rtol=0, atol=JOIN_RTOL * q_peak)

    # within rate, acceleration and jerk limits and the pose range, on a dense sample
    # (every 1 ms, and every break, where the S-curves' phases change)
    times = np.union1d(np.arange(0.0, program.duration_s, 1e-3), pose.get_segment_times())
    for order, limit in ((1, limits.rate_max), (2, limits.acceleration_max),
                         (3, limits.jerk_max)):
        peak = np.abs(pose.derivative(order).vector_values(times)).max(axis=1)
        assert np.all(peak <= limit * (1 + LIMIT_RTOL)), (order, peak / limit)
    X = pose.vector_values(times)
    assert np.all(X.min(axis=1) >= limits.pose_min - POSE_ATOL)
    assert np.all(X.max(axis=1) <= limits.pose_max + POSE_ATOL)
    # the program's own exact range holds the sample
    low, high = program.pose_range()
    assert np.all(X.min(axis=1) >= low - POSE_ATOL) and np.all(X.max(axis=1) <= high + POSE_ATOL)


def test_the_bundled_programs_are_the_four_the_lab_runs():
    names = {p.stem for p in BUNDLED_PROGRAMS}
    assert {"alpha_sweep_pitch_pause", "alpha_sweep_continuous", "beta_sweep_pitch_pause",
            "forced_oscillation_pitch"} <= names
    assert len(RIG_FILES) >= 2, "no rig of tests/rigs/ has motion_limits"


def test_the_holds_of_a_pitch_pause_program_are_its_files_holds_at_its_angles(rigs):
    rig = rigs[RIG_FILES[0]]
    path = ROOT / "rigs" / "programs" / "alpha_sweep_pitch_pause.yaml"
    config, program = read_program(path), compiled(path, rig)
    holds = [(n, s) for n, s in enumerate(config.segments) if isinstance(s, Hold)]
    assert [h.segment for h in program.holds] == [n for n, _ in holds]
    for hold, (number, segment) in zip(program.holds, holds):
        move = config.segments[number - 1]
        assert isinstance(move, Move)
        assert_allclose(hold.pose[3:], np.radians(move.attitude_deg), rtol=0, atol=POSE_ATOL)
        assert hold.end_s - hold.start_s == pytest.approx(segment.duration_s, rel=1e-12)
        assert hold.window_end_s - hold.window_start_s == pytest.approx(segment.window_s,
                                                                        rel=1e-12)
        assert hold.window_end_s == hold.end_s
        X, _, _ = program.sample(np.linspace(hold.start_s, hold.end_s, 5))
        assert_allclose(X, np.tile(hold.pose, (5, 1)), rtol=0, atol=POSE_ATOL)


# ===================================================================== errors

def _only_segment(path, kind):
    """The number of the one segment of class ``kind`` in the program file ``path``."""
    numbers = [n for n, s in enumerate(read_program(path).segments) if isinstance(s, kind)]
    assert len(numbers) == 1, numbers
    return numbers[0]


# (file, the class of the segment it blames, the limit, the axis whose limit it is)
BAD_PROGRAMS = [("bad_move_rate.yaml", Move, "rate_max", "pitch"),
                ("bad_oscillate_range.yaml", Oscillate, "pose_max", "pitch")]


def _expected_words(rig, name, kind, limit, axis):
    """What the error must name: the file, the segment (number and kind), the limit (by
    its field of the rig file, the rig file, and its value in rad or rad/s)."""
    path = TEST_PROGRAMS / name
    number = _only_segment(path, kind)
    value = getattr(rig.motion_limits, limit)[ATTITUDE_AXES[axis]]
    unit = "rad/s" if limit == "rate_max" else "rad"
    return [str(path), f"segments[{number}] ({SEGMENT_KINDS[kind]})",
            f"motion_limits.{limit}", rig.path, f"{value:.6g} {unit}"]


@pytest.mark.parametrize("name, kind, limit, axis", BAD_PROGRAMS)
def test_a_program_the_rig_cannot_fly_names_the_file_the_segment_and_the_limit(
        rigs, name, kind, limit, axis):
    rig = rigs[RIG_FILES[0]]
    with pytest.raises(ConfigError) as refused:
        load_desired_motion(TEST_PROGRAMS / name, rig)
    for words in _expected_words(rig, name, kind, limit, axis):
        assert words in str(refused.value)


@pytest.mark.parametrize("name, kind, limit, axis", BAD_PROGRAMS)
def test_check_trajectory_exits_2_on_a_program_the_rig_cannot_fly(rigs, capsys, name, kind,
                                                                   limit, axis):
    rig = rigs[RIG_FILES[0]]   # check-trajectory's default rig
    assert Path(defaults.resolve_input("rig", defaults.DEFAULT_RIG)) == Path(rig.path)
    code = app.main(["check-trajectory", "--trajectory", str(TEST_PROGRAMS / name)])
    err = capsys.readouterr().err
    assert code == 2, err
    for words in _expected_words(rig, name, kind, limit, axis):
        assert words in err


# (segments of a program file, words the error must hold besides the file)
BAD_FIELDS = {
    "unknown kind": ("  - !Hold {duration_s: 0.5, window_s: 0.5}\n"
                     "  - !Spin {axis: pitch}\n", ["segments[1]", "!Spin", "!Move"]),
    "missing field": ("  - !Move {attitude_deg: [0.0, 2.0, 0.0]}\n"
                      "  - !Hold {duration_s: 0.5}\n", ["segments[1].window_s", "missing"]),
    "unknown field": ("  - !Move {attitude_deg: [0.0, 2.0, 0.0], speed_deg_s: 3.0}\n",
                      ["segments[0].speed_deg_s", "unknown field"]),
    "window longer than its hold": ("  - !Hold {duration_s: 0.5, window_s: 1.0}\n",
                                    ["segments[0] (hold).window_s"]),
    "unknown axis": ("  - !Sweep {axis: heave, to_deg: 3.0, rate_deg_s: 1.0}\n",
                     ["segments[0] (sweep).axis", "heave"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FIELDS))
def test_a_bad_field_of_a_program_file_names_the_file_and_the_field(tmp_path, capsys, case):
    segments, words = BAD_FIELDS[case]
    path = tmp_path / "bad_field.yaml"
    path.write_text(f"name: bad_field\nsegments:\n{segments}")
    with pytest.raises(ConfigError) as refused:
        read_program(path)
    for w in [str(path), *words]:
        assert w in str(refused.value)
    assert app.main(["check-trajectory", "--trajectory", str(path)]) == 2
    err = capsys.readouterr().err
    for w in [str(path), *words]:
        assert w in err


def test_a_rig_without_motion_limits_refuses_a_program_but_loads_a_sine(rigs):
    rig = dataclasses.replace(rigs[RIG_FILES[0]], motion_limits=None)
    with pytest.raises(ConfigError) as refused:
        load_desired_motion(SHORT, rig)
    assert rig.path in str(refused.value) and "motion_limits" in str(refused.value)
    assert isinstance(load_desired_motion(SINE_FILES[0], rig), Trajectory)


# ======================================================== TrajectorySource

def _pose_before(config, number, home_pose):
    """The commanded pose (6,) where segment ``number`` starts, from the file alone: moves
    set their position and attitude, sweeps their axis; the rest do not move."""
    pose = np.array(home_pose, dtype=float)
    for segment in config.segments[:number]:
        if isinstance(segment, Move):
            if segment.position_m is not None:
                pose[:3] = segment.position_m
            if segment.attitude_deg is not None:
                pose[3:] = np.radians(segment.attitude_deg)
        elif isinstance(segment, Sweep):
            pose[ATTITUDE_AXES[segment.axis]] = math.radians(segment.to_deg)
    return pose


def _first(config, kind):
    return next(n for n, s in enumerate(config.segments) if isinstance(s, kind))


@pytest.fixture(scope="module")
def short_source(rigs):
    """(rig, file contents, compiled program, desired(t) -> (X, X_dot, X_ddot)): the
    short program's desired state read from the output port of the source the
    simulation diagram uses, in a Diagram of its own."""
    rig = rigs[RIG_FILES[0]]
    program = compiled(SHORT, rig)
    source = desired_state_source(program)
    assert isinstance(source, TrajectorySource)   # Drake's C++ system, no Python per period
    builder = DiagramBuilder()
    builder.AddNamedSystem("trajectory", source)
    builder.ExportOutput(source.get_output_port(0), "desired_state")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    port = diagram.GetOutputPort("desired_state")
    assert port.size() == 18

    def desired(t):
        context.SetTime(float(t))
        y = port.Eval(context)
        return y[:6], y[6:12], y[12:]
    return rig, read_program(SHORT), program, desired


def _segment_row(program, number):
    return next(s for s in program.segments if s.number == number and not s.appended)


def _first_of(short_source, kind):
    """(the short program's first segment of class ``kind`` as the file gives it, its
    row of the segment table, the pose axis it turns, the pose where it starts)."""
    rig, config, program, _ = short_source
    number = _first(config, kind)
    segment = config.segments[number]
    return (segment, _segment_row(program, number), ATTITUDE_AXES[segment.axis],
            _pose_before(config, number, rig.home_pose))


def test_the_source_holds_a_holds_pose_at_rest(short_source):
    rig, config, program, desired = short_source
    number = _first(config, Hold)
    row = _segment_row(program, number)
    expected = _pose_before(config, number, rig.home_pose)
    for t in np.linspace(row.start_s, row.end_s, 7):
        X, Xd, Xdd = desired(t)
        assert_allclose(X, expected, rtol=0, atol=POSE_ATOL)
        assert_allclose(Xd, 0.0, rtol=0, atol=POSE_ATOL)
        assert_allclose(Xdd, 0.0, rtol=0, atol=POSE_ATOL)


def test_the_source_sweeps_at_the_files_constant_rate(short_source):
    rig, _, _, desired = short_source
    sweep, row, axis, before = _first_of(short_source, Sweep)
    start = before[axis] if sweep.from_deg is None else math.radians(sweep.from_deg)
    direction = math.copysign(1.0, math.radians(sweep.to_deg) - start)
    rate = math.radians(sweep.rate_deg_s)
    # the jerk-limited blend from rest to the rate within the axis's limits takes
    # rate/A + A/J when the acceleration limit is reached, else 2 sqrt(rate/J); it covers
    # rate x blend / 2 (its rate curve is symmetric about half the rate)
    A = rig.motion_limits.acceleration_max[axis]
    J = rig.motion_limits.jerk_max[axis]
    blend = rate / A + A / J if rate * J >= A * A else 2.0 * math.sqrt(rate / J)
    cruise_start, cruise_end = row.start_s + blend, row.end_s - blend
    assert cruise_end > cruise_start
    others = np.arange(6) != axis
    for t in np.linspace(cruise_start, cruise_end, 9)[1:-1]:
        X, Xd, Xdd = desired(t)
        assert_allclose(Xd[axis], direction * rate, rtol=LIMIT_RTOL)
        assert_allclose(Xdd[axis], 0.0, rtol=0, atol=JOIN_RTOL * A)
        assert_allclose(X[axis], start + direction * rate * (t - row.start_s - blend / 2),
                        rtol=0, atol=SWEEP_POSITION_ATOL)
        assert_allclose(X[others], before[others], rtol=0, atol=POSE_ATOL)
        assert_allclose(np.concatenate([Xd[others], Xdd[others]]), 0.0, rtol=0,
                        atol=POSE_ATOL)


def test_the_source_oscillates_with_the_files_amplitude_and_frequency(short_source):
    _, _, program, desired = short_source
    osc, row, axis, mean = _first_of(short_source, Oscillate)
    amplitude, omega = math.radians(osc.amplitude_deg), 2 * math.pi * osc.frequency_hz
    full_from = row.start_s + osc.fade_cycles / osc.frequency_hz
    full_to = row.start_s + (osc.cycles - osc.fade_cycles) / osc.frequency_hz
    assert full_to > full_from
    # Between the fades the pieces are quintic Hermite interpolants of A sin(omega t):
    # the error e and its first two derivatives vanish at both ends of a piece of length
    # h, so e^(k) has 6 - k zeros in it and e^(6) = f^(6), whence
    # |e^(k)| <= max|f^(6)| h^(6-k) / (6-k)! with max|f^(6)| = A omega^6.
    breaks = np.asarray(program.pose.get_segment_times())
    inside = breaks[(breaks >= full_from - 1e-9) & (breaks <= full_to + 1e-9)]
    h = np.diff(inside).max()
    bound = [amplitude * omega**6 * h ** (6 - k) / math.factorial(6 - k) + POSE_ATOL
             for k in range(3)]
    others = np.arange(6) != axis
    for t in np.linspace(full_from, full_to, 11)[1:-1]:
        X, Xd, Xdd = desired(t)
        phase = omega * (t - row.start_s)
        assert_allclose(X[axis], mean[axis] + amplitude * math.sin(phase), rtol=0,
                        atol=bound[0])
        assert_allclose(Xd[axis], amplitude * omega * math.cos(phase), rtol=0, atol=bound[1])
        assert_allclose(Xdd[axis], -amplitude * omega**2 * math.sin(phase), rtol=0,
                        atol=bound[2])
        assert_allclose(X[others], mean[others], rtol=0, atol=POSE_ATOL)
    # the bounds are tight enough to tell the amplitude and frequency apart
    assert bound[2] < 1e-3 * amplitude * omega**2


def test_the_source_gives_what_the_program_evaluates_between_and_after_the_segments(
        short_source):
    rig, _, program, desired = short_source
    for t in np.linspace(0.0, program.duration_s + 1.0, 61):
        for got, expected in zip(desired(t), program.evaluate(t)):
            # the same Drake polynomials (and derivatives) evaluated in C++ either way
            assert_allclose(got, expected, rtol=0, atol=POSE_ATOL)
    # a run longer than its program stays at home at rest (Drake clamps the time)
    X, Xd, Xdd = desired(program.duration_s + 1.0)
    assert_allclose(X, rig.home_pose, rtol=0, atol=POSE_ATOL)
    assert np.all(np.abs(Xd) <= JOIN_RTOL * rig.motion_limits.rate_max)
    assert np.all(np.abs(Xdd) <= JOIN_RTOL * rig.motion_limits.acceleration_max)


# ============================================================== pickling

def test_a_program_pickles_and_unpickles_with_the_same_values(rigs):
    program = compiled(SHORT, rigs[RIG_FILES[0]])
    times = np.linspace(0.0, program.duration_s, 97)
    before = program.sample(times)   # builds and caches the Drake polynomials
    q_before = program.dynamic_pressure_Pa.vector_values(times)
    clone = pickle.loads(pickle.dumps(program))
    # bit-identical arrays make the same polynomials, evaluated by the same code: equal
    for got, expected in zip(clone.sample(times), before):
        assert_array_equal(got, expected)
    assert_array_equal(clone.dynamic_pressure_Pa.vector_values(times), q_before)
    assert clone.segments == program.segments
    assert len(clone.holds) == len(program.holds)
    for got, expected in zip(clone.holds, program.holds):
        for field in dataclasses.fields(expected):
            assert_array_equal(getattr(got, field.name), getattr(expected, field.name))
    for field in ("path", "name", "description", "rig_path", "duration_s",
                  "hermite_error_bound"):
        assert getattr(clone, field) == getattr(program, field)
    assert isinstance(desired_state_source(clone), TrajectorySource)


# ======================================================== sine trajectories

@pytest.mark.parametrize("path", SINE_FILES, ids=lambda p: p.stem)
def test_a_sine_trajectory_file_loads_as_it_did(rigs, path):
    old, new = load_trajectory(path), load_desired_motion(path, rigs[RIG_FILES[0]])
    assert desired_motion_kind(path) == "sine"
    assert type(new) is Trajectory
    for field in ("offset", "amplitude", "omega", "phase", "ramp_s", "duration_s", "name",
                  "path"):
        assert_array_equal(getattr(new, field), getattr(old, field))
    times = np.linspace(0.0, old.duration_s, 41)
    for got, expected in zip(new.sample(times), old.sample(times)):
        assert_array_equal(got, expected)
    assert isinstance(desired_state_source(new), DesiredTrajectorySource)
    centre, amplitude = new.pose_centre_and_amplitude()
    assert_array_equal(centre, old.offset)
    assert_array_equal(amplitude, np.abs(old.amplitude))
    assert new.holds == ()


def test_a_bundled_name_finds_a_sine_or_a_program_and_no_name_is_both():
    bundled = defaults.bundled_dir()
    sines = {p.stem for p in (bundled / "trajectories").glob("*.yaml")}
    programs = {p.stem for p in (bundled / "programs").glob("*.yaml")}
    assert not sines & programs
    assert set(defaults.bundled_names("trajectory")) == sines | programs
    for name in sines:
        assert defaults.resolve_input("trajectory", name) == bundled / "trajectories" / f"{name}.yaml"
    for name in programs:
        assert defaults.resolve_input("trajectory", name) == bundled / "programs" / f"{name}.yaml"
        assert desired_motion_kind(defaults.resolve_input("trajectory", name)) == "program"


# ========================================================== the commands

PROGRAM = "alpha_sweep_pitch_pause"
# Each command that takes --trajectory, with the other options it requires.
TRAJECTORY_COMMANDS = {
    "check-trajectory": ["check-trajectory"],
    "tables build": ["tables", "build", "--rig", "wind_tunnel_8w"],
    "design-gains": ["design-gains", "--out", "g.yaml"],
    "design-observer": ["design-observer", "--rig", "wind_tunnel_8w", "--gains",
                        "designed_sampled", "--bandwidth-max", "30"],
    "simulate": ["simulate", "--out", "o"],
    "pitch-test": ["pitch-test", "--target", "sim", "--out", "o"],
    "campaign": ["campaign", "--samples", "1", "--out", "o"],
}


@pytest.mark.parametrize("command", sorted(TRAJECTORY_COMMANDS))
def test_every_trajectory_option_takes_a_bundled_program_name(command):
    args = app.build_parser().parse_args([*TRAJECTORY_COMMANDS[command],
                                          "--trajectory", PROGRAM])
    assert Path(args.trajectory) == defaults.bundled_dir() / "programs" / f"{PROGRAM}.yaml"


def test_check_trajectory_tables_and_design_gains_run_on_a_program(tmp_path, capsys):
    assert app.main(["check-trajectory", "--trajectory", str(SHORT)]) == 0
    assert "short_program" in capsys.readouterr().out
    table = tmp_path / "table.npz"
    assert app.main(["tables", "build", "--rig", "wind_tunnel_8w", "--trajectory", str(SHORT),
                     "--points", "3", "--out", str(table)]) == 0
    assert table.stat().st_size > 0
    gains = tmp_path / "gains.yaml"
    assert app.main(["design-gains", "--trajectory", str(SHORT), "--out", str(gains)]) == 0
    from wdpr_hil.config.gains import load_gains
    assert load_gains(gains).path == str(gains)
    capsys.readouterr()


class _Stop(Exception):
    """Raised by the stand-in for the campaign's scheduler, once it has its inputs."""


def test_campaign_hands_its_workers_a_program_that_pickles(tmp_path, monkeypatch):
    from wdpr_hil.runs import campaign as campaign_runs
    seen = []

    def inputs_only(inputs, *args, **kwargs):   # the Dask cluster is not started
        seen.extend(inputs)
        raise _Stop
    monkeypatch.setattr(campaign_runs, "run_campaign", inputs_only)
    with pytest.raises(_Stop):
        app.main(["campaign", "--trajectory", str(SHORT), "--samples", "1", "--quiet",
                  "--out", str(tmp_path / "c")])
    program = seen[0].trajectory
    assert isinstance(program, MotionProgram) and program.path == str(SHORT)
    clone = pickle.loads(pickle.dumps(seen[0]))   # as the workers receive it
    times = np.linspace(0.0, program.duration_s, 11)
    for got, expected in zip(clone.trajectory.sample(times), program.sample(times)):
        assert_array_equal(got, expected)


def test_simulate_flies_a_program(tmp_path, capsys):
    import json
    out = tmp_path / "run"
    code = app.main(["simulate", "--trajectory", str(SHORT), "--duration",
                     str(SMOKE_DURATION_S), "--out", str(out), "--no-report", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trajectory"] == str(SHORT)
    assert summary["simulated_s"] == pytest.approx(SMOKE_DURATION_S)
    assert not summary["diverged"]
    assert (out / "run.mcap").stat().st_size > 0
