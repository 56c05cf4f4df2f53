"""The CiA 402 profile: EDS, scaling, power state machine, PDO layout, and the harness's
link against emulated drives over python-can ``virtual`` channels (4 channels of 2
drives, 1 channel of 8), faults included.

The bus file's interface is stood in for (tests/cia402_support.py: the attribute names
of ``wdpr_hil.config.bus.Bus``), and the mechanism is eight independent rotors.
"""

import contextlib
import dataclasses
import itertools
import subprocess
import sys
import time

import can
import canopen
import numpy as np
import pytest

from cia402_support import (EDS, IndependentRotors, StandInRig, bus_1x8, bus_4x2,
                            virtual_buses)
from wdpr_hil.can.cia402 import objects as od
from wdpr_hil.can.cia402 import power_state as ps
from wdpr_hil.can.cia402.drive_link import CanopenDriveLink, DriveLinkFaults
from wdpr_hil.can.cia402.emulated_drives import EmulatedDrives
from wdpr_hil.can.cia402.pdo_layout import PdoLayout
from wdpr_hil.can.cia402.scaling import Cia402Scaling, interpolation_period
from wdpr_hil.config.bus import Watchdog
from wdpr_hil.errors import RigLinkError

S = ps.PowerState
RIG = StandInRig.from_rig_file()  # the shipped rig's drives and period
HOLD = np.full(8, 0.1)  # N m, a holding torque


# ---- the EDS ---------------------------------------------------------------------------
@pytest.mark.parametrize("kind", [canopen.LocalNode, canopen.RemoteNode])
def test_the_eds_loads_with_every_object_of_the_profile(kind):
    node = kind(5, str(EDS))
    d = node.object_dictionary
    types = {od.CONTROLWORD: 0x6, od.STATUSWORD: 0x6, od.MODES_OF_OPERATION: 0x2,
             od.MODES_OF_OPERATION_DISPLAY: 0x2, od.TARGET_TORQUE: 0x3, od.TORQUE_ACTUAL: 0x3,
             od.MOTOR_RATED_TORQUE: 0x7, od.POSITION_ACTUAL: 0x4, od.VELOCITY_ACTUAL: 0x4,
             od.MAX_TORQUE: 0x6, od.QUICK_STOP_OPTION: 0x3, od.CYCLE_PERIOD: 0x7,
             od.PRODUCER_HEARTBEAT: 0x6, od.ERROR_REGISTER: 0x5}
    for index, data_type in types.items():
        assert d[index].data_type == data_type, hex(index)
    assert d[od.DEVICE_TYPE].default & 0xFFFF == od.DEVICE_PROFILE_402
    assert d[od.CONSUMER_HEARTBEAT][1].data_type == 0x7
    assert (d[od.INTERPOLATION_PERIOD][1].default, d[od.INTERPOLATION_PERIOD][2].default) == (1, -3)
    # predefined connection set with $NODEID, synchronous by default
    assert d[od.RPDO1_COMMUNICATION][1].default == 0x205
    assert d[od.TPDO1_COMMUNICATION][1].default == 0x185
    assert d[od.TPDO1_COMMUNICATION][2].default == od.SYNCHRONOUS
    assert [d[od.RPDO1_MAPPING][k].default for k in (1, 2)] == [0x60400010, 0x60710010]
    assert [d[od.TPDO1_MAPPING][k].default for k in (1, 2)] == [0x60640020, 0x606C0020]
    for index in (od.CONTROLWORD, od.TARGET_TORQUE, od.POSITION_ACTUAL, od.VELOCITY_ACTUAL):
        assert d[index].pdo_mappable, hex(index)


# ---- scaling ------------------------------------------------------------------------------
SCALING = Cia402Scaling.for_rig(RIG)


def test_scaling_comes_from_the_rig_file():
    rated = RIG.rated_torque_N_m
    assert SCALING.rated_torque_mN_m == round(1000 * rated)
    assert SCALING.counts_per_rev == RIG.encoder_counts_per_rev
    np.testing.assert_array_equal(
        SCALING.torque_to_per_mille([rated, -2.5 * rated, 0.0014 * rated]),
        [1000, -2500, 1])  # 1.4 per mille rounds to 1
    assert SCALING.rad_to_counts(2 * np.pi) == RIG.encoder_counts_per_rev


