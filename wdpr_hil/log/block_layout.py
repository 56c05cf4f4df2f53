"""BlockLayout: how a block of logged samples splits into a run's signal groups.

A run's Diagram logs every signal through one multiplexed sink, so a block of samples
is one (n, width) array.  The layout says which columns are which group, and which
groups are derived from logged ones instead of logged: the encoder angles of a
simulation (its true rotor angles rounded to whole counts, what the drives'
``motor_angle`` port computes) and, on the rig, the pose as the controller gets it.
The layout is plain data, so a run can hand it with its raw blocks to a log writer
process that imports no Drake.
"""

import dataclasses

from wdpr_hil.model.drive_electronics import encoder_angle


@dataclasses.dataclass(frozen=True)
class BlockLayout:
    """Where each signal group of a run sits in a block of logged samples.

    Attributes
    ----------
    columns : dict of str to slice
        Logged group name -> its columns, in mux order.
    encoder_rad_per_count : float or None
        Simulation: the encoder's resolution, rad; ``motor_angle`` is then derived from
        ``motor_angle_true``.  None: no derived encoder angles.
    pose_from_measured_state : bool
        HIL: ``pose`` and ``pose_rate`` are the halves of ``measured_state`` (the
        encoder pose estimate; the rig has no other).
    """

    columns: dict
    encoder_rad_per_count: float = None
    pose_from_measured_state: bool = False

    def signals(self, data):
        """{group name: (n, k) array} of a block ``data`` (n, width), derived groups
        included."""
        out = {name: data[:, columns].copy() for name, columns in self.columns.items()}
        if self.encoder_rad_per_count is not None:
            out["motor_angle"] = encoder_angle(out["motor_angle_true"],
                                               self.encoder_rad_per_count)
        if self.pose_from_measured_state:
            out["pose"] = out["measured_state"][:, :6]
            out["pose_rate"] = out["measured_state"][:, 6:]
        return out
