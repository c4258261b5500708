"""Incremental nonlinear dynamic inversion (``controller.kind = "indi"``).

Smeur, Chu & de Croon, "Adaptive incremental nonlinear dynamic inversion for attitude
control of micro air vehicles", JGCD 39(3), 2016 (eq. 13-15: the increment law with the
actuator model and the gyro passed through the same filter), and Paparazzi's
``sw/airborne/firmwares/rotorcraft/stabilization/stabilization_indi.c`` and
``guidance/guidance_indi.c`` (GPL; learned from, written anew).

Inner law (Smeur eq. 15):  du = G^-1 (nu - Omega-dot_f),  G = I^-1 B_mom W_rep.
As a wrench (the allocator maps it; with an exact allocator B W u = wrench gives the
same du):

    L, M, N = B_mom W_rep u_f + I (nu - Omega-dot_f)
    F_z     = B_Fz  W_rep u_f + m (a_c - a_f) . e_zb           (thrust incremental too)

u_f: the actuator state (ESC telemetry rpm^2 where finite, else the first-order motor
model driven by ``meas.u_last``) through the filter H(s); Omega-dot_f: the derivative
state of H(s) on the gyro; a_f: that of H(s) on the earth velocity; e_zb the body z axis
in earth axes. H is one second-order low-pass (cut-off ``filter_cutoff_hz``, damping
``filter_zeta``) used on all three signals, so they are delayed alike.

nu (rad/s^2) = K_rate o (omega_d - omega), omega_d from the quaternion P law of
:func:`octoftc.control.px4.attitude.attitude_rate_setpoint` (gains K_att, tilt first,
yaw weight ``yaw_weight``).

Outer loop (documented choice: a PD on acceleration with the incremental thrust vector
of Paparazzi's guidance_indi): a_c = a_ref + K_p (p_ref - p) + K_d (v_ref - v);
the thrust-vector demand f_d = F_z,f e_zb + m (a_c - a_f); e_zb,d = -f_d / |f_d|, tilt
limited to ``tilt_max_deg``; q_d from e_zb,d and psi_d.
"""

from __future__ import annotations

from ...scenarios.stage_config import StageConfig

import math
from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from ..._numba import kernel
from ...errors import ConfigError, ShapeError
from ...plant.dynamics import allocated_wrench
from ..lowpass import lowpass2_step
from ..px4.attitude import attitude_rate_setpoint, q_dcm_z, q_from_body_z, q_from_euler, q_to_euler, qmul
from ..px4.controller import _limit_tilt


class Config(StageConfig):
    """Gains in accelerations (INDI inverts the inertia); None = from :func:`indi_gains`."""

    kind: Literal["indi"] = "indi"

    filter_cutoff_hz: float = Field(20.0, gt=0.0)
    filter_zeta: float = Field(0.7071, gt=0.0)
    zeta_att: float = Field(0.8, gt=0.0)
    rate_ratio: float = Field(6.0, gt=1.0)
    pos_ratio: float = Field(5.0, gt=1.0)
    zeta_pos: float = Field(0.9, gt=0.0)
    K_rate: tuple[float, float, float] | None = None
    K_att: tuple[float, float, float] | None = None
    K_pos_p: tuple[float, float, float] | None = None
    K_pos_d: tuple[float, float, float] | None = None
    yaw_weight: float = Field(1.0, ge=0.0, le=1.0)
    rate_max_dps: tuple[float, float, float] = (220.0, 220.0, 200.0)
    tilt_max_deg: float = Field(45.0, gt=0.0, le=89.0)


def indi_gains(filter_cutoff_hz: float = 20.0, zeta_att: float = 0.8, rate_ratio: float = 6.0,
               pos_ratio: float = 5.0, zeta_pos: float = 0.9) -> dict:
    """Gains of the INDI cascade from the filter bandwidth (time-scale separation).

    With the filters synchronised, the INDI inner loop makes Omega-dot = nu below the
    filter bandwidth w_f = 2 pi f_c (Smeur et al. 2016, Sec. III-B). The loops above it
    are then linear integrator chains:

    * rate:      K_rate = w_f / rate_ratio                     [1/s]
    * attitude:  K_att  = K_rate / (4 zeta_att^2)              [1/s]   (closed loop
      s^2 + K_rate s + K_rate K_att: natural frequency w_a = sqrt(K_rate K_att), damping
      zeta_att)
    * position:  w_p = w_a / pos_ratio, K_p = w_p^2 [1/s^2], K_d = 2 zeta_pos w_p [1/s]

    Returns
    -------
    dict with K_rate, K_att, K_pos_p, K_pos_d (each (3,)), omega_filter, omega_att,
    omega_pos [rad/s].
    """
    for name, val in (("filter_cutoff_hz", filter_cutoff_hz), ("zeta_att", zeta_att), ("zeta_pos", zeta_pos)):
        if not (val > 0.0 and math.isfinite(val)):
            raise ConfigError(f"field '{name}' = {val!r}: must be a positive number", field=name, value=val)
    for name, val in (("rate_ratio", rate_ratio), ("pos_ratio", pos_ratio)):
        if not val > 1.0:
            raise ConfigError(f"field '{name}' = {val!r}: must be > 1 (time-scale separation)", field=name, value=val)
    wf = 2.0 * math.pi * filter_cutoff_hz
    kr = wf / rate_ratio
    ka = kr / (4.0 * zeta_att**2)
    wa = math.sqrt(kr * ka)
    wp = wa / pos_ratio
    return dict(K_rate=np.full(3, kr), K_att=np.full(3, ka), K_pos_p=np.full(3, wp * wp),
                K_pos_d=np.full(3, 2.0 * zeta_pos * wp), omega_filter=wf, omega_att=wa, omega_pos=wp)