def test_scaling_round_trips():
    rng = np.random.default_rng(1)
    peak = RIG.peak_torque_N_m
    torque = rng.uniform(-peak, peak, 1000)
    back = SCALING.per_mille_to_torque(SCALING.torque_to_per_mille(torque))
    # rounding to whole per mille: within half of rated / 1000 (plus float noise)
    np.testing.assert_allclose(back, torque, rtol=0,
                               atol=0.5e-3 * SCALING.rated_torque_N_m + 1e-12)
    pm = rng.integers(-3000, 3001, 1000)
    np.testing.assert_array_equal(SCALING.torque_to_per_mille(SCALING.per_mille_to_torque(pm)), pm)
    counts = rng.integers(-2 ** 31, 2 ** 31, 1000)
    np.testing.assert_array_equal(SCALING.rad_to_counts(SCALING.counts_to_rad(counts)), counts)
    angle = rng.uniform(-100, 100, 1000)
    np.testing.assert_allclose(SCALING.counts_to_rad(SCALING.rad_to_counts(angle)), angle,
                               rtol=0, atol=0.5 * SCALING.rad_per_count + 1e-12)
    speed = rng.uniform(-RIG.max_speed_rad_s, RIG.max_speed_rad_s, 1000)
    velocity = SCALING.rad_s_to_velocity(speed)
    # one count per second is 6e-6 rad/s, far below the 0.1 rad/s criterion
    np.testing.assert_allclose(SCALING.velocity_to_rad_s(velocity), speed, rtol=0,
                               atol=0.5 * SCALING.rad_per_count + 1e-12)
    assert SCALING.rad_per_count < 1e-4 * 0.1
    np.testing.assert_array_equal(SCALING.rad_s_to_velocity(SCALING.velocity_to_rad_s(velocity)),
                                  velocity)
    # a count difference over a 1-ms period is a whole number of counts per second
    diff = rng.integers(-50000, 50000, 1000)
    speed = diff * SCALING.rad_per_count / 1e-3
    np.testing.assert_array_equal(SCALING.rad_s_to_velocity(speed), diff * 1000)
    assert SCALING.torque_to_per_mille(1e6) == 2 ** 15 - 1  # saturates within INT16


@pytest.mark.parametrize("period_s, expected", [(1e-3, (1, -3)), (5e-4, (5, -4)),
                                                 (2e-3, (2, -3)), (2.5e-4, (25, -5)),
                                                 (0.01, (1, -2))])
def test_interpolation_period(period_s, expected):
    assert interpolation_period(period_s) == expected
    value, index = expected
    assert value * 10.0 ** index == pytest.approx(period_s, rel=1e-12)


def test_interpolation_period_refuses_what_it_cannot_say():
    with pytest.raises(ValueError, match="0x60C2"):
        interpolation_period(1.0 / 3.0)


# ---- the power state machine --------------------------------------------------------------
def test_statusword_of_every_state_reads_back_whatever_the_other_bits():
    for state in S:
        word = ps.statusword(state)
        mask, value = ps.STATUSWORD_PATTERNS[state]
        assert word & mask == value
        assert ps.state_of_statusword(word) == state
        for extra in (0x0080, 0x0100, 0x0400, 0x0800, 0xF000):  # warning, manufacturer...
            assert ps.state_of_statusword(word | extra) == state
    # the patterns of the profile (DESIGN.md)
    assert ps.state_of_statusword(0x0237) == S.OPERATION_ENABLED
    assert ps.state_of_statusword(0x0250) == S.SWITCH_ON_DISABLED
    assert ps.state_of_statusword(0x0008) == S.FAULT
    assert ps.state_of_statusword(0x0007) == S.QUICK_STOP_ACTIVE


# The transitions of CiA 402-2 as a table of its own: (from, to, number, the controlword
# test), independent of the module's dictionaries.
def _shutdown(w):
    return w & 0x87 == 0x06


def _switch_on(w):
    return w & 0x8F == 0x07


def _enable(w):
    return w & 0x8F == 0x0F


def _disable_voltage(w):
    return w & 0x82 == 0x00


def _quick_stop(w):
    return w & 0x86 == 0x02


