"""The scenario tables of the realistic sensors, ``[imu]`` and ``[fixes]`` (their equations:
:mod:`octoftc.sensors.imu`, :mod:`octoftc.sensors.stage`): kept apart so that reading a scenario
imports no Numba (``octoftc cases``, tests/cli/test_startup.py)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, Strict, model_validator

from ..scenarios.stage_config import StrictModel

_NonNeg = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
_Pos = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
_Axes = Annotated[list[_NonNeg], Field(min_length=3, max_length=3)]

#: IMU presets. ``px4-iris``: PX4's Gazebo iris (PX4-SITL_gazebo ``models/iris/iris.sdf``, the
#: ``gazebo_imu_plugin`` block: gyroscopeNoiseDensity 0.00018665, gyroscopeRandomWalk 3.8785e-05,
#: gyroscopeBiasCorrelationTime 1000, gyroscopeTurnOnBiasSigma 0.0087, accelerometerNoiseDensity
#: 0.00186, accelerometerRandomWalk 0.006, accelerometerBiasCorrelationTime 300,
#: accelerometerTurnOnBiasSigma 0.196). ``px4-sih``: PX4's simulation-in-hardware
#: (``src/modules/simulation/simulator_sih/sih.cpp``: gyro noiseGauss3f(0.14, 0.07, 0.03) rad/s,
#: accel noiseGauss3f(0.5, 1.7, 1.4) m/s^2 per sample, "from a real flight log", Bulka & Nahon,
#: ICRA 2018), white only. ``px4-iris-vibration``: the iris IMU plus the SIH figures as
#: vibration. The rate, 1000 Hz, is an assumption (the loop's rate; an ICM-42688's output data
#: rate goes to 32 kHz).
IMU_PRESETS = {
    "px4-iris": dict(rate_hz=1000.0, gyro_noise_density=1.8665e-4, gyro_random_walk=3.8785e-5,
                     gyro_bias_correlation_s=1000.0, gyro_turn_on_bias=0.0087, gyro_vibration=[0.0, 0.0, 0.0],
                     accel_noise_density=1.86e-3, accel_random_walk=6.0e-3, accel_bias_correlation_s=300.0,
                     accel_turn_on_bias=0.196, accel_vibration=[0.0, 0.0, 0.0]),
    "px4-sih": dict(rate_hz=1000.0, gyro_noise_density=0.0, gyro_random_walk=0.0, gyro_bias_correlation_s=None,
                    gyro_turn_on_bias=0.0, gyro_vibration=[0.14, 0.07, 0.03], accel_noise_density=0.0,
                    accel_random_walk=0.0, accel_bias_correlation_s=None, accel_turn_on_bias=0.0,
                    accel_vibration=[0.5, 1.7, 1.4]),
}
IMU_PRESETS["px4-iris-vibration"] = {**IMU_PRESETS["px4-iris"], "gyro_vibration": [0.14, 0.07, 0.03],
                                     "accel_vibration": [0.5, 1.7, 1.4]}


class ImuConfig(StrictModel):
    """The scenario's ``[imu]`` table. ``preset`` fills every field not given."""

    preset: Literal["px4-iris", "px4-sih", "px4-iris-vibration"] | None = None
    rate_hz: _Pos = Field(1000.0, description="sample rate [Hz] (held between samples; at most 1/dt)")
    gyro_noise_density: _NonNeg = Field(0.0, description="N_g [rad/s/sqrt(Hz)]")
    gyro_random_walk: _NonNeg = Field(0.0, description="K_g, bias random walk [rad/s^2/sqrt(Hz)]")
    gyro_bias_correlation_s: _Pos | None = Field(None, description="bias correlation time [s]; None = infinite")
    gyro_turn_on_bias: _NonNeg = Field(0.0, description="standard deviation of the turn-on bias [rad/s]")
    gyro_vibration: _Axes = Field([0.0, 0.0, 0.0], description="extra white noise per sample, x y z [rad/s]")
    accel_noise_density: _NonNeg = Field(0.0, description="N_a [m/s^2/sqrt(Hz)]")
    accel_random_walk: _NonNeg = Field(0.0, description="K_a [m/s^3/sqrt(Hz)]")
    accel_bias_correlation_s: _Pos | None = Field(None, description="bias correlation time [s]; None = infinite")
    accel_turn_on_bias: _NonNeg = Field(0.0, description="standard deviation of the turn-on bias [m/s^2]")
    accel_vibration: _Axes = Field([0.0, 0.0, 0.0], description="extra white noise per sample, x y z [m/s^2]")

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, v):
        if isinstance(v, dict) and isinstance(v.get("preset"), str) and v["preset"] in IMU_PRESETS:
            return {**IMU_PRESETS[v["preset"]], **v}
        return v


#: Fix presets. ``mocap``: the levels of issue 22's reporter (position 1 cm, velocity 2 cm/s,
#: attitude 1 mrad, roll, pitch and heading), at 100 Hz, 10 ms late (rate and delay are
#: assumptions: motion-capture systems stream at 100-360 Hz over a few ms of network). ``gnss``:
#: PX4 EKF2's defaults for a GNSS receiver (EKF2_GPS_P_NOISE 0.5 m, EKF2_GPS_V_NOISE 0.3 m/s,
#: EKF2_GPS_DELAY 110 ms) at 5 Hz (an assumption: u-blox M8 receivers' usual navigation rate), and
#: a compass heading of 0.05 rad (an assumption, about 3 deg).
FIX_PRESETS = {
    "mocap": dict(rate_hz=100.0, delay_s=0.01, position_sigma_m=0.01, velocity_sigma_mps=0.02,
                  heading_sigma_rad=0.001, attitude_sigma_rad=0.001),
    "gnss": dict(rate_hz=5.0, delay_s=0.11, position_sigma_m=0.5, velocity_sigma_mps=0.3, heading_sigma_rad=0.05,
                 attitude_sigma_rad=None),
}


class FixesConfig(StrictModel):
    """The scenario's ``[fixes]`` table (read by the ``complementary`` estimator). ``preset``
    fills every field not given."""

    preset: Literal["mocap", "gnss"] | None = None
    rate_hz: _Pos = Field(100.0, description="fix rate [Hz] (at most 1/dt)")
    delay_s: _NonNeg = Field(0.0, description="delay from measurement to delivery [s] (whole fix intervals)")
    position_sigma_m: _NonNeg = Field(0.01, description="white noise on each NED position axis [m]")
    velocity_sigma_mps: _NonNeg = Field(0.02, description="white noise on each NED velocity axis [m/s]")
    heading_sigma_rad: _NonNeg = Field(0.001, description="white noise on the heading psi [rad]")
    attitude_sigma_rad: _NonNeg | None = Field(None, description="white noise on roll and pitch [rad] (a motion-"
                                               "capture pose); None = the fix has a heading only (GNSS, compass)")

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, v):
        if isinstance(v, dict) and isinstance(v.get("preset"), str) and v["preset"] in FIX_PRESETS:
            return {**FIX_PRESETS[v["preset"]], **v}
        return v
