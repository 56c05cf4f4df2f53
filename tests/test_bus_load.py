"""CAN bus load: worst-case frame lengths, the rig's verdicts, the CLI handler."""

import argparse

import pytest
from numpy.testing import assert_allclose

from wdpr_hil.cli.bus_load import add_bus_load_arguments, bus_load_main
from wdpr_hil.can.bus_load import (BusOverloadError, bus_load,
                               bus_load_for_rig, frame_bits_worst_case,
                               require_bus_capacity)
from wdpr_hil.can.protocol import ImacProtocol, default_dbc_path


# ---------------------------------------------------------------- one frame

@pytest.mark.parametrize("n", range(0, 9))
def test_classic_standard_frame_formula(n):
    # Davis et al. 2007: 8 n + 47 + floor((34 + 8 n - 1) / 4), IFS included
    assert frame_bits_worst_case(n, is_fd=False, bitrate_switch=False) == (
        8 * n + 47 + (34 + 8 * n - 1) // 4, 0)


def test_classic_known_values():
    assert frame_bits_worst_case(8, False, False) == (135, 0)    # 64 + 47 + 24
    assert frame_bits_worst_case(0, False, False) == (55, 0)     # 47 + floor(33 / 4) = 47 + 8
    # 29-bit id: 8 n + 67 + floor((54 + 8 n - 1) / 4) = 64 + 67 + 29
    assert frame_bits_worst_case(8, False, False, extended_id=True) == (160, 0)


def test_fd_frame_hand_worked():
    # 20 data bytes, 11-bit id, bit-rate switching, worked by hand:
    #   nominal: SOF+ID+RRS+IDE+FDF+res+BRS = 17, stuff in them floor(16/4) = 4,
    #            ACK slot 1 + ACK delimiter 1 + EOF 7 + IFS 3 = 12       -> 33
    #   dynamic stuffing over SOF..data: k = 17 + 5 + 160 = 182 -> floor(181/4) = 45,
    #            45 - 4 = 41 of them in the data phase
    #   data: ESI 1 + DLC 4 + 160 + 41 + stuff count 4 + CRC-21 21
    #         + 7 fixed stuff bits + CRC delimiter 1                   -> 239
    assert frame_bits_worst_case(20, is_fd=True, bitrate_switch=True) == (33, 239)
    # 8 bytes (CRC-17, 6 fixed stuff bits): k = 86, 21 stuff, 17 in the data phase:
    #   5 + 64 + 17 + 4 + 17 + 6 + 1 = 114
    assert frame_bits_worst_case(8, True, True) == (33, 114)
    # 64 bytes: k = 534, 133 stuff, 129 in data: 5 + 512 + 129 + 4 + 21 + 7 + 1 = 679
    assert frame_bits_worst_case(64, True, True) == (33, 679)
    # without bit-rate switching every bit is nominal
    assert frame_bits_worst_case(20, True, False) == (33 + 239, 0)


def test_invalid_frames_are_refused():
    with pytest.raises(ValueError, match="0..8"):
        frame_bits_worst_case(9, False, False)
    with pytest.raises(ValueError, match="DLC"):
        frame_bits_worst_case(9, True, True)
    with pytest.raises(ValueError, match="FD"):
        frame_bits_worst_case(8, False, True)


# ---------------------------------------------------------------- the protocol

def test_fd_load_by_hand():
    protocol = ImacProtocol(default_dbc_path(), "fd")
    report = bus_load(protocol, 0.001, 1_000_000, 5_000_000, 0.05, 0.8)
    # per period: command 20 B (33 nominal + 239 data bits), motion 64 B (33 + 679),
    # status 32 B (33 + 359); heartbeats 8 B at 20 Hz each way: 33 nominal bits and
    # 5 + 64 = 69 dynamically stuffed data-phase bits + floor(68 / 4) = 17 stuff bits
    # + 4 stuff count + 17 CRC + 6 fixed stuff + 1 delimiter = 114 data bits.
    period = sum(33 / 1e6 + d / 5e6 for d in (239, 679, 359))
    heartbeats = 2 * 20 * (33 / 1e6 + 114 / 5e6)
    assert_allclose(report.load, period / 0.001 + heartbeats, rtol=1e-12)
    assert report.ok and report.load < 0.8


def test_rig_fd_at_1khz_fits(rig):
    report = bus_load_for_rig(rig)
    assert (report.variant, report.period_s) == ("fd", rig.period_s)
    assert report.load < 0.5
    require_bus_capacity(report)


def test_rig_classic_at_1khz_is_refused(rig):
    report = bus_load_for_rig(rig, variant="classic")
    assert report.load > 1.5
    with pytest.raises(BusOverloadError) as err:
        require_bus_capacity(report)
    message = str(err.value)
    for fragment in ("classic", "1 ms", "80 %", "can.variant: fd", "longer control period"):
        assert fragment in message


def test_rig_classic_fits_at_a_few_ms(rig):
    assert not bus_load_for_rig(rig, "classic", 0.002).ok
    for period in (0.004, 0.005):
        require_bus_capacity(bus_load_for_rig(rig, "classic", period))


@pytest.mark.parametrize("variant", ["fd", "classic"])
def test_periodic_load_scales_as_one_over_period(rig, variant):
    def periodic_load(period):
        report = bus_load_for_rig(rig, variant, period)
        heartbeat_ids = {m.frame_id for m in ImacProtocol(rig.dbc_path, variant).heartbeat_messages()}
        heartbeats = sum(f.per_second * report.frame_time_s(f) for f in report.frames
                         if f.id in heartbeat_ids)
        return report.load - heartbeats
    base = periodic_load(0.001)
    for period in (0.002, 0.0025, 0.01):
        assert_allclose(periodic_load(period), base * 0.001 / period, rtol=1e-12)


def test_report_lists_every_scheduled_frame(rig):
    report = bus_load_for_rig(rig, "classic", 0.005)
    protocol = ImacProtocol(rig.dbc_path, "classic")
    scheduled = (protocol.period_frames()["host_to_rig"] + protocol.period_frames()["rig_to_host"]
                 + protocol.heartbeat_messages())
    assert [f.id for f in report.frames] == [m.frame_id for m in scheduled]
    assert protocol.emergency_stop_message().frame_id not in {f.id for f in report.frames}
    text = report.format()
    assert "total" in text and "verdict: OK" in text
    for m in scheduled:
        assert m.name in text


# ---------------------------------------------------------------- CLI handler

def _args(*argv):
    return add_bus_load_arguments(argparse.ArgumentParser()).parse_args(list(argv))


def test_cli_exit_codes(rig_path, capsys):
    assert bus_load_main(_args("--rig", str(rig_path))) == 0
    assert "verdict: OK" in capsys.readouterr().out
    assert bus_load_main(_args("--rig", str(rig_path), "--variant", "classic")) == 3
    captured = capsys.readouterr()
    assert "OVERLOADED" in captured.out
    assert "can.variant: fd" in captured.err
    assert bus_load_main(_args("--rig", str(rig_path), "--variant", "classic",
                               "--period", "0.005")) == 0


def test_cli_refuses_a_non_positive_period():
    with pytest.raises(SystemExit):
        _args("--period", "0")
