"""``sensor.feedback_age_periods`` / ``--feedback-age``: the drives' feedback reaches the
controller side whole periods late, sampled where the controller samples."""

import types

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_systems.feedback_age import add_feedback_age
from hil_support import ROOT
from wdpr_hil.config.rig import load_rig, with_feedback_age

PERIOD_S = 0.002


class _Counter(LeafSystem):
    """Stands for the drives: a state output that counts the periods, updated at each
    period's start as MotorDrives' is (sample k holds k + 1 after the update at k)."""

    def __init__(self):
        super().__init__()
        index = self.DeclareDiscreteState(np.zeros(8))
        self.out = self.DeclareStateOutputPort("y", index)
        self.DeclarePeriodicDiscreteUpdateEvent(
            PERIOD_S, 0.0, lambda c, s: s.set_value(index, c.get_discrete_state(index)
                                                    .get_value() + 1.0))


class _Reader(LeafSystem):
    """Stands for the controller: at each period's start it records its input."""

    def __init__(self):
        super().__init__()
        self.seen = []
        self.u = self.DeclareVectorInputPort("u", 8)
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            PERIOD_S, 0.0, lambda c, s: self.seen.append(self.u.Eval(c)[0]))


def _samples(age):
    """What a reader sampling at each period's start gets, periods 0..9."""
    builder = DiagramBuilder()
    counter = builder.AddSystem(_Counter())
    drives = types.SimpleNamespace(motor_angle_output=counter.out,
                                   motor_velocity_output=counter.out)
    ports = add_feedback_age(builder, drives, age, PERIOD_S)
    reader = builder.AddSystem(_Reader())
    builder.Connect(ports.motor_velocity, reader.u)
    Simulator(builder.Build()).AdvanceTo(9.5 * PERIOD_S)
    return np.array(reader.seen)


@pytest.mark.parametrize("age", [1, 2])
def test_the_feedback_is_age_periods_older_at_every_sample(age):
    fresh, aged = _samples(0), _samples(age)
    assert_array_equal(aged[age:], fresh[:-age])
    assert_array_equal(aged[:age], np.zeros(age))   # the encoders at rest before the run


def test_rig_field_and_override():
    rig = load_rig(ROOT / "rigs" / "wind_tunnel_8w.yaml")
    assert rig.sensor.feedback_age_periods == 0
    assert with_feedback_age(rig, 1).sensor.feedback_age_periods == 1
    assert with_feedback_age(rig, None) is rig
    with pytest.raises(ValueError, match="whole number"):
        with_feedback_age(rig, -1)
