"""Motor electrical model and ESC modes (issue 22, docs/model.md section 7).

A brushless DC motor in steady state (the standard first-order DC-motor model, e.g.
Drela, *First-Order DC Electric Motor Model*, MIT 2007; Bangura & Mahony, ICRA 2014):

    torque balance     Q_motor = k_t (i - i_0) = Q_aero = w d Omega^2                  (M1)
    voltage balance    V = R i + k_e Omega,     k_e [V/rpm] = 1 / K_v,  k_t = 60 / (2 pi K_v) [N m/A]   (M2)

with ``d`` the drag-torque coefficient the plant uses (Table 2, N m/rpm^2) and w the
rotor's true effectiveness (a ``propeller`` fault scales the aerodynamic torque by w). So
the current of each rotor is

    i = w d Omega^2 / k_t + i_0     (0 when the rotor does not turn)                   (M3)

Two ESC modes:

* ``rpm`` (closed-loop speed control, e.g. BLHeli_32 / AM32 rpm mode): the ESC holds the
  commanded speed; on a propeller loss the speed holds and the current (M3) drops, to i_0
  for a total loss.
* ``duty`` (open loop, the default of most ESC firmwares): the ESC applies the voltage
  V = duty V_bat that gives the commanded speed with a healthy propeller, from (M1)-(M2):

      V(Omega_cmd) = R (d Omega_cmd^2 / k_t + i_0) + k_e Omega_cmd                    (M4)

  and the rotor turns at the steady speed that voltage gives under its true load, the
  positive root of  (R w d / k_t) Omega^2 + k_e Omega - (V - R i_0) = 0:

      Omega_ss = 2 (V - R i_0) / (k_e + sqrt(k_e^2 + 4 (R w d / k_t)(V - R i_0)))      (M5)

  so a healthy rotor turns at Omega_cmd and an unloaded one (w = 0) at the no-load speed
  (V - R i_0) / k_e: it speeds up. The vehicle's first-order lag (``motor_time_constant_s``,
  D5) takes the rotor to Omega_ss; the current is (M3) at the actual speed (the inertial
  term J_r dOmega/dt / k_t of the transient is neglected: first order, quasi-static).

Kernels here are Numba kernels (:mod:`octoftc._numba`); ``NUMBA_DISABLE_JIT=1`` runs them as Python.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._numba import kernel

from .motor_table import ESC_MODES, Motor  # noqa: F401  (the [motor] table, importable without Numba)


class MotorParams(NamedTuple):
    """What the kernels read (:func:`motor_params`); ``on`` False = no electrical model."""

    on: bool
    open_loop: bool  # ESC in duty mode
    kt: float  # N m/A
    ke: float  # V/rpm
    R: float  # ohm
    i0: float  # A
    v_bat: float  # V
    d: float  # N m/rpm^2, the plant's drag-torque coefficient


def motor_params(vehicle) -> MotorParams:
    m = getattr(vehicle, "motor", None)
    d = float(vehicle.torque_coeff_Nm_per_rpm2)
    if m is None:
        return MotorParams(on=False, open_loop=False, kt=1.0, ke=1.0, R=0.0, i0=0.0, v_bat=1.0, d=d)
    return MotorParams(on=True, open_loop=m.esc == "duty", kt=60.0 / (2.0 * math.pi * m.kv_rpm_per_V),
                       ke=1.0 / m.kv_rpm_per_V, R=float(m.resistance_ohm), i0=float(m.no_load_current_A),
                       v_bat=float(m.battery_V), d=d)


@kernel
def current_A(M, speed_rpm, w):
    """(M3): the current of a rotor turning at ``speed_rpm`` with propeller effectiveness ``w`` [A]."""
    if speed_rpm <= 0.0:
        return 0.0
    return w * M.d * speed_rpm * speed_rpm / M.kt + M.i0


@kernel
def duty_voltage(M, speed_cmd_rpm):
    """(M4): the voltage an open-loop ESC applies for a commanded speed, within [0, V_bat] [V]."""
    if speed_cmd_rpm <= 0.0:
        return 0.0
    v = M.R * (M.d * speed_cmd_rpm * speed_cmd_rpm / M.kt + M.i0) + M.ke * speed_cmd_rpm
    return min(v, M.v_bat)


@kernel
def steady_speed_rpm(M, volts, w):
    """(M5): the steady speed under ``volts`` with the load ``w d Omega^2`` [rpm] (0 below R i_0)."""
    c = volts - M.R * M.i0
    if c <= 0.0:
        return 0.0
    a = M.R * w * M.d / M.kt
    return 2.0 * c / (M.ke + math.sqrt(M.ke * M.ke + 4.0 * a * c))


@kernel
def duty_target_sq(M, u_cmd, w_true, fault_kind, u_out):
    """The speeds squared [rpm^2] an open-loop ESC drives each rotor towards: (M5) at the voltage
    (M4) of its command, under its true propeller load (w of a ``propeller`` fault, kind 0; a
    ``motor`` fault is applied by the actuator stage as before)."""
    for i in range(u_cmd.shape[0]):
        cmd = math.sqrt(u_cmd[i]) if u_cmd[i] > 0.0 else 0.0
        w = w_true[i] if fault_kind[i] == 0 else 1.0
        om = steady_speed_rpm(M, duty_voltage(M, cmd), w)
        u_out[i] = om * om


@kernel
def currents(M, speed_act, w_plant, out):
    """(M3) for every rotor [A] (``w_plant``: the propeller effectiveness the plant applies)."""
    for i in range(speed_act.shape[0]):
        out[i] = current_A(M, speed_act[i], w_plant[i])
