"""Scenario files: validation with field-naming errors, built-ins, trajectory smoothness."""

import numpy as np
import pytest

from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import TABLE4, builtin_names, builtin_scenario
from octoftc.scenarios.schema import load_scenario, parse_scenario, resolved_scenario, scenario_to_toml
from octoftc.scenarios.trajectory import TrajParams, reference, smoothstep9


def test_builtins_follow_table4_with_E4():
    assert builtin_scenario("case1").faults.effectiveness == [1.0] * 8
    assert builtin_scenario("case3").faults.effectiveness == [1, 0, 1, 0, 0, 1, 0, 1]
    assert builtin_scenario("case2").faults.effectiveness == [1, 0, 0.7, 0.5, 1, 0.3, 0, 1]
    for c in TABLE4:
        assert f"{c}-paper" in builtin_names()
    p = builtin_scenario("case4-paper")
    assert (p.allocation.kind, p.allocation.weighting, p.controller.outer_form, p.modes.two_rotor_axis) == (
        "blocks", "printed", "position", "roll")
    d = builtin_scenario("case4")
    assert (d.allocation.kind, d.controller.kind, d.controller.outer_form, d.modes.two_rotor_axis) == (
        "joint", "smc", "full-reference", "pair")
    assert builtin_scenario("case3-printed").geometry == "printed"


@pytest.mark.parametrize("data,field", [
    ({"bogus": 1}, "bogus"),
    ({"faults": {"effectiveness": [1, 1, 1]}}, "faults.effectiveness"),
    ({"faults": {"effectiveness": [1, 1, 1, 1, 1, 1, 1, 1.5]}}, "faults.effectiveness.7"),
    ({"faults": {"effectiveness": [1, 1, 1, 1, 1, 1, 1, -0.1]}}, "faults.effectiveness.7"),
    ({"duration_s": 0}, "duration_s"),
    ({"duration_s": -5}, "duration_s"),
    ({"dt_s": 0}, "dt_s"),
    ({"dt_s": -1e-3}, "dt_s"),
    ({"wind": {"preset": "paper-indoor", "speed": 3}}, "wind.speed"),
    ({"controller": {"inner_form": "magic"}}, "controller.inner_form"),
    ({"noise": {"variance": [1e-7, 1e-7]}}, "noise.variance"),
    ({"limits": {"tilt_max_deg": 95}}, "limits.tilt_max_deg"),
])
def test_invalid_scenarios_name_the_field(data, field):
    with pytest.raises(ConfigError) as err:
        parse_scenario(data)
    msg = str(err.value)
    assert field.split(".")[-1] in msg or field in msg, msg
    assert "=" in msg  # the value given is shown


def test_toml_roundtrip_is_exact(tmp_path):
    sc = builtin_scenario("case2-paper").with_(seed=7, **{"faults.onset_s": 3.0, "fdi.delay_s": 0.1})
    p = tmp_path / "s.toml"
    p.write_text(scenario_to_toml(sc))
    back = load_scenario(p)
    assert back == resolved_scenario(sc)  # the vehicle comes back embedded, field for field
    assert back.vehicle.name == "storm8" and scenario_to_toml(back) == scenario_to_toml(sc)


def test_unknown_key_in_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\n[faults]\neffectivness = [1,1,1,1,1,1,1,1]\n')
    with pytest.raises(ConfigError, match="effectivness"):
        load_scenario(p)
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")


def test_unknown_builtin():
    with pytest.raises(ConfigError, match="case9"):
        builtin_scenario("case9")


def test_smoothstep_is_C4():
    # sigma(0) = 0, sigma(1) = 1, derivatives 1..4 vanish at both ends (numerical check of 3 and 4)
    s = np.array([0.0, 1e-3, 0.5, 1 - 1e-3, 1.0])
    sig = np.array([smoothstep9(x)[0] for x in s])
    assert sig[0] == 0 and sig[-1] == 1 and sig[2] == pytest.approx(0.5)
    assert smoothstep9(1e-3)[0] < 1e-12 and 1 - smoothstep9(1 - 1e-3)[0] < 1e-12  # O(s^5) at the ends


