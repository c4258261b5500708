"""The estimator stage: what the flight controller takes for the state (docs/model.md, section 7.4).

``[estimator] kind`` chooses it by name, like the other stages:

* ``ideal`` (the default, and the paper): the true state plus the ``[noise]`` table (D4), bit
  for bit the loop's sensors of every earlier release;
* ``complementary``: attitude from the gyroscope and the accelerometer (Mahony's explicit
  complementary filter), heading, velocity and position from the accelerometer and the
  position/velocity fixes (``[fixes]``), with the gyro and accelerometer biases estimated.

``complementary`` (one step of dt; the IMU sample held between samples), with R the estimated
body-to-earth rotation (quaternion q), f the accelerometer's specific force, omega_y the gyro:

    e   = v x v_hat,  v = (f - b_a)/|f - b_a|,  v_hat = R^T (0, 0, -1)            (C1)  (skipped unless 0.5 g < |f - b_a| < 1.5 g)
    omega = omega_y - b_g + k_P e,   b_g <- b_g - k_I e dt,   q <- q (x) exp(omega dt / 2)   (C2)
    a   = R (f - b_a) + (0, 0, g),   v_e <- v_e + a dt,   p <- p + v_e dt             (C3)

(Mahony, Hamel & Pflimlin, IEEE TAC 53(5) 2008, eq. (32), with one vector, gravity). At each
fix (position z_p, velocity z_v, heading z_psi, taken at t - D and delivered at t), the
innovations against the estimate *stored at the measurement time* correct the present one (a
constant-gain filter with the fix delay of PX4 EKF2's delayed-horizon idea, in its simplest
form), with T the fix interval and w_c the position bandwidth:

    e_p = z_p - p(t - D),  e_v = z_v - v_e(t - D),  e_psi = wrap(z_psi - psi(t - D))
    p += 3 w_c T e_p,   v_e += 3 w_c^2 T e_p + k_v T e_v,   b_a -= R^T (w_c^3 T e_p)     (C4)
    q <- q_z(k_psi T e_psi) (x) q    (a rotation about earth z: psi alone changes)         (C5)

(C4) is the third-order complementary filter p, v, b_a with the characteristic polynomial
(s + w_c)^3 on the position error. The controller reads Measured.x = (Euler angles of q,
R^T v_e, omega_y - b_g, p). In hover a horizontal accelerometer bias and a tilt give the same
measurement: the filter splits them by its gains, and only a yaw motion separates them (the
bound in tests/sensors/test_estimator.py is stated with that in mind).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, NamedTuple

import numpy as np
from pydantic import Field, Strict

from .._numba import kernel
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
    attitude_ki: _NonNeg = Field(0.05, description="k_I of (C2), gyro bias [1/s^2]")
    heading_gain: _NonNeg = Field(1.0, description="k_psi of (C5) [1/s]")
    position_bandwidth_radps: _Pos = Field(2.0, description="w_c of (C4) [rad/s]")
    velocity_gain: _NonNeg = Field(1.0, description="k_v of (C4) [1/s]")
    accel_bias: Annotated[bool, Strict()] = Field(True, description="estimate the accelerometer bias (C4)")
    initial_attitude_error_deg: _Deg3 = Field([0.0, 0.0, 0.0], description="the estimate starts at the true "
                                              "attitude plus these Euler angles (phi, theta, psi) [deg]")


class Params(NamedTuple):
    kind: int  # KIND_IDEAL or KIND_COMPLEMENTARY
    kp: float
    ki: float
    kpsi: float
    k1: float  # 3 w_c
    k2: float  # 3 w_c^2
    k3: float  # w_c^3 (0 without the bias estimate)
    kv: float
    g: float


def build(cfg, g: float) -> Params:
    if cfg is None or cfg.kind == "ideal":
        return Params(KIND_IDEAL, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, g)
    w = cfg.position_bandwidth_radps
    return Params(KIND_COMPLEMENTARY, cfg.attitude_kp, cfg.attitude_ki, cfg.heading_gain, 3 * w, 3 * w * w,
                  w ** 3 if cfg.accel_bias else 0.0, cfg.velocity_gain, g)


class State(NamedTuple):
    q: np.ndarray  # (4,) body-to-earth quaternion (w, x, y, z)
    bg: np.ndarray  # (3,) gyro bias estimate [rad/s]
    ba: np.ndarray  # (3,) accelerometer bias estimate [m/s^2]
    p: np.ndarray  # (3,) NED position [m]
    v: np.ndarray  # (3,) NED velocity [m/s]
    R: np.ndarray  # (3, 3) body-to-earth rotation of q
    psi: np.ndarray  # (1,) the continuous (unwrapped) heading of the output [rad]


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
    st = State(q, np.zeros(3), np.zeros(3), x0[9:12].copy(), np.zeros(3), np.zeros((3, 3)), np.array([psi]))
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
        a = R[i, 0] * f0 + R[i, 1] * f1 + R[i, 2] * f2 + (g if i == 2 else 0.0)
        es.v[i] += a * dt
        es.p[i] += es.v[i] * dt


@kernel
def fix_update(ep, es, z, T):
    """(C4)-(C5) for one delivered fix ``z`` = (z_p 3, z_v 3, z_psi, p 3, v_e 3, psi at the measurement time)."""
    R = es.R
    k1 = ep.k1 * T
    k2 = ep.k2 * T
    k3 = ep.k3 * T
    kv = ep.kv * T
    c0 = 0.0
    c1 = 0.0
    c2 = 0.0
    for i in range(3):
        e_p = z[i] - z[7 + i]
        e_v = z[3 + i] - z[10 + i]
        es.p[i] += k1 * e_p
        es.v[i] += k2 * e_p + kv * e_v
        if i == 0:
            c0 = k3 * e_p
        elif i == 1:
            c1 = k3 * e_p
        else:
            c2 = k3 * e_p
    for j in range(3):  # b_a -= R^T (w_c^3 T e_p), in body axes
        es.ba[j] -= R[0, j] * c0 + R[1, j] * c1 + R[2, j] * c2
    d = ep.kpsi * T * wrap_pi(z[6] - z[13])
    if d != 0.0:  # (C5): q <- q_z(d) (x) q
        c = math.cos(0.5 * d)
        s = math.sin(0.5 * d)
        q = es.q
        a0 = q[0]
        a1 = q[1]
        a2 = q[2]
        a3 = q[3]
        q[0] = c * a0 - s * a3
        q[1] = c * a1 - s * a2
        q[2] = c * a2 + s * a1
        q[3] = c * a3 + s * a0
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
