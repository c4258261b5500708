"""The PX4 multicopter cascade as a controller stage (``controller.kind = "px4"``).

Learned from PX4-Autopilot (BSD-3), written anew:

* ``src/modules/mc_pos_control/PositionControl/PositionControl.cpp``: position P, velocity
  PID to an acceleration, acceleration to a thrust vector, thrust limits and the two
  anti-windups (vertical: freeze; horizontal: tracking, Rundqwist 1990);
* ``src/lib/mathlib/math/ControlMath`` ``bodyzToAttitude`` / ``limitTilt``;
* ``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp``: quaternion P law,
  tilt first, yaw by ``MC_YAW_WEIGHT`` (see :mod:`.attitude`);
* ``src/lib/rate_control/rate_control.cpp``: rate PID with D on the measured (filtered)
  angular acceleration, the I-factor, integrator limits and the allocator-saturation
  anti-windup.

Units. PX4's position loop is already in accelerations (``MPC_*_ACC`` gains) and is used
as is; its hover thrust is m g (the vehicle's mass is known). The rate loop's output is a
*physical* torque [N m]: PX4's normalised rate gains are converted by :func:`px4_gains`.

Anti-windup on allocator saturation. PX4 sets per-axis saturation flags from the
unallocated torque (demand minus ``effectiveness * actuator_sp``). Here the controller
forms the same quantity itself, one step late, from the contract's own inputs: the
allocated wrench of the previous step is ``B W_rep u_last`` (``meas.u_last`` are the
commands the allocator sent, ``report.w`` the reported effectiveness) and the previous
demand is kept in ``State.wrench_prev``. Axis i is saturated positive when
``wrench_prev[i] - allocated[i] > sat_tol * kappa[i]`` (negative for ``< -...``); then
the rate integrator of that axis only integrates errors that reduce the demand. No
wiring between the controller's and the allocator's states is needed.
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
from ...plant.geometry import effectiveness_from_geometry
from ..lowpass import lowpass2_step
from .attitude import attitude_rate_setpoint, q_from_body_z, q_from_euler, q_to_euler, qmul

DEG = math.pi / 180.0


class Config(StageConfig):
    """PX4 parameters (names and defaults of PX4 v1.15 parameter reference) and the few
    octoftc additions (lower case). Angles in degrees where PX4 uses degrees."""

    kind: Literal["px4"] = "px4"

    MPC_XY_P: float = Field(0.95, ge=0.0)
    MPC_Z_P: float = Field(1.0, ge=0.0)
    MPC_XY_VEL_P_ACC: float = Field(1.8, ge=0.0)
    MPC_XY_VEL_I_ACC: float = Field(0.4, ge=0.0)
    MPC_XY_VEL_D_ACC: float = Field(0.2, ge=0.0)
    MPC_Z_VEL_P_ACC: float = Field(4.0, ge=0.0)
    MPC_Z_VEL_I_ACC: float = Field(2.0, ge=0.0)
    MPC_Z_VEL_D_ACC: float = Field(0.0, ge=0.0)
    MPC_XY_VEL_MAX: float = Field(12.0, gt=0.0)
    MPC_Z_VEL_MAX_UP: float = Field(3.0, gt=0.0)
    MPC_Z_VEL_MAX_DN: float = Field(1.5, gt=0.0)
    MPC_TILTMAX_AIR: float = Field(45.0, gt=0.0, le=89.0)
    MPC_THR_MIN: float = Field(0.12, ge=0.0, lt=1.0)
    MPC_THR_MAX: float = Field(1.0, gt=0.0, le=1.0)
    MPC_VELD_LP: float = Field(5.0, gt=0.0)
    MC_ROLL_P: float = Field(6.5, ge=0.0)
    MC_PITCH_P: float = Field(6.5, ge=0.0)
    MC_YAW_P: float = Field(2.8, ge=0.0)
    MC_YAW_WEIGHT: float = Field(0.4, ge=0.0, le=1.0)
    MC_ROLLRATE_MAX: float = Field(220.0, gt=0.0)
    MC_PITCHRATE_MAX: float = Field(220.0, gt=0.0)
    MC_YAWRATE_MAX: float = Field(200.0, gt=0.0)
    MC_ROLLRATE_P: float = Field(0.15, ge=0.0)
    MC_ROLLRATE_I: float = Field(0.2, ge=0.0)
    MC_ROLLRATE_D: float = Field(0.003, ge=0.0)
    MC_ROLLRATE_K: float = Field(1.0, gt=0.0)
    MC_RR_INT_LIM: float = Field(0.30, ge=0.0)
    MC_PITCHRATE_P: float = Field(0.15, ge=0.0)
    MC_PITCHRATE_I: float = Field(0.2, ge=0.0)
    MC_PITCHRATE_D: float = Field(0.003, ge=0.0)
    MC_PITCHRATE_K: float = Field(1.0, gt=0.0)
    MC_PR_INT_LIM: float = Field(0.30, ge=0.0)
    MC_YAWRATE_P: float = Field(0.2, ge=0.0)
    MC_YAWRATE_I: float = Field(0.1, ge=0.0)
    MC_YAWRATE_D: float = Field(0.0, ge=0.0)
    MC_YAWRATE_K: float = Field(1.0, gt=0.0)
    MC_YR_INT_LIM: float = Field(0.30, ge=0.0)
    IMU_DGYRO_CUTOFF: float = Field(30.0, gt=0.0)
    # octoftc additions
    gain_rule: str = Field("inertia", pattern="^(inertia|normalised)$")
    thrust_to_weight: float = Field(2.0, gt=1.0)
    sat_tol: float = Field(1e-3, gt=0.0)


# Rows of Params.gains (each 3 wide: x/roll, y/pitch, z/yaw) and of State.z, named by these
# constants (and readable as attributes from Python). Packed into two arrays on purpose: the
# compiled loop pays per array a stage touches in every step. One field per quantity measured
# +11 % per step for px4 and +23 % for indi in the loop (docs/architecture.md, "Stage contracts").
(G_POS, G_VEL_P, G_VEL_I, G_VEL_D, G_ATT, G_RATE_LIM, G_RATE_P, G_RATE_I, G_RATE_D, G_INT_LIM,
 G_KAPPA) = range(11)
GAIN_ROWS = ("k_pos", "k_vel_p", "k_vel_i", "k_vel_d", "k_att", "rate_lim", "k_rate_p", "k_rate_i", "k_rate_d",
             "int_lim", "kappa")
GAIN_UNITS = ("1/s", "1/s", "1/s^2", "-", "1/s", "rad/s", "N m s/rad", "N m/rad", "N m s^2/rad", "N m", "N m")

# Rows of State.z (each 4 wide).
(Z_VEL_INT, Z_RATE_INT, Z_VEL_PREV, Z_VEL_DOT, Z_OM_F, Z_OM_FD, Z_WRENCH_PREV, Z_MISC, Z_Q, Z_QD, Z_RATE_SP,
 Z_ALLOCATED) = range(12)
STATE_ROWS = ("vel_int", "rate_int", "vel_prev", "vel_dot", "om_f", "om_fd", "wrench_prev", "misc", "q", "qd",
              "rate_sp", "allocated")


class Params(NamedTuple):
    """Numbers of the cascade. ``gains`` (11, 3): rows :data:`GAIN_ROWS` in
    :data:`GAIN_UNITS` (also readable as attributes, e.g. ``params.k_rate_p``)."""

    mass: float
    g: float
    vel_max_xy: float
    vel_up: float
    vel_dn: float
    tilt_max: float  # rad
    thr_min: float  # N (collective)
    thr_max: float  # N
    veld_wc: float  # rad/s, first-order cut-off of the velocity derivative
    yaw_w: float
    dgyro_wn: float  # rad/s
    sat_tol: float
    gains: np.ndarray  # (11, 3)
    B: np.ndarray  # (4, n)

    def __getattr__(self, name):
        if name in GAIN_ROWS:
            return self.gains[GAIN_ROWS.index(name)]
        raise AttributeError(name)


class State(NamedTuple):
    """``z`` (12, 4): rows :data:`STATE_ROWS` (velocity integrator [m/s^2], rate integrator
    [N m], previous velocity, filtered velocity derivative, filtered rates and their
    derivative, previous wrench demand, misc (started flag), scratch, the allocated wrench
    B W_rep u_last). Rows are readable as
    attributes (``state.rate_int`` is the first three entries of its row)."""

    z: np.ndarray

    def __getattr__(self, name):
        if name in STATE_ROWS:
            row = self.z[STATE_ROWS.index(name)]
            return row if name in ("wrench_prev", "q", "qd", "allocated") else row[:3]
        raise AttributeError(name)


# --- gain design -----------------------------------------------------------------
#: PX4's SITL reference airframe (Gazebo ``x500``): mass [kg], inertia [kg m^2], rotor
#: positions (+-0.174 m, +-0.174 m), max rotor thrust 8.54858e-6 * 1000^2 N, moment ratio
#: 0.016 m. PX4's default rate gains are tuned for airframes of this class.
X500 = dict(mass_kg=2.0, inertia_kgm2=(0.021667, 0.021667, 0.040), arm_m=0.174 * math.sqrt(2.0),
            azimuth_deg=(45.0, -135.0, -45.0, 135.0), spin=(1, 1, -1, -1), thrust_max_N=8.54858,
            moment_ratio_m=0.016)


def px4_torque_unit(E: np.ndarray) -> np.ndarray:
    """Torque [N m] of one PX4 normalised unit on roll, pitch, yaw for the effectiveness E.

    PX4 normalises the mix M = E^+ (``ControlAllocationPseudoInverse::
    updateControlAllocationMatrixScale``): roll and pitch columns share
    s_rp = sqrt(max(|M_L|^2, |M_M|^2) / (n/2)); yaw uses s_N = max_i M_N,i. A normalised
    command c then asks for the physical torque c / s, so kappa = 1 / s.

    Parameters
    ----------
    E : (4, n) rows (F_z, L, M, N) per unit actuator (here: per unit of max thrust).

    Returns
    -------
    (3,) kappa_L, kappa_M, kappa_N [N m]
    """
    E = np.asarray(E, dtype=float)
    if E.ndim != 2 or E.shape[0] != 4:
        raise ShapeError(f"E must have shape (4, n), got {E.shape}")
    Mx = np.linalg.pinv(E)
    n = E.shape[1]
    s_rp = math.sqrt(max(Mx[:, 1] @ Mx[:, 1], Mx[:, 2] @ Mx[:, 2]) / (n / 2.0))
    s_n = float(np.max(Mx[:, 3]))
    return np.array([1.0 / s_rp, 1.0 / s_rp, 1.0 / s_n])


def rotor_max_sq(vehicle, thrust_to_weight: float = 2.0) -> float:
    """Omega_max^2 [rpm^2] of the vehicle, or, when it has no limit, the speed at which all
    rotors give ``thrust_to_weight`` times the weight (PX4 needs a full-scale actuator)."""
    if math.isfinite(vehicle.rotor_speed_sq_max):
        return float(vehicle.rotor_speed_sq_max)
    return thrust_to_weight * vehicle.weight_N / (vehicle.n_rotors * vehicle.thrust_coeff_N_per_rpm2)


def px4_gains(vehicle, config: Config | None = None, rule: str | None = None,
              thrust_to_weight: float | None = None) -> dict:
    """Physical rate-loop gains from PX4's normalised defaults.

    Rules (``rule``):

    ``"inertia"`` (default)
        keep the angular-acceleration gains that PX4's defaults give on its reference
        airframe (:data:`X500`): K_phys = K_px4 * kappa_ref * I / I_ref per axis, where
        kappa_ref = :func:`px4_torque_unit` of the x500's effectiveness (actuators in
        units of its max thrust). The rate loop of every vehicle then has the x500's
        poles: K_phys / I = K_px4 kappa_ref / I_ref.
    ``"normalised"``
        what PX4 itself would command on this vehicle: K_phys = K_px4 * kappa, with kappa
        the torque unit of this vehicle's effectiveness at full-scale rotor thrust
        (:func:`rotor_max_sq`, i.e. ``thrust_to_weight`` when the vehicle has no limit).

    P, I and D of each axis include ``MC_*RATE_K``; integrator limits scale like I.

    Returns
    -------
    dict with k_rate_p, k_rate_i, k_rate_d, int_lim (each (3,), N m per rad/s, rad,
    rad/s^2 and N m), kappa (3,) [N m] of this vehicle, kappa_ref (3,), omega_rate (3,)
    [1/s] = k_rate_p / I.
    """
    cfg = config if config is not None else Config()
    rule = rule or cfg.gain_rule
    tw = thrust_to_weight if thrust_to_weight is not None else cfg.thrust_to_weight
    if rule not in ("inertia", "normalised"):
        raise ConfigError(f"gain rule {rule!r} is not known; allowed: inertia, normalised", field="gain_rule",
                          value=rule)
    ref = X500
    Eref = effectiveness_from_geometry(ref["arm_m"], np.array(ref["azimuth_deg"]), np.array(ref["spin"]),
                                       ref["thrust_max_N"], ref["thrust_max_N"] * ref["moment_ratio_m"])
    kappa_ref = px4_torque_unit(Eref)
    from ...plant.geometry import effectiveness_matrix

    Ev = effectiveness_matrix(vehicle) * rotor_max_sq(vehicle, tw)
    kappa = px4_torque_unit(Ev)
    I = np.asarray(vehicle.inertia_kgm2, dtype=float)
    if rule == "inertia":
        unit = kappa_ref * I / np.asarray(ref["inertia_kgm2"])
    else:
        unit = kappa
    K = np.array([cfg.MC_ROLLRATE_K, cfg.MC_PITCHRATE_K, cfg.MC_YAWRATE_K])
    P = K * np.array([cfg.MC_ROLLRATE_P, cfg.MC_PITCHRATE_P, cfg.MC_YAWRATE_P]) * unit
    Ig = K * np.array([cfg.MC_ROLLRATE_I, cfg.MC_PITCHRATE_I, cfg.MC_YAWRATE_I]) * unit
    D = K * np.array([cfg.MC_ROLLRATE_D, cfg.MC_PITCHRATE_D, cfg.MC_YAWRATE_D]) * unit
    lim = np.array([cfg.MC_RR_INT_LIM, cfg.MC_PR_INT_LIM, cfg.MC_YR_INT_LIM]) * unit
    return dict(k_rate_p=P, k_rate_i=Ig, k_rate_d=D, int_lim=lim, kappa=kappa, kappa_ref=kappa_ref,
                unit=unit, omega_rate=P / I)


def build(config: Config, vehicle, dt: float, B) -> Params:
    """Pack the PX4 cascade for ``vehicle`` at control step ``dt`` [s]; B (4, n) per rpm^2."""
    B = np.ascontiguousarray(np.asarray(B, dtype=float))
    if B.ndim != 2 or B.shape[0] != 4:
        raise ShapeError(f"B must have shape (4, n), got {B.shape}")
    wn = 2.0 * math.pi * config.IMU_DGYRO_CUTOFF
    if wn * dt > 0.5:
        raise ConfigError(f"field 'IMU_DGYRO_CUTOFF' = {config.IMU_DGYRO_CUTOFF!r} Hz is too high for dt = {dt} s "
                          f"(need 2 pi f dt <= 0.5, i.e. f <= {0.5 / (2 * math.pi * dt):.1f} Hz)",
                          field="IMU_DGYRO_CUTOFF", value=config.IMU_DGYRO_CUTOFF)
    gains = px4_gains(vehicle, config)
    t_full = vehicle.n_rotors * vehicle.thrust_coeff_N_per_rpm2 * rotor_max_sq(vehicle, config.thrust_to_weight)
    c = config
    gains = np.vstack([
        [c.MPC_XY_P, c.MPC_XY_P, c.MPC_Z_P],
        [c.MPC_XY_VEL_P_ACC, c.MPC_XY_VEL_P_ACC, c.MPC_Z_VEL_P_ACC],
        [c.MPC_XY_VEL_I_ACC, c.MPC_XY_VEL_I_ACC, c.MPC_Z_VEL_I_ACC],
        [c.MPC_XY_VEL_D_ACC, c.MPC_XY_VEL_D_ACC, c.MPC_Z_VEL_D_ACC],
        [c.MC_ROLL_P, c.MC_PITCH_P, c.MC_YAW_P],
        np.array([c.MC_ROLLRATE_MAX, c.MC_PITCHRATE_MAX, c.MC_YAWRATE_MAX]) * DEG,
        gains["k_rate_p"], gains["k_rate_i"], gains["k_rate_d"], gains["int_lim"], gains["unit"],
    ]).astype(float)
    return Params(
        mass=float(vehicle.mass_kg), g=float(vehicle.gravity_mps2),
        vel_max_xy=float(c.MPC_XY_VEL_MAX), vel_up=float(c.MPC_Z_VEL_MAX_UP), vel_dn=float(c.MPC_Z_VEL_MAX_DN),
        tilt_max=c.MPC_TILTMAX_AIR * DEG, thr_min=c.MPC_THR_MIN * t_full, thr_max=c.MPC_THR_MAX * t_full,
        veld_wc=2.0 * math.pi * c.MPC_VELD_LP, yaw_w=float(c.MC_YAW_WEIGHT), dgyro_wn=wn, sat_tol=float(c.sat_tol),
        gains=np.ascontiguousarray(gains), B=B,
    )


def init_state(params: Params) -> State:
    return State(np.zeros((12, 4)))


@kernel
def _limit_tilt(bz0, bz1, bz2, tilt_max):
    """PX4 ``ControlMath::limitTilt`` about the earth z axis (0, 0, 1)."""
    c = min(1.0, max(-1.0, bz2))
    ang = math.acos(c)
    if ang <= tilt_max:
        return bz0, bz1, bz2
    h = math.sqrt(bz0 * bz0 + bz1 * bz1)
    if h < 1e-12:
        return 0.0, 0.0, 1.0
    s = math.sin(tilt_max)
    return bz0 / h * s, bz1 / h * s, math.cos(tilt_max)


@kernel
def step(params, state, t, dt, meas, ref, report, out):
    """One step of the cascade: position -> velocity -> thrust vector -> attitude -> rates.

    Reads meas.x (Euler, body velocity, body rates, NED position), meas.u_last and
    report.w (for the saturation flags); writes out.wrench (F_z [N], L, M, N [N m]),
    out.att_d (phi_d, theta_d, psi_d) [rad] and out.diag = (e_p, e_q [rad/s], e_x, e_y,
    e_z [m]) with e = demand - measured.
    """
    P = params
    K = P.gains
    z = state.z
    x = meas.x
    m = P.mass
    g = P.g
    q = z[Z_Q]
    qa = q_from_euler(x[0], x[1], x[2])
    for i in range(4):
        q[i] = qa[i]
    # earth velocity v = R v_b
    c0, c1, c2, c3 = qmul(q[0], q[1], q[2], q[3], 0.0, x[3], x[4], x[5])
    _, v0, v1, v2 = qmul(c0, c1, c2, c3, q[0], -q[1], -q[2], -q[3])
    vel = (v0, v1, v2)
    started = z[Z_MISC, 0] != 0.0
    if not started:
        for i in range(3):
            z[Z_VEL_PREV, i] = vel[i]
            z[Z_VEL_DOT, i] = 0.0
            z[Z_OM_F, i] = x[6 + i]
            z[Z_OM_FD, i] = 0.0
    # velocity derivative, first-order low-pass (MPC_VELD_LP)
    a = P.veld_wc * dt / (1.0 + P.veld_wc * dt)
    for i in range(3):
        raw = (vel[i] - z[Z_VEL_PREV, i]) / dt
        z[Z_VEL_DOT, i] += a * (raw - z[Z_VEL_DOT, i])
        z[Z_VEL_PREV, i] = vel[i]

    # --- position P with velocity feed-forward and limits (_positionControl)
    vsp0 = ref[3] + K[G_POS, 0] * (ref[0] - x[9])
    vsp1 = ref[4] + K[G_POS, 1] * (ref[1] - x[10])
    vsp2 = ref[5] + K[G_POS, 2] * (ref[2] - x[11])
    h = math.sqrt(vsp0 * vsp0 + vsp1 * vsp1)
    if h > P.vel_max_xy:
        vsp0 *= P.vel_max_xy / h
        vsp1 *= P.vel_max_xy / h
    vsp2 = min(P.vel_dn, max(-P.vel_up, vsp2))
    # --- velocity PID to acceleration (_velocityControl), D on the measured acceleration
    ev0, ev1, ev2 = vsp0 - vel[0], vsp1 - vel[1], vsp2 - vel[2]
    acc0 = ref[6] + K[G_VEL_P, 0] * ev0 + z[Z_VEL_INT, 0] - K[G_VEL_D, 0] * z[Z_VEL_DOT, 0]
    acc1 = ref[7] + K[G_VEL_P, 1] * ev1 + z[Z_VEL_INT, 1] - K[G_VEL_D, 1] * z[Z_VEL_DOT, 1]
    acc2 = ref[8] + K[G_VEL_P, 2] * ev2 + z[Z_VEL_INT, 2] - K[G_VEL_D, 2] * z[Z_VEL_DOT, 2]
    # --- acceleration to thrust vector (_accelerationControl); hover thrust = m g
    nb = math.sqrt(acc0 * acc0 + acc1 * acc1 + g * g)
    bz0, bz1, bz2 = _limit_tilt(-acc0 / nb, -acc1 / nb, g / nb, P.tilt_max)
    coll = (m * acc2 - m * g) / bz2  # N, negative = up
    th0, th1, th2 = bz0 * coll, bz1 * coll, bz2 * coll
    # vertical anti-windup and saturation
    if (th2 >= -P.thr_min and ev2 >= 0.0) or (th2 <= -P.thr_max and ev2 <= 0.0):
        ev2 = 0.0
    th2 = min(-P.thr_min, max(-P.thr_max, th2))
    txy_max = math.sqrt(max(0.0, P.thr_max * P.thr_max - th2 * th2))
    t0, t1 = th0, th1
    hn = math.sqrt(th0 * th0 + th1 * th1)
    if hn > txy_max:
        th0 *= txy_max / hn
        th1 *= txy_max / hn
    # horizontal tracking anti-windup (in acceleration units)
    arw = 2.0 / K[G_VEL_P, 0] if K[G_VEL_P, 0] > 0.0 else 0.0
    ev0 -= arw * (t0 - th0) / m
    ev1 -= arw * (t1 - th1) / m
    z[Z_VEL_INT, 0] += K[G_VEL_I, 0] * ev0 * dt
    z[Z_VEL_INT, 1] += K[G_VEL_I, 1] * ev1 * dt
    z[Z_VEL_INT, 2] += K[G_VEL_I, 2] * ev2 * dt

    # --- attitude demand from the thrust vector (bodyzToAttitude), heading psi_d
    tn = math.sqrt(th0 * th0 + th1 * th1 + th2 * th2)
    qd = z[Z_QD]
    qq = q_from_body_z(-th0 / tn, -th1 / tn, -th2 / tn, ref[9])
    for i in range(4):
        qd[i] = qq[i]
    rate_sp = z[Z_RATE_SP]
    attitude_rate_setpoint(q, qd, K[G_ATT], P.yaw_w, ref[10], K[G_RATE_LIM], rate_sp)

    # --- rate PID; saturation flags from the previous step's allocation B W_rep u_last
    lowpass2_step(x[6:9], z[Z_OM_F], z[Z_OM_FD], P.dgyro_wn, 0.7071067811865476, dt)
    al4 = z[Z_ALLOCATED]  # B W_rep u_last: the wrench of the last allocation
    allocated_wrench(P.B, report.w, meas.u_last, al4)
    for i in range(3):
        unal = z[Z_WRENCH_PREV, 1 + i] - al4[1 + i]
        tol = P.sat_tol * K[G_KAPPA, i]
        err = rate_sp[i] - x[6 + i]
        out.wrench[1 + i] = K[G_RATE_P, i] * err + z[Z_RATE_INT, i] - K[G_RATE_D, i] * z[Z_OM_FD, i]
        # integrator (RateControl::updateIntegral)
        if started:
            if unal > tol:
                err = min(err, 0.0)
            elif unal < -tol:
                err = max(err, 0.0)
        fi = err / (400.0 * math.pi / 180.0)
        fi = max(0.0, 1.0 - fi * fi)
        ri = z[Z_RATE_INT, i] + fi * K[G_RATE_I, i] * err * dt
        if math.isfinite(ri):
            z[Z_RATE_INT, i] = min(K[G_INT_LIM, i], max(-K[G_INT_LIM, i], ri))
    out.wrench[0] = -tn
    for i in range(4):
        z[Z_WRENCH_PREV, i] = out.wrench[i]
    ea = q_to_euler(qd[0], qd[1], qd[2], qd[3])
    out.att_d[0] = ea[0]
    out.att_d[1] = ea[1]
    out.att_d[2] = ea[2]
    out.diag[0] = rate_sp[0] - x[6]
    out.diag[1] = rate_sp[1] - x[7]
    out.diag[2] = ref[0] - x[9]
    out.diag[3] = ref[1] - x[10]
    out.diag[4] = ref[2] - x[11]
    z[Z_MISC, 0] = 1.0
