"""Wind-tunnel test programs: the schema of ``rigs/programs/*.yaml``.

A program is what a lab runs in the tunnel: a list of segments, each a mapping with a
type tag, flown one after the other from the rig's home pose at rest with the wind off::

    segments:
      - !Wind {dynamic_pressure_Pa: 150.0, ramp_s: 5.0}
      - !Move {attitude_deg: [0.0, -10.0, 0.0]}
      - !Hold {duration_s: 2.0, window_s: 1.0}
      - !Sweep {axis: pitch, to_deg: 20.0, rate_deg_s: 1.0}
      - !Oscillate {axis: pitch, amplitude_deg: 3.0, frequency_hz: 1.0, cycles: 10,
                    fade_cycles: 2}

Angles are in degrees in the file, as a lab writes them (converted to rad when the
program is compiled, :mod:`wdpr_hil.config.program_compiler`); units are in the field
names.  Segments are numbered from 0, as in the field names of errors
(``segments[3] (oscillate).amplitude_deg``).  :func:`read_program` checks what the file
alone decides (types, signs, axis names, a window longer than its hold); whether the rig
can fly it is the compiler's to say.
"""

import dataclasses
import math
import typing

from wdpr_hil.config.loading import ConfigError, load_typed, require_shape

# The axes a sweep or an oscillation turns about (an index into the pose X).
ATTITUDE_AXES = {"roll": 3, "pitch": 4, "yaw": 5}


@dataclasses.dataclass
class Move:
    # Position to move to, (x, y, z) of P in W, m (omit: keep the current position).
    position_m: typing.Optional[list[float]] = None
    # Attitude to move to, (roll, pitch, yaw), deg (omit: keep the current attitude).
    attitude_deg: typing.Optional[list[float]] = None
    # Time the move takes, s (omit: the fastest jerk-limited move within the rig's
    # motion_limits).
    duration_s: typing.Optional[float] = None

    OPTIONAL_FIELDS: typing.ClassVar = ("position_m", "attitude_deg", "duration_s")


@dataclasses.dataclass
class Hold:
    # Time the pose is held, s.
    duration_s: float = 0.0
    # The balance averages over the last window_s of the hold, s (0 < window_s <= duration_s).
    window_s: float = 0.0


@dataclasses.dataclass
class Sweep:
    # The attitude axis swept: roll, pitch or yaw.
    axis: str = ""
    # Angle the sweep starts from, deg (omit: where the program is; if given it must be
    # where the program is).
    from_deg: typing.Optional[float] = None
    # Angle the sweep ends at, deg.
    to_deg: float = 0.0
    # Constant rate between the jerk-limited blends into and out of it, deg/s (> 0; the
    # direction follows from to_deg).
    rate_deg_s: float = 0.0

    OPTIONAL_FIELDS: typing.ClassVar = ("from_deg",)


@dataclasses.dataclass
class Oscillate:
    # The attitude axis: roll, pitch or yaw.
    axis: str = ""
    # Amplitude of the sine about the current pose, deg (> 0).
    amplitude_deg: float = 0.0
    # Frequency of the sine, Hz (> 0).
    frequency_hz: float = 0.0
    # Periods of the sine, fades included (> 0).
    cycles: float = 0.0
    # Periods over which the amplitude fades in at the start and out at the end (a quintic
    # smoothstep envelope; > 0 and at most half of cycles).
    fade_cycles: float = 0.0


@dataclasses.dataclass
class Wind:
    # Dynamic pressure q = rho V^2 / 2 the tunnel ramps to, Pa (0: wind off).
    dynamic_pressure_Pa: float = 0.0
    # Time of the ramp (a quintic smoothstep of q), s (> 0); the pose holds meanwhile.
    ramp_s: float = 0.0


# One segment of a program: a mapping tagged with one of these classes' names.
Segment = typing.Union[Move, Hold, Sweep, Oscillate, Wind]
# The kind of each segment class, as the segment table and errors name it.
SEGMENT_KINDS = {Move: "move", Hold: "hold", Sweep: "sweep", Oscillate: "oscillate",
                 Wind: "wind"}


