"""``wdpr-hil wind-envelope`` on the shipped rig, and the pre-flight check with the wind on:
a program above the envelope is refused (exit 6) naming time, segment and wire; one well
inside it keeps the tunnel's tension margin."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wdpr_hil.cli import app
from wdpr_hil.config.rig import load_rig
from wdpr_hil.design.wind_envelope import gust_factor, wind_envelope

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rigs" / "wind_tunnel_8w.yaml"
# The attitude the programs below hold (deg of pitch): inside the envelope's sweep.
HOLD_PITCH_DEG = 12.0


def _envelope_q_at(rig, pitch_deg):
    """The envelope's q (Pa) at one pitch, computed here through the design function."""
    tunnel = rig.tunnel
    still = np.zeros(6)
    envelope = wind_envelope(
        rig, lambda X, q: tunnel.aero_model.aero_states(X, still, q, tunnel)[0, :6], "pitch",
        np.radians([pitch_deg]), tunnel.tension_margin_N, 40000.0, 1.0,
        peak_factor=gust_factor(tunnel.turbulence_intensity))
    assert not envelope.limited[0], "the envelope at this pitch lies above the search limit"
    return float(envelope.q_max_Pa[0])


def _program(tmp_path, name, q_Pa):
    """A program that holds HOLD_PITCH_DEG with the wind at q_Pa (then wind off, home)."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"""# A test program: hold a pitch with the wind at {q_Pa:.1f} Pa.
name: {name}
description: "hold {HOLD_PITCH_DEG} deg at {q_Pa:.1f} Pa"
segments:
  - !Move {{attitude_deg: [0.0, {HOLD_PITCH_DEG}, 0.0]}}
  - !Wind {{dynamic_pressure_Pa: {q_Pa:.1f}, ramp_s: 1.0}}
  - !Hold {{duration_s: 1.0, window_s: 0.5}}
  - !Wind {{dynamic_pressure_Pa: 0.0, ramp_s: 1.0}}
  - !Move {{attitude_deg: [0.0, 0.0, 0.0]}}
""")
    return path


@pytest.fixture(scope="module")
def shipped_rig():
    return load_rig(RIG)


def test_wind_envelope_prints_plots_and_agrees_with_the_design_function(tmp_path, capsys,
                                                                       shipped_rig):
    plot = tmp_path / "envelope.png"
    assert app.main(["wind-envelope", "--from", "-10", "--to", "20", "--step", "10",
                     "--plot", str(plot), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    points = document["points"]
    assert [p["pitch_deg"] for p in points] == [-10.0, 0.0, 10.0, 20.0]
    assert plot.stat().st_size > 0
    for p in points:
        assert p["q_max_Pa"] > 0
        assert p["speed_max_m_s"] == pytest.approx(
            math.sqrt(2 * p["q_max_Pa"] / shipped_rig.tunnel.air_density_kg_m3), rel=1e-12)
    # the CLI's figure at 10 deg is the design function's (same search, 1-Pa resolution)
    expected = _envelope_q_at(shipped_rig, 10.0)
    (at_10,) = [p for p in points if p["pitch_deg"] == 10.0]
    if not at_10["search_limit_reached"]:
        assert at_10["q_max_Pa"] == pytest.approx(expected, abs=1.0)
    # the table form names the lowest point
    assert app.main(["wind-envelope", "--step", "15", "--plot", ""]) == 0
    assert "lowest: q" in capsys.readouterr().out


def test_a_bad_sweep_exits_2(capsys):
    assert app.main(["wind-envelope", "--from", "10", "--to", "0", "--plot", ""]) == 2
    assert "--to" in capsys.readouterr().err


def test_a_program_at_one_and_a_half_times_the_envelope_is_refused(tmp_path, capsys,
                                                                   shipped_rig):
    q_env = _envelope_q_at(shipped_rig, HOLD_PITCH_DEG)
    over = _program(tmp_path, "over_envelope", 1.5 * q_env)
    code = app.main(["check-trajectory", "--rig", str(RIG), "--trajectory", str(over)])
    text = capsys.readouterr()
    assert code == 6, text.out + text.err
    (line,) = [l for l in text.out.splitlines() if "wind_tension_margin:" in l]
    assert line.lstrip().startswith("FAIL")
    # the time (inside the hold at the full q), the segment and the wires at their bounds
    assert "at t = " in line and "segments[" in line and "wires " in line


def test_a_program_well_inside_the_envelope_keeps_the_margin(tmp_path, capsys, shipped_rig):
    q_env = _envelope_q_at(shipped_rig, HOLD_PITCH_DEG)
    inside = _program(tmp_path, "inside_envelope", 0.5 * q_env)
    app.main(["check-trajectory", "--rig", str(RIG), "--trajectory", str(inside)])
    (line,) = [l for l in capsys.readouterr().out.splitlines() if "wind_tension_margin:" in l]
    assert line.lstrip().startswith("PASS"), line
