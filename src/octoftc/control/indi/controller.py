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


# Rows of Params.gains (3 wide) and of State.z (4 wide), State.U (n wide), named by these
# constants (and readable as attributes from Python). Packed on purpose: the compiled loop pays
# per array a stage touches in every step; one field per quantity measured +23 % per step in the
# loop (docs/architecture.md, "Stage contracts").
G_RATE, G_ATT, G_POS_P, G_POS_D, G_RATE_LIM, G_INERTIA = range(6)
GAIN_ROWS = ("K_rate", "K_att", "K_pos_p", "K_pos_d", "rate_lim", "inertia")
Z_OM_F, Z_OM_FD, Z_V_F, Z_A_F, Z_MISC, Z_Q, Z_QD, Z_RATE_SP, Z_VEL, Z_NU, Z_WRENCH_F = range(11)
STATE_ROWS = ("om_f", "om_fd", "v_f", "a_f", "misc", "q", "qd", "rate_sp", "vel", "nu", "wrench_f")
U_ACT, U_F, U_FD = range(3)


class Params(NamedTuple):
    """gains (6, 3): rows :data:`GAIN_ROWS` (1/s, 1/s, 1/s^2, 1/s, rad/s, kg m^2)."""

    mass: float
    g: float
    motor_tau: float
    wn: float
    zeta: float
    yaw_w: float
    tilt_max: float
    gains: np.ndarray
    B: np.ndarray  # (4, n)

    def __getattr__(self, name):
        if name in GAIN_ROWS:
            return self.gains[GAIN_ROWS.index(name)]
        raise AttributeError(name)


class State(NamedTuple):
    """U (3, n): actuator model, its filtered value u_f and derivative [rpm^2]; z (11, 4):
    rows :data:`STATE_ROWS` (filtered rates, Omega-dot_f [rad/s^2], filtered earth
    velocity, a_f [m/s^2], misc (started flag), scratch, nu [rad/s^2], B W_rep u_f [N, N m])."""

    U: np.ndarray
    z: np.ndarray

    def __getattr__(self, name):
        if name in STATE_ROWS:
            row = self.z[STATE_ROWS.index(name)]
            return row if name in ("q", "qd", "wrench_f") else row[:3]
        if name in ("u_act", "u_f", "u_fd"):
            return self.U[("u_act", "u_f", "u_fd").index(name)]
        raise AttributeError(name)

    @property
    def started(self):
        return self.z[Z_MISC, :1]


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
    gains = np.vstack([pick("K_rate"), pick("K_att"), pick("K_pos_p"), pick("K_pos_d"),
                       np.asarray(config.rate_max_dps, float) * math.pi / 180.0,
                       np.asarray(vehicle.inertia_kgm2, float)])
    return Params(mass=float(vehicle.mass_kg), g=float(vehicle.gravity_mps2),
                  motor_tau=float(vehicle.motor_time_constant_s), wn=wn, zeta=float(config.filter_zeta),
                  yaw_w=float(config.yaw_weight), tilt_max=math.radians(config.tilt_max_deg),
                  gains=np.ascontiguousarray(gains), B=B)


def init_state(params: Params) -> State:
    return State(U=np.zeros((3, params.B.shape[1])), z=np.zeros((11, 4)))


