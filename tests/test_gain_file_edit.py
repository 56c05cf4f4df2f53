"""``write_P_into_gains``: a comment-preserving YAML round trip (ruamel.yaml) of a gain file.

Values: ruamel.yaml writes a float as ``repr(float)``, the shortest decimal text that
reads back to the same double, so P and eta must come back exactly (``rtol=0``), and
the loader (Drake's YAML via :func:`wdpr_hil.config.gains.load_gains`) must agree.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from wdpr_hil.config.gains import load_gains
from wdpr_hil.design.observer_lmi import write_P_into_gains

ROOT = Path(__file__).resolve().parents[1]
DESIGNED = ROOT / "rigs" / "gains" / "designed_sampled.yaml"


def _comments(text):
    return [line for line in text.splitlines() if line.lstrip().startswith("#")]


def _top_level_keys(text):
    return [line.split(":", 1)[0] for line in text.splitlines()
            if line and not line[0].isspace() and not line.startswith(("#", "-"))]


def _new_P(seed):
    """A symmetric positive definite 6x6 P whose entries span many decades (long reprs,
    exponents), as a design can give."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, 6)) * 10.0 ** rng.integers(-12, 3, (6, 6))
    return A @ A.T + np.diag(rng.uniform(1e-3, 10.0, 6))


@pytest.fixture
def gains_copy(tmp_path):
    path = tmp_path / "designed_sampled.yaml"
    shutil.copy(DESIGNED, path)
    return path


def test_comments_key_order_and_other_lines_survive(gains_copy, tmp_path):
    before = gains_copy.read_text()
    out = tmp_path / "out.yaml"
    write_P_into_gains(gains_copy, _new_P(1), 0.0123, out)
    after = out.read_text()
    assert _comments(after) == _comments(before)
    assert len(_comments(before)) > 20
    assert _top_level_keys(after) == _top_level_keys(before)
    # only the six rows of P and the eta line differ, line by line, in place
    changed = [i for i, (a, b) in enumerate(zip(before.splitlines(), after.splitlines()))
               if a != b]
    assert len(before.splitlines()) == len(after.splitlines())
    assert [after.splitlines()[i].split(":")[0].split("[")[0] for i in changed] == \
        ["eta"] + ["  - "] * 6
    assert gains_copy.read_text() == before  # the source is not touched


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_values_round_trip_exactly(gains_copy, seed):
    P, eta = _new_P(seed), 10.0 ** -seed / 3.0
    original = load_gains(gains_copy)
    returned = write_P_into_gains(gains_copy, P, eta, gains_copy)  # in place, as the CLI
    reloaded = load_gains(gains_copy)
    # rtol=0: repr(float) text reads back to the same double
    assert_allclose(reloaded.P, P, rtol=0, atol=0)
    assert_allclose(returned.P, P, rtol=0, atol=0)
    assert reloaded.eta == returned.eta == eta
    for field in ("Gamma", "kappa", "chi", "Pi", "K_P", "boundary_layer_width"):
        assert_allclose(getattr(reloaded, field), getattr(original, field), rtol=0, atol=0)
    assert reloaded.switching == original.switching
    assert reloaded.friction_compensation_N_m == original.friction_compensation_N_m


def test_writing_the_file_s_own_values_changes_nothing(gains_copy):
    before = gains_copy.read_text()
    g = load_gains(gains_copy)
    write_P_into_gains(gains_copy, g.P, g.eta, gains_copy)
    assert gains_copy.read_text() == before


def test_an_inline_P_stays_inline(tmp_path):
    src = tmp_path / "inline.yaml"
    text = DESIGNED.read_text()
    start = text.index("P:\n")
    end = text.index("# Pi,")
    src.write_text(text[:start] + "P: [" + ", ".join(["[0, 0, 0, 0, 0, 0]"] * 6) + "]\n"
                   + text[end:])
    write_P_into_gains(src, 0.5 * np.eye(6), 0.25, src)
    after = src.read_text()
    assert after.count("P: [[0.5, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.5,") == 1
    assert _comments(after) == _comments(text)
    assert_allclose(load_gains(src).P, 0.5 * np.eye(6), rtol=0, atol=0)


def test_refused_input_leaves_the_file_and_no_temporary_file(gains_copy):
    before = gains_copy.read_text()
    with pytest.raises(ValueError, match="6x6"):
        write_P_into_gains(gains_copy, np.eye(5), 0.1, gains_copy)
    no_eta = gains_copy.with_name("no_eta.yaml")
    no_eta.write_text("\n".join(l for l in before.splitlines() if not l.startswith("eta:")))
    with pytest.raises(ValueError, match="no top-level eta"):
        write_P_into_gains(no_eta, np.eye(6), 0.1, gains_copy)
    # a P that load_gains refuses (not positive semi-definite): checked before the
    # file is replaced
    with pytest.raises(Exception, match="positive semi-definite"):
        write_P_into_gains(gains_copy, -np.eye(6), 0.1, gains_copy)
    assert gains_copy.read_text() == before
    assert sorted(p.name for p in gains_copy.parent.iterdir()) == \
        ["designed_sampled.yaml", "no_eta.yaml"]
