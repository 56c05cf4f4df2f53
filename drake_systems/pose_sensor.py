"""PoseSensor: the vision measurement of pose and pose rate."""

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import Multiplexer


def sensor_is_ideal(sensor_config):
    """Whether the rig's ``sensor`` section asks for no noise and no latency."""
    c = sensor_config
    return (c.position_noise_m == 0 and c.attitude_noise_rad == 0
            and int(c.latency_periods) == 0)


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
    """

    def __init__(self, sensor_config, period_s):
        super().__init__()
        c = sensor_config
        self._period = period_s
        self._sigma = np.array([c.position_noise_m] * 3 + [c.attitude_noise_rad] * 3)
        self._seed = int(c.seed)
        self._latency = int(c.latency_periods)
        self._recent_noise = {}   # k -> noise of sample k (see _noise)
        self.pose_input = self.DeclareVectorInputPort("pose", 6)
        self.pose_rate_input = self.DeclareVectorInputPort("pose_rate", 6)
        tickets = {self.pose_input.ticket(), self.pose_rate_input.ticket(), self.time_ticket()}
        if self._latency > 0:
            self._buffer_index = self.DeclareDiscreteState(np.full(12 * self._latency, np.nan))
            tickets.add(self.discrete_state_ticket(self._buffer_index))
            self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._shift_buffer)
        self.measured_state_output = self.DeclareVectorOutputPort(
            "measured_state", 12, self._calc_measured_state, prerequisites_of_calc=tickets)

    def _noise(self, k):
        """Pose noise (6,) m, rad of sample k, a pure function of (seed, k).  The last
        two samples' noises are memoised (a cache, not state: each period needs the
        noise of k and of k - 1, and the next period the noise of k again)."""
        if not np.any(self._sigma > 0) or k < 0:
            return np.zeros(6)
        cached = self._recent_noise.get(k)
        if cached is None:
            cached = np.random.default_rng([self._seed, k]).normal(0.0, 1.0, 6) * self._sigma
            self._recent_noise = {j: v for j, v in self._recent_noise.items() if j == k - 1}
            self._recent_noise[k] = cached
        return cached.copy()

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
        if np.any(self._sigma > 0):
            n_k, n_prev = self._noise(k), self._noise(k - 1)
            y[:6] += n_k
            y[6:] += (n_k - n_prev) / self._period
        output.SetFromVector(y)

    def _shift_buffer(self, context, discrete_state):
        buf = context.get_discrete_state().value(self._buffer_index)
        discrete_state.set_value(self._buffer_index,
                                 np.concatenate([buf[12:], self._true_state(context)]))


@dataclasses.dataclass
class PoseSensorPorts:
    """The ports of the pose sensor in a Diagram, whichever system implements it."""

    pose_input: object            # (6,) m, rad
    pose_rate_input: object       # (6,) m/s, rad/s
    measured_state_output: object  # (12,) [X; X_dot] as measured


def add_pose_sensor(builder, sensor_config, period_s, name="pose_sensor"):
    """Add the pose sensor of ``sensor_config`` (a rig's ``sensor`` section).

    An ideal sensor (no noise, no latency) only stacks pose and pose rate: a C++
    ``Multiplexer`` does that with no Python call in the loop.  Otherwise
    :class:`PoseSensor`.  Returns :class:`PoseSensorPorts`.
    """
    if sensor_is_ideal(sensor_config):
        mux = builder.AddNamedSystem(name, Multiplexer([6, 6]))
        # Drake names the mux's ports u0, u1 (inputs) and y0 (output)
        return PoseSensorPorts(mux.GetInputPort("u0"), mux.GetInputPort("u1"),
                               mux.GetOutputPort("y0"))
    sensor = builder.AddNamedSystem(name, PoseSensor(sensor_config, period_s))
    return PoseSensorPorts(sensor.pose_input, sensor.pose_rate_input,
                           sensor.measured_state_output)
