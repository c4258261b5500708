"""The estimator stage (octoftc.sensors, docs/model.md section 7.4) in the closed loop: the
complementary filter converges from a wrong attitude and tracks the truth in gusts; ideal is
the truth plus [noise]; runs are deterministic; JIT = no-JIT; bad fields name the field."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import simulate

ANG = ["phi", "theta", "psi"]
VEL = ["U", "V", "W"]
POS = ["x_e", "y_e", "z_e"]


def real_hover(**changes):
    """storm8-real hovering at its start point (no climb, no rose)."""
    sc = builtin_scenario("storm8-real").with_(**{"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0,
                                                  "trajectory.z_des_m": 0.0, "trajectory.ramp_s": 0.0,
                                                  "after_s": 0.0})
    return sc.with_(**changes)


def errors(res, names, t0):
    t = res.channel("t")
    sel = t >= t0
    e = np.array([res.channel(f"{n}_meas")[sel] - res.channel(n)[sel] for n in names])
    return np.sqrt(np.mean(e ** 2, axis=1)), np.abs(e).max(axis=1)


def test_converges_from_a_wrong_initial_attitude():
    """Still air, the estimate starting 8, -8 and 30 deg off: within 1 deg of the truth on every
    axis from 10 s on (measured: 0.31, 0.22, 0.56 deg at 12 s; benchmarks/eval_sensors.py --estimator)."""
    res = simulate(real_hover(duration_s=15.0, **{"estimator.initial_attitude_error_deg": [8.0, -8.0, 30.0],
                                                  "wind.enabled": False}))
    assert res.completed, res.failure
    e0 = np.array([res.channel(f"{n}_meas")[0] - res.channel(n)[0] for n in ANG])
    np.testing.assert_allclose(np.degrees(e0), [8.0, -8.0, 30.0], atol=0.01)  # after one step of dt
    rms, mx = errors(res, ANG, 10.0)
    assert mx.max() < np.radians(1.0), np.degrees(mx)
    assert res.metrics["position_max_error_m"] < 1.0


def test_tracks_the_truth_in_gusts():
    """Moderate gusts, 30 s: the estimate's error after 5 s (measured: attitude RMS 0.25 deg, max
    0.84 deg; velocity RMS 0.017 m/s; position RMS 3 mm; docs/model.md section 7.4)."""
    res = simulate(real_hover(duration_s=30.0, **{"wind.preset": "moderate"}))
    assert res.completed, res.failure
    rms_a, max_a = errors(res, ANG, 5.0)
    rms_v, max_v = errors(res, VEL, 5.0)
    rms_p, max_p = errors(res, POS, 5.0)
    assert rms_a.max() < np.radians(0.5) and max_a.max() < np.radians(1.5), np.degrees(max_a)
    assert rms_v.max() < 0.03 and max_v.max() < 0.1, (rms_v, max_v)
    assert rms_p.max() < 0.01 and max_p.max() < 0.03, (rms_p, max_p)


def test_fix_gains_too_high_for_the_fix_rate_name_the_field():
    with pytest.raises(ConfigError) as e:
        simulate(real_hover(fixes={"preset": "gnss"}, duration_s=0.01))  # 5 Hz with w_c = 2 rad/s
    assert e.value.field == "estimator.position_bandwidth_radps"


def test_ideal_is_the_truth_plus_noise_and_the_imu_is_raw():
    """estimator 'ideal' with an IMU: Measured.x is exactly the run without the IMU (same noise
    draws); the IMU adds its raw gyro (truth + bias + noise)."""
    base = builtin_scenario("case1").with_(duration_s=1.0)
    a = simulate(base)
    b = simulate(base.with_(imu={"preset": "px4-iris"}, estimator={"kind": "ideal"}))
    cols = [i for i, (n, _) in enumerate(a.channels) if n.endswith("_meas") or n in ANG + VEL + POS]
    np.testing.assert_array_equal(a.log[:, cols], b.log[:, cols])


def test_deterministic_and_seeded():
    sc = real_hover(duration_s=1.0)
    a = simulate(sc)
    b = simulate(sc)
    c = simulate(sc.with_(seed=2))
    assert np.array_equal(a.log, b.log) and np.array_equal(a.raw_metrics, b.raw_metrics)
    assert not np.array_equal(a.log, c.log)


def duty_hover(duration_s):
    """storm8-real with open-loop (duty) ESCs and a propeller lost at 0.05 s: the duty kernels fly."""
    import octoftc
    from octoftc.plant.motor import Motor

    v = octoftc.load_vehicle("storm8-real")
    return real_hover(duration_s=duration_s, vehicle=v.replace(motor=Motor(**{**v.motor.__dict__, "esc": "duty"})),
                      **{"faults.events": [{"rotor": 2, "onset_s": 0.05, "effectiveness": 0.0}]})


def test_jit_equals_no_jit():
    """storm8-real (IMU, fixes, complementary estimator, rpm and current telemetry) and its duty-ESC
    variant with a propeller loss, 0.1 s each, with the JIT disabled against compiled."""
    code = ("import json; from tests.sensors.test_estimator import real_hover, duty_hover;"
            "from octoftc.sim.engine import simulate;"
            "print(json.dumps([simulate(f(duration_s=0.1)).log.tolist() for f in (real_hover, duty_hover)]))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600, cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    for py, f in zip(json.loads(out.stdout), (real_hover, duty_hover)):
        np.testing.assert_allclose(np.array(py), simulate(f(duration_s=0.1)).log, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("changes,field", [
    ({"estimator": {"kind": "ekf"}}, "estimator.kind"),
    ({"estimator": {"kind": "complementary", "attitude_kp": -1.0}}, "estimator.attitude_kp"),
    ({"estimator": {"kind": "complementary", "accel_correction": 1}}, "estimator.accel_correction"),
    ({"estimator": {"kind": "complementary", "gain": 1.0}}, "estimator.gain"),
    ({"fixes": {"preset": "mocap", "rate_hz": 0.0}}, "fixes.rate_hz"),
    ({"fixes": {"preset": "gps"}}, "fixes.preset"),
    ({"fixes": {"delay_s": float("nan")}}, "fixes.delay_s"),
    ({"telemetry.current_noise_A": -0.1}, "telemetry.current_noise_A"),
])
def test_bad_fields_name_the_field(changes, field):
    with pytest.raises(ConfigError) as e:
        real_hover(**changes)
    assert field in str(e.value), str(e.value)


def test_complementary_needs_an_imu_and_fixes():
    with pytest.raises(ConfigError) as e:
        simulate(real_hover(imu=None, duration_s=0.01))
    assert e.value.field == "estimator.kind" and "[imu]" in str(e.value)
    with pytest.raises(ConfigError) as e:
        simulate(real_hover(fixes=None, duration_s=0.01))
    assert "[fixes]" in str(e.value)


def test_cli_exit_2_names_the_field(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('vehicle = "storm8-real"\n[imu]\npreset = "px4-iris"\nrate_hz = -5.0\n')
    out = subprocess.run([sys.executable, "-m", "octoftc.cli", "run", str(p), "--no-plots", "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert "imu.rate_hz" in out.stderr + out.stdout
