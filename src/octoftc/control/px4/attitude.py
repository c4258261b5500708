"""Quaternion attitude P law of PX4 (``mc_att_control/AttitudeControl/AttitudeControl.cpp``).

Learned from PX4 (BSD-3); our own code. Quaternions are (w, x, y, z), Hamilton, and
rotate body vectors into NED earth axes (PX4's convention). All helpers return tuples of
floats (no heap allocation in compiled code).

The law (Brescianini, Hehn & D'Andrea 2013, "Nonlinear quadrocopter attitude control",
ETH report; PX4's implementation):

1. reduced attitude q_red: the shortest rotation taking the current thrust axis e_z to the
   demanded one e_z,d, applied to q (tilt first, no yaw);
2. the remaining yaw rotation q_dyaw = q_red^-1 q_d is scaled by the yaw weight w_psi
   (``MC_YAW_WEIGHT``): q_d' = q_red * (cos(w_psi a/2), 0, 0, sin(w_psi a/2));
3. the error q_e = q^-1 q_d' gives e = 2 sgn(q_e,w) vec(q_e) (sin(alpha/2)-scaled axis);
4. omega_d = K o e with K_psi / w_psi (PX4 compensates the yaw weight in the gain), plus
   the yaw-rate feed-forward psi-dot_d along the earth z axis seen in body axes, then
   limited per axis.
"""

from __future__ import annotations

import math

from ..._numba import kernel