class Params(NamedTuple):
    """Numbers of the INDI cascade."""

    mass: float  # kg
    g: float  # m/s^2
    motor_tau: float  # s, first-order motor model (0: instant)
    wn: float  # rad/s, cut-off of the filter H(s)
    zeta: float  # damping of H(s)
    yaw_w: float
    tilt_max: float  # rad
    K_rate: np.ndarray  # (3,) 1/s
    K_att: np.ndarray  # (3,) 1/s
    K_pos_p: np.ndarray  # (3,) 1/s^2
    K_pos_d: np.ndarray  # (3,) 1/s
    rate_lim: np.ndarray  # (3,) rad/s
    inertia: np.ndarray  # (3,) kg m^2
    B: np.ndarray  # (4, n)


class State(NamedTuple):
    """The cascade's memory (each array owned by the kernel and updated in place)."""

    u_act: np.ndarray  # (n,) rpm^2, actuator state (telemetry or the motor model)
    u_f: np.ndarray  # (n,) rpm^2, u_act through H(s)
    u_fd: np.ndarray  # (n,) rpm^2/s, its derivative
    om_f: np.ndarray  # (3,) rad/s, filtered body rates
    om_fd: np.ndarray  # (3,) rad/s^2, Omega-dot_f
    v_f: np.ndarray  # (3,) m/s, filtered earth velocity
    a_f: np.ndarray  # (3,) m/s^2, a_f
    started: np.ndarray  # (1,) 1.0 after the first step
    q: np.ndarray  # (4,) attitude quaternion (scratch)
    qd: np.ndarray  # (4,) demanded attitude quaternion
    rate_sp: np.ndarray  # (3,) rad/s, rate set point
    vel: np.ndarray  # (3,) m/s, earth velocity (scratch)
    nu: np.ndarray  # (3,) rad/s^2, virtual control
    wrench_f: np.ndarray  # (4,) N, N m: B W_rep u_f, the filtered wrench of the rotors


def build(config: Config, vehicle, dt: float, B) -> Params:
    B = np.ascontiguousarray(np.asarray(B, dtype=float))
    if B.ndim != 2 or B.shape[0] != 4 or B.shape[1] != vehicle.n_rotors:
        raise ShapeError(f"B must have shape (4, {vehicle.n_rotors}), got {B.shape}")
    g = indi_gains(config.filter_cutoff_hz, config.zeta_att, config.rate_ratio, config.pos_ratio, config.zeta_pos)
    wn = g["omega_filter"]
    if wn * dt > 0.5:
        raise ConfigError(f"field 'filter_cutoff_hz' = {config.filter_cutoff_hz!r} Hz is too high for dt = {dt} s "
                          f"(need 2 pi f dt <= 0.5, i.e. f <= {0.5 / (2 * math.pi * dt):.1f} Hz)",
                          field="filter_cutoff_hz", value=config.filter_cutoff_hz)
    pick = lambda k: np.asarray(getattr(config, k) if getattr(config, k) is not None else g[k], dtype=float)  # noqa: E731
    vec = lambda v: np.ascontiguousarray(np.asarray(v, dtype=float).reshape(3))  # noqa: E731
    return Params(mass=float(vehicle.mass_kg), g=float(vehicle.gravity_mps2),
                  motor_tau=float(vehicle.motor_time_constant_s), wn=wn, zeta=float(config.filter_zeta),
                  yaw_w=float(config.yaw_weight), tilt_max=math.radians(config.tilt_max_deg),
                  K_rate=vec(pick("K_rate")), K_att=vec(pick("K_att")), K_pos_p=vec(pick("K_pos_p")),
                  K_pos_d=vec(pick("K_pos_d")), rate_lim=vec(np.asarray(config.rate_max_dps, float) * math.pi / 180.0),
                  inertia=vec(vehicle.inertia_kgm2), B=B)


def init_state(params: Params) -> State:
    n = params.B.shape[1]
    z3 = lambda: np.zeros(3)  # noqa: E731
    return State(u_act=np.zeros(n), u_f=np.zeros(n), u_fd=np.zeros(n), om_f=z3(), om_fd=z3(), v_f=z3(), a_f=z3(),
                 started=np.zeros(1), q=np.zeros(4), qd=np.zeros(4), rate_sp=z3(), vel=z3(), nu=z3(),
                 wrench_f=np.zeros(4))


