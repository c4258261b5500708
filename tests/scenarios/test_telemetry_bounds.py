"""Issue 25 item 9: [telemetry] sizes bounded by the run, enabled or not."""

from __future__ import annotations

import pytest

from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario


@pytest.mark.parametrize("enabled", [False, True])
@pytest.mark.parametrize("change, field, words", [
    ({"telemetry.delay_s": 1e300}, "telemetry.delay_s", "delay_s <= duration_s"),
    ({"telemetry.delay_s": 1e7}, "telemetry.delay_s", "delay_s <= duration_s"),
    ({"telemetry.rate_hz": 1e-300}, "telemetry.rate_hz", "rate_hz >= 1/duration_s"),
    ({"telemetry.rate_hz": 1e12}, "telemetry.rate_hz", "rate_hz <= 1/dt_s"),
])
def test_telemetry_sizes_are_bounded_by_the_run(enabled, change, field, words):
    sc = builtin_scenario("case1").with_(duration_s=10.0)
    with pytest.raises(ConfigError) as e:
        sc.with_(**{"telemetry.enabled": enabled, **change})
    assert e.value.field == field and words in str(e.value)


def test_long_delay_within_the_run_is_bounded_and_nothing_is_allocated_when_off():
    from octoftc.sim.engine import Simulator

    sc = builtin_scenario("case1").with_(duration_s=20000.0, log_every=0)
    with pytest.raises(ConfigError, match="samples in flight"):
        sc.with_(**{"telemetry.delay_s": 15000.0})
    off = sc.with_(duration_s=2.0, **{"telemetry.delay_s": 2.0})
    assert Simulator(off).context.ls.telem_buf.shape[0] == 1  # disabled: no delay buffer
    on = off.with_(**{"telemetry.enabled": True})
    assert Simulator(on).context.ls.telem_buf.shape[0] == 2001
    assert sc.with_(**{"telemetry.rate_hz": 1000.0, "telemetry.delay_s": 0.5}).telemetry.delay_s == 0.5


def test_kalman_refuses_telemetry_it_cannot_work_with():
    """Item 10: kalman with ESC telemetry at <= 100 Hz isolated healthy rotors and crashed a
    fault-free flight; it is refused by name below 200 Hz (measured boundary)."""
    sc = builtin_scenario("case1").with_(**{"fdi": {"kind": "kalman"}})
    for rate in (100.0, 150.0, 10.0):
        with pytest.raises(ConfigError) as e:
            sc.with_(**{"telemetry.enabled": True, "telemetry.rate_hz": rate})
        assert e.value.field == "telemetry.rate_hz" and "kalman" in str(e.value) and "200" in str(e.value)
    sc.with_(**{"telemetry.enabled": True, "telemetry.rate_hz": 200.0})
    sc.with_(**{"telemetry.rate_hz": 10.0})  # telemetry off: no constraint
    builtin_scenario("case1").with_(**{"telemetry.enabled": True, "telemetry.rate_hz": 10.0})  # oracle
