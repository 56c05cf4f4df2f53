"""Rig files: the shipped rig loads; every kind of bad file is refused with a
ConfigError whose message names the file and the dotted field.

Bad files are modified copies of the shipped rig: loaded with PyYAML, changed,
dumped into tmp_path (PyYAML writes NaN as ``.nan`` and infinity as ``.inf``).
"""

import copy
import hashlib
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from wdpr_hil.config.loading import ConfigError
from wdpr_hil.model.kinematics import wire_jacobian
from wdpr_hil.config.rig import load_rig

ROOT = Path(__file__).resolve().parent.parent
RIG_PATH = ROOT / "rigs" / "wind_tunnel_8w.yaml"


def _numbers_as_floats(node):
    """PyYAML (YAML 1.1) reads ``4.0e4`` (no exponent sign) as a string; turn
    such strings back into floats so the dumped variants hold plain numbers."""
    if isinstance(node, dict):
        return {k: _numbers_as_floats(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_numbers_as_floats(v) for v in node]
    if isinstance(node, str):
        try:
            return float(node)
        except ValueError:
            return node
    return node


@pytest.fixture(scope="module")
def raw(rig_path):
    data = _numbers_as_floats(yaml.safe_load(rig_path.read_text()))
    assert data["wires"]["axial_stiffness_N"] == 4.0e4
    assert isinstance(data["name"], str)
    return data


def legacy_can_section():
    """The ``can:`` section of a rig file of the schema before bus files: the values of
    the bundled imac_fd bus, the DBC path absolute (so a copy anywhere loads), its
    watchdogs in control periods of the shipped rig's period (that schema had no seconds)."""
    bus = yaml.safe_load((ROOT / "rigs" / "can" / "imac_fd.yaml").read_text())
    period_s = yaml.safe_load(RIG_PATH.read_text())["control"]["period_s"]
    section = {k: v for k, v in bus.items() if k not in ("name", "profile", "channels")}
    section["dbc"] = str((ROOT / "rigs" / "can" / bus["dbc"]).resolve())
    for kind in ("command", "feedback"):
        section[f"{kind}_timeout_periods"] = round(section.pop(f"{kind}_timeout_s") / period_s)
    return section


@pytest.fixture(scope="module")
def legacy_raw(raw):
    """The shipped rig as a file of the older schema: a can section, no bus."""
    data = copy.deepcopy(raw)
    del data["bus"]
    data["can"] = legacy_can_section()
    return data


def write_variant(tmp_path, raw, change, name="bad_rig.yaml"):
    data = copy.deepcopy(raw)
    change(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def expect_config_error(path, field):
    """load_rig(path) must raise ConfigError naming ``path`` and ``field``."""
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    assert f"field '{field}'" in msg, msg
    assert info.value.field == field
    return info.value


def numpy_jacobian_at_home(p_PA, p_WB, home):
    """Twist Jacobian at a pose with zero angles, from the definition."""
    assert np.allclose(home[3:], 0.0)
    rows = []
    for a, b in zip(np.asarray(p_PA, float), np.asarray(p_WB, float)):
        r = a  # R = I at home
        l = b - np.asarray(home[:3], float) - r
        u = l / np.linalg.norm(l)
        rows.append(-np.concatenate([u, np.cross(r, u)]))
    return np.array(rows)


# ------------------------------------------------------------- the good file
def test_shipped_rig_loads(rig, rig_path, raw):
    assert rig.name == "wind_tunnel_8w"
    assert rig.path == str(rig_path)
    assert rig.p_PA.shape == (8, 3) and rig.p_WB.shape == (8, 3)
    assert_allclose(rig.p_PA, raw["geometry"]["p_PA"], rtol=0, atol=0)
    assert_allclose(rig.p_WB, raw["geometry"]["p_WB"], rtol=0, atol=0)
    assert_allclose(rig.home_pose, [0, 0, -0.582, 0, 0, 0], rtol=0, atol=0)
    assert rig.mass_kg == pytest.approx(1.028, rel=1e-12)
    assert rig.mu == pytest.approx(0.0025 * math.pi, rel=1e-12)   # Table 2
    assert rig.M0 == pytest.approx(7e-5, rel=1e-12)
    assert rig.C0 == pytest.approx(0.005, rel=1e-12)
    assert_allclose(rig.gravity_W, [0, 0, 9.82], rtol=0, atol=0)   # z axis down
    assert_allclose(rig.inertia_P_kg_m2, np.diag(raw["platform"]["inertia_diag_kg_m2"]),
                    rtol=0, atol=0)
    assert rig.tension_min_N < rig.tension_max_N
    assert len(rig.sha256) == 64
    # the shipped geometry is well away from the singularity threshold
    sv = np.linalg.svd(wire_jacobian(rig, rig.home_pose), compute_uv=False)
    assert sv[-1] > raw["geometry"]["min_jacobian_singular_value"]
    assert sv[-1] == pytest.approx(0.1228, abs=5e-4)


def _sha256_of(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_rig_hash_is_the_sha256_of_the_file_bytes(rig, rig_path, tmp_path):
    """``Rig.sha256`` is the SHA-256 of the file's bytes, so it names the very file a run
    used: a byte-for-byte copy elsewhere has the same hash, and any change of the bytes
    -- a value, or only a comment -- gives another one."""
    assert rig.sha256 == _sha256_of(rig_path)
    # a copy in another folder (its bus a bundled name, so it still loads), one line added
    # so that its bytes differ
    text = rig_path.read_text()
    assert text.count("bus: imac_fd") == 1
    moved = tmp_path / "copy.yaml"
    moved.write_text("# a copy\n" + text)
    copied = load_rig(moved)
    assert copied.bus == rig.bus
    assert copied.sha256 == _sha256_of(moved) != rig.sha256
    same = tmp_path / "elsewhere" / "same_bytes.yaml"
    same.parent.mkdir()
    same.write_bytes(moved.read_bytes())
    assert load_rig(same).sha256 == copied.sha256
    # a comment: every value as before, other bytes, another hash
    commented = tmp_path / "commented.yaml"
    commented.write_bytes(moved.read_bytes() + b"# checked 2026-12-18\n")
    with_comment = load_rig(commented)
    assert with_comment.sha256 == _sha256_of(commented)
    assert with_comment.sha256 != copied.sha256
    assert_array_equal(with_comment.p_WB, copied.p_WB)
    assert with_comment.mass_kg == copied.mass_kg
    # one value: another hash
    assert text.count("mass_kg: 1.028") == 1
    heavier = tmp_path / "heavier.yaml"
    heavier.write_text(moved.read_text().replace("mass_kg: 1.028", "mass_kg: 1.029"))
    assert load_rig(heavier).sha256 == _sha256_of(heavier)
    assert len({_sha256_of(p) for p in (rig_path, moved, commented, heavier)}) == 4


# ------------------------------------------------------------- bad files
def _set(section, key, value):
    def change(d):
        d[section][key] = value
    return change


def _drop(section, key):
    def change(d):
        del d[section][key]
    return change


def _vision_without_filter_bandwidth(d):
    d["sensor"]["mode"] = "vision"
    d["sensor"]["vision_filter_bandwidth_rad_s"] = 0.0


def _nan_in_p_WB(d):
    d["geometry"]["p_WB"][3][1] = float("nan")


def _inf_in_home(d):
    d["geometry"]["home_pose"][2] = float("inf")


BAD = [
    # (id, change, field)
    ("missing_rotor_inertia", _drop("drives", "rotor_inertia_kg_m2"), "drives.rotor_inertia_kg_m2"),
    ("missing_mass", _drop("platform", "mass_kg"), "platform.mass_kg"),
    ("missing_section", lambda d: d.pop("sensor"), "sensor"),
    ("unknown_drive_field", _set("drives", "gear_backlash_rad", 0.001), "drives.gear_backlash_rad"),
    ("unknown_top_field", lambda d: d.update(colour="red"), "colour"),
    ("p_PA_7_rows", lambda d: d["geometry"].update(p_PA=d["geometry"]["p_PA"][:7]), "geometry.p_PA"),
    ("p_WB_9_rows", lambda d: d["geometry"]["p_WB"].append([0.0, 0.0, 0.0]), "geometry.p_WB"),
    ("p_PA_2_columns", lambda d: d["geometry"].update(p_PA=[p[:2] for p in d["geometry"]["p_PA"]]),
     "geometry.p_PA"),
    ("home_5_entries", lambda d: d["geometry"]["home_pose"].pop(), "geometry.home_pose"),
    ("mass_zero", _set("platform", "mass_kg", 0.0), "platform.mass_kg"),
    ("mass_negative", _set("platform", "mass_kg", -1.028), "platform.mass_kg"),
    ("mass_nan", _set("platform", "mass_kg", float("nan")), "platform.mass_kg"),
    ("rotor_inertia_zero", _set("drives", "rotor_inertia_kg_m2", 0.0), "drives.rotor_inertia_kg_m2"),
    ("mu_negative", _set("drives", "transmission_m_per_rad", -0.00785), "drives.transmission_m_per_rad"),
    ("viscous_negative", _set("drives", "viscous_friction_N_m_s_per_rad", -0.005),
     "drives.viscous_friction_N_m_s_per_rad"),
    ("inertia_zero_moment", _set("platform", "inertia_diag_kg_m2", [0.003, 0.0, 0.02]),
     "platform.inertia_diag_kg_m2"),
    ("inertia_not_triangle", _set("platform", "inertia_diag_kg_m2", [0.003, 0.005, 0.02]),
     "platform.inertia_diag_kg_m2"),
    ("nan_in_p_WB", _nan_in_p_WB, "geometry.p_WB"),
    ("inf_in_home_pose", _inf_in_home, "geometry.home_pose"),
    ("tension_min_equals_max", _set("wires", "tension_min_N", 60.0), "wires.tension_min_N"),
    ("tension_min_above_max", _set("wires", "tension_min_N", 80.0), "wires.tension_min_N"),
    ("peak_below_rated", _set("drives", "peak_torque_N_m", 1.0), "drives.peak_torque_N_m"),
    ("near_singular_threshold", _set("geometry", "min_jacobian_singular_value", 0.2),
     "geometry.p_PA"),
    ("pose_residual_limit_zero", _set("control", "pose_residual_max_m", 0.0),
     "control.pose_residual_max_m"),
    ("sensor_mode_unknown", _set("sensor", "mode", "laser"), "sensor.mode"),
    ("vision_filter_bandwidth_zero", _vision_without_filter_bandwidth,
     "sensor.vision_filter_bandwidth_rad_s"),
    ("vision_filter_above_nyquist", _set("sensor", "vision_filter_bandwidth_rad_s", 4000.0),
     "sensor.vision_filter_bandwidth_rad_s"),
    ("bus_unknown", lambda d: d.update(bus="no_such_bus"), "bus"),
    ("bus_file_missing", lambda d: d.update(bus="can/no_such_bus.yaml"), "bus"),
    ("bus_and_can_section", lambda d: d.update(can=legacy_can_section()), "bus"),
]


# A rig file of the schema before bus files: its can section is checked as before.
LEGACY_BAD = [
    ("can_variant_unknown", _set("can", "variant", "flexray"), "can.variant"),
    ("can_bitrate_zero", _set("can", "bitrate", 0), "can.bitrate"),
    ("can_fd_data_bitrate_below_nominal", _set("can", "data_bitrate", 500000),
     "can.data_bitrate"),
    ("can_bus_load_above_one", _set("can", "max_bus_load", 1.5), "can.max_bus_load"),
    ("can_timeout_periods_zero", _set("can", "feedback_timeout_periods", 0),
     "can.feedback_timeout_periods"),
    ("can_unknown_field", _set("can", "node_id", 3), "can.node_id"),
    ("can_dbc_missing", _set("can", "dbc", "no_such_database.dbc"), "can.dbc"),
]


@pytest.mark.parametrize("change, field", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_rig_file_is_refused_naming_file_and_field(tmp_path, raw, change, field):
    path = write_variant(tmp_path, raw, change)
    expect_config_error(path, field)


@pytest.mark.parametrize("change, field", [b[1:] for b in LEGACY_BAD],
                         ids=[b[0] for b in LEGACY_BAD])
def test_bad_can_section_of_an_older_rig_file_is_refused(tmp_path, legacy_raw, change, field):
    path = write_variant(tmp_path, legacy_raw, change)
    expect_config_error(path, field)


def test_nan_is_written_as_yaml_nan(tmp_path, raw):
    # the NaN case above really exercises YAML's .nan
    path = write_variant(tmp_path, raw, _nan_in_p_WB)
    assert ".nan" in path.read_text()


def _all_attachments_at_origin(d):
    d["geometry"]["p_PA"] = [[0.0, 0.0, 0.0] for _ in range(8)]


def _planar(d):
    # every attachment point and every pulley in the horizontal plane of P at
    # home: u_i and r_i lie in that plane, so r_i x u_i is vertical and the
    # z, roll and pitch columns of J vanish.
    z = d["geometry"]["home_pose"][2]
    d["geometry"]["p_PA"] = [[x, y, 0.0] for x, y, _ in d["geometry"]["p_PA"]]
    d["geometry"]["p_WB"] = [[x, y, z] for x, y, _ in d["geometry"]["p_WB"]]


@pytest.mark.parametrize("change", [_all_attachments_at_origin, _planar],
                         ids=["attachments_at_origin", "planar"])
def test_rank_deficient_geometry_is_refused(tmp_path, raw, change):
    data = copy.deepcopy(raw)
    change(data)
    g = data["geometry"]
    J = numpy_jacobian_at_home(g["p_PA"], g["p_WB"], g["home_pose"])
    rank = np.linalg.matrix_rank(J)
    assert rank == 3, "the constructed geometry must really lose rank"
    path = write_variant(tmp_path, raw, change)
    err = expect_config_error(path, "geometry.p_PA")
    m = re.search(r"rank (\d+)", str(err))
    assert m is not None and int(m.group(1)) == rank, str(err)


def test_nonexistent_file_is_refused(tmp_path):
    path = tmp_path / "no_such_rig.yaml"
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    assert str(path) in str(info.value)
    assert "no such file" in str(info.value)


def test_invalid_yaml_is_refused(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    assert str(path) in str(info.value)


# ------------------------------------------------ defects found and fixed

@pytest.mark.parametrize("change, field", [
    (_set("platform", "mass_kg", "heavy"), "platform.mass_kg"),
    (_set("drives", "encoder_counts_per_rev", 1.5), "drives.encoder_counts_per_rev"),
], ids=["string_mass", "float_encoder_counts"])
def test_wrong_type_names_the_field(tmp_path, raw, change, field):
    path = write_variant(tmp_path, raw, change)
    expect_config_error(path, field)


def test_non_mapping_section_names_the_section(tmp_path, raw):
    path = write_variant(tmp_path, raw, lambda d: d.update(drives=None))
    expect_config_error(path, "drives")


def test_zero_length_wire_at_home_is_refused(tmp_path, raw):
    def change(d):
        d["geometry"]["p_PA"][0] = [0.0, 0.0, 0.0]
        d["geometry"]["p_WB"][0] = list(d["geometry"]["home_pose"][:3])
    path = write_variant(tmp_path, raw, change)
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    assert str(path) in str(info.value) and "geometry." in str(info.value)


def test_rig_files_written_before_the_sensor_mode_and_wire_model_load_with_defaults(tmp_path):
    """A rig file without sensor.mode, sensor.vision_filter_bandwidth_rad_s and
    wires.model (the schema before they existed) measures with the encoders, as the
    rig does, and simulates elastic wires."""
    import yaml
    root = Path(__file__).resolve().parent.parent
    d = yaml.safe_load((root / "rigs" / "wind_tunnel_8w.yaml").read_text())
    for section, key in (("sensor", "mode"), ("sensor", "vision_filter_bandwidth_rad_s"),
                         ("wires", "model")):
        del d[section][key]
    del d["bus"]                      # nor bus files: a can section
    d["can"] = legacy_can_section()
    path = tmp_path / "old_schema.yaml"
    path.write_text(yaml.safe_dump(d))
    rig = load_rig(path)
    assert rig.sensor.mode == "encoders"
    assert rig.config.wires.model == "elastic"
