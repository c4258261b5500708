"""Inner (attitude) sliding-mode loop, eq. (17)-(27), (45)-(48), (67) with errata E5, E7, E9.

The virtual control v_hat [rad/s^2] drives (p, q); the allocator turns it into rotor
commands together with the matched terms zeta = (c1 q r, c2 p r) (feedback linearisation,
eq. 25 and E5). In roll-only mode (D8, D9) only the component along the axis e is kept.
"""

from __future__ import annotations

import math

from .._numba import kernel

INNER_FORMS = ("literal", "tracking")
INNER_LITERAL, INNER_TRACKING = range(2)


@kernel
def inner_law(M, Phi, P2, rho, delta, x_r, att, rates, att_d, form, axis, single_axis, s_out, v_out):
    """Switching function s (eq. 38 / E7) and virtual control v_hat (eq. 45-47).

    Parameters
    ----------
    M : (2, 4) = [M_a  M_b], columns (x_r1, x_r2, phi, theta)
    Phi, P2 : (2, 2); rho, delta : float (Table 3)
    x_r : (2,) integral states [rad s]; att : (phi, theta) [rad]; rates : (p, q) [rad/s]
    att_d : (phi_d, theta_d) [rad]
    form : 0 literal  s = M x1 + x2;  1 tracking  s = M x1 + x2 - S_r r, S_r = M_b (E7)
    axis : (2,) unit axis e; single_axis : bool (roll-only mode: keep s and v along e)

    v_hat = -M (A11 x1 + A12 x2 + k B_r1 r) + Phi s - rho P2 s / (||P2 s|| + delta)

    which is eq. (46) (k = 0) or its tracking form (k = 1). Writes s_out, v_out (2,).
    """
    k = 1.0 if form == 1 else 0.0
    e0 = axis[0]
    e1 = axis[1]
    # s = M_a x_r + M_b (att - k att_d) + rates
    s0 = (M[0, 0] * x_r[0] + M[0, 1] * x_r[1] + M[0, 2] * (att[0] - k * att_d[0]) + M[0, 3] * (att[1] - k * att_d[1])
          + rates[0])
    s1 = (M[1, 0] * x_r[0] + M[1, 1] * x_r[1] + M[1, 2] * (att[0] - k * att_d[0]) + M[1, 3] * (att[1] - k * att_d[1])
          + rates[1])
    if single_axis:
        se = e0 * s0 + e1 * s1
        s0 = e0 * se
        s1 = e1 * se
    # A11 x1 + B_r1 r = (k r - att, 0... ) on the x_r rows, rates on the attitude rows
    dxr0 = k * att_d[0] - att[0]
    dxr1 = k * att_d[1] - att[1]
    lin0 = (-(M[0, 0] * dxr0 + M[0, 1] * dxr1 + M[0, 2] * rates[0] + M[0, 3] * rates[1])
            + Phi[0, 0] * s0 + Phi[0, 1] * s1)
    lin1 = (-(M[1, 0] * dxr0 + M[1, 1] * dxr1 + M[1, 2] * rates[0] + M[1, 3] * rates[1])
            + Phi[1, 0] * s0 + Phi[1, 1] * s1)
    ps0 = P2[0, 0] * s0 + P2[0, 1] * s1
    ps1 = P2[1, 0] * s0 + P2[1, 1] * s1
    g = rho / (math.sqrt(ps0 * ps0 + ps1 * ps1) + delta)
    v0 = lin0 - g * ps0
    v1 = lin1 - g * ps1
    if single_axis:
        ve = e0 * v0 + e1 * v1
        v0 = e0 * ve
        v1 = e1 * ve
    s_out[0] = s0
    s_out[1] = s1
    v_out[0] = v0
    v_out[1] = v1


@kernel
def inner_integrator_rate(att, att_d, axis, single_axis, out2):
    """x_r-dot = r - C x_p, eq. (17); in roll-only mode only the component along e (D8)."""
    d0 = att_d[0] - att[0]
    d1 = att_d[1] - att[1]
    if single_axis:
        de = axis[0] * d0 + axis[1] * d1
        d0 = axis[0] * de
        d1 = axis[1] * de
    out2[0] = d0
    out2[1] = d1