@dataclasses.dataclass
class ProgramConfig:
    # Name of the program.
    name: str = ""
    # What the program is for; the compiled program's description adds what the compiler
    # appended (a wind-off ramp, the move home).
    description: str = ""
    # Time over which the wind is brought off when the program ends with it on, s (omit:
    # the rig's motion_limits.wind_off_ramp_s).
    wind_off_ramp_s: typing.Optional[float] = None
    # The segments, flown in order from the home pose at rest with the wind off.
    segments: list[Segment] = dataclasses.field(default_factory=list)

    OPTIONAL_FIELDS: typing.ClassVar = ("description", "wind_off_ramp_s")


def segment_field(number, segment, field=None):
    """The field name of a segment in errors: ``segments[3] (oscillate).amplitude_deg``."""
    name = f"segments[{number}] ({SEGMENT_KINDS[type(segment)]})"
    return name if field is None else f"{name}.{field}"


def _positive(path, field, value, allow_zero=False):
    """``value`` as float if finite and > 0 (>= 0), else ConfigError naming ``field``."""
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ConfigError(path, field, f"must be finite and {'>= 0' if allow_zero else '> 0'}, "
                                       f"got {v}")
    return v


def _finite(path, field, value):
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(path, field, f"must be finite, got {v}")
    return v


def _axis(path, field, name):
    if name not in ATTITUDE_AXES:
        raise ConfigError(path, field, f"unknown axis {name!r}: sweeps and oscillations turn "
                                       f"about one of {', '.join(ATTITUDE_AXES)}")
    return ATTITUDE_AXES[name]


def _check_segment(path, number, segment):
    """Raise ConfigError for what a segment's own fields rule out."""
    def field(name):
        return segment_field(number, segment, name)
    if isinstance(segment, Move):
        if segment.position_m is None and segment.attitude_deg is None:
            raise ConfigError(path, segment_field(number, segment),
                              "give position_m, attitude_deg or both")
        if segment.position_m is not None:
            require_shape(path, field("position_m"), segment.position_m, (3,))
        if segment.attitude_deg is not None:
            require_shape(path, field("attitude_deg"), segment.attitude_deg, (3,))
        if segment.duration_s is not None:
            _positive(path, field("duration_s"), segment.duration_s)
    elif isinstance(segment, Hold):
        duration = _positive(path, field("duration_s"), segment.duration_s)
        window = _positive(path, field("window_s"), segment.window_s)
        if window > duration:
            raise ConfigError(path, field("window_s"), f"the averaging window of {window:g} s "
                                                       f"is longer than its hold, {duration:g} s")
    elif isinstance(segment, Sweep):
        _axis(path, field("axis"), segment.axis)
        if segment.from_deg is not None:
            _finite(path, field("from_deg"), segment.from_deg)
        _finite(path, field("to_deg"), segment.to_deg)
        _positive(path, field("rate_deg_s"), segment.rate_deg_s)
    elif isinstance(segment, Oscillate):
        _axis(path, field("axis"), segment.axis)
        _positive(path, field("amplitude_deg"), segment.amplitude_deg)
        _positive(path, field("frequency_hz"), segment.frequency_hz)
        cycles = _positive(path, field("cycles"), segment.cycles)
        fade = _positive(path, field("fade_cycles"), segment.fade_cycles)
        if 2 * fade > cycles:
            raise ConfigError(path, field("fade_cycles"), f"fades of {fade:g} periods in and "
                                                          f"out do not fit in {cycles:g} cycles")
    elif isinstance(segment, Wind):
        _positive(path, field("dynamic_pressure_Pa"), segment.dynamic_pressure_Pa,
                  allow_zero=True)
        _positive(path, field("ramp_s"), segment.ramp_s)


def read_program(path) -> ProgramConfig:
    """Load a program file and check what the file alone decides.

    Raises
    ------
    ConfigError
        Naming the file and the field (``segments[2] (hold).window_s``): a missing or
        unknown field or tag, a wrong type, a negative or zero duration, rate, amplitude,
        frequency or cycle count, a negative dynamic pressure, an axis that is not roll,
        pitch or yaw, a window longer than its hold, fades longer than their oscillation,
        a move that names no target, or no segments at all.
    """
    config = load_typed(path, ProgramConfig)
    if not config.segments:
        raise ConfigError(path, "segments", "a program needs at least one segment")
    if config.wind_off_ramp_s is not None:
        _positive(path, "wind_off_ramp_s", config.wind_off_ramp_s)
    for number, segment in enumerate(config.segments):
        _check_segment(path, number, segment)
    return config
