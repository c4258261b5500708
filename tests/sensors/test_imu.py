"""IMU model (octoftc.sensors.imu, docs/model.md section 7.2): Allan deviation of a static
record, turn-on bias, the specific force."""

import numpy as np
import pytest

import octoftc
from octoftc.plant.dynamics import dcm_body_from_earth, plant_params
from octoftc.sensors.imu import IMU_PRESETS, ImuConfig, imu_params, imu_state, specific_force, static_record

RATE_HZ = 100.0
BLOCK = 10  # samples per base cluster: 0.1 s
DURATION_S = 20000.0
TAUS = np.array([0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000])


def overlapping_adev(means, m):
    """Overlapping Allan deviation at tau = m tau0 from cluster means at tau0 (IEEE Std 952, C.1)."""
    c = np.concatenate([[0.0], np.cumsum(means)])
    avg = (c[m:] - c[:-m]) / m
    d = avg[m:] - avg[:-m]
    return np.sqrt(0.5 * np.mean(d * d))


@pytest.fixture(scope="module")
def record():
    """A 20 000-s static record of the iris IMU at 100 Hz with the bias a pure random walk."""
    cfg = ImuConfig(preset="px4-iris", rate_hz=RATE_HZ, gyro_bias_correlation_s=None, accel_bias_correlation_s=None,
                    gyro_turn_on_bias=0.0, accel_turn_on_bias=0.0)
    ip = imu_params(cfg, 1.0 / RATE_HZ)
    rng = np.random.Generator(np.random.PCG64(2026))
    st = imu_state(ip, rng)
    n = int(DURATION_S * RATE_HZ)
    out = np.zeros((n // BLOCK, 6))
    static_record(ip, st, rng, n, BLOCK, out)
    tau0 = BLOCK / RATE_HZ
    adev = np.array([[overlapping_adev(out[:, j], int(round(t / tau0))) for j in range(6)] for t in TAUS])
    return cfg, adev


def fit_N_K(adev2):
    """Least squares of ADEV^2(tau) = N^2 / tau + K^2 tau / 3, in relative error."""
    A = np.column_stack([1.0 / TAUS, TAUS / 3.0]) / adev2[:, None]
    a, c = np.linalg.lstsq(A, np.ones(len(TAUS)), rcond=None)[0]
    return np.sqrt(a), np.sqrt(c)


@pytest.mark.parametrize("sensor", ["gyro", "accel"])
def test_allan_deviation_recovers_noise_density_and_random_walk(record, sensor):
    cfg, adev = record
    cols = slice(0, 3) if sensor == "gyro" else slice(3, 6)
    adev2 = np.mean(adev[:, cols] ** 2, axis=1)  # pooled over the three axes
    N_true = getattr(cfg, f"{sensor}_noise_density")
    K_true = getattr(cfg, f"{sensor}_random_walk")
    N, K = fit_N_K(adev2)
    assert N == pytest.approx(N_true, rel=0.05)
    assert K == pytest.approx(K_true, rel=0.15)
    # the slope +1/2 region: log-log slope over 200..1000 s
    s = np.polyfit(np.log(TAUS[-3:]), 0.5 * np.log(adev2[-3:]), 1)[0]
    assert s == pytest.approx(0.5, abs=0.1)
    if sensor == "gyro":  # white noise dominates at 1 s: ADEV(1 s) is the density
        i1 = int(np.flatnonzero(TAUS == 1)[0])
        assert np.sqrt(adev2[i1]) == pytest.approx(N_true, rel=0.05)


def test_turn_on_bias_has_the_preset_spread():
    ip = imu_params(ImuConfig(preset="px4-iris"), 0.001)
    b = np.array([imu_state(ip, np.random.Generator(np.random.PCG64(s))).bias for s in range(2000)])
    np.testing.assert_allclose(b[:, :3].std(), 0.0087, rtol=0.05)
    np.testing.assert_allclose(b[:, 3:].std(), 0.196, rtol=0.05)
    assert abs(b.mean(axis=0)).max() < 4 * 0.196 / np.sqrt(2000)


def test_presets_and_per_sample_noise():
    ip = imu_params(ImuConfig(preset="px4-iris"), 0.001)
    assert ip.every == 1
    np.testing.assert_allclose(ip.sigma[:3], 1.8665e-4 * np.sqrt(1000.0))  # N / sqrt(T_s)
    ip = imu_params(ImuConfig(preset="px4-iris-vibration", rate_hz=250.0), 0.001)
    assert ip.every == 4
    np.testing.assert_allclose(ip.sigma[:3], np.hypot(1.8665e-4 * np.sqrt(250.0), [0.14, 0.07, 0.03]))
    np.testing.assert_allclose(ip.sigma[3:], np.hypot(1.86e-3 * np.sqrt(250.0), [0.5, 1.7, 1.4]))
    assert IMU_PRESETS["px4-sih"]["gyro_vibration"] == [0.14, 0.07, 0.03]
    # an explicit field wins over the preset
    assert ImuConfig(preset="px4-iris", gyro_noise_density=1e-3).gyro_noise_density == 1e-3


def test_specific_force_is_acceleration_minus_gravity_in_body_axes():
    """Property on random states: f = dV/dt + omega x V - R_be (0, 0, g), from the plant's derivative."""
    rng = np.random.default_rng(7)
    veh = octoftc.load_vehicle("storm8")
    P = plant_params(veh)
    f5 = np.zeros(5)
    f = np.zeros(3)
    R = np.zeros((3, 3))
    for _ in range(200):
        x = np.concatenate([rng.uniform(-1.2, 1.2, 3), rng.normal(0, 3, 3), rng.normal(0, 2, 3), rng.normal(0, 5, 3)])
        u = rng.uniform(0, 9000.0, 8) ** 2
        w = rng.uniform(0, 1, 8)
        wind = rng.normal(0, 2, 6)
        xd = octoftc.state_derivative(x, u, veh, wind=wind, effectiveness=w)
        a = xd[3:6] + np.cross(x[6:9], x[3:6])  # inertial acceleration in body axes
        dcm_body_from_earth(x[0], x[1], x[2], R)
        g_b = R @ np.array([0.0, 0.0, veh.gravity_mps2])
        specific_force(x, u, w, wind, P, f5, f)
        np.testing.assert_allclose(f, a - g_b, atol=1e-10 * max(1.0, np.abs(a).max()))


def test_bad_imu_fields_name_the_field():
    from octoftc.errors import ConfigError
    from octoftc.scenarios.builtin import builtin_scenario

    sc = builtin_scenario("case1")
    for key, val in (("imu.rate_hz", -1.0), ("imu.gyro_noise_density", "big"), ("imu.accel_vibration", [1.0, 2.0]),
                     ("imu.preset", "mpu6000"), ("imu.gyro_turn_on_bias", True), ("imu.volts", 1.0)):
        data = sc.model_dump()
        data["imu"] = {"preset": "px4-iris"}
        data["imu"][key.split(".")[1]] = val
        with pytest.raises(ConfigError) as e:
            octoftc.scenarios.schema.parse_scenario(data)
        assert key in str(e.value), str(e.value)