@kernel
def step(params, state, t, dt, meas, ref, report, out):
    """One INDI step (module docstring). Writes out.wrench, out.att_d, out.diag =
    (e_p, e_q [rad/s], e_x, e_y, e_z [m])."""
    P = params
    x = meas.x
    n = P.B.shape[1]
    u_act = state.u_act
    u_f = state.u_f
    # actuator state: telemetry where available, else the motor model on u_last
    a_m = 1.0 if P.motor_tau <= 0.0 else 1.0 - math.exp(-dt / P.motor_tau)
    for i in range(n):
        rpm = meas.rotor_rpm[i]
        if math.isfinite(rpm):
            u_act[i] = rpm * rpm
        else:
            u_act[i] += a_m * (meas.u_last[i] - u_act[i])
    q = state.q
    qa = q_from_euler(x[0], x[1], x[2])
    for i in range(4):
        q[i] = qa[i]
    c0, c1, c2, c3 = qmul(q[0], q[1], q[2], q[3], 0.0, x[3], x[4], x[5])
    _, v0, v1, v2 = qmul(c0, c1, c2, c3, q[0], -q[1], -q[2], -q[3])
    vel = state.vel
    vel[0] = v0
    vel[1] = v1
    vel[2] = v2
    if state.started[0] == 0.0:
        for i in range(n):
            u_f[i] = u_act[i]
            state.u_fd[i] = 0.0
        for i in range(3):
            state.om_f[i] = x[6 + i]
            state.om_fd[i] = 0.0
            state.v_f[i] = vel[i]
            state.a_f[i] = 0.0
        state.started[0] = 1.0
    # the same filter on actuators, gyro and velocity (synchronisation)
    lowpass2_step(u_act, u_f, state.u_fd, P.wn, P.zeta, dt)
    lowpass2_step(x[6:9], state.om_f, state.om_fd, P.wn, P.zeta, dt)
    lowpass2_step(vel, state.v_f, state.a_f, P.wn, P.zeta, dt)
    # filtered wrench of the rotors: B W_rep u_f
    wf = state.wrench_f
    allocated_wrench(P.B, report.w, u_f, wf)
    Ff = wf[0]
    Lf = wf[1]
    Mf = wf[2]
    Nf = wf[3]
    # --- outer loop: PD on acceleration, incremental thrust vector
    ezb = q_dcm_z(q[0], q[1], q[2], q[3])
    m = P.mass
    ac0 = ref[6] + P.K_pos_p[0] * (ref[0] - x[9]) + P.K_pos_d[0] * (ref[3] - vel[0])
    ac1 = ref[7] + P.K_pos_p[1] * (ref[1] - x[10]) + P.K_pos_d[1] * (ref[4] - vel[1])
    ac2 = ref[8] + P.K_pos_p[2] * (ref[2] - x[11]) + P.K_pos_d[2] * (ref[5] - vel[2])
    da0 = m * (ac0 - state.a_f[0])
    da1 = m * (ac1 - state.a_f[1])
    da2 = m * (ac2 - state.a_f[2])
    if Ff > -1e-6:
        # rotors at rest (no actuator state yet): start from the hover thrust vector
        f0 = da0
        f1 = da1
        f2 = -m * P.g + da2
    else:
        f0 = Ff * ezb[0] + da0
        f1 = Ff * ezb[1] + da1
        f2 = Ff * ezb[2] + da2
    fn = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    bz0, bz1, bz2 = _limit_tilt(-f0 / fn, -f1 / fn, -f2 / fn, P.tilt_max)
    qd = state.qd
    qq = q_from_body_z(bz0, bz1, bz2, ref[9])
    for i in range(4):
        qd[i] = qq[i]
    # thrust along the current body z: F_z,f + m (a_c - a_f) . e_zb
    Fz = f0 * ezb[0] + f1 * ezb[1] + f2 * ezb[2]
    # --- attitude and rates -> nu, then the INDI increment on the moments
    rate_sp = state.rate_sp
    attitude_rate_setpoint(q, qd, P.K_att, P.yaw_w, ref[10], P.rate_lim, rate_sp)
    nu = state.nu
    for i in range(3):
        nu[i] = P.K_rate[i] * (rate_sp[i] - x[6 + i])
    out.wrench[0] = min(Fz, 0.0)
    out.wrench[1] = Lf + P.inertia[0] * (nu[0] - state.om_fd[0])
    out.wrench[2] = Mf + P.inertia[1] * (nu[1] - state.om_fd[1])
    out.wrench[3] = Nf + P.inertia[2] * (nu[2] - state.om_fd[2])
    ea = q_to_euler(qd[0], qd[1], qd[2], qd[3])
    out.att_d[0] = ea[0]
    out.att_d[1] = ea[1]
    out.att_d[2] = ea[2]
    out.diag[0] = rate_sp[0] - x[6]
    out.diag[1] = rate_sp[1] - x[7]
    out.diag[2] = ref[0] - x[9]
    out.diag[3] = ref[1] - x[10]
    out.diag[4] = ref[2] - x[11]
