"""Stand-ins for the CiA 402 tests and benchmark: the bus file's interface, a rig with
only what the profile reads, and a mechanism of eight independent rotors."""

import dataclasses
import uuid
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EDS = ROOT / "rigs" / "can" / "cia402_servo.eds"


@dataclasses.dataclass(frozen=True)
class Channel:
    name: str
    node_ids: tuple


@dataclasses.dataclass(frozen=True)
class StandInBus:
    """The attributes of ``wdpr_hil.config.bus.Bus`` the CiA 402 code reads."""

    channels: tuple
    profile: str = "cia402"
    variant: str = "cst"
    bitrate: int = 1_000_000
    heartbeat_period_s: float = 0.05       # the bundled bus files' 20 Hz
    command_timeout_periods: int = 3
    feedback_timeout_periods: int = 3
    max_consecutive_frame_errors: int = 3
    lockstep_timeout_s: float = 0.2
    lockstep_command_timeout_s: float = 3.0
    eds_path: str = str(EDS)

    def _where(self, i):
        k = i
        for c, channel in enumerate(self.channels):
            if k < len(channel.node_ids):
                return c, channel.node_ids[k]
            k -= len(channel.node_ids)
        raise IndexError(f"drive {i}: the bus has only {i - k} drives")

    def node_id(self, i):
        return self._where(i)[1]

    def drive_channel(self, i):
        return self._where(i)[0]


def bus_4x2(**changes):
    """4 channels of 2 drives, node ids 1..8 (cia402_4x2)."""
    channels = tuple(Channel(f"can{c}", (2 * c + 1, 2 * c + 2)) for c in range(4))
    return dataclasses.replace(StandInBus(channels), **changes)


def bus_1x8(**changes):
    """One channel of 8 drives, node ids 1..8 (cia402_1x8)."""
    return dataclasses.replace(StandInBus((Channel("can0", tuple(range(1, 9))),)), **changes)


@dataclasses.dataclass(frozen=True)
class StandInRig:
    """The rig fields the CiA 402 code reads (the values of rigs/wind_tunnel_8w.yaml)."""

    encoder_counts_per_rev: int = 2 ** 20
    rated_torque_N_m: float = 1.27
    peak_torque_N_m: float = 3.81
    period_s: float = 0.001
    max_speed_rad_s: float = 314.0
    rotor_inertia_kg_m2: float = 7.0e-5
    viscous_N_m_s: float = 0.005
    coulomb_N_m: float = 0.01


class IndependentRotors:
    """Eight rotors with inertia, viscous and Coulomb friction, one period per
    ``step`` (semi-implicit Euler in ``substeps``); counts are the angle in whole
    encoder counts, speeds the count difference over the period (as the drives'
    encoders give them).  Deterministic: two instances stepped with the same torques
    give the same counts."""

    def __init__(self, rig, substeps=10):
        self._rig = rig
        self._h = rig.period_s / substeps
        self._substeps = substeps
        self.angle = np.zeros(8)
        self.omega = np.zeros(8)
        self.counts = np.zeros(8, dtype=np.int64)
        self.steps = 0
        self.torques = []

    def step(self, torques_N_m):
        r = self._rig
        tau = np.asarray(torques_N_m, float).copy()
        self.torques.append(tau)
        for _ in range(self._substeps):
            friction = r.viscous_N_m_s * self.omega + r.coulomb_N_m * np.tanh(self.omega / 1e-3)
            self.omega += self._h * (tau - friction) / r.rotor_inertia_kg_m2
            self.angle += self._h * self.omega
        counts = np.rint(self.angle * r.encoder_counts_per_rev / (2 * np.pi)).astype(np.int64)
        speeds = (counts - self.counts) * (2 * np.pi / r.encoder_counts_per_rev) / r.period_s
        self.counts = counts
        self.steps += 1
        return counts.copy(), speeds


def virtual_buses(bus_config):
    """(harness buses, drive buses, third-party buses): one python-can virtual bus per
    channel for each, on fresh channel names."""
    tag = uuid.uuid4().hex[:8]
    names = [f"cia402-{tag}-{c.name}" for c in bus_config.channels]

    def open_all():
        return [can.Bus(interface="virtual", channel=n, receive_own_messages=False)
                for n in names]
    return open_all(), open_all(), open_all()
