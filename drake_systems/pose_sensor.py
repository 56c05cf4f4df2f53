"""PoseSensor: the vision measurement of pose and pose rate (and the ideal one)."""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import Multiplexer

from drake_systems.rig_structure import require_same_structure

from drake_systems.vision_filter import vision_tracking_filter


def sensor_is_ideal(sensor_config):
    """Whether the rig's ``sensor`` section gives the true pose and rate as they are:
    ``ideal`` mode without latency, or a ``vision`` mode with neither noise nor latency
    (the tracking filter aside)."""
    c = sensor_config
    noiseless = c.mode == "ideal" or (c.position_noise_m == 0 and c.attitude_noise_rad == 0)
    return noiseless and int(c.latency_periods) == 0


class PoseSensor(LeafSystem):
    """Pose and pose rate with optional white noise and whole-period latency.

    Ideal by default (rig ``sensor`` section all zero): output = input.  The
    noise of sample k is drawn from a generator seeded with (seed, k), so a
    run is reproducible and independent of how often the port is evaluated;
    the rate noise is the difference of consecutive pose noises over the
    period, as differentiating a noisy pose would give.

    Input ports
    -----------
    pose : (6,) m, rad
    pose_rate : (6,) m/s, rad/s

    Output ports
    ------------
    measured_state : (12,) [X; X_dot] as measured

    Parameters in the Context: the noise's standard deviations and seed are a numeric
    parameter [sigma (6) m and rad; seed] (default: ``sensor_config``'s;
    :meth:`set_sensor` sets a drawn plant's); the latency is the system's structure.
    """

    def __init__(self, sensor_config, period_s):
        super().__init__()
        c = sensor_config
        self._config = c
        self._period = period_s
        self._latency = int(c.latency_periods)
        self._noise_index = self.DeclareNumericParameter(BasicVector(_noise_vector(c)))
        self._recent_noise = {}   # (seed, k) -> unit noise of sample k (see _noise)
        self.pose_input = self.DeclareVectorInputPort("pose", 6)
        self.pose_rate_input = self.DeclareVectorInputPort("pose_rate", 6)
        tickets = {self.pose_input.ticket(), self.pose_rate_input.ticket(), self.time_ticket()}
        if self._latency > 0:
            self._buffer_index = self.DeclareDiscreteState(np.full(12 * self._latency, np.nan))
            tickets.add(self.discrete_state_ticket(self._buffer_index))
            self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._shift_buffer)
        self.measured_state_output = self.DeclareVectorOutputPort(
            "measured_state", 12, self._calc_measured_state, prerequisites_of_calc=tickets)

    def set_sensor(self, context, sensor_config):
        """Put the noise of ``sensor_config`` (a drawn plant's ``sensor``: its standard
        deviations and seed) into ``context`` (this system's), and its latency buffer
        back to its start.

        Raises
        ------
        ValueError
            ``sensor_config`` differs from the built one in more than the noise and seed.
        """
        require_same_structure(self._config, sensor_config, _NOISE_FIELDS, "PoseSensor")
        context.get_mutable_numeric_parameter(self._noise_index).SetFromVector(
            _noise_vector(sensor_config))
        if self._latency > 0:
            context.get_mutable_discrete_state(self._buffer_index).SetFromVector(
                np.full(12 * self._latency, np.nan))

    def _noise(self, k, sigma, seed):
        """Pose noise (6,) m, rad of sample k, a pure function of (seed, k) times the
        standard deviations ``sigma`` (6,).  The last two samples' unit noises are
        memoised by (seed, k) (a cache, not state: each period needs the noise of k and
        of k - 1, and the next period the noise of k again)."""
        if k < 0:
            return np.zeros(6)
        unit = self._recent_noise.get((seed, k))
        if unit is None:
            unit = np.random.default_rng([seed, k]).normal(0.0, 1.0, 6)
            self._recent_noise = {key: v for key, v in self._recent_noise.items()
                                  if key == (seed, k - 1)}
            self._recent_noise[(seed, k)] = unit
        return unit * sigma

    def _true_state(self, context):
        return np.concatenate([self.pose_input.Eval(context), self.pose_rate_input.Eval(context)])

    def _calc_measured_state(self, context, output):
        k = int(round(context.get_time() / self._period))
        y = self._true_state(context)
        if self._latency > 0:
            oldest = context.get_discrete_state().value(self._buffer_index)[:12]
            if np.all(np.isfinite(oldest)):
                y = oldest.copy()
            k -= self._latency
        noise = context.get_numeric_parameter(self._noise_index).value()
        sigma = noise[:6]
        if np.any(sigma > 0):
            seed = int(noise[6])
            n_k, n_prev = self._noise(k, sigma, seed), self._noise(k - 1, sigma, seed)
            y[:6] += n_k
            y[6:] += (n_k - n_prev) / self._period
        output.SetFromVector(y)

    def _shift_buffer(self, context, discrete_state):
        buf = context.get_discrete_state().value(self._buffer_index)
        discrete_state.set_value(self._buffer_index,
                                 np.concatenate([buf[12:], self._true_state(context)]))


