"""Stand-ins for the CiA 402 tests and benchmark: the bus file's interface, a rig with
only what the profile reads, and a mechanism of eight independent rotors."""

import dataclasses
import uuid
from pathlib import Path

import can
import numpy as np
import yaml

from wdpr_hil.config.bus import Watchdog

ROOT = Path(__file__).resolve().parents[1]
EDS = ROOT / "rigs" / "can" / "cia402_servo.eds"
RIG_FILE = ROOT / "rigs" / "wind_tunnel_8w.yaml"


@dataclasses.dataclass(frozen=True)
class Channel:
    name: str
    node_ids: tuple


@dataclasses.dataclass(frozen=True)
class StandInBus:
    """The attributes of ``wdpr_hil.config.bus.Bus`` the CiA 402 code reads (defaults:
    the IMAC bus's values in rigs/wind_tunnel_8w.yaml's ``can`` section)."""

    channels: tuple
    profile: str = "cia402"
    variant: str = "cst"
    bitrate: int = 1_000_000
    heartbeat_period_s: float = 0.05       # the bundled bus files' 20 Hz
    # the bundled bus files' 3 ms, as in older files: 3 periods at any period
    command_timeout: Watchdog = Watchdog("command_timeout_periods", None, 3)
    feedback_timeout: Watchdog = Watchdog("feedback_timeout_periods", None, 3)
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
    """The rig fields the CiA 402 code reads, and the rotors' (N m, s, rad/s, kg m^2)."""

    encoder_counts_per_rev: int
    rated_torque_N_m: float
    peak_torque_N_m: float
    period_s: float
    max_speed_rad_s: float
    rotor_inertia_kg_m2: float
    viscous_N_m_s: float
    coulomb_N_m: float

    @classmethod
    def from_rig_file(cls, path=RIG_FILE):
        """The values of a rig file's ``drives`` and ``control`` sections (read as YAML:
        no rig validation, no compiled kernels)."""
        data = yaml.safe_load(Path(path).read_text())
        d = data["drives"]
        return cls(encoder_counts_per_rev=int(d["encoder_counts_per_rev"]),
                   rated_torque_N_m=float(d["rated_torque_N_m"]),
                   peak_torque_N_m=float(d["peak_torque_N_m"]),
                   period_s=float(data["control"]["period_s"]),
                   max_speed_rad_s=float(d["max_speed_rad_s"]),
                   rotor_inertia_kg_m2=float(d["rotor_inertia_kg_m2"]),
                   viscous_N_m_s=float(d["viscous_friction_N_m_s_per_rad"]),
                   coulomb_N_m=float(d["coulomb_friction_N_m"]))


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
