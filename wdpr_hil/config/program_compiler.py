"""Compile a test program (:mod:`wdpr_hil.config.program_file`) against a rig's
``motion_limits`` into a :class:`wdpr_hil.config.motion_program.MotionProgram`.

Each segment becomes polynomial pieces of the pose (6 rows) and of the tunnel's dynamic
pressure q (1 row), starting where the segment before it ended, at rest:

* ``move``: a synchronised straight line in pose space, X = X0 + d s(t), with s a
  7-phase jerk-limited S-curve from 0 to 1 (cubic pieces) whose rate, acceleration and
  jerk limits are the lowest over the moving axes of limit_i / |d_i|: every axis arrives
  together, at rest, and none exceeds its limits.  With ``duration_s`` the cruise rate is
  lowered until the move takes that long (refused when even the fastest takes longer);
* ``hold``: a constant pose; its last ``window_s`` is a :class:`HoldPoint`'s window;
* ``sweep``: one attitude axis at the given constant rate, with jerk-limited blends
  into and out of it within the axis's acceleration and jerk limits (refused when the
  rate is above ``rate_max`` or the sweep is too short to reach it);
* ``oscillate``: ``A e(t) sin(2 pi f t)`` about the current pose with a quintic
  smoothstep fade in and out over ``fade_cycles`` periods, as quintic Hermite pieces
  within :data:`HERMITE_TOLERANCE_RAD` of the sine (C2 at every break; the bound is
  :func:`wdpr_hil.model.motion_profiles.hermite_error_bound`);
* ``wind``: the pose holds while q ramps (a quintic smoothstep) to its new value.

Every program starts at the rig's home pose at rest with q = 0; one that does not end at
home with q = 0 gets a wind-off ramp and a move home appended, and its description says so.
Every segment's pieces are then checked against the limits exactly (the extremes of the
polynomials, not samples): its peak rate, acceleration and jerk per axis, and its poses
against ``pose_min .. pose_max``.  What cannot be flown is a ConfigError naming the program
file, the segment (``segments[3] (oscillate).amplitude_deg``), the limit and the rig file.
"""

import dataclasses
import math

import numpy as np

from wdpr_hil.config.loading import ConfigError
from wdpr_hil.config.motion_program import HoldPoint, MotionProgram, ProgramSegment
from wdpr_hil.config.program_file import (ATTITUDE_AXES, SEGMENT_KINDS, Hold, Move,
                                          Oscillate, Sweep, Wind, segment_field)
from wdpr_hil.model import motion_profiles as mp
from wdpr_hil.model.kinematics import POSE_AXES

# Largest error of an oscillation's quintic Hermite pieces against its sine, rad.
HERMITE_TOLERANCE_RAD = 1e-9
# A peak within this relative amount of its limit respects it (the S-curve reaches its
# limits exactly, up to rounding).
LIMIT_RTOL = 1e-9
# Poses within this of the range's ends (m, rad), and a sweep's from_deg within this of
# where the program is (rad), count as there.
POSE_ATOL = 1e-12
_LIMITS = (("rate", "rate_max", 1), ("acceleration", "acceleration_max", 2),
           ("jerk", "jerk_max", 3))


def _amount(axis, value, order=0):
    """A pose quantity (derivative ``order``) in words with its unit, angles in deg and rad."""
    per = {0: "", 1: "/s", 2: "/s^2", 3: "/s^3"}[order]
    if axis < 3:
        return f"{value:.6g} m{per}"
    return f"{math.degrees(value):.6g} deg{per} ({value:.6g} rad{per})"


def _pose_words(pose, before):
    """The coordinates of ``pose`` that differ from ``before``, in words."""
    words = [f"{POSE_AXES[a]} {pose[a]:.6g} m" if a < 3 else
             f"{POSE_AXES[a]} {math.degrees(pose[a]):.6g} deg"
             for a in range(6) if pose[a] != before[a]]
    return ", ".join(words) or "the same pose"


@dataclasses.dataclass
class _State:
    """Where the program is at the end of what has been compiled: rest is implied."""

    pose: np.ndarray
    dynamic_pressure_Pa: float
    t_s: float = 0.0


