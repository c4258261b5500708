"""Vehicle records (octoftc.plant.vehicle): presets, Table 2 values, validation errors.

Every invalid value must raise :class:`octoftc.errors.ConfigError` whose message names the
field and the value given.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

import octoftc
from octoftc.errors import ConfigError
from octoftc.plant.vehicle import RPM_TO_RADPS, Vehicle, load_vehicle, vehicle_presets

STORM8_TOML = """\
name = "my-octo"
mass_kg = 1.214
inertia_kgm2 = [0.009565, 0.013746, 0.017866]
thrust_coeff_N_per_rpm2 = 7.8e-8
torque_coeff_Nm_per_rpm2 = 1.8065e-9
arm_m = 0.21
rotor_inertia_kgm2 = 5.3e-5
{extra}
[ring]
count = 8
first_azimuth_deg = 67.5
step_deg = -45.0
first_spin = 1
"""


@pytest.fixture(scope="module")
def storm8() -> Vehicle:
    return load_vehicle("storm8")


# --------------------------------------------------------------------------- presets
def test_presets_listed():
    assert {"storm8", "quad-x", "hexa"} <= set(vehicle_presets())


def test_storm8_matches_table_2(storm8):
    """Table 2 of the paper, and the E3 ring (rotor i at 67.5 - 45 (i-1) deg, spin +,-,...)."""
    assert storm8.mass_kg == 1.214
    assert storm8.inertia_kgm2 == (0.009565, 0.013746, 0.017866)
    assert storm8.thrust_coeff_N_per_rpm2 == 7.8e-8
    assert storm8.torque_coeff_Nm_per_rpm2 == 1.8065e-9
    assert storm8.arm_m == 0.21
    assert storm8.gravity_mps2 == 9.807
    assert storm8.n_rotors == 8
    assert storm8.azimuth_deg == tuple(67.5 - 45.0 * i for i in range(8))
    assert storm8.spin == (1, -1, 1, -1, 1, -1, 1, -1)
    # documented choices (docs/model.md): J_r, D1, D2, D5 defaults
    assert storm8.rotor_inertia_kgm2 == 5.3e-5
    assert storm8.drag_translational_Nspm == (0.3, 0.3, 0.3)
    assert storm8.drag_rotational_Nmsprad == (0.01436, 0.01436, 0.01436)
    assert storm8.rotor_speed_max_rpm is None and storm8.rotor_speed_sq_max == math.inf
    assert storm8.motor_time_constant_s == 0.0


def test_storm8_hover_speed(storm8):
    """Eight equal rotors carry m g at sqrt(m g / (8 b)) = 4368 rpm (C table: 'Table 2 gives 4368')."""
    assert abs(storm8.hover_speed_rpm - 4368.0) < 1.0
    assert storm8.hover_speed_rpm == pytest.approx(math.sqrt(1.214 * 9.807 / (8 * 7.8e-8)), rel=1e-15)
    assert storm8.weight_N == pytest.approx(1.214 * 9.807, rel=1e-15)


def test_d2_yaw_damping_balances_two_rotor_torque_at_1100_deg_per_s(storm8):
    """D2: N_trim = d m g / b balances D_r,z r at r = 1100 deg/s."""
    n_trim = storm8.torque_coeff_Nm_per_rpm2 * storm8.weight_N / storm8.thrust_coeff_N_per_rpm2
    assert n_trim == pytest.approx(0.2757, abs=5e-5)
    r_ss = n_trim / storm8.drag_rotational_Nmsprad[2]
    assert math.degrees(r_ss) == pytest.approx(1100.0, rel=1e-3)


def test_rpm_conversion():
    assert RPM_TO_RADPS == pytest.approx(2 * math.pi / 60, rel=1e-15)


def test_other_presets():
    quad = load_vehicle("quad-x")
    hexa = load_vehicle("hexa")
    assert quad.n_rotors == 4 and quad.spin == (1, -1, 1, -1)
    assert quad.azimuth_deg == (45.0, -45.0, -135.0, -225.0)
    assert hexa.n_rotors == 6 and hexa.spin == (1, -1, 1, -1, 1, -1)
    assert hexa.azimuth_deg == tuple(30.0 - 60.0 * i for i in range(6))


def test_vehicle_is_frozen_and_replace_validates(storm8):
    with pytest.raises(dataclasses.FrozenInstanceError):
        storm8.mass_kg = 2.0  # type: ignore[misc]
    heavier = storm8.replace(mass_kg=2.0)
    assert heavier.mass_kg == 2.0 and storm8.mass_kg == 1.214
    assert heavier.azimuth_deg == storm8.azimuth_deg
    # hashable (plant_params caches on it) and equal by value
    assert hash(storm8.replace()) == hash(storm8) and storm8.replace() == storm8


def test_toplevel_api_reexports():
    assert octoftc.load_vehicle is load_vehicle
    assert callable(octoftc.effectiveness_matrix) and callable(octoftc.state_derivative)


def test_toml_file_roundtrip(tmp_path, storm8):
    p = tmp_path / "octo.toml"
    p.write_text(STORM8_TOML.format(extra=""))
    v = load_vehicle(p)
    assert v.name == "my-octo"
    assert v.azimuth_deg == storm8.azimuth_deg and v.spin == storm8.spin
    # defaults: no drag, no lag, no limit (the paper's model (6))
    assert v.drag_translational_Nspm == (0.0, 0.0, 0.0)
    assert v.drag_rotational_Nmsprad == (0.0, 0.0, 0.0)
    assert v.motor_time_constant_s == 0.0 and v.rotor_speed_max_rpm is None
    assert load_vehicle(str(p)) == v


# --------------------------------------------------------------------------- validation
BAD_FIELDS = [
    # (change, field named in the message, value named in the message)
    ({"mass_kg": 0.0}, "mass_kg", "0.0"),
    ({"mass_kg": -1.214}, "mass_kg", "-1.214"),
    ({"mass_kg": float("nan")}, "mass_kg", "nan"),
    ({"inertia_kgm2": (0.009565, 0.0, 0.017866)}, "inertia_kgm2", "0.0"),
    ({"inertia_kgm2": (-0.009565, 0.013746, 0.017866)}, "inertia_kgm2", "-0.009565"),
    ({"thrust_coeff_N_per_rpm2": 0.0}, "thrust_coeff_N_per_rpm2", "0.0"),
    ({"torque_coeff_Nm_per_rpm2": -1.8065e-9}, "torque_coeff_Nm_per_rpm2", "-1.8065e-09"),
    ({"rotor_inertia_kgm2": -5.3e-5}, "rotor_inertia_kgm2", "-5.3e-05"),
    ({"arm_m": -0.21}, "arm_m", "-0.21"),
    ({"drag_translational_Nspm": (0.3, -0.3, 0.3)}, "drag_translational_Nspm", "-0.3"),
    ({"drag_rotational_Nmsprad": (0.0, 0.0, -0.01436)}, "drag_rotational_Nmsprad", "-0.01436"),
    ({"motor_time_constant_s": -0.02}, "motor_time_constant_s", "-0.02"),
    ({"rotor_speed_max_rpm": 0.0}, "rotor_speed_max_rpm", "0.0"),
    ({"gravity_mps2": 0.0}, "gravity_mps2", "0.0"),
    ({"spin": (1, -1, 1, -1, 1, -1, 1, 2)}, "spin", "2"),
    ({"spin": (1, -1, 1, -1, 1, -1, 1, 0)}, "spin", "0"),
]


@pytest.mark.parametrize("change,field,value", BAD_FIELDS, ids=[f"{c[1]}={c[2]}" for c in BAD_FIELDS])
def test_invalid_value_raises_config_error_naming_field_and_value(storm8, change, field, value):
    with pytest.raises(ConfigError) as ei:
        storm8.replace(**change)
    msg = str(ei.value)
    assert field in msg, msg
    assert value in msg, msg
    assert ei.value.field is not None and ei.value.field.split(".")[0] == field
    assert isinstance(ei.value, ValueError)  # catchable without knowing octoftc


def test_spin_length_must_match_azimuths(storm8):
    with pytest.raises(ConfigError) as ei:
        storm8.replace(spin=(1, -1))
    msg = str(ei.value)
    assert "spin" in msg and "azimuth_deg" in msg
    assert "2 entries" in msg and "8 rotors" in msg


def test_azimuth_count_limits(storm8):
    with pytest.raises(ConfigError) as ei:
        storm8.replace(azimuth_deg=(), spin=())
    assert "azimuth_deg" in str(ei.value)


def test_unknown_field_in_replace(storm8):
    with pytest.raises(ConfigError) as ei:
        storm8.replace(mass_lb=2.7)
    assert "mass_lb" in str(ei.value) and "2.7" in str(ei.value)


def test_unknown_preset():
    with pytest.raises(ConfigError) as ei:
        load_vehicle("storm9")
    msg = str(ei.value)
    assert "storm9" in msg and "storm8" in msg  # names the value and what is allowed
    assert ei.value.field == "vehicle" and ei.value.value == "storm9"


def test_missing_toml_file(tmp_path):
    with pytest.raises(ConfigError) as ei:
        load_vehicle(tmp_path / "nope.toml")
    assert "nope.toml" in str(ei.value)


def test_unknown_key_in_toml_file(tmp_path):
    p = tmp_path / "typo.toml"
    p.write_text(STORM8_TOML.format(extra="mass_kgs = 1.3"))
    with pytest.raises(ConfigError) as ei:
        load_vehicle(p)
    msg = str(ei.value)
    assert "mass_kgs" in msg and "1.3" in msg
    assert "unknown key" in msg or "Unexpected keyword argument" in msg
    assert "typo.toml" in msg  # names the file


def test_unknown_key_in_ring_table(tmp_path):
    p = tmp_path / "ringtypo.toml"
    p.write_text(STORM8_TOML.format(extra="").replace("first_spin = 1", "first_spn = 1"))
    with pytest.raises(ConfigError) as ei:
        load_vehicle(p)
    assert "ring.first_spn" in str(ei.value)


def test_invalid_value_in_toml_file(tmp_path):
    p = tmp_path / "neg.toml"
    p.write_text(STORM8_TOML.format(extra="").replace("mass_kg = 1.214", "mass_kg = -1.214"))
    with pytest.raises(ConfigError) as ei:
        load_vehicle(p)
    assert "mass_kg" in str(ei.value) and "-1.214" in str(ei.value)


def test_malformed_toml(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("mass_kg = = 1\n")
    with pytest.raises(ConfigError) as ei:
        load_vehicle(p)
    assert "TOML" in str(ei.value)


# -- issue 12: hostile inputs end in a ConfigError, never another exception ------------------
@pytest.mark.parametrize("raw, what", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "binary"),
    (b'name = "caf\xe9"\n', "UTF-8"),
])
def test_binary_or_non_utf8_vehicle_file(tmp_path, raw, what):
    p = tmp_path / "v.toml"
    p.write_bytes(raw)
    with pytest.raises(ConfigError, match=what) as e:
        load_vehicle(p)
    assert e.value.field == "vehicle" and str(p) in str(e.value)


@pytest.mark.parametrize("ring, field", [
    ("count = 8.7", "ring.count"), ("count = true", "ring.count"), ('count = "8"', "ring.count"),
    ("count = 0", "ring.count"), ("first_spin = 1.0", "ring.first_spin"), ("step_deg = nan", "ring.step_deg"),
    ("step_deg = true", "ring.step_deg"),
])
def test_ring_counts_are_integers_and_numbers_finite(tmp_path, ring, field):
    key = ring.split(" = ")[0]
    text = STORM8_TOML.format(extra="")
    text = "\n".join(ring if line.startswith(key + " =") else line for line in text.splitlines())
    if key not in STORM8_TOML:
        text += "\n" + ring
    p = tmp_path / "v.toml"
    p.write_text(text + "\n")
    with pytest.raises(ConfigError) as e:
        load_vehicle(p)
    assert e.value.field == field


@pytest.mark.parametrize("change, field", [
    ({"mass_kg": True}, "mass_kg"), ({"mass_kg": "1.2"}, "mass_kg"), ({"spin": (1, -1, 1, -1, 1, -1, 1, 1.0)}, "spin"),
    ({"azimuth_deg": (0.0,) * 7 + (math.inf,)}, "azimuth_deg"), ({"spin": (True,) * 8}, "spin"),
    ({"name": ""}, "name"),
])
def test_strict_types(storm8, change, field):
    with pytest.raises(ConfigError) as e:
        storm8.replace(**change)
    assert (e.value.field or "").startswith(field)


def test_a_name_where_a_vehicle_is_expected(storm8):
    from octoftc.plant.vehicle import as_vehicle

    assert as_vehicle("storm8") == storm8 and as_vehicle(storm8) is storm8
    assert load_vehicle(storm8) is storm8
    with pytest.raises(ConfigError, match="argument 'vehicle'"):
        as_vehicle("storm9")
    for bad in (8, None, 1.5, ["storm8"]):
        with pytest.raises(ConfigError, match="vehicle"):
            as_vehicle(bad)
    with pytest.raises(ConfigError, match="vehicle"):
        load_vehicle("x" * 300 + ".toml")  # a name longer than the file system allows
    with pytest.raises(ConfigError, match="vehicle"):
        load_vehicle("bad\0name")


def test_vehicle_table_loads_like_its_file(storm8):
    from dataclasses import asdict

    assert load_vehicle(asdict(storm8)) == storm8


def test_a_folder_named_like_a_preset_does_not_shadow_it(tmp_path, monkeypatch):
    """A run's output folder ``hexa-real`` in the working directory made ``vehicle = "hexa-real"``
    fail with "vehicle file 'hexa-real' does not exist"; a folder is never a vehicle file."""
    from octoftc.plant.vehicle import _load_vehicle

    monkeypatch.chdir(tmp_path)
    (tmp_path / "hexa-real").mkdir()
    (tmp_path / "nothing").mkdir()
    assert _load_vehicle("hexa-real").n_rotors == 6
    with pytest.raises(ConfigError, match="unknown vehicle preset 'nothing'"):
        _load_vehicle("nothing")
