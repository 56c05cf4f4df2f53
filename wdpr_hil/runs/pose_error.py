"""The pose error as reports give it: metres and degrees, one column per pose axis."""

import numpy as np

# The pose axes in report units: positions in m, ZYX angles in deg.
AXES = ("x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg")


def pose_error_in_report_units(pose, desired_pose):
    """Pose error X - X_d (n, 6) in m and deg, columns named by :data:`AXES`.

    Parameters
    ----------
    pose, desired_pose : (n, 6) poses, m and rad
    """
    e = np.asarray(pose, dtype=float) - desired_pose
    e[:, 3:] = np.degrees(e[:, 3:])
    return e
