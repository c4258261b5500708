"""The realistic sensors stage of the loop (issue 22): records, their construction, the kernels.

:class:`RealParams` is ``LoopParams.real`` and :class:`RealState` is ``LoopState.real``; the
loop (:func:`octoftc.sim.loop.advance_one`) calls :func:`sensors_real` instead of its
truth-plus-noise sensors only when ``RealParams.on`` (an ``[imu]`` table or an estimator other
than ``ideal``), :func:`current_telemetry` when the ESC reports current, and the open-loop ESC's
:func:`octoftc.plant.motor.duty_target_sq` when the vehicle's ESC runs in duty mode. Without
any of these (every preset of the paper) the loop runs exactly its earlier code.

Fixes (``[fixes]``): position, NED velocity and heading of the true state plus white noise,
taken every 1/rate and delivered ``delay_s`` later (rounded to whole samples), as the ESC
telemetry is.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._numba import kernel
from ..plant.dynamics import dcm_body_from_earth
from ..plant.motor import MotorParams, currents, motor_params
from . import estimator as E
from .imu import ImuParams, ImuState, imu_params, imu_sample, imu_state, specific_force

from .config import FIX_PRESETS, FixesConfig  # noqa: F401  (the [fixes] table, importable without Numba)


class FixParams(NamedTuple):
    every: int  # loop steps per fix
    delay: int  # fixes
    sigma: np.ndarray  # (9,): position (3) [m], velocity (3) [m/s], roll, pitch, heading [rad]
    attitude: bool  # the fix has roll and pitch (else heading only)


class RealParams(NamedTuple):
    on: bool  # the realistic sensors path (sensors_real) instead of truth + noise
    est: E.Params
    imu_on: bool
    imu: ImuParams
    fix: FixParams
    motor: MotorParams
    current_on: bool  # ESC current telemetry (telemetry enabled and a [motor] table)
    current_sigma: float  # A


class RealState(NamedTuple):
    rng_imu: np.random.Generator
    rng_fix: np.random.Generator
    rng_cur: np.random.Generator
    imu: ImuState
    est: E.State
    fix_buf: np.ndarray  # (delay + 1, 19): z_p, z_v, z Euler angles, then p, v_e, q of the estimate at that time
    Rt: np.ndarray  # (3, 3) scratch
    cur_buf: np.ndarray  # (telemetry delay + 1, n)
    cur: np.ndarray  # (n,) scratch
    u_esc: np.ndarray  # (n,) open-loop ESC targets [rpm^2]


def real_params(sc, vehicle, dt: float) -> RealParams:
    """``LoopParams.real`` of scenario ``sc`` (off for the paper's idealised sensors)."""
    est_cfg = getattr(sc, "estimator", None)
    imu_cfg = getattr(sc, "imu", None)
    fix_cfg = getattr(sc, "fixes", None)
    att = fix_cfg is not None and fix_cfg.attitude_sigma_rad is not None
    ep = E.build(est_cfg, float(vehicle.gravity_mps2), att)
    if ep.kind == E.KIND_COMPLEMENTARY:
        from ..errors import ConfigError

        if imu_cfg is None:
            raise ConfigError("field 'estimator.kind' = 'complementary': needs an [imu] table (e.g. imu.preset = "
                              "'px4-iris')", field="estimator.kind", value="complementary")
        if fix_cfg is None:
            raise ConfigError("field 'estimator.kind' = 'complementary': needs a [fixes] table (e.g. fixes.preset = "
                              "'mocap')", field="estimator.kind", value="complementary")
    fc = fix_cfg if fix_cfg is not None else FixesConfig()
    every = max(1, int(round(1.0 / (fc.rate_hz * dt))))
    delay = int(round(fc.delay_s / (every * dt)))
    if ep.kind == E.KIND_COMPLEMENTARY:
        _check_fix_gains(est_cfg, every * dt)
    sig = np.array([fc.position_sigma_m] * 3 + [fc.velocity_sigma_mps] * 3 + [fc.attitude_sigma_rad or 0.0] * 2
                   + [fc.heading_sigma_rad])
    mp = motor_params(vehicle)
    tm = sc.telemetry
    cur_sigma = getattr(tm, "current_noise_A", None)
    return RealParams(on=imu_cfg is not None or ep.kind != E.KIND_IDEAL, est=ep, imu_on=imu_cfg is not None,
                      imu=imu_params(imu_cfg, dt), fix=FixParams(every=every, delay=delay, sigma=sig, attitude=att),
                      motor=mp, current_on=bool(tm.enabled) and mp.on,
                      current_sigma=float(cur_sigma) if cur_sigma is not None else 0.0)


def _check_fix_gains(cfg, T: float) -> None:
    """(C4)-(C5) apply each fix as a step of gain x T: a step of one (or more) overshoots (the
    discrete correction is that of the continuous filter only for gain x T << 1)."""
    from ..errors import ConfigError

    w = cfg.position_bandwidth_radps
    for field, val, step in (("position_bandwidth_radps", w, 3 * w * T), ("velocity_gain", cfg.velocity_gain,
                                                                        cfg.velocity_gain * T),
                             ("fix_attitude_gain", cfg.fix_attitude_gain, cfg.fix_attitude_gain * T)):
        if step > 0.5:
            raise ConfigError(f"field 'estimator.{field}' = {val:g}: with fixes every {T:g} s each fix moves the "
                              f"estimate by {step:.2f} of its innovation (> 0.5); lower it (or raise fixes.rate_hz)",
                              field=f"estimator.{field}", value=val)


def real_state(rp: RealParams, sc, x0: np.ndarray, seed: int, n: int, telem_delay: int) -> RealState:
    """``LoopState.real`` at t = 0. Its generators are streams 3, 4, 5 of the run's seed (the
    wind, noise and telemetry streams 0-2 are untouched)."""
    gens = [np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(j,)))) for j in (3, 4, 5)]
    est_cfg = getattr(sc, "estimator", None)
    return RealState(rng_imu=gens[0], rng_fix=gens[1], rng_cur=gens[2], imu=imu_state(rp.imu, gens[0]),
                     est=E.init_state(x0, est_cfg), fix_buf=np.zeros((rp.fix.delay + 1, 19)), Rt=np.zeros((3, 3)),
                     cur_buf=np.zeros((telem_delay + 1, n)), cur=np.zeros(n), u_esc=np.zeros(n))