SPEC = [
    (S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, 2, _shutdown),
    (S.READY_TO_SWITCH_ON, S.SWITCHED_ON, 3, _switch_on),
    (S.READY_TO_SWITCH_ON, S.OPERATION_ENABLED, "3+4", _enable),
    (S.SWITCHED_ON, S.OPERATION_ENABLED, 4, _enable),
    (S.OPERATION_ENABLED, S.SWITCHED_ON, 5, _switch_on),
    (S.SWITCHED_ON, S.READY_TO_SWITCH_ON, 6, _shutdown),
    (S.READY_TO_SWITCH_ON, S.SWITCH_ON_DISABLED, 7,
     lambda w: _disable_voltage(w) or _quick_stop(w)),
    (S.OPERATION_ENABLED, S.READY_TO_SWITCH_ON, 8, _shutdown),
    (S.OPERATION_ENABLED, S.SWITCH_ON_DISABLED, 9, _disable_voltage),
    (S.SWITCHED_ON, S.SWITCH_ON_DISABLED, 10, lambda w: _disable_voltage(w) or _quick_stop(w)),
    (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE, 11, _quick_stop),
    (S.QUICK_STOP_ACTIVE, S.SWITCH_ON_DISABLED, 12, _disable_voltage),
]


@pytest.mark.parametrize("quick_stop_option", [2, 6])
def test_every_state_and_controlword_follows_the_profile(quick_stop_option):
    for state, word, previous in itertools.product(S, range(256), (0x00, 0x80)):
        command = ps.command_of(word, previous)
        got = ps.next_state(state, command, quick_stop_option)
        if word & 0x80:  # bit 7: a fault reset on its rising edge, else no command
            expected = (S.SWITCH_ON_DISABLED if state == S.FAULT and not previous & 0x80
                        else state)
        else:
            targets = [to for frm, to, _, test in SPEC if frm == state and test(word)]
            if state == S.QUICK_STOP_ACTIVE and _enable(word) and quick_stop_option >= 5:
                targets.append(S.OPERATION_ENABLED)  # transition 16
            assert len(targets) <= 1, (state, hex(word))
            expected = targets[0] if targets else state
        assert got == expected, (state.name, hex(word), hex(previous), command)


def test_faults_and_the_reactions_that_end_by_themselves():
    for state in S:
        after = ps.fault(state)
        assert after == (state if state in (S.FAULT, S.FAULT_REACTION_ACTIVE)
                         else S.FAULT_REACTION_ACTIVE)
    assert ps.fault_reaction_done(S.FAULT_REACTION_ACTIVE) == S.FAULT
    assert ps.fault_reaction_done(S.OPERATION_ENABLED) == S.OPERATION_ENABLED
    for option in range(9):
        done = ps.quick_stop_done(S.QUICK_STOP_ACTIVE, option)
        assert done == (S.QUICK_STOP_ACTIVE if option >= 5 else S.SWITCH_ON_DISABLED)
    assert [s for s in S if ps.applies_torque(s)] == [S.OPERATION_ENABLED]


def test_the_controlwords_toward_enabled_reach_it_from_every_state():
    for start in S:
        state, previous, steps = start, 0, 0
        while state != S.OPERATION_ENABLED and steps < 10:
            steps += 1
            if state == S.FAULT_REACTION_ACTIVE:
                state = ps.fault_reaction_done(state)  # the drive ends its reaction
                continue
            if state == S.NOT_READY_TO_SWITCH_ON:
                assert ps.controlword_toward_enabled(state) is None
                break  # (the drive leaves it by itself at power-up)
            word = ps.controlword_toward_enabled(state)
            if word & ps.FAULT_RESET_BIT:
                previous = 0x00  # the harness writes a word without bit 7 first
            state = ps.next_state(state, ps.command_of(word, previous))
            previous = word
        assert state in (S.OPERATION_ENABLED, S.NOT_READY_TO_SWITCH_ON), start
        assert steps <= 5
    # a drive in Fault refuses enable operation, and a held bit 7 resets nothing
    assert ps.next_state(S.FAULT, ps.command_of(0x0F, 0x00)) == S.FAULT
    assert ps.next_state(S.FAULT, ps.command_of(0x80, 0x80)) == S.FAULT


# ---- PDO layout ---------------------------------------------------------------------------
OD = canopen.LocalNode(1, str(EDS)).object_dictionary