@kernel
def step(params, state, t, dt, meas, ref, report, out):
    """One INDI step (module docstring). Writes out.wrench, out.att_d, out.diag =
    (e_p, e_q [rad/s], e_x, e_y, e_z [m])."""
    P = params
    K = P.gains
    x = meas.x
    n = P.B.shape[1]
    B = P.B
    w = report.w
    U = state.U
    z = state.z
    u_act = U[U_ACT]
    u_f = U[U_F]
    # actuator state: telemetry where available, else the motor model on u_last
    a_m = 1.0 if P.motor_tau <= 0.0 else 1.0 - math.exp(-dt / P.motor_tau)
    for i in range(n):
        rpm = meas.rotor_rpm[i]
        if math.isfinite(rpm):
            u_act[i] = rpm * rpm
        else:
            u_act[i] += a_m * (meas.u_last[i] - u_act[i])
    q = z[Z_Q]
    qa = q_from_euler(x[0], x[1], x[2])
    for i in range(4):
        q[i] = qa[i]
    c0, c1, c2, c3 = qmul(q[0], q[1], q[2], q[3], 0.0, x[3], x[4], x[5])
    _, v0, v1, v2 = qmul(c0, c1, c2, c3, q[0], -q[1], -q[2], -q[3])
    vel = z[Z_VEL]
    vel[0] = v0
    vel[1] = v1
    vel[2] = v2
    if z[Z_MISC, 0] == 0.0:
        for i in range(n):
            u_f[i] = u_act[i]
            U[U_FD, i] = 0.0
        for i in range(3):
            z[Z_OM_F, i] = x[6 + i]
            z[Z_OM_FD, i] = 0.0
            z[Z_V_F, i] = vel[i]
            z[Z_A_F, i] = 0.0
        z[Z_MISC, 0] = 1.0
    # the same filter on actuators, gyro and velocity (synchronisation)
    lowpass2_step(u_act, u_f, U[U_FD], P.wn, P.zeta, dt)
    lowpass2_step(x[6:9], z[Z_OM_F], z[Z_OM_FD], P.wn, P.zeta, dt)
    lowpass2_step(vel, z[Z_V_F], z[Z_A_F], P.wn, P.zeta, dt)
    # filtered wrench of the rotors: B W_rep u_f
    wrench_f = z[Z_WRENCH_F]
    allocated_wrench(B, w, u_f, wrench_f)
    Ff = wrench_f[0]
    Lf = wrench_f[1]
    Mf = wrench_f[2]
    Nf = wrench_f[3]
    # --- outer loop: PD on acceleration, incremental thrust vector
    ezb = q_dcm_z(q[0], q[1], q[2], q[3])
    m = P.mass
    ac0 = ref[6] + K[G_POS_P, 0] * (ref[0] - x[9]) + K[G_POS_D, 0] * (ref[3] - vel[0])
    ac1 = ref[7] + K[G_POS_P, 1] * (ref[1] - x[10]) + K[G_POS_D, 1] * (ref[4] - vel[1])
    ac2 = ref[8] + K[G_POS_P, 2] * (ref[2] - x[11]) + K[G_POS_D, 2] * (ref[5] - vel[2])
    da0 = m * (ac0 - z[Z_A_F, 0])
    da1 = m * (ac1 - z[Z_A_F, 1])
    da2 = m * (ac2 - z[Z_A_F, 2])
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
    qd = z[Z_QD]
    qq = q_from_body_z(bz0, bz1, bz2, ref[9])
    for i in range(4):
        qd[i] = qq[i]
    # thrust along the current body z: F_z,f + m (a_c - a_f) . e_zb
    Fz = f0 * ezb[0] + f1 * ezb[1] + f2 * ezb[2]
    # --- attitude and rates -> nu, then the INDI increment on the moments
    rate_sp = z[Z_RATE_SP]
    attitude_rate_setpoint(q, qd, K[G_ATT], P.yaw_w, ref[10], K[G_RATE_LIM], rate_sp)
    nu = z[Z_NU]
    for i in range(3):
        nu[i] = K[G_RATE, i] * (rate_sp[i] - x[6 + i])
    out.wrench[0] = min(Fz, 0.0)
    out.wrench[1] = Lf + K[G_INERTIA, 0] * (nu[0] - z[Z_OM_FD, 0])
    out.wrench[2] = Mf + K[G_INERTIA, 1] * (nu[1] - z[Z_OM_FD, 1])
    out.wrench[3] = Nf + K[G_INERTIA, 2] * (nu[2] - z[Z_OM_FD, 2])
    ea = q_to_euler(qd[0], qd[1], qd[2], qd[3])
    out.att_d[0] = ea[0]
    out.att_d[1] = ea[1]
    out.att_d[2] = ea[2]
    out.diag[0] = rate_sp[0] - x[6]
    out.diag[1] = rate_sp[1] - x[7]
    out.diag[2] = ref[0] - x[9]
    out.diag[3] = ref[1] - x[10]
    out.diag[4] = ref[2] - x[11]
