"""The HIL command line refuses what it must, before anything moves."""

import uuid

import pytest

from wdpr_hil.cli import app as cli
from wdpr_hil.can.host_link import FaultPlan

from hil_support import ROOT, rig_file_variant

RIG = ROOT / "rigs" / "wind_tunnel_8w.yaml"


def test_bus_load_command_accepts_fd_at_1khz(capsys):
    assert cli.main(["bus-load", "--rig", str(RIG)]) == 0
    out = capsys.readouterr().out
    assert "fd" in out.lower() and "%" in out


def test_bus_load_command_refuses_classic_at_1khz(capsys):
    assert cli.main(["bus-load", "--rig", str(RIG), "--variant", "classic",
                     "--period", "0.001"]) == 3


def test_hil_run_over_an_overloaded_bus_is_refused_before_sending(tmp_path, capsys):
    rig = rig_file_variant(tmp_path, can={"variant": "classic"})  # classic CAN at the rig's 1 kHz
    code = cli.main(["pitch-test", "--target", "hil", "--rig", str(rig),
                     "--can-interface", "virtual", "--can-channel", uuid.uuid4().hex,
                     "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 3
    err = capsys.readouterr().err
    assert "refused" in err and "classic" in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_hil_run_without_a_rig_says_so(tmp_path, capsys):
    code = cli.main(["pitch-test", "--target", "hil", "--can-interface", "virtual",
                     "--can-channel", uuid.uuid4().hex, "--connect-timeout", "0.5",
                     "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 4
    assert "no rig answered within 0.5 s" in capsys.readouterr().err


def test_hil_target_needs_interface_and_channel(tmp_path, capsys):
    assert cli.main(["pitch-test", "--target", "hil", "--out", str(tmp_path / "o"),
                     "--quiet"]) == 2
    assert "--target hil needs --can-interface and --can-channel" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("specs, expected", [
    (["drop=0.05"], {"drop_fraction": 0.05}),
    (["stop-commands@1.5", "emergency-stop@2"], {"stop_commands_at_s": 1.5,
                                                 "emergency_stop_at_s": 2.0}),
    (["corrupt-checksum@0.5", "unknown-frame@1", "wrong-length@1.2"],
     {"corrupt_checksum_from_s": 0.5, "unknown_frame_at_s": 1.0, "wrong_length_at_s": 1.2}),
    (["encoder-slip@0.7"], {"encoder_slip_at_s": 0.7}),
])
def test_fault_plan_parses_the_cli_spelling(specs, expected):
    plan = FaultPlan.parse(specs, seed=3)
    for field, value in expected.items():
        assert getattr(plan, field) == value
    assert plan.seed == 3


@pytest.mark.parametrize("spec", ["drop=1.5", "explode@1", "stop-commands", "drop=x"])
def test_fault_plan_rejects_bad_specs(spec):
    with pytest.raises(ValueError):
        FaultPlan.parse([spec])


SIX_DOF = str(ROOT / "rigs" / "trajectories" / "six_dof_sine.yaml")


def test_hil_run_of_a_trajectory_failing_its_preflight_check_is_refused(tmp_path, capsys):
    """No rig is needed to see the refusal: it comes before the bus is opened."""
    code = cli.main(["pitch-test", "--target", "hil", "--trajectory", SIX_DOF,
                     "--can-interface", "virtual", "--can-channel", uuid.uuid4().hex,
                     "--connect-timeout", "0.5", "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 6
    err = capsys.readouterr().err
    assert "pre-flight check of six_dof_sine: FAIL" in err and "--force" in err
    assert "wrench_feasible" in err          # the explanation is printed
    assert not (tmp_path / "out").exists()


def test_forced_hil_run_starts_and_says_so_in_its_summary(tmp_path, capsys):
    """The pitch test on a rig file whose conditioning limit (10) is below the pitch
    test's cond(J) of 18-20: the check fails, --force starts the run anyway."""
    from hil_support import virtual_rig
    from conftest import read_summary
    strict = rig_file_variant(tmp_path, preflight={"max_jacobian_condition_number": 10.0})
    table = tmp_path / "table.npz"
    assert cli.main(["tables", "build", "--rig", str(strict), "--trajectory",
                     str(ROOT / "rigs" / "trajectories" / "pitch_sine.yaml"),
                     "--out", str(table)]) == 0
    out = tmp_path / "out"
    with virtual_rig(strict, tmp_path, "lockstep") as rig_handle:
        code = cli.main(["pitch-test", "--target", "hil", "--mode", "lockstep", "--rig",
                         str(strict), "--jacobian-table", str(table), "--duration", "0.2",
                         "--force", "--no-report", "--can-interface", rig_handle.interface,
                         "--can-channel", rig_handle.channel, "--out", str(out), "--quiet"])
    assert code == 0
    assert "(starting anyway: --force)" in capsys.readouterr().err
    summary = read_summary(out)
    assert summary["preflight"] == {**summary["preflight"], "pass": False, "forced": True,
                                    "failed": ["jacobian_condition"]}
    assert summary["simulated_s"] > 0.19


def test_a_bus_that_fails_to_close_does_not_hide_the_runs_own_error(capsys, monkeypatch):
    """open_link's clean-up: a peer that has gone makes python-can-remote's shutdown raise
    OSError ("Transport endpoint is not connected"); the error that ended the run must be
    the one raised, and the failed close is reported."""
    from wdpr_hil.config.rig import load_rig
    from wdpr_hil.runs import hil_link
    from wdpr_hil.runs.hil import HilSettings

    opened = []

    def open_a_bus_whose_peer_goes(*args, **kwargs):
        bus = real_open(*args, **kwargs)
        close = bus.shutdown

        def shutdown():
            close()
            raise OSError(107, "Transport endpoint is not connected")
        bus.shutdown = shutdown
        opened.append(bus)
        return bus

    class RunEnded(Exception):
        pass

    real_open = hil_link.open_bus
    monkeypatch.setattr(hil_link, "open_bus", open_a_bus_whose_peer_goes)
    settings = HilSettings(interface="virtual", channel=f"gone-{uuid.uuid4().hex}",
                           mode="lockstep")
    with pytest.raises(RunEnded):
        with hil_link.open_link(load_rig(RIG), settings):
            raise RunEnded
    assert len(opened) == 1
    err = capsys.readouterr().err
    assert "closing the CAN bus" in err and "Transport endpoint is not connected" in err