def test_pdo_layout_packs_in_frame_order_whatever_the_callers_order():
    layout = PdoLayout.from_mapping(0x201, 1, ((od.TARGET_TORQUE, 0, 16), (od.CONTROLWORD, 0, 16)),
                                    OD)
    pack = layout.packer((od.CONTROLWORD, od.TARGET_TORQUE))
    data = pack(0x000F, -1234)
    assert data == (-1234).to_bytes(2, "little", signed=True) + (0x0F).to_bytes(2, "little")
    assert layout.unpacker((od.CONTROLWORD, od.TARGET_TORQUE))(data) == (0x0F, -1234)
    tpdo = PdoLayout.from_mapping(0x181, 1, od.TPDO1_OBJECTS, OD)
    assert tpdo.codec.size == 8  # two INT32, little-endian
    assert tpdo.unpacker((od.POSITION_ACTUAL, od.VELOCITY_ACTUAL))(
        tpdo.codec.pack(-5, 7)) == (-5, 7)


def test_pdo_layout_refuses_what_struct_cannot_carry():
    with pytest.raises(ValueError, match="whole number"):
        PdoLayout.from_mapping(0x201, 1, ((od.CONTROLWORD, 0, 12),), OD)
    with pytest.raises(ValueError, match="does not have"):
        PdoLayout.from_mapping(0x201, 1, ((0x2000, 0, 16),), OD)
    with pytest.raises(ValueError, match="8"):
        PdoLayout.from_mapping(0x181, 1, od.TPDO1_OBJECTS + ((od.STATUSWORD, 0, 16),), OD)
    layout = PdoLayout.from_mapping(0x201, 1, od.RPDO1_OBJECTS, OD)
    with pytest.raises(ValueError, match="expected"):
        layout.packer((od.CONTROLWORD, od.MAX_TORQUE))


# ---- over the bus -------------------------------------------------------------------------
@dataclasses.dataclass
class Session:
    link: CanopenDriveLink
    drives: EmulatedDrives
    mechanism: IndependentRotors
    observers: list   # a third party's bus on every channel: sees every frame


@contextlib.contextmanager
def session(bus_config, mode="lockstep", faults=None, rig=RIG, link_rig=None, **drive_options):
    host, device, observers = virtual_buses(bus_config)
    mechanism = IndependentRotors(rig)
    drives = EmulatedDrives(device, bus_config, rig, mechanism, mode, stream=None,
                            **drive_options)
    link = CanopenDriveLink(host, bus_config, link_rig or rig, mode, faults)
    try:
        drives.start()
        yield Session(link, drives, mechanism, observers)
    finally:
        link.close()
        drives.close()
        for bus in host + device + observers:
            bus.shutdown()


def _value(drive, index, sub=0):
    return drive.value(index, sub)


BUSES = {"4x2": bus_4x2, "1x8": bus_1x8}


@pytest.mark.parametrize("layout", sorted(BUSES))
def test_configuration_and_enable_over_the_bus(layout):
    bus_config = BUSES[layout]()
    with session(bus_config) as s:
        fb = s.link.connect()
        np.testing.assert_array_equal(fb.position_counts, 0)
        host_id = s.link.host_node_id
        assert host_id == 127
        for d in s.drives.drives:
            n = d.node_id
            assert _value(d, od.RPDO1_COMMUNICATION, 1) == 0x200 + n
            assert _value(d, od.RPDO1_COMMUNICATION, 2) == od.SYNCHRONOUS
            assert [_value(d, od.RPDO1_MAPPING, k) for k in range(3)] == [2, 0x60400010,
                                                                         0x60710010]
            assert _value(d, od.TPDO1_COMMUNICATION, 1) == 0x180 + n
            assert _value(d, od.TPDO1_COMMUNICATION, 2) == od.SYNCHRONOUS
            assert [_value(d, od.TPDO1_MAPPING, k) for k in range(3)] == [2, 0x60640020,
                                                                         0x606C0020]
            assert _value(d, od.CYCLE_PERIOD) == round(RIG.period_s * 1e6)  # us
            assert (_value(d, od.INTERPOLATION_PERIOD, 1),
                    _value(d, od.INTERPOLATION_PERIOD, 2)) == interpolation_period(RIG.period_s)
            assert _value(d, od.MAX_TORQUE) == round(1000 * RIG.peak_torque_N_m
                                                     / RIG.rated_torque_N_m)  # per mille
            assert _value(d, od.MODES_OF_OPERATION_DISPLAY) == od.MODE_CST
            assert _value(d, od.PRODUCER_HEARTBEAT) == round(1000 * bus_config.heartbeat_period_s)
            # lock-step: the consumer time is at least lockstep_command_timeout_s
            limit_ms = round(1000 * max(3 * bus_config.heartbeat_period_s,
                                        bus_config.lockstep_command_timeout_s))
            assert _value(d, od.CONSUMER_HEARTBEAT, 1) == host_id << 16 | limit_ms
            assert d.node.nmt.state == "PRE-OPERATIONAL"
            assert d.state == S.SWITCH_ON_DISABLED
        fb = s.link.enable(HOLD)
        assert all(d.node.nmt.state == "OPERATIONAL" for d in s.drives.drives)
        assert s.drives.states() == [S.OPERATION_ENABLED] * 8
        # the first period ran with the holding torque (quantized to per mille)
        held = SCALING.per_mille_to_torque(SCALING.torque_to_per_mille(HOLD))
        np.testing.assert_array_equal(s.mechanism.torques[0], held)
        np.testing.assert_array_equal(fb.position_counts, s.mechanism.counts)
        s.link.disable()
        assert s.drives.states() == [S.SWITCH_ON_DISABLED] * 8
        assert set(s.link.final_states.values()) == {S.SWITCH_ON_DISABLED}


