"""Second-order low-pass filter shared by the baseline controllers (INDI, PX4 D-term).

    y'' = wn^2 (u - y) - 2 zeta wn y'

discretised by semi-implicit Euler at the control step (stable for wn dt < 1; the
builders require wn dt <= 0.5). The filter keeps y (the filtered signal) and y' (its
derivative), so the derivative of the filtered gyro is read from the state, not by a
finite difference. Applied to the gyro and to the actuator model alike, it delays both
by the same amount (the synchronisation of Smeur, Chu & de Croon 2016, Sec. III-B).
"""

from __future__ import annotations

from .._numba import kernel


@kernel
def lowpass2_step(u, y, yd, wn, zeta, dt):
    """Advance the filter state (y, yd) of every element of ``u`` by one step (in place)."""
    w2 = wn * wn
    c = 2.0 * zeta * wn
    for i in range(u.shape[0]):
        d = yd[i] + dt * (w2 * (u[i] - y[i]) - c * yd[i])
        # flush to zero below 1e-150: a decaying state would otherwise reach subnormal
        # numbers, which cost ~100x per operation on x86
        yd[i] = d if abs(d) > 1e-150 else 0.0
        v = y[i] + dt * yd[i]
        y[i] = v if abs(v) > 1e-150 else 0.0


@kernel
def lowpass2_set(u, y, yd):
    """Settle the filter on the constant input ``u`` (y = u, y' = 0)."""
    for i in range(u.shape[0]):
        y[i] = u[i]
        yd[i] = 0.0
