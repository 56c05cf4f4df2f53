"""The age of the drives' feedback in a simulation: encoder counts and speeds a whole
number of control periods late, as a paced HIL run gets them when its feedback missed
its period (rig ``sensor.feedback_age_periods``)."""

import dataclasses

from pydrake.systems.primitives import DiscreteTimeDelay

NUM_DRIVES = 8


@dataclasses.dataclass
class DriveFeedbackPorts:
    """The drives' feedback as the controller side of a Diagram reads it."""

    motor_angle: object     # (8,) encoder angles, rad
    motor_velocity: object  # (8,) encoder speeds, rad/s


def add_feedback_age(builder, drives, periods, period_s, name="feedback_age"):
    """The drives' ``motor_angle`` and ``motor_velocity`` ``periods`` control periods late.

    Drake's C++ ``DiscreteTimeDelay`` (no Python call in the loop) samples each port at
    every period's start, the instant at which the controller samples: read at sample k
    (the controller) or half a period after it (the encoder pose sensor, which reads the
    drives' ports after their update), both readers get the feedback exactly ``periods``
    periods older than without it (the first periods read the
    encoders at rest: zero counts, zero speed).  With ``periods`` 0 the drives' own ports
    are returned and nothing is added.

    Parameters
    ----------
    builder : DiagramBuilder
    drives : drake_systems.motor_drives.MotorDrives
    periods : int, whole control periods (>= 0)
    period_s : float, control period, s

    Returns
    -------
    DriveFeedbackPorts
    """
    periods = int(periods)
    if periods < 0:
        raise ValueError(f"feedback age must be >= 0 periods, got {periods}")
    if periods == 0:
        return DriveFeedbackPorts(drives.motor_angle_output, drives.motor_velocity_output)
    ports = {}
    for signal, port in (("motor_angle", drives.motor_angle_output),
                         ("motor_velocity", drives.motor_velocity_output)):
        # DiscreteTimeDelay(h, n) samples at each update and outputs the sample n updates
        # before the latest, so a reader at the same instants gets it n + 1 periods late
        # (n = 0: a zero-order hold of one period); tests/test_feedback_age.py checks it
        delay = builder.AddNamedSystem(f"{name}_{signal}",
                                       DiscreteTimeDelay(period_s, periods - 1, NUM_DRIVES))
        builder.Connect(port, delay.get_input_port())
        ports[signal] = delay.get_output_port()
    return DriveFeedbackPorts(**ports)