class _Compiler:
    """Compiles the segments one after the other (see the module docstring)."""

    def __init__(self, path, rig):
        self.path, self.rig, self.limits = str(path), rig, rig.motion_limits
        self.state = _State(np.array(rig.home_pose, dtype=float), 0.0)
        self.pose_pieces, self.pressure_pieces = [], []
        self.segments, self.holds = [], []
        self.hermite_error_bound = 0.0

    # ----------------------------------------------------------------- checks
    def _limit_name(self, name):
        return f"motion_limits.{name} of rig {self.rig.path}"

    def _refuse(self, field, problem):
        raise ConfigError(self.path, field, problem)

    def _check(self, pieces, field_of_axis):
        """Refuse pieces whose peak rate, acceleration or jerk exceeds the limits or whose
        poses leave pose_min .. pose_max; ``field_of_axis(axis, what)`` names the field
        to blame."""
        lim = self.limits
        for word, name, order in _LIMITS:
            low, high = mp.piece_extrema(pieces, order)
            peak = np.maximum(-low.min(axis=0), high.max(axis=0))
            limit = getattr(lim, name)
            over = np.flatnonzero(peak > limit * (1 + LIMIT_RTOL))
            if over.size:
                a = int(over[0])
                self._refuse(field_of_axis(a, word),
                             f"needs a peak {POSE_AXES[a]} {word} of {_amount(a, peak[a], order)}, "
                             f"above {self._limit_name(name)}: {_amount(a, limit[a], order)}")
        low, high = mp.piece_extrema(pieces, 0)
        low, high = low.min(axis=0), high.max(axis=0)
        for values, bound, name, side in ((low, lim.pose_min, "pose_min", "below"),
                                          (high, lim.pose_max, "pose_max", "above")):
            out = np.flatnonzero((values < bound - POSE_ATOL) if side == "below"
                                 else (values > bound + POSE_ATOL))
            if out.size:
                a = int(out[0])
                self._refuse(field_of_axis(a, "range"),
                             f"leaves the pose range: {POSE_AXES[a]} reaches "
                             f"{_amount(a, values[a])}, {side} {self._limit_name(name)}: "
                             f"{_amount(a, bound[a])}")

    # ----------------------------------------------------------------- output
    def _add(self, number, segment, pose_pieces, pressure_pieces, description,
             appended=False):
        """Record a compiled segment of ``pose_pieces.duration_s`` (None: it takes no time)."""
        start = self.state.t_s
        if pose_pieces is not None:
            self.pose_pieces.append(pose_pieces)
            self.pressure_pieces.append(pressure_pieces)
            self.state.t_s = start + pose_pieces.duration_s
        self.segments.append(ProgramSegment(number, SEGMENT_KINDS[type(segment)], start,
                                            self.state.t_s, description, appended))

    def _holding(self, duration_s):
        """(pose pieces, q pieces) of standing still for ``duration_s``, q unchanged."""
        return (mp.constant_pieces(self.state.pose, duration_s),
                mp.constant_pieces([self.state.dynamic_pressure_Pa], duration_s))

    # --------------------------------------------------------------- segments
    def move(self, number, segment):
        target = self.state.pose.copy()
        if segment.position_m is not None:
            target[:3] = segment.position_m
        if segment.attitude_deg is not None:
            target[3:] = np.radians(segment.attitude_deg)
        self._move_to(number, segment, target)

    def _move_to(self, number, segment, target, appended=False):
        here = self.state.pose
        delta = target - here

        def field(axis, what):
            if what == "range":
                return segment_field(number, segment,
                                     "position_m" if axis < 3 else "attitude_deg")
            return segment_field(number, segment, "duration_s")
        if not np.any(delta):
            if segment.duration_s is None:
                self._add(number, segment, None, None, "move to where it is: nothing to do",
                          appended)
            else:
                self._add(number, segment, *self._holding(segment.duration_s),
                          f"move to where it is: wait {segment.duration_s:g} s", appended)
            return
        lim = self.limits
        rate, acceleration, jerk = mp.path_limits(delta, lim.rate_max, lim.acceleration_max,
                                                  lim.jerk_max)
        if segment.duration_s is None:
            profile = mp.s_curve(1.0, rate, acceleration, jerk)
        else:
            profile = mp.s_curve_with_duration(1.0, segment.duration_s, rate, acceleration, jerk)
            if profile is None:
                self._refuse(field(0, "rate"),
                             self._too_short(delta, segment.duration_s,
                                             mp.s_curve(1.0, rate, acceleration, jerk)))
        pieces = mp.straight_line(here, delta, mp.s_curve_pieces(profile))
        self._check(pieces, field)
        words = ("home" if np.array_equal(target, self.rig.home_pose)
                 else "to " + _pose_words(target, here))
        self.state.pose = target
        self._add(number, segment, pieces,
                  mp.constant_pieces([self.state.dynamic_pressure_Pa], pieces.duration_s),
                  f"move {words} in {pieces.duration_s:.4g} s", appended)

    def _too_short(self, delta, duration_s, fastest):
        """Why a move of ``delta`` (6,) in ``duration_s`` (s) cannot be flown, naming the
        limit: the rate_max of the axis whose mean rate |delta_i| / duration_s is the
        largest fraction of its limit when that mean is above it (no profile then fits),
        else acceleration_max and jerk_max, which make the ``fastest`` profile (SCurve
        of the path parameter) take longer than ``duration_s``."""
        lim = self.limits
        mean_rate = np.abs(delta) / duration_s
        a = int(np.argmax(mean_rate / lim.rate_max))
        slowest = (f"within rate_max, acceleration_max and jerk_max it takes at least "
                   f"{fastest.duration_s:.6g} s")
        if mean_rate[a] > lim.rate_max[a]:
            return (f"a move of {_amount(a, abs(delta[a]))} of {POSE_AXES[a]} in "
                    f"{duration_s:g} s needs a mean {POSE_AXES[a]} rate of "
                    f"{_amount(a, mean_rate[a], 1)}, above {self._limit_name('rate_max')}: "
                    f"{_amount(a, lim.rate_max[a], 1)} ({slowest})")
        return (f"a move of {duration_s:g} s needs more acceleration or jerk than "
                f"{self._limit_name('acceleration_max')} and jerk_max allow ({slowest})")

    def hold(self, number, segment):
        pose, pressure = self._holding(segment.duration_s)
        self._add(number, segment, pose, pressure, f"hold {segment.duration_s:g} s, "
                                                   f"averaging over the last {segment.window_s:g} s")
        end = self.state.t_s
        self.holds.append(HoldPoint(len(self.holds), number, end - segment.duration_s, end,
                                    end - segment.window_s, end, self.state.pose.copy(),
                                    self.state.dynamic_pressure_Pa))

    def sweep(self, number, segment):
        axis = ATTITUDE_AXES[segment.axis]
        here = self.state.pose

        def field(name):
            return segment_field(number, segment, name)
        if segment.from_deg is not None and abs(math.radians(segment.from_deg)
                                                - here[axis]) > POSE_ATOL:
            self._refuse(field("from_deg"),
                         f"the sweep starts at {segment.from_deg:g} deg but the program is at "
                         f"{segment.axis} {math.degrees(here[axis]):.6g} deg there")
        lim = self.limits
        rate = math.radians(segment.rate_deg_s)
        if rate > lim.rate_max[axis] * (1 + LIMIT_RTOL):
            self._refuse(field("rate_deg_s"),
                         f"{segment.rate_deg_s:g} deg/s is above {self._limit_name('rate_max')}"
                         f": {_amount(axis, lim.rate_max[axis], 1)}")
        distance = math.radians(segment.to_deg) - here[axis]
        if distance == 0:
            self._refuse(field("to_deg"), f"the program is at {segment.axis} "
                                          f"{segment.to_deg:g} deg already: nothing to sweep")
        blends = mp.blend_distance(rate, lim.acceleration_max[axis], lim.jerk_max[axis])
        profile = mp.s_curve(abs(distance), rate, lim.acceleration_max[axis],
                             lim.jerk_max[axis])
        if profile.cruise_s == 0:
            self._refuse(field("rate_deg_s"),
                         f"a sweep of {math.degrees(abs(distance)):.6g} deg never reaches "
                         f"{segment.rate_deg_s:g} deg/s: the blends into and out of the rate "
                         f"need {math.degrees(blends):.6g} deg within "
                         f"{self._limit_name('acceleration_max')} and jerk_max")
        delta = np.zeros(6)
        delta[axis] = distance
        pieces = mp.straight_line(here, delta, mp.s_curve_pieces(profile))
        self._check(pieces, lambda a, what: field("to_deg" if what == "range" else "rate_deg_s"))
        start_deg = math.degrees(here[axis])
        self.state.pose = here.copy()
        self.state.pose[axis] = math.radians(segment.to_deg)
        self._add(number, segment, pieces,
                  mp.constant_pieces([self.state.dynamic_pressure_Pa], pieces.duration_s),
                  f"sweep {segment.axis} {start_deg:.6g} -> {segment.to_deg:g} deg at "
                  f"{segment.rate_deg_s:g} deg/s ({profile.cruise_s:.4g} s at the rate, "
                  f"{pieces.duration_s:.4g} s in all)")

    def oscillate(self, number, segment):
        axis = ATTITUDE_AXES[segment.axis]
        sine, bound = mp.faded_sine_pieces(math.radians(segment.amplitude_deg),
                                           segment.frequency_hz, segment.cycles,
                                           segment.fade_cycles, HERMITE_TOLERANCE_RAD)
        delta = np.zeros(6)
        delta[axis] = 1.0
        pieces = mp.straight_line(self.state.pose, delta, sine)
        self._check(pieces, lambda a, what: segment_field(number, segment, "amplitude_deg"))
        self.hermite_error_bound = max(self.hermite_error_bound, bound)
        self._add(number, segment, pieces,
                  mp.constant_pieces([self.state.dynamic_pressure_Pa], pieces.duration_s),
                  f"oscillate {segment.axis} +-{segment.amplitude_deg:g} deg at "
                  f"{segment.frequency_hz:g} Hz about {math.degrees(self.state.pose[axis]):.6g}"
                  f" deg, {segment.cycles:g} cycles with fades of {segment.fade_cycles:g} "
                  f"({len(pieces.durations)} quintic pieces, error <= {bound:.2g} rad)")

    def wind(self, number, segment, appended=False):
        before, after = self.state.dynamic_pressure_Pa, float(segment.dynamic_pressure_Pa)
        pose = mp.constant_pieces(self.state.pose, segment.ramp_s)
        self.state.dynamic_pressure_Pa = after
        words = (f"wind off over {segment.ramp_s:g} s" if after == 0 else
                 f"wind to q = {after:g} Pa over {segment.ramp_s:g} s")
        self._add(number, segment, pose, mp.smoothstep_pieces(before, after, segment.ramp_s),
                  words + f" (from {before:g} Pa)", appended)

    def segment(self, number, segment):
        {Move: self.move, Hold: self.hold, Sweep: self.sweep, Oscillate: self.oscillate,
         Wind: self.wind}[type(segment)](number, segment)

    # ------------------------------------------------------------------ ending
    def end_at_home_with_wind_off(self, wind_off_ramp_s):
        """Append a wind-off ramp and a move home where the program ends elsewhere; the
        notes (str) to add to its description, empty when nothing was appended."""
        notes = []
        number = len(self.segments)
        if self.state.dynamic_pressure_Pa != 0:
            source = ("its wind_off_ramp_s" if wind_off_ramp_s is not None else
                      self._limit_name("wind_off_ramp_s"))
            ramp = (wind_off_ramp_s if wind_off_ramp_s is not None
                    else self.limits.wind_off_ramp_s)
            self.wind(number, Wind(0.0, ramp), appended=True)
            notes.append(f"segments[{number}] (wind): wind off over {ramp:g} s ({source})")
            number += 1
        if not np.allclose(self.state.pose, self.rig.home_pose, rtol=0, atol=POSE_ATOL):
            self._move_to(number, Move(), np.array(self.rig.home_pose, dtype=float),
                          appended=True)
            notes.append(f"segments[{number}] (move): {self.segments[-1].description}")
        if not notes:
            return ""
        return ("The program did not end at home with the wind off; the compiler appended "
                + "; ".join(notes) + ".")