def test_reference_derivatives_are_consistent():
    T = TrajParams(0.1, -10.0, 10.0, 2.0, 1.0)
    out = np.zeros(9)
    h = 1e-5
    for t in (0.5, 1.7, 5.0, 12.0, 40.0):
        reference(t + h, T, out)
        p1 = out.copy()
        reference(t - h, T, out)
        p0 = out.copy()
        reference(t, T, out)
        np.testing.assert_allclose((p1[:3] - p0[:3]) / (2 * h), out[3:6], atol=1e-7)
        np.testing.assert_allclose((p1[3:6] - p0[3:6]) / (2 * h), out[6:9], atol=1e-6)
    reference(0.0, T, out)
    assert np.all(out == 0.0)  # starts at rest at the origin (D6)
    reference(30.0, T, out)
    tau = 30.0 - 1.0  # warped time after the ramp
    assert out[0] == pytest.approx(np.sin(0.2 * tau) * np.cos(0.1 * tau))  # eq. (103)
    assert out[1] == pytest.approx(np.sin(0.2 * tau) * np.sin(0.1 * tau))
    assert out[2] == -10.0


# -- issue 12: strict types, finite floats, safe names ---------------------------------------
@pytest.mark.parametrize("change, field", [
    ({"trajectory.z_des_m": float("nan")}, "trajectory.z_des_m"),
    ({"trajectory.psi_d_deg": float("inf")}, "trajectory.psi_d_deg"),
    ({"controller.inner.Phi": float("-inf")}, "controller.inner.Phi"),
    ({"limits.tilt_max_deg": float("nan")}, "limits.tilt_max_deg"),
    ({"seed": True}, "seed"), ({"seed": 2**63}, "seed"), ({"log_every": 1.0}, "log_every"),
    ({"duration_s": True}, "duration_s"), ({"duration_s": "2"}, "duration_s"),
    ({"noise.enabled": "yes"}, "noise.enabled"), ({"allocation.redistribute": 1}, "allocation.redistribute"),
    ({"faults.effectiveness": [1, 1, 1, 1, 1, 1, 1, True]}, "faults.effectiveness"),
    ({"noise.variance": float("inf")}, "noise.variance"),
    ({"name": "../x"}, "name"), ({"name": "a" * 101}, "name"), ({"name": "/abs"}, "name"),
    ({"controller.outer.Q": [1e300] * 9}, "controller.outer.Q"),
])
def test_meaningless_values_are_refused_naming_the_field(change, field):
    with pytest.raises(ConfigError) as e:
        builtin_scenario("case1").with_(**change)
    assert e.value.field.startswith(field)


def test_integers_accepted_for_floats_and_safe_names_kept():
    sc = builtin_scenario("case1").with_(duration_s=2, name="a-b_c.1", **{"trajectory.z_des_m": -5})
    assert sc.duration_s == 2.0 and isinstance(sc.duration_s, float)
    assert all(builtin_scenario(n).name == n for n in builtin_names())


def test_safety_net_covers_fields_declared_with_plain_types():
    # a field added later as plain `float`/`int` still refuses bool, str and NaN
    from octoftc.scenarios.schema import _Model

    class Later(_Model):
        x: float = 0.0
        n: int = 0

    for bad in ({"x": True}, {"x": "1"}, {"x": float("nan")}, {"n": True}):
        with pytest.raises(Exception, match="boolean|string|finite"):
            Later(**bad)
    assert Later(x=1, n=2).x == 1.0


def test_relative_vehicle_path_is_relative_to_the_scenario_file(tmp_path, monkeypatch):
    import shutil
    from importlib import resources

    d = tmp_path / "d"
    d.mkdir()
    shutil.copy(resources.files("octoftc") / "presets" / "vehicles" / "hexa.toml", d / "v.toml")
    (d / "s.toml").write_text('vehicle = "v.toml"\n[faults]\neffectiveness = [1, 1, 1, 1, 1, 1]\n')
    monkeypatch.chdir(tmp_path)
    sc = load_scenario("d/s.toml")
    assert sc.vehicle == str((d / "v.toml").resolve())
    embedded = resolved_scenario(sc)
    assert embedded.vehicle.n_rotors == 6 and "[vehicle]" in scenario_to_toml(sc)


def test_trim_subset_refuses_the_roll_axis_it_would_ignore():
    """allocation.kind = trim-subset always keeps a pair's own axis, so modes.two_rotor_axis = "roll"
    is refused (naming the field) instead of being ignored; "pair" is accepted."""
    sc = builtin_scenario("case4-spin-trim")
    assert sc.allocation.kind == "trim-subset" and sc.modes.two_rotor_axis == "pair"
    with pytest.raises(ConfigError) as e:
        sc.with_(**{"modes.two_rotor_axis": "roll"})
    assert e.value.field == "modes.two_rotor_axis" and "trim-subset" in str(e.value)
