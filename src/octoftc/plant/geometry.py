"""Rotor geometry -> control effectiveness B_Omega (eq. 7): one pure function.

Plant and controllers both call :func:`effectiveness_matrix`; nothing else builds B.

Frames: body x forward, y right, z down (NED-like). A rotor at azimuth a (from body x
towards body y) and arm l sits at r = (l cos a, l sin a, 0). Its thrust b*Omega^2 acts
along -z, so its moment r x F is L = -b y Omega^2, M = +b x Omega^2; its reaction torque
is N = spin * d * Omega^2 (eq. 7, row 4, and eq. 8).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError, ShapeError
from .vehicle import as_vehicle, Vehicle

#: Rows of B_Omega.
WRENCH_ROWS = ("F_z", "L", "M", "N")
WRENCH_UNITS = ("N", "N m", "N m", "N m")


def effectiveness_from_geometry(
    arm_m: float,
    azimuth_deg: np.ndarray,
    spin: np.ndarray,
    thrust_coeff: float,
    torque_coeff: float,
) -> np.ndarray:
    """B_Omega for any rotor count and layout, eq. (7).

    Parameters
    ----------
    arm_m : float
        Arm length l [m].
    azimuth_deg : (n,) array_like
        Rotor azimuths from body x towards body y [deg].
    spin : (n,) array_like of +1/-1
        Yaw-torque sign of each rotor.
    thrust_coeff, torque_coeff : float
        b [N/rpm^2] and d [N m/rpm^2].

    Returns
    -------
    B : (4, n) ndarray
        Rows (F_z [N], L, M, N [N m]) per unit Omega_i^2 [rpm^2].
    """
    az = np.deg2rad(np.asarray(azimuth_deg, dtype=float))
    sp = np.asarray(spin, dtype=float)
    if az.ndim != 1 or sp.shape != az.shape:
        raise ShapeError(f"azimuth_deg and spin must be 1-D of equal length, got {az.shape} and {sp.shape}")
    x = arm_m * np.cos(az)
    y = arm_m * np.sin(az)
    b = float(thrust_coeff)
    B = np.empty((4, az.size))
    B[0] = -b
    B[1] = -b * y
    B[2] = b * x
    B[3] = float(torque_coeff) * sp
    # exact zeros where cos/sin round to ~1e-17 (keeps symmetric layouts symmetric)
    B[np.abs(B) < 1e-15 * max(b, 1e-300)] = 0.0
    return B


def printed_effectiveness(vehicle: Vehicle) -> np.ndarray:
    """The matrix of eq. (7) exactly as printed (erratum E3: its even columns are wrong).

    Only defined for eight rotors, with l1 = l cos(22.5 deg), l2 = l sin(22.5 deg).
    """
    vehicle = as_vehicle(vehicle)
    if vehicle.n_rotors != 8:
        raise ConfigError(f"the printed B_Omega of eq. (7) exists only for 8 rotors, vehicle has {vehicle.n_rotors}",
                          field="n_rotors", value=vehicle.n_rotors)
    b, d, L = vehicle.thrust_coeff_N_per_rpm2, vehicle.torque_coeff_Nm_per_rpm2, vehicle.arm_m
    l1, l2 = L * math.cos(math.radians(22.5)), L * math.sin(math.radians(22.5))
    return np.array(
        [
            [-b] * 8,
            [-b * l1, b * l1, b * l2, b * l2, b * l1, -b * l1, -b * l2, -b * l2],
            [b * l2, b * l2, b * l1, -b * l1, -b * l2, -b * l2, -b * l1, b * l1],
            [d, -d, d, -d, d, -d, d, -d],
        ]
    )


GEOMETRY_VARIANTS = ("ring", "printed")


def effectiveness_matrix(vehicle: Vehicle, variant: str = "ring") -> np.ndarray:
    """B_Omega (4 x n) of ``vehicle``: rows F_z [N], L, M, N [N m] per rpm^2 (eq. 7).

    Parameters
    ----------
    vehicle : Vehicle
    variant : {"ring", "printed"}
        ``"ring"`` (default) builds B from the vehicle's arm, azimuths and spins (E3);
        ``"printed"`` returns the literal matrix of eq. (7) (8 rotors only).
    """
    vehicle = as_vehicle(vehicle)
    if variant == "ring":
        return effectiveness_from_geometry(
            vehicle.arm_m,
            np.asarray(vehicle.azimuth_deg),
            np.asarray(vehicle.spin),
            vehicle.thrust_coeff_N_per_rpm2,
            vehicle.torque_coeff_Nm_per_rpm2,
        )
    if variant == "printed":
        return printed_effectiveness(vehicle)
    raise ConfigError(f"geometry variant {variant!r} is not known; allowed: {', '.join(GEOMETRY_VARIANTS)}",
                      field="geometry", value=variant)


def hover_trim(B: np.ndarray, weight_N: float, effectiveness=None, rows=(0, 1, 2, 3),
               u_max: float = math.inf) -> tuple[bool, np.ndarray, float]:
    """Non-negative rotor commands that hold a level hover, if any exist.

    Solves  min ||B_r W u - tau_r||  s.t.  0 <= u <= u_max,  tau = (-m g, 0, 0, 0),
    over the kept wrench rows ``rows`` (yaw is free when row 3 is dropped).

    Returns
    -------
    feasible : bool
        True if the residual is below 1e-6 of the weight.
    u : (n,) ndarray
        The bounded least-squares rotor commands Omega^2 [rpm^2].
    residual : float
        ||B_r W u - tau_r|| [N or N m].
    """
    from scipy.optimize import lsq_linear

    n = B.shape[1]
    w = np.ones(n) if effectiveness is None else np.asarray(effectiveness, dtype=float)
    rows = list(rows)
    A = B[rows] * w
    tau = np.array([-weight_N, 0.0, 0.0, 0.0])[rows]
    # scale rows so that thrust and moments weigh alike
    scale = 1.0 / np.maximum(np.abs(A).max(axis=1), 1e-300)
    ub = np.full(n, u_max if math.isfinite(u_max) else np.inf)
    ub[w <= 0] = 1e-12  # failed rotors take no command
    res = lsq_linear(A * scale[:, None], tau * scale, bounds=(np.zeros(n), ub), method="bvls",
                     tol=1e-14, lsmr_tol=None)
    u = np.where(w > 0, res.x, 0.0)
    resid = float(np.linalg.norm(A @ u - tau))
    return resid < 1e-6 * weight_N, u, resid


def moment_margins(B: np.ndarray, w, weight_N: float, u_max: float = math.inf) -> tuple[float, float]:
    """(roll/pitch margin, yaw margin) [N m] at the level hover: how far the healthy rotors can push
    each moment away from the hover without losing it.

    Roll/pitch: for each d in {+-e_L, +-e_M}, max s such that 0 <= u <= u_max (failed rotors at 0)
    with (F_z, L, M) of (B W) u = (-m g, 0, 0) + s d and N free (yaw may be given up for a moment);
    the least of the four. Yaw: the same for d in {+-e_N} with L = M = 0; the least of the two.
    -inf where no level hover exists. A margin of 0 puts the hover on the boundary of the attainable
    set (the attainable-control-set index of Du, Quan & Cai, "Controllability analysis for multirotor
    helicopter rotor degradation and failure", JGCD 2015, taken per axis): e.g. a hexarotor with two
    adjacent rotors lost has a level hover with roll/pitch margin 0 (the healthy rotors lie in a closed
    half plane), and the PNPNPN hexarotor's yaw margin is 0 with any rotor lost.

    Parameters
    ----------
    B : (4, n) ndarray
        Effectiveness matrix (eq. 7, 28): rows F_z, L, M, N per unit Omega^2 [rpm^2].
    w : (n,) array_like
        Rotor effectiveness; rotors with w = 0 take no command.
    weight_N : float
        m g [N].
    u_max : float
        Omega_max^2 [rpm^2] (inf = no limit).

    Returns
    -------
    (float, float)
        Roll/pitch margin and yaw margin [N m]."""
    from scipy.optimize import linprog

    n = B.shape[1]
    A = B * np.asarray(w, dtype=float)
    sA = np.abs(A).max()  # variables x = sA u: commands of the order of newtons
    tau = np.array([-weight_N, 0.0, 0.0, 0.0])
    bounds = [(0.0, (u_max * sA if math.isfinite(u_max) else None) if wi > 0 else 0.0) for wi in w] + [(None, None)]
    c = np.zeros(n + 1)
    c[-1] = -1.0  # maximise s
    out = []
    for axes, rows in (((1, 2), [0, 1, 2]), ((3,), [0, 1, 2, 3])):
        best = math.inf
        for k in axes:
            for sgn in (1.0, -1.0):
                d = np.zeros(4)
                d[k] = sgn
                r = linprog(c, A_eq=np.hstack([A / sA, -d[:, None]])[rows], b_eq=tau[rows], bounds=bounds,
                            method="highs")
                best = min(best, r.x[-1] if r.status == 0 else -math.inf)
        out.append(best)
    return float(out[0]), float(out[1])
