"""``advance_with_checks``: one ``AdvanceTo`` with a Drake monitor doing the checks.

A small discrete-time diagram (a 1 kHz counter that also integrates a sine, logged)
stands in for the closed loop: fast, and with the same kinds of events (periodic
discrete updates, periodic publishes of a VectorLogSink).
"""

import io
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from wdpr_hil.errors import RunStopped
from wdpr_hil.runs.simulation import advance_with_checks

PERIOD_S = 1e-3


class _Counter(LeafSystem):
    """x[0] += 1 and x[1] += h sin(x[0] h) every period; raises ``fail`` at ``fail_at_s``."""

    def __init__(self, fail=None, fail_at_s=math.inf):
        super().__init__()
        self._fail, self._fail_at_s = fail, fail_at_s
        state = self.DeclareDiscreteState(2)
        self.DeclareStateOutputPort("x", state)
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD_S, 0.0, self._update)

    def _update(self, context, state):
        if context.get_time() >= self._fail_at_s:
            raise self._fail
        x = context.get_discrete_state_vector().CopyToVector()
        state.get_mutable_vector().SetFromVector(
            [x[0] + 1, x[1] + PERIOD_S * math.sin(x[0] * PERIOD_S)])


def _simulator(**counter):
    builder = DiagramBuilder()
    system = builder.AddSystem(_Counter(**counter))
    logger = LogVectorOutput(system.get_output_port(), builder, PERIOD_S)
    simulator = Simulator(builder.Build())
    return simulator, system, logger


def _state(simulator, system):
    return system.GetMyContextFromRoot(simulator.get_context()) \
        .get_discrete_state_vector().CopyToVector()


def _log(simulator, logger):
    log = logger.FindLog(simulator.get_context())
    return np.array(log.sample_times()), np.array(log.data())


def _never(t):
    return None


def test_results_bit_identical_to_chunked_advance_to():
    """The monitor does not change the integration: the same states and log as the
    former loop of 50-ms AdvanceTo chunks with a check after each."""
    chunked, system_a, logger_a = _simulator()
    chunked.Initialize()
    t = 0.0
    while t < 1.0 - 1e-12:
        t = min(1.0, t + 0.05)
        chunked.AdvanceTo(t)
    monitored, system_b, logger_b = _simulator()
    diverged, reason, wall = advance_with_checks(monitored, 1.0, _never, progress=None,
                                                 initialize=True)
    assert (diverged, reason) == (False, "completed") and wall > 0
    assert np.array_equal(_state(chunked, system_a), _state(monitored, system_b))
    times_a, data_a = _log(chunked, logger_a)
    times_b, data_b = _log(monitored, logger_b)
    assert np.array_equal(times_a, times_b) and np.array_equal(data_a, data_b)
    assert len(times_b) == 1001
    assert monitored.get_context().get_time() == 1.0
    assert monitored.get_monitor() is None  # cleared afterwards


def test_checks_fall_on_the_check_times_and_the_end():
    simulator, _, _ = _simulator()
    seen = []
    advance_with_checks(simulator, 0.33, lambda t: seen.append(t), check_every_s=0.05,
                        progress=None, initialize=True)
    expected = [0.05 * k for k in range(1, 7)] + [0.33]
    np.testing.assert_allclose(seen, expected, rtol=0, atol=1e-12)


def test_divergence_stops_at_the_first_failing_check():
    simulator, system, _ = _simulator()
    diverged, reason, _ = advance_with_checks(
        simulator, 1.0, lambda t: "too far" if t > 0.22 else None, progress=None,
        initialize=True)
    assert diverged
    assert reason == "diverged: too far at t = 0.250 s"
    assert simulator.get_context().get_time() == pytest.approx(0.25, abs=1e-12)
    assert _state(simulator, system)[0] == 250  # updates at 0, ..., 0.249 s


def test_every_step_checks_detect_earlier():
    simulator, _, _ = _simulator()
    diverged, reason, _ = advance_with_checks(
        simulator, 1.0, lambda t: "too far" if t > 0.22 else None, check_every_s=0,
        progress=None, initialize=True)
    assert diverged and reason == "diverged: too far at t = 0.221 s"


@pytest.mark.parametrize("fail, expected", [
    (RunStopped("the rig stopped answering"), "stopped: the rig stopped answering"),
    (ValueError("bad number"), "error: ValueError: bad number"),
    (KeyboardInterrupt(), "stopped: interrupted (Ctrl-C) at t = 0.100 s"),
])
def test_exceptions_become_stop_reasons(fail, expected):
    simulator, _, logger = _simulator(fail=fail, fail_at_s=0.1)
    diverged, reason, _ = advance_with_checks(simulator, 1.0, _never, progress=None,
                                              initialize=True)
    assert reason == expected
    assert diverged == isinstance(fail, ValueError)
    times, _ = _log(simulator, logger)
    assert times[-1] == pytest.approx(0.1, abs=1e-12)  # what was logged is kept
    assert simulator.get_monitor() is None


def test_exception_raised_by_a_check_is_reported():
    simulator, _, _ = _simulator()

    def check(t):
        if t > 0.1:
            raise RunStopped("link lost")

    assert advance_with_checks(simulator, 1.0, check, progress=None, initialize=True)[1] \
        == "stopped: link lost"


def test_progress_lines_are_rate_limited_and_end_with_the_final_time():
    simulator, _, _ = _simulator()
    stream = io.StringIO()
    advance_with_checks(simulator, 0.5, _never, progress=stream, progress_every_s=3600,
                        initialize=True)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "simulated   0.50 / 0.50 s" in lines[0]
    simulator, _, _ = _simulator()
    stream = io.StringIO()
    advance_with_checks(simulator, 0.05, _never, progress=stream, progress_every_s=0,
                        initialize=True)
    assert len(stream.getvalue().splitlines()) == 51  # each step, then the end


def test_already_at_the_end_does_nothing():
    simulator, system, _ = _simulator()
    simulator.Initialize()
    simulator.AdvanceTo(0.2)
    before = _state(simulator, system)
    assert advance_with_checks(simulator, 0.2, _never, progress=None)[:2] == \
        (False, "completed")
    assert np.array_equal(_state(simulator, system), before)