def compile_program(path, config, rig):
    """Compile a program file's contents for ``rig``.

    Parameters
    ----------
    path : str or os.PathLike, the program file (named in errors and kept)
    config : wdpr_hil.config.program_file.ProgramConfig, as :func:`read_program` gives it
    rig : wdpr_hil.config.rig.Rig, with a ``motion_limits`` section

    Returns
    -------
    MotionProgram

    Raises
    ------
    ConfigError
        The rig has no motion_limits (naming the rig file and the section); or a segment
        cannot be flown within them (naming the program file, the segment and the limit).
    """
    if rig.motion_limits is None:
        raise ConfigError(rig.path, "motion_limits",
                          f"missing: the rig file has no motion_limits section, which the test "
                          f"program {path} needs (rate_max, acceleration_max, jerk_max, "
                          f"pose_min, pose_max, wind_off_ramp_s; see rigs/wind_tunnel_8w.yaml)")
    compiler = _Compiler(path, rig)
    for number, segment in enumerate(config.segments):
        compiler.segment(number, segment)
    notes = compiler.end_at_home_with_wind_off(config.wind_off_ramp_s)
    if not compiler.pose_pieces:
        raise ConfigError(path, "segments", "the program takes no time (every segment is a "
                                            "move to where it already is)")
    description = " ".join(part for part in (config.description.strip(), notes) if part)
    return MotionProgram(path=str(path), name=config.name, description=description,
                         rig_path=rig.path, pose_pieces=mp.concatenate(compiler.pose_pieces),
                         pressure_pieces=mp.concatenate(compiler.pressure_pieces),
                         segments=tuple(compiler.segments), holds=tuple(compiler.holds),
                         hermite_error_bound=compiler.hermite_error_bound)