@kernel
def q_from_euler(phi, theta, psi):
    """Quaternion of the 3-2-1 Euler angles (phi, theta, psi) [rad]."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@kernel
def q_to_euler(w, x, y, z):
    """3-2-1 Euler angles (phi, theta, psi) [rad] of a unit quaternion."""
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    theta = math.asin(min(1.0, max(-1.0, s)))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


@kernel
def qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a * b."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@kernel
def q_dcm_z(w, x, y, z):
    """Third column of the body-to-earth rotation: the body z axis in earth axes."""
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), w * w - x * x - y * y + z * z)


@kernel
def q_rotate_inv(w, x, y, z, v0, v1, v2):
    """R(q)^T v: an earth vector in body axes."""
    # R^T v = v + 2 w (v x u) + 2 u x (u x v)... written out via the conjugate
    c0, c1, c2, c3 = qmul(w, -x, -y, -z, 0.0, v0, v1, v2)
    r0, r1, r2, r3 = qmul(c0, c1, c2, c3, w, x, y, z)
    return r1, r2, r3


@kernel
def q_between(s0, s1, s2, d0, d1, d2):
    """Shortest rotation taking the vector s onto d (both in the same frame)."""
    c0 = s1 * d2 - s2 * d1
    c1 = s2 * d0 - s0 * d2
    c2 = s0 * d1 - s1 * d0
    dt = s0 * d0 + s1 * d1 + s2 * d2
    cn = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    if cn < 1e-9 and dt < 0.0:
        # opposite vectors: rotate by pi about an axis orthogonal to s
        a0, a1, a2 = abs(s0), abs(s1), abs(s2)
        if a0 < a1:
            o = (1.0, 0.0, 0.0) if a0 < a2 else (0.0, 0.0, 1.0)
        else:
            o = (0.0, 1.0, 0.0) if a1 < a2 else (0.0, 0.0, 1.0)
        c0 = s1 * o[2] - s2 * o[1]
        c1 = s2 * o[0] - s0 * o[2]
        c2 = s0 * o[1] - s1 * o[0]
        q0 = 0.0
    else:
        q0 = dt + math.sqrt((s0 * s0 + s1 * s1 + s2 * s2) * (d0 * d0 + d1 * d1 + d2 * d2))
    nrm = math.sqrt(q0 * q0 + c0 * c0 + c1 * c1 + c2 * c2)
    return q0 / nrm, c0 / nrm, c1 / nrm, c2 / nrm


@kernel
def q_from_body_z(bz0, bz1, bz2, psi):
    """Attitude whose body z axis is the unit earth vector bz and whose heading is psi
    (PX4 ``ControlMath::bodyzToAttitude``): x_b = y_C x z_b / |.|, y_b = z_b x x_b with
    y_C = (-sin psi, cos psi, 0)."""
    yc0, yc1 = -math.sin(psi), math.cos(psi)
    x0 = yc1 * bz2
    x1 = -yc0 * bz2
    x2 = yc0 * bz1 - yc1 * bz0
    if bz2 < 0.0:  # upside down: keep x pointing along the heading
        x0, x1, x2 = -x0, -x1, -x2
    xn = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if xn < 1e-9:
        x0, x1, x2 = 0.0, 0.0, 1.0
        xn = 1.0
    x0, x1, x2 = x0 / xn, x1 / xn, x2 / xn
    y0 = bz1 * x2 - bz2 * x1
    y1 = bz2 * x0 - bz0 * x2
    y2 = bz0 * x1 - bz1 * x0
    # rotation matrix columns x, y, z -> quaternion (Shepperd)
    m00, m11, m22 = x0, y1, bz2
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 0.5 / math.sqrt(tr + 1.0)
        w = 0.25 / s
        qx = (y2 - bz1) * s
        qy = (bz0 - x2) * s
        qz = (x1 - y0) * s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w = (y2 - bz1) / s
        qx = 0.25 * s
        qy = (y0 + x1) / s
        qz = (bz0 + x2) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w = (bz0 - x2) / s
        qx = (y0 + x1) / s
        qy = 0.25 * s
        qz = (bz1 + y2) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w = (x1 - y0) / s
        qx = (bz0 + x2) / s
        qy = (bz1 + y2) / s
        qz = 0.25 * s
    return w, qx, qy, qz


@kernel
def attitude_rate_setpoint(q, qd, K, yaw_w, yawspeed_ff, rate_lim, out):
    """PX4's attitude P law (module docstring, steps 1-4): writes omega_d (3,) [rad/s].

    q, qd : (4,) current and demanded attitude; K : (3,) MC_ROLL_P, MC_PITCH_P, MC_YAW_P
    [1/s]; yaw_w : MC_YAW_WEIGHT in [0, 1]; yawspeed_ff [rad/s]; rate_lim : (3,) [rad/s].
    """
    ez = q_dcm_z(q[0], q[1], q[2], q[3])
    ezd = q_dcm_z(qd[0], qd[1], qd[2], qd[3])
    r0, r1, r2, r3 = q_between(ez[0], ez[1], ez[2], ezd[0], ezd[1], ezd[2])
    if abs(r1) > 1.0 - 1e-5 or abs(r2) > 1.0 - 1e-5:
        r0, r1, r2, r3 = qd[0], qd[1], qd[2], qd[3]
    else:
        r0, r1, r2, r3 = qmul(r0, r1, r2, r3, q[0], q[1], q[2], q[3])
    # delta yaw: q_red^-1 q_d, canonical (w >= 0)
    y0, y1, y2, y3 = qmul(r0, -r1, -r2, -r3, qd[0], qd[1], qd[2], qd[3])
    if y0 < 0.0:
        y0, y3 = -y0, -y3
    y0 = min(1.0, max(-1.0, y0))
    y3 = min(1.0, max(-1.0, y3))
    c = math.cos(yaw_w * math.acos(y0))
    s = math.sin(yaw_w * math.asin(y3))
    d0, d1, d2, d3 = qmul(r0, r1, r2, r3, c, 0.0, 0.0, s)
    e0, e1, e2, e3 = qmul(q[0], -q[1], -q[2], -q[3], d0, d1, d2, d3)
    sg = 2.0 if e0 >= 0.0 else -2.0
    ky = K[2] / yaw_w if yaw_w > 1e-4 else K[2]
    out[0] = sg * e1 * K[0]
    out[1] = sg * e2 * K[1]
    out[2] = sg * e3 * ky
    zb = q_rotate_inv(q[0], q[1], q[2], q[3], 0.0, 0.0, 1.0)
    for i in range(3):
        out[i] += zb[i] * yawspeed_ff
        out[i] = min(rate_lim[i], max(-rate_lim[i], out[i]))
