"""IMU model: a 3-axis gyroscope and accelerometer (docs/model.md, section 7.2).

Each axis, sampled every T_s = 1/rate (the same model as the Gazebo IMU plugin that PX4's SITL
uses, ``gazebo_imu_plugin.cpp`` of PX4/PX4-SITL_gazebo, after Kalibr's IMU noise model):

    y_k = s_k + b_k + (N / sqrt(T_s)) n_k + sigma_vib v_k                      (I1)
    b_{k+1} = phi b_k + K sqrt(tau/2 (1 - phi^2)) xi_k,   phi = exp(-T_s / tau)  (I2)
    b_0 ~ N(0, sigma_on^2)  (turn-on bias)                                      (I3)

with s the true signal (body rates for the gyroscope, specific force for the accelerometer),
N the noise density [unit/sqrt(Hz)], K the bias random walk [unit/s/sqrt(Hz)], tau the bias
correlation time (None = infinite: b_{k+1} = b_k + K sqrt(T_s) xi_k, a pure random walk),
sigma_vib an extra white noise per sample and axis standing for vibration (PX4 SIH's figures),
and n, v, xi independent standard normal draws. The Allan deviation of (I1)-(I2) is
sqrt(N^2 / tau_A + K^2 tau_A / 3) for tau_A << tau (IEEE Std 952-1997, annex C), so N is the
deviation at tau_A = 1 s and K the slope +1/2 region (tests/sensors/test_imu.py).

The specific force is what an accelerometer at the centre of gravity measures: the body-axis
sum of the non-gravitational forces over the mass, (rotor thrust + drag) / m, which equals the
inertial acceleration minus gravity, in body axes (:func:`specific_force`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._numba import kernel
from ..plant.dynamics import rotor_forces

from .config import IMU_PRESETS, ImuConfig  # noqa: F401  (the [imu] table lives where reading it needs no Numba)


class ImuParams(NamedTuple):
    every: int  # loop steps per sample
    sigma: np.ndarray  # (6,) per-sample white noise: gyro x y z [rad/s], accel x y z [m/s^2]
    phi: np.ndarray  # (6,) bias Gauss-Markov factor per sample (I2)
    sigma_b: np.ndarray  # (6,) bias driving noise per sample (I2)
    turn_on: np.ndarray  # (6,) turn-on bias standard deviations (I3)


class ImuState(NamedTuple):
    bias: np.ndarray  # (6,) current biases
    y: np.ndarray  # (6,) the last sample: gyro (3) [rad/s], specific force (3) [m/s^2]
    f: np.ndarray  # (3,) true specific force (scratch)
    f5: np.ndarray  # (5,) rotor wrench scratch


def _bias_terms(K: float, tau, Ts: float) -> tuple[float, float]:
    if tau is None:
        return 1.0, K * math.sqrt(Ts)
    phi = math.exp(-Ts / tau)
    return phi, K * math.sqrt(0.5 * tau * (1.0 - phi * phi))


def imu_params(cfg: ImuConfig | None, dt: float) -> ImuParams:
    """Per-sample numbers of (I1)-(I3) for a loop step ``dt`` (None: an IMU that is off, never sampled)."""
    if cfg is None:
        z = np.zeros(6)
        return ImuParams(every=1, sigma=z, phi=np.ones(6), sigma_b=z.copy(), turn_on=z.copy())
    every = max(1, int(round(1.0 / (cfg.rate_hz * dt))))
    Ts = every * dt
    sig = np.empty(6)
    phi = np.empty(6)
    sb = np.empty(6)
    on = np.empty(6)
    for j, (N, K, tau, b0, vib) in enumerate(
            ((cfg.gyro_noise_density, cfg.gyro_random_walk, cfg.gyro_bias_correlation_s, cfg.gyro_turn_on_bias,
              cfg.gyro_vibration),
             (cfg.accel_noise_density, cfg.accel_random_walk, cfg.accel_bias_correlation_s, cfg.accel_turn_on_bias,
              cfg.accel_vibration))):
        p, s = _bias_terms(K, tau, Ts)
        for a in range(3):
            sig[3 * j + a] = math.sqrt((N / math.sqrt(Ts)) ** 2 + vib[a] ** 2)
            phi[3 * j + a] = p
            sb[3 * j + a] = s
            on[3 * j + a] = b0
    return ImuParams(every=every, sigma=sig, phi=phi, sigma_b=sb, turn_on=on)


def imu_state(ip: ImuParams, rng: np.random.Generator) -> ImuState:
    """The state at turn-on: biases drawn from (I3) with ``rng`` (the IMU's own generator)."""
    bias = ip.turn_on * rng.standard_normal(6) if np.any(ip.turn_on > 0) else np.zeros(6)
    return ImuState(bias=bias, y=np.full(6, np.nan), f=np.zeros(3), f5=np.zeros(5))


@kernel
def specific_force(x, u, w, wind, P, f5, out):
    """The specific force in body axes [m/s^2]: (rotor thrust B W u along body z, plus the D1 drag
    on the air-relative velocity) / m, for the rotor input ``u`` [rpm^2] held at state ``x``.
    Equals d(V_body)/dt + omega x V_body - R_be (0, 0, g), the inertial acceleration minus gravity."""
    rotor_forces(u, w, P, f5)
    Dt = P.Dt
    m = P.mass
    out[0] = -Dt[0] * (x[3] - wind[0]) / m
    out[1] = -Dt[1] * (x[4] - wind[1]) / m
    out[2] = (f5[0] - Dt[2] * (x[5] - wind[2])) / m


@kernel
def imu_sample(ip, st, omega0, omega1, omega2, rng):
    """One sample (I1), then the bias step (I2): writes ``st.y`` from the true rates and ``st.f``."""
    y = st.y
    b = st.bias
    f = st.f
    for j in range(6):
        s = (omega0 if j == 0 else omega1 if j == 1 else omega2) if j < 3 else f[j - 3]
        y[j] = s + b[j] + (ip.sigma[j] * rng.standard_normal() if ip.sigma[j] > 0.0 else 0.0)
    for j in range(6):
        if ip.sigma_b[j] > 0.0:
            b[j] = ip.phi[j] * b[j] + ip.sigma_b[j] * rng.standard_normal()
        elif ip.phi[j] != 1.0:
            b[j] = ip.phi[j] * b[j]


@kernel
def static_record(ip, st, rng, n_samples, block, out):
    """A static IMU record for the Allan-deviation test: ``n_samples`` samples at rest (true rates
    0, specific force ``st.f``), averaged over blocks of ``block`` samples into ``out`` (m, 6)."""
    m = n_samples // block
    for i in range(m):
        acc = np.zeros(6)
        for _ in range(block):
            imu_sample(ip, st, 0.0, 0.0, 0.0, rng)
            for j in range(6):
                acc[j] += st.y[j]
        for j in range(6):
            out[i, j] = acc[j] / block
