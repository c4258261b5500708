"""Rigid-body octorotor dynamics, eq. (1), (4)-(8) with errata E1-E2 and the air model D1-D2.

State order (12): ``[phi theta psi U V W p q r x_e y_e z_e]``
  Euler angles [rad] (3-2-1), body velocity [m/s], body rates [rad/s], NED position [m].
Input: rotor speeds squared Omega_i^2 [rpm^2] (n), true effectiveness w_i in [0, 1] (n),
and the air: ``wind = (u_w, v_w, w_w, p_g, q_g, r_g)``, wind velocity [m/s] and gust
angular rates [rad/s], both in body axes (zero = still air).

All functions here are Numba kernels (see :mod:`octoftc._numba`); with
``NUMBA_DISABLE_JIT=1`` the same code runs as Python.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .._numba import inline_kernel, kernel
from ..errors import ConfigError, ShapeError
from .geometry import effectiveness_matrix
from .vehicle import RPM_TO_RADPS, Vehicle, as_vehicle

N_STATES = 12
STATE_NAMES = ("phi", "theta", "psi", "U", "V", "W", "p", "q", "r", "x_e", "y_e", "z_e")
STATE_UNITS = ("rad", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "m", "m", "m")
(PHI, THETA, PSI, U, V, W, P, Q, R, X, Y, Z) = range(12)


class PlantParams(NamedTuple):
    """Numeric parameters of the plant kernel (built once per vehicle by :func:`plant_params`)."""

    mass: float  # kg
    Ixx: float  # kg m^2
    Iyy: float
    Izz: float
    g: float  # m/s^2
    Jr: float  # kg m^2
    Dt: np.ndarray  # (3,) N s/m
    Dr: np.ndarray  # (3,) N m s/rad
    B: np.ndarray  # (4, n) per rpm^2
    spin: np.ndarray  # (n,) +-1
    rpm_to_radps: float
    motor_tau: float  # s


@lru_cache(maxsize=64)
def _plant_params_cached(vehicle: Vehicle, geometry: str) -> PlantParams:
    Ixx, Iyy, Izz = vehicle.inertia_kgm2
    B = np.ascontiguousarray(effectiveness_matrix(vehicle, geometry))
    B.setflags(write=False)
    return PlantParams(mass=float(vehicle.mass_kg), Ixx=float(Ixx), Iyy=float(Iyy), Izz=float(Izz),
                       g=float(vehicle.gravity_mps2), Jr=float(vehicle.rotor_inertia_kgm2),
                       Dt=np.asarray(vehicle.drag_translational_Nspm, dtype=float),
                       Dr=np.asarray(vehicle.drag_rotational_Nmsprad, dtype=float), B=B,
                       spin=np.asarray(vehicle.spin, dtype=float), rpm_to_radps=RPM_TO_RADPS,
                       motor_tau=float(vehicle.motor_time_constant_s))


def plant_params(vehicle: Vehicle, geometry: str = "ring") -> PlantParams:
    """Pack ``vehicle`` for the kernels; ``geometry`` selects B (``"ring"`` or ``"printed"``, E3)."""
    return _plant_params_cached(as_vehicle(vehicle), geometry)


@kernel
def dcm_body_from_earth(phi, theta, psi, R):
    """R_b^i(phi, theta, psi), eq. (5) with erratum E1 (standard 3-2-1); fills ``R`` (3x3).

    Body vector = R @ earth vector; earth velocity = R.T @ (U, V, W), eq. (4).
    """
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    R[0, 0] = cth * cps
    R[0, 1] = cth * sps
    R[0, 2] = -sth
    R[1, 0] = sph * sth * cps - cph * sps
    R[1, 1] = sph * sth * sps + cph * cps
    R[1, 2] = sph * cth
    R[2, 0] = cph * sth * cps + sph * sps
    R[2, 1] = cph * sth * sps - sph * cps
    R[2, 2] = cph * cth


@inline_kernel
def allocated_wrench(B, w, u, out):
    """out[0:4] = (F_z, L, M, N) = B diag(w) u [N, N m] (eq. 7, 28): the wrench of rotor inputs
    u [rpm^2] with effectiveness w. The one place this product is formed: the plant (true w),
    the log's allocated wrench and the allocators' ``allocated`` (reported w) and PX4's
    saturation flags all call it, so they agree to the bit."""
    Fz = 0.0
    Lm = 0.0
    Mm = 0.0
    Nm = 0.0
    for i in range(u.shape[0]):
        wu = w[i] * u[i]
        Fz += B[0, i] * wu
        Lm += B[1, i] * wu
        Mm += B[2, i] * wu
        Nm += B[3, i] * wu
    out[0] = Fz
    out[1] = Lm
    out[2] = Mm
    out[3] = Nm


@kernel
def rotor_forces(u, w_eff, P, f5):
    """Rotor wrench and residual speed over one step: f5 = (F_z, L, M, N, Omega_r).

    (F_z, L, M, N) = B_Omega W u (eq. 7, 28; :func:`allocated_wrench`) [N, N m];
    Omega_r = sum_i spin_i Omega_i (eq. 8) [rad/s]. Constant while the input is held, so RK4
    computes it once per step.
    """
    allocated_wrench(P.B, w_eff, u, f5)
    om_r = 0.0
    for i in range(u.shape[0]):
        if u[i] > 0.0:
            om_r += P.spin[i] * math.sqrt(u[i])
    f5[4] = om_r * P.rpm_to_radps


@kernel
def state_derivative_kernel(x, u, w_eff, wind, P, out):
    """dx/dt of eq. (6) (with (1), (4), (5), (8), errata E1-E2) plus the air terms D1-D2.

    Forces: thrust F_z from B W u; drag F_aero = -D_t (V_b - V_wind,b).
    Moments: (L, M, N) from B W u; damping M_aero = -D_r (omega - omega_gust);
    gyroscopic J_r q Omega_r / Ixx and -J_r p Omega_r / Iyy (Omega_r in rad/s).
    """
    f5 = np.empty(5)
    rotor_forces(u, w_eff, P, f5)
    rigid_body_derivative(x, f5, wind, P, out)


@kernel
def rigid_body_derivative(x, f5, wind, P, out):
    """The body of :func:`state_derivative_kernel` for a given rotor wrench and Omega_r
    ``f5`` (from :func:`rotor_forces`)."""
    phi, theta, psi = x[0], x[1], x[2]
    Ub, Vb, Wb = x[3], x[4], x[5]
    p, q, r = x[6], x[7], x[8]
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    tth = sth / cth
    Fz = f5[0]
    Lm = f5[1]
    Mm = f5[2]
    Nm = f5[3]
    om_r = f5[4]

    Dt = P.Dt
    Dr = P.Dr
    Fx = -Dt[0] * (Ub - wind[0])
    Fy = -Dt[1] * (Vb - wind[1])
    Fz += -Dt[2] * (Wb - wind[2])
    Lm += -Dr[0] * (p - wind[3])
    Mm += -Dr[1] * (q - wind[4])
    Nm += -Dr[2] * (r - wind[5])

    m = P.mass
    g = P.g
    Ixx, Iyy, Izz = P.Ixx, P.Iyy, P.Izz
    # kinematics, eq. (1) rows 1-3 (E2: row 2 is q cos(phi) - r sin(phi))
    out[0] = p + (q * sph + r * cph) * tth
    out[1] = q * cph - r * sph
    out[2] = (q * sph + r * cph) / cth
    # translational dynamics in body axes, eq. (1) rows 4-6
    out[3] = Vb * r - q * Wb - g * sth + Fx / m
    out[4] = Wb * p - Ub * r + g * cth * sph + Fy / m
    out[5] = Ub * q - p * Vb + g * cth * cph + Fz / m
    # rotational dynamics, eq. (1) rows 7-9 (E2: r-dot has p q), gyroscopic tau(t) once
    out[6] = (q * r * (Iyy - Izz) + P.Jr * q * om_r + Lm) / Ixx
    out[7] = (p * r * (Izz - Ixx) - P.Jr * p * om_r + Mm) / Iyy
    out[8] = (p * q * (Ixx - Iyy) + Nm) / Izz
    # navigation, eq. (4): earth velocity = R^T (U, V, W), R of eq. (5) with E1
    r00 = cth * cps
    r01 = cth * sps
    r02 = -sth
    r10 = sph * sth * cps - cph * sps
    r11 = sph * sth * sps + cph * cps
    r12 = sph * cth
    r20 = cph * sth * cps + sph * sps
    r21 = cph * sth * sps - sph * cps
    r22 = cph * cth
    out[9] = r00 * Ub + r10 * Vb + r20 * Wb
    out[10] = r01 * Ub + r11 * Vb + r21 * Wb
    out[11] = r02 * Ub + r12 * Vb + r22 * Wb


class RK4Work(NamedTuple):
    """Scratch buffers of :func:`rk4_step` (allocated once per run, never per step)."""

    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    xt: np.ndarray
    f5: np.ndarray


def rk4_work() -> RK4Work:
    return RK4Work(k1=np.zeros(N_STATES), k2=np.zeros(N_STATES), k3=np.zeros(N_STATES), k4=np.zeros(N_STATES),
                   xt=np.zeros(N_STATES), f5=np.zeros(5))


@kernel
def rk4_step(x, u, w_eff, wind, P, dt, work, x_next):
    """One classical RK4 step of :func:`state_derivative_kernel`; input and air held over the step."""
    k1, k2, k3, k4, xt, f5 = work
    rotor_forces(u, w_eff, P, f5)
    rigid_body_derivative(x, f5, wind, P, k1)
    for j in range(12):
        xt[j] = x[j] + 0.5 * dt * k1[j]
    rigid_body_derivative(xt, f5, wind, P, k2)
    for j in range(12):
        xt[j] = x[j] + 0.5 * dt * k2[j]
    rigid_body_derivative(xt, f5, wind, P, k3)
    for j in range(12):
        xt[j] = x[j] + dt * k3[j]
    rigid_body_derivative(xt, f5, wind, P, k4)
    for j in range(12):
        x_next[j] = x[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@kernel
def motor_lag_step(speed_rpm, u_cmd, tau, dt, u_out):
    """First-order motor lag tau dOmega/dt = Omega_cmd - Omega, solved exactly over dt (D5).

    Updates ``speed_rpm`` in place and writes the speeds squared held over the *next*
    plant step into ``u_out``. With tau = 0 the rotor follows the command at once.
    """
    if tau <= 0.0:
        for i in range(u_cmd.shape[0]):
            speed_rpm[i] = math.sqrt(u_cmd[i]) if u_cmd[i] > 0.0 else 0.0
            u_out[i] = u_cmd[i]
        return
    a = math.exp(-dt / tau)
    for i in range(u_cmd.shape[0]):
        u_out[i] = speed_rpm[i] * speed_rpm[i]
        cmd = math.sqrt(u_cmd[i]) if u_cmd[i] > 0.0 else 0.0
        speed_rpm[i] = cmd + (speed_rpm[i] - cmd) * a


# ---------------------------------------------------------------------------------
# Public API for users who bring their own controller
# ---------------------------------------------------------------------------------
def _as_vector(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} contains a non-finite value: {arr.tolist()}", field=name)
    return np.ascontiguousarray(arr)


def state_derivative(state, rotor_speed_sq, vehicle: Vehicle, wind=None, effectiveness=None,
                     geometry: str = "ring") -> np.ndarray:
    """Time derivative of the 12-state octorotor model, eq. (6) with E1-E2 and D1-D2.

    Parameters
    ----------
    state : (12,) array_like
        ``[phi theta psi U V W p q r x_e y_e z_e]`` in rad, m/s, rad/s, m (NED, z down).
    rotor_speed_sq : (n,) array_like
        Omega_i^2 [rpm^2]. Must lie in [0, Omega_max^2]: the plant does not clip (clipping
        is the allocator's business and is counted there); out-of-range raises ValueError.
    vehicle : Vehicle
    wind : (6,) array_like, optional
        ``(u_w, v_w, w_w, p_g, q_g, r_g)`` in body axes [m/s, rad/s]; None = still air.
    effectiveness : (n,) array_like, optional
        True rotor effectiveness w_i in [0, 1] (eq. 28); None = all healthy.
    geometry : {"ring", "printed"}

    Returns
    -------
    (12,) ndarray
    """
    vehicle = as_vehicle(vehicle)
    n = vehicle.n_rotors
    x = _as_vector("state", state, N_STATES)
    u = _as_vector("rotor_speed_sq", rotor_speed_sq, n)
    umax = vehicle.rotor_speed_sq_max
    bad = np.flatnonzero((u < 0.0) | (u > umax))
    if bad.size:
        i = int(bad[0])
        raise ConfigError(
            f"rotor_speed_sq[{i}] = {float(u[i])!r} rpm^2 is outside [0, {float(umax)!r}] (rotor {i + 1}); "
            "the plant takes physical speeds only, clip in the allocator",
            field=f"rotor_speed_sq[{i}]", value=float(u[i]))
    wv = np.zeros(6) if wind is None else _as_vector("wind", wind, 6)
    w = np.ones(n) if effectiveness is None else _as_vector("effectiveness", effectiveness, n)
    if np.any((w < 0) | (w > 1)):
        raise ConfigError(f"effectiveness must lie in [0, 1], got {w.tolist()}", field="effectiveness")
    if abs(math.cos(x[THETA])) < 1e-9:
        raise ConfigError(f"state theta = {float(x[THETA])!r} rad is at the Euler singularity (|theta| = pi/2)",
                          field="state[1]", value=float(x[THETA]))
    out = np.empty(N_STATES)
    state_derivative_kernel(x, u, w, wv, plant_params(vehicle, geometry), out)
    return out

