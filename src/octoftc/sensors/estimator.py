"""The estimator stage: what the flight controller takes for the state (docs/model.md, section 7.4).

``[estimator] kind`` chooses it by name, like the other stages:

* ``ideal`` (the default, and the paper): the true state plus the ``[noise]`` table (D4), bit
  for bit the loop's sensors of every earlier release;
* ``complementary``: attitude from the gyroscope and the accelerometer (Mahony's explicit
  complementary filter), heading, velocity and position from the accelerometer and the
  position/velocity fixes (``[fixes]``), with the gyro and accelerometer biases estimated.

``complementary`` (one step of dt; the IMU sample held between samples), with R the estimated
body-to-earth rotation (quaternion q), f the accelerometer's specific force, omega_y the gyro:

    e   = v x v_hat,  v = f/|f|,  v_hat = R^T (0, 0, -1)     (C1)  (skipped unless 0.5 g < |f| < 1.5 g)
    omega = omega_y - b_g + k_P e,   b_g <- b_g - k_I e dt,   q <- q (x) exp(omega dt / 2)   (C2)
    a   = R f + (0, 0, g) + c,   v_e <- v_e + a dt,   p <- p + v_e dt                     (C3)

(Mahony, Hamel & Pflimlin, IEEE TAC 53(5) 2008, eq. (32), with one vector, gravity; c is an
earth-axis acceleration correction). At each fix (position z_p, velocity z_v, attitude z_R, taken at
t - D and delivered at t), the
innovations against the estimate *stored at the measurement time* correct the present one (a
constant-gain filter with the fix delay handled as in PX4 EKF2's delayed horizon, in its
simplest form), with T the fix interval and w_c the position bandwidth:

    e_p = z_p - p(t - D),  e_v = z_v - v_e(t - D),  delta = vex(skew(z_R R(t - D)^T))  (earth axes)
    p += 3 w_c T e_p,   v_e += 3 w_c^2 T e_p + k_v T e_v,   c += w_c^3 T e_p             (C4)
    q <- exp(k_R T delta / 2) (x) q,   b_g <- b_g - k_IR T R^T delta                      (C5)

A fix without attitude (``fixes.attitude_sigma_rad`` unset: GNSS with a compass) has only a
heading: z_R is then the estimate's own roll and pitch with the measured heading, and delta is a
rotation about earth z. (C4) is the third-order complementary filter (p, v_e, c), characteristic
polynomial (s + w_c)^3 on the position error; (C5) also integrates the gyro bias the gravity
vector cannot see (yaw). c absorbs the accelerometer bias and the acceleration error g delta of a
tilt error; it is not fed back to the attitude. In hover a horizontal accelerometer bias b and a
tilt b/g give the same specific force (only a yaw motion separates them), so without attitude
fixes the attitude carries a tilt error of about |b_xy| / g (0.02 rad for the iris's 0.196 m/s^2
turn-on bias). With attitude fixes (motion capture) the tilt is measured, and the
accelerometer bias is estimated in body axes from the specific force the attitude predicts in
quasi-static flight,

    b_a <- b_a + k_b dt (f - b_a + g R^T (0, 0, 1))                                      (C6)

and (C1)-(C3) use f - b_a.
The controller reads Measured.x = (Euler angles of q, R^T v_e, omega_y - b_g, p).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, NamedTuple

import numpy as np
from pydantic import Field, Strict

from .._numba import kernel
from ..plant.dynamics import dcm_body_from_earth
from ..scenarios.stage_config import StageConfig

_NonNeg = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
_Pos = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
_Deg3 = Annotated[list[Annotated[float, Strict(), Field(ge=-180.0, le=180.0, allow_inf_nan=False)]],
                  Field(min_length=3, max_length=3)]

KIND_IDEAL, KIND_COMPLEMENTARY = 0, 1


class IdealConfig(StageConfig):
    """``[estimator] kind = "ideal"``: the truth plus ``[noise]`` (D4), as before this stage existed."""

    kind: Literal["ideal"] = "ideal"


class ComplementaryConfig(StageConfig):
    """``[estimator] kind = "complementary"``: (C1)-(C5) of the module docstring."""

    kind: Literal["complementary"] = "complementary"
    attitude_kp: _NonNeg = Field(1.0, description="k_P of (C2) [rad/s per unit error]")
    attitude_ki: _NonNeg = Field(0.2, description="k_I of (C2), gyro bias [1/s^2]")
    fix_attitude_gain: _NonNeg = Field(1.0, description="k_R of (C5): attitude (or heading) fix gain [1/s]")
    fix_attitude_ki: _NonNeg = Field(0.2, description="k_IR of (C5): gyro bias from the fixes [1/s^2]")
    accel_bias_gain: _NonNeg = Field(0.2, description="k_b of (C6) [1/s] (used with attitude fixes only)")
    position_bandwidth_radps: _Pos = Field(2.0, description="w_c of (C4) [rad/s]")
    velocity_gain: _NonNeg = Field(1.0, description="k_v of (C4) [1/s]")
    accel_correction: Annotated[bool, Strict()] = Field(True, description="estimate the acceleration "
                                                        "correction c of (C3)-(C4) (accelerometer bias, tilt)")
    initial_attitude_error_deg: _Deg3 = Field([0.0, 0.0, 0.0], description="the estimate starts at the true "
                                              "attitude plus these Euler angles (phi, theta, psi) [deg]")


class Params(NamedTuple):
    kind: int  # KIND_IDEAL or KIND_COMPLEMENTARY
    kp: float
    ki: float
    kR: float
    kiR: float
    kb: float  # (C6); 0 without attitude fixes
    k1: float  # 3 w_c
    k2: float  # 3 w_c^2
    k3: float  # w_c^3 (0 without the acceleration correction)
    kv: float
    g: float


def build(cfg, g: float, attitude_fixes: bool = False) -> Params:
    if cfg is None or cfg.kind == "ideal":
        return Params(kind=KIND_IDEAL, kp=0.0, ki=0.0, kR=0.0, kiR=0.0, kb=0.0, k1=0.0, k2=0.0, k3=0.0, kv=0.0, g=g)
    w = cfg.position_bandwidth_radps
    return Params(kind=KIND_COMPLEMENTARY, kp=cfg.attitude_kp, ki=cfg.attitude_ki, kR=cfg.fix_attitude_gain,
                  kiR=cfg.fix_attitude_ki, kb=cfg.accel_bias_gain if attitude_fixes else 0.0, k1=3 * w, k2=3 * w * w,
                  k3=w ** 3 if cfg.accel_correction else 0.0, kv=cfg.velocity_gain, g=g)


class State(NamedTuple):
    q: np.ndarray  # (4,) body-to-earth quaternion (w, x, y, z)
    bg: np.ndarray  # (3,) gyro bias estimate [rad/s]
    c: np.ndarray  # (3,) earth-axis acceleration correction c of (C3) [m/s^2]
    ba: np.ndarray  # (3,) accelerometer bias estimate of (C6), body axes [m/s^2]
    p: np.ndarray  # (3,) NED position [m]
    v: np.ndarray  # (3,) NED velocity [m/s]
    R: np.ndarray  # (3, 3) body-to-earth rotation of q
    psi: np.ndarray  # (1,) the continuous (unwrapped) heading of the output [rad]
    Rf: np.ndarray  # (3, 3) scratch: the fix's attitude
    Rh: np.ndarray  # (3, 3) scratch: the estimate's attitude at the fix time


def euler_to_quat(phi, theta, psi):
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy])


def init_state(x0: np.ndarray, cfg) -> State:
    """The estimate at t = 0: the starting state, with ``initial_attitude_error_deg`` added."""
    err = np.radians(getattr(cfg, "initial_attitude_error_deg", [0.0, 0.0, 0.0]))
    phi, theta, psi = x0[0] + err[0], x0[1] + err[1], x0[2] + err[2]
    q = euler_to_quat(phi, theta, psi)
    st = State(q=q, bg=np.zeros(3), c=np.zeros(3), ba=np.zeros(3), p=x0[9:12].copy(), v=np.zeros(3), R=np.zeros((3, 3)),
               psi=np.array([psi]), Rf=np.zeros((3, 3)), Rh=np.zeros((3, 3)))
    quat_to_dcm(st.q, st.R)
    # the true earth velocity (R_eb of the true attitude times the body velocity)
    qt = euler_to_quat(x0[0], x0[1], x0[2])
    Rt = np.zeros((3, 3))
    quat_to_dcm(qt, Rt)
    st.v[:] = Rt @ x0[3:6]
    return st


@kernel
def quat_to_dcm(q, R):
    """Body-to-earth rotation matrix of the unit quaternion q = (w, x, y, z)."""
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@kernel
def wrap_pi(a):
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@kernel
def heading(q):
    return math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]))


@kernel
def propagate(ep, es, y, dt):
    """(C1)-(C3) over one step with the IMU sample ``y`` = (gyro 3, specific force 3)."""
    q = es.q
    R = es.R
    bg = es.bg
    ba = es.ba
    g = ep.g
    f0 = y[3] - ba[0]
    f1 = y[4] - ba[1]
    f2 = y[5] - ba[2]
    nf = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    if 0.5 * g < nf < 1.5 * g:  # (C1): quasi-static only
        v0 = f0 / nf
        v1 = f1 / nf
        v2 = f2 / nf
        h0 = -R[2, 0]
        h1 = -R[2, 1]
        h2 = -R[2, 2]
        e0 = v1 * h2 - v2 * h1
        e1 = v2 * h0 - v0 * h2
        e2 = v0 * h1 - v1 * h0
        if ep.kb > 0.0:  # (C6): the bias the attitude (pinned by the fixes) predicts
            kbd = ep.kb * dt
            ba[0] += kbd * (f0 + g * R[2, 0])
            ba[1] += kbd * (f1 + g * R[2, 1])
            ba[2] += kbd * (f2 + g * R[2, 2])
    w0 = y[0] - bg[0] + ep.kp * e0
    w1 = y[1] - bg[1] + ep.kp * e1
    w2 = y[2] - bg[2] + ep.kp * e2
    bg[0] -= ep.ki * e0 * dt
    bg[1] -= ep.ki * e1 * dt
    bg[2] -= ep.ki * e2 * dt
    # (C2): q <- q (x) exp(omega dt / 2)
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    ha = 0.5 * wn * dt
    c = math.cos(ha)
    s = math.sin(ha) / wn if wn > 0.0 else 0.5 * dt
    d0 = c
    d1 = s * w0
    d2 = s * w1
    d3 = s * w2
    a0 = q[0]
    a1 = q[1]
    a2 = q[2]
    a3 = q[3]
    q[0] = a0 * d0 - a1 * d1 - a2 * d2 - a3 * d3
    q[1] = a0 * d1 + a1 * d0 + a2 * d3 - a3 * d2
    q[2] = a0 * d2 - a1 * d3 + a2 * d0 + a3 * d1
    q[3] = a0 * d3 + a1 * d2 - a2 * d1 + a3 * d0
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for j in range(4):
        q[j] /= n
    quat_to_dcm(q, R)
    # (C3)
    for i in range(3):
        a = R[i, 0] * f0 + R[i, 1] * f1 + R[i, 2] * f2 + (g if i == 2 else 0.0) + es.c[i]
        es.v[i] += a * dt
        es.p[i] += es.v[i] * dt


@kernel
def euler_of(q, out):
    """3-2-1 Euler angles (phi, theta, psi) of the body-to-earth quaternion q [rad]."""
    out[0] = math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] * q[1] + q[2] * q[2]))
    out[1] = math.asin(max(-1.0, min(1.0, 2 * (q[0] * q[2] - q[3] * q[1]))))
    out[2] = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]))


@kernel
def fix_update(ep, es, z, T):
    """(C4)-(C5) for one delivered fix ``z`` = (z_p 3, z_v 3, z Euler angles 3, then p 3, v_e 3 and
    q 4 of the estimate at the measurement time)."""
    k1 = ep.k1 * T
    k2 = ep.k2 * T
    k3 = ep.k3 * T
    kv = ep.kv * T
    for i in range(3):
        e_p = z[i] - z[9 + i]
        e_v = z[3 + i] - z[12 + i]
        es.p[i] += k1 * e_p
        es.v[i] += k2 * e_p + kv * e_v
        es.c[i] += k3 * e_p
    # (C5): delta = vex of the skew part of z_R R_then^T (earth axes)
    Rf = es.Rf
    Rh = es.Rh
    dcm_body_from_earth(z[6], z[7], z[8], Rf)  # earth -> body: z_R^T
    quat_to_dcm(z[15:19], Rh)  # body -> earth at the measurement time
    # D = z_R Rh^T = Rf^T Rh^T, D_ij = sum_k Rf[k, i] Rh[j, k]
    d01 = 0.0
    d10 = 0.0
    d02 = 0.0
    d20 = 0.0
    d12 = 0.0
    d21 = 0.0
    for k in range(3):
        d01 += Rf[k, 0] * Rh[1, k]
        d10 += Rf[k, 1] * Rh[0, k]
        d02 += Rf[k, 0] * Rh[2, k]
        d20 += Rf[k, 2] * Rh[0, k]
        d12 += Rf[k, 1] * Rh[2, k]
        d21 += Rf[k, 2] * Rh[1, k]
    a0 = 0.5 * (d21 - d12)
    a1 = 0.5 * (d02 - d20)
    a2 = 0.5 * (d10 - d01)
    R = es.R
    kb = ep.kiR * T
    for j in range(3):  # b_g -= k_IR T R^T delta
        es.bg[j] -= kb * (R[0, j] * a0 + R[1, j] * a1 + R[2, j] * a2)
    k = ep.kR * T
    r0 = k * a0
    r1 = k * a1
    r2 = k * a2
    n = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if n > 0.0:  # q <- exp(k_R T delta / 2) (x) q, a rotation in earth axes
        c = math.cos(0.5 * n)
        s = math.sin(0.5 * n) / n
        b1 = s * r0
        b2 = s * r1
        b3 = s * r2
        q = es.q
        q0 = q[0]
        q1 = q[1]
        q2 = q[2]
        q3 = q[3]
        q[0] = c * q0 - b1 * q1 - b2 * q2 - b3 * q3
        q[1] = c * q1 + b1 * q0 + b2 * q3 - b3 * q2
        q[2] = c * q2 - b1 * q3 + b2 * q0 + b3 * q1
        q[3] = c * q3 + b1 * q2 - b2 * q1 + b3 * q0
        quat_to_dcm(q, R)


@kernel
def output(es, y, xm):
    """Measured.x from the estimate: Euler angles (psi continuous), R^T v_e, gyro - b_g, p."""
    q = es.q
    R = es.R
    xm[0] = math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] * q[1] + q[2] * q[2]))
    xm[1] = math.asin(max(-1.0, min(1.0, 2 * (q[0] * q[2] - q[3] * q[1]))))
    psi = es.psi[0] + wrap_pi(heading(q) - es.psi[0])
    es.psi[0] = psi
    xm[2] = psi
    for j in range(3):
        xm[3 + j] = R[0, j] * es.v[0] + R[1, j] * es.v[1] + R[2, j] * es.v[2]
        xm[6 + j] = y[j] - es.bg[j]
        xm[9 + j] = es.p[j]