def _cyclic_frames(observer):
    frames = []
    while (msg := observer.recv(0.0)) is not None:
        if msg.arbitration_id == od.SYNC_COB_ID or 0x180 < msg.arbitration_id < 0x280:
            frames.append(msg.arbitration_id)
    return frames


def _torques(k):
    """Torque of period k, N m: a different sine on each drive, within the peak."""
    return 0.6 * np.sin(0.05 * k + np.arange(8))


@pytest.mark.parametrize("layout", sorted(BUSES))
def test_lockstep_periods_carry_torques_in_and_counts_and_speeds_out(layout):
    bus_config = BUSES[layout]()
    periods = 100
    with session(bus_config) as s:
        s.link.connect()
        s.link.enable(HOLD)
        for obs in s.observers:
            _cyclic_frames(obs)  # forget what came before the loop
        replica = IndependentRotors(RIG)
        replica.step(SCALING.per_mille_to_torque(SCALING.torque_to_per_mille(HOLD)))
        for k in range(periods):
            fb = s.link.step(k * RIG.period_s, _torques(k))
            assert fb is not None, k
            counts, speeds = replica.step(
                SCALING.per_mille_to_torque(SCALING.torque_to_per_mille(_torques(k))))
            # the same code and inputs on both sides: counts equal; the speed is a whole
            # number of counts per second, so it crosses the bus exactly
            np.testing.assert_array_equal(fb.position_counts, counts)
            np.testing.assert_allclose(fb.velocity_rad_s, speeds, rtol=1e-12, atol=0)
        assert np.abs(replica.omega).max() > 1.0  # (the rotors did move)
        assert s.link.stats.feedback_received == periods + 1
        assert s.link.stats.feedback_late == s.link.stats.feedback_lost == 0
        # every channel: each period RPDOs, then one SYNC, then the TPDOs, once per node
        for c, (channel, obs) in enumerate(zip(bus_config.channels, s.observers)):
            frames = _cyclic_frames(obs)
            rpdos = sorted(0x200 + n for n in channel.node_ids)
            tpdos = sorted(0x180 + n for n in channel.node_ids)
            n = len(channel.node_ids)
            assert len(frames) == periods * (2 * n + 1), channel.name
            for k in range(periods):
                one = frames[k * (2 * n + 1):(k + 1) * (2 * n + 1)]
                assert sorted(one[:n]) == rpdos and one[n] == od.SYNC_COB_ID \
                    and sorted(one[n + 1:]) == tpdos, (channel.name, k, [hex(f) for f in one])
        s.link.disable()
        assert s.drives.states() == [S.SWITCH_ON_DISABLED] * 8


def test_rpdos_after_the_sync_act_one_period_later():
    """The synchronous RPDO waits for the next SYNC: sent after the period's SYNC, the
    torque of period k acts in period k + 1 (why the link sends them before)."""
    bus_config = bus_4x2()
    host, device, observers = virtual_buses(bus_config)
    mechanism = IndependentRotors(RIG)
    drives = EmulatedDrives(device, bus_config, RIG, mechanism, stream=None).start()
    link = CanopenDriveLink(host, bus_config, RIG, "lockstep", rpdos_before_sync=False)
    try:
        link.connect()
        link.enable(HOLD)
        sent = []
        for k in range(5):
            link.step(k * RIG.period_s, _torques(k))
            sent.append(SCALING.per_mille_to_torque(SCALING.torque_to_per_mille(_torques(k))))
        # period 0 of the mechanism ran the holding torque (by SDO), period 1 too (the
        # first RPDO came after the first SYNC), then each torque one period late
        np.testing.assert_array_equal(mechanism.torques[2:6], sent[:4])
        link.disable()
    finally:
        link.close()
        drives.close()
        for bus in host + device + observers:
            bus.shutdown()