# The fields of a rig's ``sensor`` section that are PoseSensor's numeric parameter.
_NOISE_FIELDS = ("position_noise_m", "attitude_noise_rad", "seed")


def _noise_vector(sensor_config):
    """PoseSensor's numeric parameter of a ``sensor`` section: [sigma (6); seed], the
    position noise's m three times, the attitude noise's rad three times."""
    c = sensor_config
    if not 0 <= int(c.seed) < 2 ** 53:   # a float64 holds every integer below 2^53
        raise ValueError(f"sensor noise seed must be in [0, 2^53), got {c.seed}")
    return np.array([c.position_noise_m] * 3 + [c.attitude_noise_rad] * 3 + [float(c.seed)],
                    dtype=float)


@dataclasses.dataclass
class PoseSensorPorts:
    """The ports of the pose sensor in a Diagram, whichever system implements it."""

    pose_input: object            # (6,) m, rad
    pose_rate_input: object       # (6,) m/s, rad/s
    measured_state_output: object  # (12,) [X; X_dot] as the controller gets it


def add_pose_sensor(builder, sensor_config, period_s, initial_pose=None, name="pose_sensor"):
    """Add the ``ideal`` or ``vision`` pose sensor of ``sensor_config`` (a rig's
    ``sensor`` section; the ``encoders`` mode is
    :class:`drake_systems.encoder_pose_sensor.EncoderPoseSensor`).

    The true pose and rate without noise or latency only stack: a C++ ``Multiplexer``
    does that with no Python call in the loop.  Otherwise :class:`PoseSensor` (in
    ``ideal`` mode with the noise left out).  In ``vision`` mode the measurement goes
    through the tracking filter (:func:`drake_systems.vision_filter.vision_tracking_filter`,
    at the rig's ``vision_filter_bandwidth_rad_s``, starting at ``initial_pose``) before
    the controller: a controller fed by vision filters it by design.
    Returns :class:`PoseSensorPorts`.
    """
    config = sensor_config
    if config.mode == "ideal":
        config = dataclasses.replace(config, position_noise_m=0.0, attitude_noise_rad=0.0)
    if sensor_is_ideal(config):
        mux = builder.AddNamedSystem(name, Multiplexer([6, 6]))
        # Drake names the mux's ports u0, u1 (inputs) and y0 (output)
        ports = PoseSensorPorts(mux.GetInputPort("u0"), mux.GetInputPort("u1"),
                                mux.GetOutputPort("y0"))
    else:
        sensor = builder.AddNamedSystem(name, PoseSensor(config, period_s))
        ports = PoseSensorPorts(sensor.pose_input, sensor.pose_rate_input,
                                sensor.measured_state_output)
    if config.mode != "vision":
        return ports
    tracker = builder.AddNamedSystem(f"{name}_filter", vision_tracking_filter(
        config.vision_filter_bandwidth_rad_s, period_s, initial_pose))
    builder.Connect(ports.measured_state_output, tracker.get_input_port())
    return dataclasses.replace(ports, measured_state_output=tracker.get_output_port())