@kernel
def sensors_real(rp, rs, k, dt, x, u_app, w_plant, wind_b, P, sig, rng_noise, meas):
    """The sensors stage with an IMU and/or a real estimator: the IMU sample (held between samples)
    into ``meas.gyro`` / ``meas.accel``, the fixes, and the estimate into ``meas.x``."""
    imu = rs.imu
    y = imu.y
    if rp.imu_on:
        if k % rp.imu.every == 0:
            specific_force(x, u_app, w_plant, wind_b, P, imu.f5, imu.f)
            imu_sample(rp.imu, imu, x[6], x[7], x[8], rs.rng_imu)
        for j in range(3):
            meas.gyro[j] = y[j]
            meas.accel[j] = y[3 + j]
    xm = meas.x
    ep = rp.est
    if ep.kind == E.KIND_IDEAL:  # the truth plus [noise] (D4), as in the loop's own sensors stage
        for j in range(12):
            xm[j] = x[j] + sig[j] * rng_noise.standard_normal() if sig[j] > 0.0 else x[j]
        return
    es = rs.est
    E.propagate(ep, es, y, dt)
    fp = rp.fix
    if k % fp.every == 0:
        buf = rs.fix_buf
        d = buf.shape[0]
        c = k // fp.every
        row = buf[c % d]
        Rt = rs.Rt
        dcm_body_from_earth(x[0], x[1], x[2], Rt)  # earth velocity = R^T (U, V, W)
        rng = rs.rng_fix
        for i in range(3):
            row[i] = x[9 + i] + (fp.sigma[i] * rng.standard_normal() if fp.sigma[i] > 0.0 else 0.0)
        for i in range(3):
            ve = Rt[0, i] * x[3] + Rt[1, i] * x[4] + Rt[2, i] * x[5]
            row[3 + i] = ve + (fp.sigma[3 + i] * rng.standard_normal() if fp.sigma[3 + i] > 0.0 else 0.0)
        E.euler_of(es.q, row[6:9])  # the estimate's own angles, replaced by what the fix measures
        for i in range(3):
            if i == 2 or fp.attitude:
                row[6 + i] = x[i] + (fp.sigma[6 + i] * rng.standard_normal() if fp.sigma[6 + i] > 0.0 else 0.0)
        for i in range(3):
            row[9 + i] = es.p[i]
            row[12 + i] = es.v[i]
        for i in range(4):
            row[15 + i] = es.q[i]
        if c >= fp.delay:
            E.fix_update(ep, es, buf[(c - fp.delay) % d], fp.every * dt)
    E.output(es, y, xm)


@kernel
def current_telemetry(rp, rs, k, every, delay, speed_act, w_plant, out):
    """ESC current telemetry [A] (M3 of :mod:`octoftc.plant.motor`) with noise, on the rpm
    telemetry's schedule (a sample every ``every`` steps, ``delay`` samples late)."""
    buf = rs.cur_buf
    d = buf.shape[0]
    if k % every == 0:
        slot = (k // every) % d
        currents(rp.motor, speed_act, w_plant, rs.cur)
        for i in range(rs.cur.shape[0]):
            noise = rp.current_sigma * rs.rng_cur.standard_normal() if rp.current_sigma > 0 else 0.0
            buf[slot, i] = rs.cur[i] + noise
        if k // every >= delay:
            old = (k // every - delay) % d
            for i in range(rs.cur.shape[0]):
                out[i] = buf[old, i]