def test_a_drive_that_refuses_cst_is_named():
    with session(bus_4x2(), supported_modes=(8, 9)) as s:
        with pytest.raises(RigLinkError, match=r"node 1 \(drive 1, channel can0\) refused "
                                               r"cyclic synchronous torque: 0x6061 .* reads 0"):
            s.link.connect()


def test_a_drive_with_another_rated_torque_is_named():
    other = dataclasses.replace(RIG, rated_torque_N_m=RIG.rated_torque_N_m + 0.03)
    with session(bus_4x2(), link_rig=other) as s:
        with pytest.raises(RigLinkError, match=f"node 1 .* 0x6076 is "
                                               f"{round(1000 * RIG.rated_torque_N_m)} mN m, the "
                                               f"rig file's {round(1000 * other.rated_torque_N_m)}"
                                               " mN m"):
            s.link.connect()


# ---- faults -------------------------------------------------------------------------------
def _run_until_stopped(s, torques=None, max_periods=2000, hook=None):
    """Step until the link raises; return its message."""
    for k in range(max_periods):
        if hook is not None:
            hook(k)
        try:
            s.link.step(k * RIG.period_s, HOLD if torques is None else torques)
        except RigLinkError as err:
            return str(err)
    raise AssertionError(f"the link ran {max_periods} periods without stopping")


def _all_disabled(s):
    """Every drive off on both ends: the emulated drives apply no torque, and the link's
    last look by SDO found none in Operation enabled or Quick stop active."""
    on = (S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE)
    assert all(state not in on for state in s.drives.states()), s.drives.states()
    assert len(s.link.final_states) == 8
    assert all(state is not None and state not in on
               for state in s.link.final_states.values()), s.link.final_states


def _lenient_link(s):
    """The link's own check of the drives' heartbeats at 2 s: what a test of the
    drives' reaction watches is theirs (on a loaded machine a heartbeat thread can be
    starved of the interpreter for a tenth of a second)."""
    s.link.heartbeat_timeout_s = 2.0


def test_host_heartbeat_lost_quick_stops_the_drives():
    # the drives' consumer time max(3 x 20 ms, 0.1 s): a short test
    bus_config = bus_4x2(heartbeat_period_s=0.02, lockstep_command_timeout_s=0.1)
    with session(bus_config, faults=DriveLinkFaults(stop_heartbeat_at_s=0.005)) as s:
        _lenient_link(s)
        s.link.connect()
        s.link.enable(HOLD)
        message = _run_until_stopped(s)
        assert "EMCY from node" in message and "0x8130" in message and "heartbeat" in message
        assert "drives disabled (all 8 disabled" in message
        assert any("no host heartbeat" in e and "QUICK_STOP_ACTIVE" in e
                   for e in s.drives.events)
        _all_disabled(s)


def test_sync_stopping_times_the_drives_out():
    bus_config = bus_1x8(lockstep_command_timeout_s=0.05)
    with session(bus_config, faults=DriveLinkFaults(stop_sync_at_s=0.005)) as s:
        _lenient_link(s)
        s.link.connect()
        s.link.enable(HOLD)
        message = _run_until_stopped(s)
        assert "0x8700" in message and "SYNC lost" in message, message
        assert all(state == S.FAULT for state in s.drives.states())
        assert any("no SYNC for" in e for e in s.drives.events)
        _all_disabled(s)


