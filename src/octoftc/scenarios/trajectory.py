"""The paper's manoeuvre, D6: a C4-smooth climb to z_des and the rose of eq. (103).

x_d = sin(2 w tau) cos(w tau),  y_d = sin(2 w tau) sin(w tau),  z_d = z_des sigma(t / T_climb)

where sigma is the degree-9 smoothstep (zero derivatives up to order 4 at both ends) and
tau(t) is a warped time with tau-dot = sigma(t / T_ramp), so the rose starts from rest and
is C4 everywhere; for t >= T_ramp, tau = t - T_ramp / 2.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._numba import kernel


class TrajParams(NamedTuple):
    omega_d: float  # rad/s
    z_des: float  # m (negative = up)
    climb_s: float  # s
    ramp_s: float  # s
    amplitude_m: float  # m (1 in eq. 103)
    psi_d: float = 0.0  # rad, constant yaw demand


@kernel
def smoothstep9(s):
    """sigma(s), sigma'(s), sigma''(s) of the C4 smoothstep on [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    s2 = s * s
    s4 = s2 * s2
    sig = s4 * s * (126.0 + s * (-420.0 + s * (540.0 + s * (-315.0 + 70.0 * s))))
    d1 = s4 * (630.0 + s * (-2520.0 + s * (3780.0 + s * (-2520.0 + 630.0 * s))))
    d2 = s2 * s * (2520.0 + s * (-12600.0 + s * (22680.0 + s * (-17640.0 + 5040.0 * s))))
    return sig, d1, d2


@kernel
def smoothstep9_integral(s):
    """int_0^s sigma = 21 s^6 - 60 s^7 + 67.5 s^8 - 35 s^9 + 7 s^10 (1/2 at s = 1)."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 0.5 + (s - 1.0)
    s2 = s * s
    return s2 * s2 * s2 * (21.0 + s * (-60.0 + s * (67.5 + s * (-35.0 + 7.0 * s))))


@kernel
def reference(t, T, out):
    """The guidance stage: position, velocity and acceleration demand at time t, NED
    [m, m/s, m/s^2], into out[0:9] = (p_d, v_d, a_d); with out of length 11 (the contract's
    reference), also out[9] = psi_d [rad] and out[10] = psi-dot_d = 0 [rad/s]."""
    w = T.omega_d
    A = T.amplitude_m
    if T.ramp_s > 0.0:
        sig, dsig, _ = smoothstep9(t / T.ramp_s)
        tau = T.ramp_s * smoothstep9_integral(t / T.ramp_s)
        taud = sig
        taudd = dsig / T.ramp_s
    else:
        tau, taud, taudd = t, 1.0, 0.0
    a1 = w * tau
    a3 = 3.0 * w * tau
    # x = (sin 3a + sin a)/2, y = (cos a - cos 3a)/2 with a = w tau
    x = 0.5 * (math.sin(a3) + math.sin(a1))
    y = 0.5 * (math.cos(a1) - math.cos(a3))
    xp = 0.5 * w * (3.0 * math.cos(a3) + math.cos(a1))
    yp = 0.5 * w * (3.0 * math.sin(a3) - math.sin(a1))
    xpp = -0.5 * w * w * (9.0 * math.sin(a3) + math.sin(a1))
    ypp = 0.5 * w * w * (9.0 * math.cos(a3) - math.cos(a1))
    out[0] = A * x
    out[1] = A * y
    out[3] = A * xp * taud
    out[4] = A * yp * taud
    out[6] = A * (xpp * taud * taud + xp * taudd)
    out[7] = A * (ypp * taud * taud + yp * taudd)
    if T.climb_s > 0.0:
        sig, d1, d2 = smoothstep9(t / T.climb_s)
        out[2] = T.z_des * sig
        out[5] = T.z_des * d1 / T.climb_s
        out[8] = T.z_des * d2 / (T.climb_s * T.climb_s)
    else:
        out[2] = T.z_des
        out[5] = 0.0
        out[8] = 0.0
    if out.shape[0] >= 11:
        out[9] = T.psi_d
        out[10] = 0.0
