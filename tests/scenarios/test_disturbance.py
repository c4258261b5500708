"""The scenario's ``[disturbance]``: a deterministic air step in body axes (docs/scenarios.md).

Validated with the field named (exit 2 from the CLI); from its onset the air stage adds it to the
Dryden gusts (wind on) or makes it the whole air input (wind off); absent, nothing changes.
"""

import subprocess
import sys

import numpy as np
import pytest

from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.scenarios.schema import load_scenario, parse_scenario, resolved_scenario, scenario_to_toml
from octoftc.sim.engine import prepare, simulate

AIR = ("wind_u", "wind_v", "wind_w", "gust_p", "gust_q", "gust_r")
STEP = {"onset_s": 0.2, "wind_mps": [2.0, -1.0, 0.5], "gust_radps": [0.3, 0.0, -0.2]}


def _air(res):
    return np.column_stack([res.channel(c) for c in AIR])


@pytest.mark.parametrize("table, field", [
    ({"onset_s": -1.0}, "disturbance.onset_s"),
    ({"onset_s": float("inf")}, "disturbance.onset_s"),
    ({"onset_s": True}, "disturbance.onset_s"),
    ({"wind_mps": [1.0, 2.0]}, "disturbance.wind_mps"),
    ({"gust_radps": [0.0, 0.0, 0.0, 1.0]}, "disturbance.gust_radps"),
    ({"wind_mps": [float("nan"), 0.0, 0.0]}, "disturbance.wind_mps"),
    ({"gust_radps": [0.0, "1", 0.0]}, "disturbance.gust_radps"),
    ({"speed": 3.0}, "disturbance.speed"),
])
def test_bad_disturbance_is_refused_naming_the_field(table, field):
    with pytest.raises(ConfigError) as e:
        parse_scenario({"disturbance": table})
    assert e.value.field.startswith(field)
    assert field in str(e.value) and "=" in str(e.value)  # the field and the value given


def test_bad_disturbance_exits_2_from_the_cli(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[disturbance]\nonset_s = -0.5\n")
    r = subprocess.run([sys.executable, "-m", "octoftc.cli", "run", str(bad), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "disturbance.onset_s" in r.stderr and not (tmp_path / "o").exists()


def test_off_by_default_and_round_trips_through_toml(tmp_path):
    sc = builtin_scenario("case1")
    assert sc.disturbance is None and "disturbance" not in scenario_to_toml(sc)  # written files unchanged
    lp = prepare(sc.with_(duration_s=0.01)).lp
    assert lp.dist_onset_s == np.inf and np.array_equal(lp.dist_air, np.zeros(6))
    sc = sc.with_(disturbance=STEP)
    p = tmp_path / "s.toml"
    p.write_text(scenario_to_toml(sc))
    back = load_scenario(p)
    assert back == resolved_scenario(sc) and back.disturbance.wind_mps == [2.0, -1.0, 0.5]
    lp = prepare(back.with_(duration_s=0.01)).lp
    assert lp.dist_onset_s == 0.2
    np.testing.assert_array_equal(lp.dist_air, [2.0, -1.0, 0.5, 0.3, 0.0, -0.2])


def test_the_step_is_the_air_input_in_still_air_and_added_to_the_gusts():
    base = builtin_scenario("case1").with_(duration_s=0.5)
    still = base.with_(**{"wind.enabled": False})
    res = simulate(still.with_(disturbance=STEP))
    t = res.channel("t")
    air = _air(res)
    step = np.array(STEP["wind_mps"] + STEP["gust_radps"])
    assert np.array_equal(air[t < 0.2], np.zeros_like(air[t < 0.2]))
    assert np.array_equal(air[t >= 0.2], np.broadcast_to(step, air[t >= 0.2].shape))
    ref = simulate(still)
    assert np.array_equal(res.log[t < 0.2], ref.log[t < 0.2])  # nothing changes before the onset
    assert not np.array_equal(res.log[-1], ref.log[-1])  # the plant felt it
    gusty, plain = simulate(base.with_(disturbance=STEP)), simulate(base)
    before = t < 0.2
    assert np.array_equal(gusty.log[before], plain.log[before])
    # at the onset the state and the gusts are those of the flight without it (the step draws no random
    # number): the air input is theirs plus the step (later the attitude, which rotates the gusts, differs)
    k = int(np.flatnonzero(~before)[0])
    np.testing.assert_allclose(_air(gusty)[k] - _air(plain)[k], step, atol=1e-12, rtol=0)
    assert np.array_equal(gusty.log[k, :13], plain.log[k, :13])
