"""The drive's units to and from SI, from the rig file (docs/hil.md, "CiA 402 profile").

=====================  =======================  ===========================================
object                 drive unit               SI
=====================  =======================  ===========================================
0x6071, 0x6077, 0x6072 INT16 / UINT16 per mille  N m: per mille * rated torque / 1000
                       of 0x6076
0x6076 rated torque    UINT32 mN m              ``drives.rated_torque_N_m`` * 1000, rounded
0x6064 position        INT32 encoder counts     rad: counts * 2 pi / counts_per_rev
0x606C velocity        INT32 counts per second  rad/s: (counts/s) * 2 pi / counts_per_rev
=====================  =======================  ===========================================

Velocity in counts per second: one unit is 2 pi / 2^20 rad/s = 6.0e-6 rad/s for the
rig's 20-bit encoder, 1/16700 of the paper's 0.1 rad/s bound on motor #1's velocity
error, and a count difference over a 1-ms (or 2-ms, 0.5-ms) period is a whole number of
counts per second, so the drive's count-difference speed travels exactly; the rig's
top speed (``drives.max_speed_rad_s``, 314 rad/s) is 5.2e7 counts/s, 2.4 % of INT32.
Torque in per mille of the rated torque (CiA 402's unit): the resolution is
rated / 1000 (1.27 mN m here, 1/8 of the drive's Coulomb friction).
"""

import dataclasses

import numpy as np

INT16_MAX = 2 ** 15 - 1
INT32_MAX = 2 ** 31 - 1


@dataclasses.dataclass(frozen=True)
class Cia402Scaling:
    """Conversions between SI and the drive's units.

    Parameters
    ----------
    counts_per_rev : int
        Encoder counts per motor revolution.
    rated_torque_mN_m : int
        The motor rated torque 0x6076, mN m (the per-mille reference).
    """

    counts_per_rev: int
    rated_torque_mN_m: int

    @classmethod
    def for_rig(cls, rig):
        """The scaling of ``rig`` (``encoder_counts_per_rev``, ``rated_torque_N_m``)."""
        rated = int(round(rig.rated_torque_N_m * 1000.0))
        if rated <= 0:
            raise ValueError(f"rated torque {rig.rated_torque_N_m} N m is below 1 mN m")
        return cls(int(rig.encoder_counts_per_rev), rated)

    @property
    def rated_torque_N_m(self):
        """The per-mille reference, N m (0x6076 / 1000)."""
        return self.rated_torque_mN_m / 1000.0

    @property
    def rad_per_count(self):
        """Motor angle of one encoder count, rad."""
        return 2.0 * np.pi / self.counts_per_rev

    # ---- torque ----------------------------------------------------------------------
    def torque_to_per_mille(self, torque_N_m):
        """Torque (N m) -> per mille of the rated torque, rounded, within INT16 (int64)."""
        pm = np.rint(np.asarray(torque_N_m, float) * (1.0e6 / self.rated_torque_mN_m))
        return np.clip(pm, -INT16_MAX, INT16_MAX).astype(np.int64)

    def per_mille_to_torque(self, per_mille):
        """Per mille of the rated torque -> N m (float64)."""
        return np.asarray(per_mille, float) * (self.rated_torque_mN_m * 1.0e-6)

    # ---- position ----------------------------------------------------------------------
    def counts_to_rad(self, counts):
        """Encoder counts -> motor angle, rad (float64)."""
        return np.asarray(counts, float) * self.rad_per_count

    def rad_to_counts(self, angle_rad):
        """Motor angle (rad) -> encoder counts, rounded (int64)."""
        return np.rint(np.asarray(angle_rad, float) / self.rad_per_count).astype(np.int64)

    # ---- velocity ----------------------------------------------------------------------
    def velocity_to_rad_s(self, counts_per_s):
        """Velocity actual (counts/s) -> rad/s (float64)."""
        return np.asarray(counts_per_s, float) * self.rad_per_count

    def rad_s_to_velocity(self, speed_rad_s):
        """Speed (rad/s) -> velocity actual (counts/s), rounded, within INT32 (int64)."""
        v = np.rint(np.asarray(speed_rad_s, float) / self.rad_per_count)
        return np.clip(v, -INT32_MAX, INT32_MAX).astype(np.int64)


def interpolation_period(period_s):
    """(value, index) of 0x60C2 for ``period_s``: period = value * 10^index s, value in
    1..255 (UINT8) with the largest index that represents the period exactly (1 ms: (1,
    -3)).  Raises ValueError for a period no such pair gives within 1e-9 relative."""
    for index in range(0, -10, -1):
        value = period_s / 10.0 ** index
        if abs(value - round(value)) <= 1e-9 * value and 1 <= round(value) <= 255:
            return int(round(value)), index
    raise ValueError(f"a period of {period_s} s is no value * 10^index with value in "
                     "1..255 (0x60C2)")