def test_a_drive_in_fault_refuses_enable_until_a_fault_reset():
    with session(bus_4x2()) as s:
        s.link.connect()
        s.drives.trip(2, 0x5000, "a test fault")
        with pytest.raises(RigLinkError, match=r"node 3 \(drive 3, channel can1\) is in Fault "
                                               r"\(error code 0x603F = 0x5000\): it refuses "
                                               "enable until a fault reset"):
            s.link.enable(HOLD, reset_faults=False)
        _all_disabled(s)
        # enable operation by SDO: still in Fault
        node = s.link.drives[2].node
        node.sdo[od.CONTROLWORD].raw = 0x0F
        assert ps.state_of_statusword(node.sdo[od.STATUSWORD].raw) == S.FAULT
        # with a fault reset (a rising edge of bit 7) it comes up
        fb = s.link.enable(HOLD)
        assert fb is not None and s.drives.states() == [S.OPERATION_ENABLED] * 8
        s.link.disable()
        _all_disabled(s)
        assert node.sdo[od.ERROR_REGISTER].raw == 0  # (SDO again after the loop)


def test_an_over_speed_emcy_from_one_drive_disables_all_and_stops():
    torques = HOLD.copy()
    # most of the peak torque on drive 4 alone: past the top speed within some 10 ms
    torques[3] = 0.8 * RIG.peak_torque_N_m
    with session(bus_4x2()) as s:
        s.link.connect()
        s.link.enable(HOLD)
        message = _run_until_stopped(s, torques, max_periods=200)
        assert message.startswith("EMCY from node 4 (drive 4, channel can1): code 0x8400 "
                                  "(velocity speed controller (over-speed))"), message
        assert "drives disabled (all 8 disabled" in message
        states = s.drives.states()
        assert states[3] == S.FAULT and states.count(S.SWITCH_ON_DISABLED) == 7
        _all_disabled(s)


def test_nmt_stop_of_one_node_mid_run():
    bus_config = bus_4x2()
    with session(bus_config) as s:
        s.link.connect()
        s.link.enable(HOLD)
        stopper = s.observers[bus_config.drive_channel(4)]

        def stop_node_5(k):
            if k == 20:  # NMT stop to node 5, from a third party on its channel
                stopper.send(can.Message(arbitration_id=od.NMT_COB_ID, data=[0x02, 5],
                                         is_extended_id=False))
        message = _run_until_stopped(s, hook=stop_node_5, max_periods=200)
        assert message.startswith("node 5 (drive 5, channel can2) left NMT Operational "
                                  "(heartbeat: STOPPED)"), message
        assert any("node 5" in e and "NMT STOPPED" in e for e in s.drives.events)
        _all_disabled(s)


def test_paced_periods_run_on_the_drives_clock():
    """Paced: the drives advance on their own clock and answer each SYNC at once.

    At a 5-ms period, and with timeouts of 20 periods: the harness and the drives share
    one interpreter here, on a shared machine (benchmarks/cia402_cycle.py has the cost
    of a period)."""
    rig = dataclasses.replace(RIG, period_s=0.005)
    bus_config = bus_4x2(command_timeout=Watchdog("command_timeout_periods", None, 20),
                         feedback_timeout=Watchdog("feedback_timeout_periods", None, 20))
    with session(bus_config, mode="paced", rig=rig) as s:
        s.link.connect()
        s.link.enable(HOLD)
        start = s.mechanism.steps
        periods, fresh = 60, 0
        t0 = time.perf_counter()
        for k in range(periods):
            time.sleep(max(0.0, t0 + k * rig.period_s - time.perf_counter()))
            fresh += s.link.step(k * rig.period_s, HOLD) is not None
        elapsed = time.perf_counter() - t0
        steps = s.mechanism.steps - start
        # the mechanism ran one period per period of wall time, not one per SYNC (its
        # clock thread may be late on a loaded machine: within 30 %)
        assert 0.7 * elapsed / rig.period_s <= steps <= 1.3 * elapsed / rig.period_s + 2
        assert fresh >= periods // 2, fresh
        s.link.disable()
        _all_disabled(s)


def test_the_profile_loads_no_drake_system():
    """Like the IMAC link, the CiA 402 link and drives run without pydrake."""
    code = ("import sys, wdpr_hil.can.cia402.drive_link, wdpr_hil.can.cia402.emulated_drives;"
            "print(any(m.startswith(('pydrake', 'drake_systems')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True, cwd=EDS.parents[2]).stdout
    assert out.strip() == "False"


def test_the_link_connects_again_after_a_run():
    """A second session on the same link and drives: configure, enable, run, disable."""
    with session(bus_4x2()) as s:
        for _ in range(2):
            s.link.connect()
            s.link.enable(HOLD)
            for k in range(5):
                assert s.link.step(k * RIG.period_s, HOLD) is not None
            s.link.disable()
            _all_disabled(s)
