"""Rigid-body dynamics (octoftc.plant.dynamics): physics properties of eq. (1), (4)-(8), E1-E2, D1-D2, D5.

State order ``[phi theta psi U V W p q r x_e y_e z_e]`` (rad, m/s, rad/s, m; NED, z down).
Inputs: Omega_i^2 [rpm^2]; wind ``(u_w, v_w, w_w, p_g, q_g, r_g)`` in body axes.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import octoftc
from octoftc._numba import JIT_DISABLED
from octoftc.errors import ConfigError, ShapeError
from octoftc.plant.dynamics import (dcm_body_from_earth, motor_lag_step, plant_params, rk4_step, rk4_work,
                                    rotor_forces, state_derivative, state_derivative_kernel)
from octoftc.plant.geometry import effectiveness_matrix, hover_trim
from octoftc.plant.vehicle import RPM_TO_RADPS, load_vehicle

TABLE4 = {
    1: [1, 1, 1, 1, 1, 1, 1, 1],
    2: [1, 0, 0.7, 0.5, 1, 0.3, 0, 1],
    3: [1, 0, 1, 0, 0, 1, 0, 1],  # E4
    4: [0, 0, 0, 1, 0, 0, 1, 1],
    5: [1, 0, 0, 0, 1, 0, 0, 0],
}
ROWS = {1: (0, 1, 2, 3), 2: (0, 1, 2, 3), 3: (0, 1, 2, 3), 4: (0, 1, 2), 5: (0, 1)}


@pytest.fixture(scope="module")
def storm8():
    return load_vehicle("storm8")


@pytest.fixture(scope="module")
def bare(storm8):
    """Model (6) exactly: no drag, no rotational damping, no rotor inertia."""
    return storm8.replace(drag_translational_Nspm=(0.0, 0.0, 0.0), drag_rotational_Nmsprad=(0.0, 0.0, 0.0),
                          rotor_inertia_kgm2=0.0)


def integrate(x0, u, vehicle, dt, n, wind=None, w=None, geometry="ring", record=False):
    """n RK4 steps of the compiled plant from Python (inputs and air held constant)."""
    P = plant_params(vehicle, geometry)
    work = rk4_work()
    x = np.array(x0, dtype=float)
    xn = np.empty(12)
    u = np.ascontiguousarray(u, dtype=float)
    wv = np.zeros(6) if wind is None else np.asarray(wind, dtype=float)
    wv = np.ascontiguousarray(wv)
    we = np.ones(vehicle.n_rotors) if w is None else np.asarray(w, dtype=float)
    traj = [x.copy()] if record else None
    for _ in range(n):
        rk4_step(x, u, we, wv, P, dt, work, xn)
        x, xn = xn, x
        if record:
            traj.append(x.copy())
    return np.array(traj) if record else x


def dcm(phi, theta, psi):
    R = np.empty((3, 3))
    dcm_body_from_earth(phi, theta, psi, R)
    return R


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


# --------------------------------------------------------------------------- equilibria
def test_hover_equilibrium_storm8(storm8):
    hover = storm8.hover_speed_rpm
    assert abs(hover - 4368.0) < 1.0
    x = np.zeros(12)
    x[11] = -10.0  # altitude does not enter
    x[2] = 0.7  # nor does heading
    xdot = state_derivative(x, np.full(8, hover ** 2), storm8)
    assert np.max(np.abs(xdot)) <= 1e-12 * storm8.gravity_mps2, xdot
    # and the integrated state stays put
    xe = integrate(x, np.full(8, hover ** 2), storm8, 1e-3, 1000)
    np.testing.assert_allclose(xe, x, atol=1e-12)


@pytest.mark.parametrize("case", [1, 2, 3, 4, 5])
def test_table4_trims_hold_hover_in_the_plant(storm8, case):
    """The Table 4 trims (ring geometry) give zero linear and roll/pitch acceleration; Cases 4-5 spin up in yaw."""
    B = effectiveness_matrix(storm8)
    w = np.array(TABLE4[case], dtype=float)
    ok, u, _ = hover_trim(B, storm8.weight_N, w, ROWS[case])
    assert ok
    xdot = state_derivative(np.zeros(12), u, storm8, effectiveness=w)
    g = storm8.gravity_mps2
    assert np.max(np.abs(xdot[:8])) <= 1e-10 * g, xdot
    n_trim = storm8.torque_coeff_Nm_per_rpm2 * storm8.weight_N / storm8.thrust_coeff_N_per_rpm2
    expected_rdot = {1: 0.0, 2: 0.0, 3: 0.0, 4: -n_trim, 5: n_trim}[case] / storm8.inertia_kgm2[2]
    assert xdot[8] == pytest.approx(expected_rdot, abs=1e-9)


def test_effectiveness_scales_thrust(storm8):
    """True effectiveness w multiplies rotor i's thrust and torque (eq. 28); w = 0 is a failed rotor."""
    hover = storm8.hover_speed_rpm
    u = np.full(8, hover ** 2)
    w = np.array([1.0, 0.5, 1.0, 1.0, 1.0, 0.5, 1.0, 1.0])
    xdot = state_derivative(np.zeros(12), u, storm8, effectiveness=w)
    B = effectiveness_matrix(storm8)
    F, L, M, N = B @ (w * u)
    Ixx, Iyy, Izz = storm8.inertia_kgm2
    assert xdot[5] == pytest.approx(storm8.gravity_mps2 + F / storm8.mass_kg, rel=1e-12)
    assert xdot[5] == pytest.approx(storm8.gravity_mps2 / 8, rel=1e-12)  # lost one eighth of the thrust
    np.testing.assert_allclose(xdot[6:9], [L / Ixx, M / Iyy, N / Izz], rtol=1e-12, atol=1e-12)
    assert xdot[8] == pytest.approx(2 * 0.5 * storm8.torque_coeff_Nm_per_rpm2 * u[0] / Izz, rel=1e-12)


def test_d2_yaw_spin_settles_at_1100_deg_per_s(storm8):
    """D2: with D_r,z = 0.01436 the two-rotor trim (Case 5) spins up to about 1100 deg/s (paper: ~3 rev/s)."""
    B = effectiveness_matrix(storm8)
    w = np.array(TABLE4[5], dtype=float)
    _, u, _ = hover_trim(B, storm8.weight_N, w, ROWS[5])
    x = integrate(np.zeros(12), u, storm8, 2e-3, 7500, w=w)  # 15 s = 12 time constants Izz / D_r
    assert math.degrees(x[8]) == pytest.approx(1100.0, rel=2e-3)
    # with J_r = 0 the spin about the major axis is stable: roll, pitch and W stay at rest
    x0 = integrate(np.zeros(12), u, storm8.replace(rotor_inertia_kgm2=0.0), 2e-3, 7500, w=w)
    assert math.degrees(x0[8]) == pytest.approx(1100.0, rel=2e-3)
    assert np.max(np.abs(x0[[0, 1, 3, 4, 5, 6, 7]])) < 1e-12


def _spin_pq_block(vehicle, case):
    """Analytic Jacobian d(p-dot, q-dot)/d(p, q) about the level two/three-rotor trim spinning at its D2 rate."""
    Ixx, Iyy, Izz = vehicle.inertia_kgm2
    Dp, Dq, Dr = vehicle.drag_rotational_Nmsprad
    B = effectiveness_matrix(vehicle)
    w = np.array(TABLE4[case], dtype=float)
    _, u, _ = hover_trim(B, vehicle.weight_N, w, ROWS[case])
    r = (B @ (w * u))[3] / Dr
    om_r = float(np.dot(vehicle.spin, np.sqrt(u))) * RPM_TO_RADPS
    Jr = vehicle.rotor_inertia_kgm2
    A = np.array([[-Dp / Ixx, (r * (Iyy - Izz) + Jr * om_r) / Ixx],
                  [(r * (Izz - Ixx) - Jr * om_r) / Iyy, -Dq / Iyy]])
    return A, u, w, r, om_r


@pytest.mark.parametrize("case", [4, 5])
def test_spinning_trim_roll_pitch_coupling_depends_on_rotor_inertia(storm8, case):
    """Cases 4-5 spin at ~1100 deg/s; the free roll/pitch motion about that spin is a gyrostat whose stability
    depends on J_r: unstable for J_r Omega_r between r (Izz - Iyy) and r (Izz - Ixx) (docs/model.md)."""
    A, u, w, r, om_r = _spin_pq_block(storm8, case)
    assert abs(math.degrees(r)) == pytest.approx(1100.0, rel=1e-3)
    assert r * om_r > 0  # Omega_r (eq. 8) and N (row 4 of (7)) share the spin signs
    # the plant's Jacobian is the analytic one
    x = np.zeros(12)
    x[8] = r
    J = np.empty((2, 2))
    h = 1e-6
    for j, k in enumerate((6, 7)):
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        J[:, j] = (state_derivative(xp, u, storm8, effectiveness=w)[[6, 7]]
                   - state_derivative(xm, u, storm8, effectiveness=w)[[6, 7]]) / (2 * h)
    np.testing.assert_allclose(J, A, rtol=1e-6, atol=1e-9)
    Ixx, Iyy, Izz = storm8.inertia_kgm2
    lo, hi = abs(r) * (Izz - Iyy) / abs(om_r), abs(r) * (Izz - Ixx) / abs(om_r)
    assert lo == pytest.approx(4.32e-5, rel=1e-2) and hi == pytest.approx(8.71e-5, rel=1e-2)
    assert lo < storm8.rotor_inertia_kgm2 < hi
    assert np.max(np.linalg.eigvals(A).real) == pytest.approx(1.648, abs=2e-3)  # 1/s, open-loop divergence
    for jr in (0.0, 2e-5, 1e-4):  # outside the window: damped oscillation
        A2 = _spin_pq_block(storm8.replace(rotor_inertia_kgm2=jr), case)[0]
        assert np.max(np.linalg.eigvals(A2).real) < 0


# --------------------------------------------------------------------------- free fall
def test_free_fall(storm8):
    veh = storm8.replace(drag_translational_Nspm=(0.0, 0.0, 0.0))
    g = veh.gravity_mps2
    x0 = np.zeros(12)
    xdot = state_derivative(x0, np.zeros(8), veh)
    assert xdot[5] == g
    assert np.all(np.delete(xdot, 5) == 0.0)
    dt, n = 0.01, 100
    traj = integrate(x0, np.zeros(8), veh, dt, n, record=True)
    t = dt * np.arange(n + 1)
    # RK4 is exact for this quadratic: z = g t^2 / 2, W = g t, z down (NED)
    np.testing.assert_allclose(traj[:, 11], 0.5 * g * t ** 2, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(traj[:, 5], g * t, rtol=1e-12, atol=1e-13)
    np.testing.assert_array_equal(traj[:, [0, 1, 2, 3, 4, 6, 7, 8, 9, 10]], 0.0)


def test_free_fall_with_drag_and_tilt(storm8):
    """With D1 drag the fall decelerates by D_t W / m; a rolled vehicle still falls along earth z."""
    W = 2.0
    x = np.zeros(12)
    x[5] = W
    xdot = state_derivative(x, np.zeros(8), storm8)
    assert xdot[5] == pytest.approx(storm8.gravity_mps2 - storm8.drag_translational_Nspm[2] * W / storm8.mass_kg,
                                    rel=1e-14)
    veh = storm8.replace(drag_translational_Nspm=(0.0, 0.0, 0.0))
    x = np.zeros(12)
    x[:3] = (0.4, -0.3, 1.1)
    xe = integrate(x, np.zeros(8), veh, 0.01, 100)
    np.testing.assert_allclose(xe[9:12], [0.0, 0.0, 0.5 * veh.gravity_mps2], atol=1e-12)


# --------------------------------------------------------------------------- torque-free rotation
def test_torque_free_rotation_conserves_momentum_and_energy(bare):
    """J_r = 0, no aero, zero rotor speed: inertial angular momentum R^T I w and 0.5 w.I w are constant."""
    I = np.asarray(bare.inertia_kgm2)
    x0 = np.zeros(12)
    x0[:3] = (0.1, -0.2, 0.3)
    x0[6:9] = (0.4, -0.3, 2.5)  # tumbling about the major axis (stable; theta stays far from 90 deg)
    traj = integrate(x0, np.zeros(8), bare, 5e-4, 6000, record=True)  # 3 s, ~1.2 revolutions
    assert np.max(np.abs(traj[:, 1])) < 1.0  # Euler singularity avoided

    def momentum(x):
        return dcm(*x[:3]).T @ (I * x[6:9])

    def energy(x):
        return 0.5 * np.dot(I * x[6:9], x[6:9])

    H0, E0 = momentum(traj[0]), energy(traj[0])
    Hs = np.array([momentum(x) for x in traj[::100]])
    Es = np.array([energy(x) for x in traj[::100]])
    assert np.max(np.linalg.norm(Hs - H0, axis=1)) / np.linalg.norm(H0) <= 1e-8
    assert np.max(np.abs(Es - E0)) / E0 <= 1e-8
    # it really tumbles: body rates change (p, q precess) while H is constant
    assert np.ptp(traj[:, 6]) > 0.3 and np.ptp(traj[:, 7]) > 0.3


def test_rdot_row_is_pq(bare):
    """E2: r-dot = p q (Ixx - Iyy) / Izz (printed: q r)."""
    Ixx, Iyy, Izz = bare.inertia_kgm2
    x = np.zeros(12)
    x[6:9] = (0.7, -0.4, 0.9)
    p, q, r = x[6:9]
    xdot = state_derivative(x, np.zeros(8), bare)
    assert xdot[6] == pytest.approx(q * r * (Iyy - Izz) / Ixx, rel=1e-14)
    assert xdot[7] == pytest.approx(p * r * (Izz - Ixx) / Iyy, rel=1e-14)
    assert xdot[8] == pytest.approx(p * q * (Ixx - Iyy) / Izz, rel=1e-14)
    assert xdot[8] != pytest.approx(q * r * (Ixx - Iyy) / Izz, rel=1e-3)


# --------------------------------------------------------------------------- gyroscopic term
def test_gyroscopic_term_units_and_sign(storm8):
    """Eq. (8): Omega_r = sum spin_i Omega_i in rad/s (from rpm); p-dot gets J_r q Omega_r / Ixx,
    q-dot -J_r p Omega_r / Iyy."""
    no_jr = storm8.replace(rotor_inertia_kgm2=0.0)
    om = np.array([5000.0, 4000.0] * 4)  # rpm
    u = om ** 2
    om_r = 4 * (5000.0 - 4000.0) * 2 * math.pi / 60  # = 418.88 rad/s
    f5 = np.empty(5)
    rotor_forces(u, np.ones(8), plant_params(storm8), f5)
    assert f5[4] == pytest.approx(om_r, rel=1e-14)
    x = np.zeros(12)
    x[6:9] = (0.2, 0.5, -0.3)
    d = state_derivative(x, u, storm8) - state_derivative(x, u, no_jr)
    Jr = storm8.rotor_inertia_kgm2
    Ixx, Iyy, _ = storm8.inertia_kgm2
    assert d[6] == pytest.approx(Jr * 0.5 * om_r / Ixx, rel=1e-10)
    assert d[6] == pytest.approx(1.16054, rel=1e-4)  # a units slip (rpm for rad/s) would be x9.55
    assert d[7] == pytest.approx(-Jr * 0.2 * om_r / Iyy, rel=1e-10)
    assert np.all(np.delete(d, [6, 7]) == 0.0)
    # physical consistency: the rotors' angular momentum is h = (0, 0, -J_r Omega_r) (a "+" rotor drives the
    # body with +d Omega^2 about z-down, so it spins about -z), and the moment on the body is -w x h.
    h = np.array([0.0, 0.0, -Jr * om_r])
    gyro = -np.cross(x[6:9], h)
    np.testing.assert_allclose(d[6:9], gyro / np.array([Ixx, Iyy, 1.0]), rtol=1e-10, atol=1e-15)


def test_gyroscopic_term_zero_in_symmetric_hover(storm8):
    x = np.zeros(12)
    x[6:8] = (0.3, -0.2)
    u = np.full(8, storm8.hover_speed_rpm ** 2)
    no_jr = storm8.replace(rotor_inertia_kgm2=0.0)
    np.testing.assert_array_equal(state_derivative(x, u, storm8), state_derivative(x, u, no_jr))


# --------------------------------------------------------------------------- drag D1
def test_drag_vanishes_in_comoving_air(storm8, bare):
    """D1: F_aero = -D_t (V_b - V_wind), M_aero = -D_r (w - w_gust): zero when the air moves with the body."""
    x = np.zeros(12)
    x[:3] = (0.1, -0.05, 0.8)
    x[3:6] = (1.2, -0.7, 0.4)
    x[6:9] = (0.2, -0.1, 0.5)
    u = np.full(8, 4500.0 ** 2)
    jr_only = bare.replace(rotor_inertia_kgm2=storm8.rotor_inertia_kgm2)
    wind = np.concatenate([x[3:6], x[6:9]])
    np.testing.assert_array_equal(state_derivative(x, u, storm8, wind=wind), state_derivative(x, u, jr_only))
    # still air: the drag terms are exactly -D V / m and -D w / I
    d = state_derivative(x, u, storm8) - state_derivative(x, u, jr_only)
    Dt = np.asarray(storm8.drag_translational_Nspm)
    Dr = np.asarray(storm8.drag_rotational_Nmsprad)
    np.testing.assert_allclose(d[3:6], -Dt * x[3:6] / storm8.mass_kg, rtol=1e-9)
    np.testing.assert_allclose(d[6:9], -Dr * x[6:9] / np.asarray(storm8.inertia_kgm2), rtol=1e-9)
    np.testing.assert_array_equal(d[[0, 1, 2, 9, 10, 11]], 0.0)


def test_wind_pushes_vehicle_downwind(storm8):
    """A head wind (u_w < 0, air moving towards -x body) decelerates; a gust rate drives the body rate."""
    x = np.zeros(12)
    u = np.full(8, storm8.hover_speed_rpm ** 2)
    xdot = state_derivative(x, u, storm8, wind=(-1.0, 0.5, 0.0, 0.0, 0.0, 0.1))
    assert xdot[3] == pytest.approx(-0.3 / storm8.mass_kg, rel=1e-12)
    assert xdot[4] == pytest.approx(0.15 / storm8.mass_kg, rel=1e-12)
    assert xdot[8] == pytest.approx(0.01436 * 0.1 / storm8.inertia_kgm2[2], rel=1e-12)


# --------------------------------------------------------------------------- DCM (E1), kinematics, navigation
ANGLES = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.2, 0.9, -2.8), (2.5, -1.3, 0.4), (math.pi, 0.01, -math.pi)]


@pytest.mark.parametrize("ang", ANGLES)
def test_dcm_is_standard_321_and_orthogonal(ang):
    phi, theta, psi = ang
    R = dcm(phi, theta, psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    # scipy 'ZYX' (intrinsic yaw-pitch-roll) gives earth <- body; R is body <- earth
    R_sp = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix().T
    np.testing.assert_allclose(R, R_sp, atol=1e-15)
    # E1: row 1 = [c th c ps, c th s ps, -s th], R[1, 2] = s ph c th
    c, s = math.cos, math.sin
    np.testing.assert_allclose(R[0], [c(theta) * c(psi), c(theta) * s(psi), -s(theta)], atol=1e-16)
    assert R[1, 2] == pytest.approx(s(phi) * c(theta), abs=1e-16)


@pytest.mark.parametrize("ang", ANGLES[1:4])
def test_navigation_is_RT_V_and_kinematics_match_dcm(bare, ang):
    """Eq. (4): earth velocity = R^T (U, V, W). Rows 1-3 of (1) with E2: dR/dt = -[w]x R."""
    x = np.zeros(12)
    x[:3] = ang
    x[3:6] = (1.5, -0.8, 0.6)
    x[6:9] = (0.3, -0.7, 0.45)
    xdot = state_derivative(x, np.zeros(8), bare)
    R = dcm(*x[:3])
    np.testing.assert_allclose(xdot[9:12], R.T @ x[3:6], rtol=1e-14, atol=1e-15)
    h = 1e-6
    Rdot = (dcm(*(x[:3] + h * xdot[:3])) - dcm(*(x[:3] - h * xdot[:3]))) / (2 * h)
    np.testing.assert_allclose(Rdot, -skew(x[6:9]) @ R, atol=1e-8)


@pytest.mark.parametrize("ang", ANGLES[1:4])
def test_translational_rows_give_gravity_in_earth_axes(bare, ang):
    """Rows 4-6 of (1): with no thrust and no drag the earth-frame acceleration is (0, 0, g), for any attitude
    and motion."""
    x = np.zeros(12)
    x[:3] = ang
    x[3:6] = (1.5, -0.8, 0.6)
    x[6:9] = (0.3, -0.7, 0.45)
    xdot = state_derivative(x, np.zeros(8), bare)
    R = dcm(*x[:3])
    a_earth = R.T @ (xdot[3:6] + np.cross(x[6:9], x[3:6]))
    np.testing.assert_allclose(a_earth, [0.0, 0.0, bare.gravity_mps2], atol=1e-14)


# --------------------------------------------------------------------------- determinism, JIT parity
def _reference_inputs():
    x = np.array([0.05, -0.1, 0.3, 0.4, -0.2, 0.1, 0.3, -0.2, 0.6, 1.0, -2.0, -10.0])
    u = (np.array([4300.0, 4400, 4500, 4200, 4368, 4100, 4600, 4250])) ** 2
    wind = np.array([0.2, -0.1, 0.05, 0.01, -0.02, 0.03])
    w = np.array([1.0, 0.0, 0.7, 0.5, 1.0, 0.3, 0.0, 1.0])
    return x, u, wind, w


def test_deterministic(storm8):
    x, u, wind, w = _reference_inputs()
    a = state_derivative(x, u, storm8, wind=wind, effectiveness=w)
    b = state_derivative(x.copy(), u.copy(), storm8, wind=wind.copy(), effectiveness=w.copy())
    assert a.tobytes() == b.tobytes()
    r1 = integrate(x, u, storm8, 1e-3, 500, wind=wind, w=w)
    r2 = integrate(x, u, storm8, 1e-3, 500, wind=wind, w=w)
    assert r1.tobytes() == r2.tobytes()
    # inputs are not modified
    x2, u2, wind2, w2 = _reference_inputs()
    assert np.array_equal(x, x2) and np.array_equal(u, u2) and np.array_equal(wind, wind2) and np.array_equal(w, w2)


PARITY_SCRIPT = r"""
import json, numpy as np
from octoftc._numba import JIT_DISABLED
from octoftc.plant.dynamics import state_derivative, rk4_step, rk4_work, plant_params, motor_lag_step
from octoftc.plant.vehicle import load_vehicle
v = load_vehicle("storm8")
x = np.array(%(x)s); u = np.array(%(u)s); wind = np.array(%(wind)s); w = np.array(%(w)s)
xdot = state_derivative(x, u, v, wind=wind, effectiveness=w)
P = plant_params(v); work = rk4_work(); xn = np.empty(12); xs = x.copy()
for _ in range(20):
    rk4_step(xs, u, w, wind, P, 1e-3, work, xn); xs, xn = xn, xs
sp = np.full(8, 4000.0); uo = np.empty(8)
for _ in range(5):
    motor_lag_step(sp, u, 0.03, 1e-3, uo)
print(json.dumps({"jit_disabled": JIT_DISABLED, "xdot": xdot.tolist(), "x": xs.tolist(), "speed": sp.tolist()}))
"""


def _run_parity(disable_jit: bool) -> dict:
    x, u, wind, w = _reference_inputs()
    code = PARITY_SCRIPT % {"x": x.tolist(), "u": u.tolist(), "wind": wind.tolist(), "w": w.tolist()}
    env = dict(os.environ, NUMBA_DISABLE_JIT="1" if disable_jit else "0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["jit_disabled"] is disable_jit
    return res


def test_jit_and_python_agree():
    """The same kernels compiled and with NUMBA_DISABLE_JIT=1 agree to 1e-12."""
    py = _run_parity(disable_jit=True)
    jit = _run_parity(disable_jit=False)
    for key in ("xdot", "x", "speed"):
        a, b = np.array(jit[key]), np.array(py[key])
        scale = max(1.0, float(np.max(np.abs(a))))
        assert np.max(np.abs(a - b)) <= 1e-12 * scale, (key, a - b)
    # and both agree with this process (whatever its mode)
    x, u, wind, w = _reference_inputs()
    here = state_derivative(x, u, load_vehicle("storm8"), wind=wind, effectiveness=w)
    np.testing.assert_allclose(here, jit["xdot"], rtol=1e-12, atol=1e-12)
    assert JIT_DISABLED in (True, False)


# --------------------------------------------------------------------------- validation of the public API
def test_negative_rotor_speed_sq_raises(storm8):
    u = np.full(8, 4368.0 ** 2)
    u[4] = -1.0
    with pytest.raises(ConfigError) as ei:
        state_derivative(np.zeros(12), u, storm8)
    msg = str(ei.value)
    assert "rotor_speed_sq[4]" in msg and "-1.0" in msg and "rotor 5" in msg
    assert ei.value.field == "rotor_speed_sq[4]" and ei.value.value == -1.0


def test_rotor_speed_above_limit_raises(storm8):
    """D5: the public function takes physical commands only, [0, Omega_max^2]."""
    lim = storm8.replace(rotor_speed_max_rpm=8000.0)
    u = np.full(8, 4368.0 ** 2)
    state_derivative(np.zeros(12), np.full(8, 8000.0 ** 2), lim)  # on the limit is fine
    u[2] = 8001.0 ** 2
    with pytest.raises(ConfigError) as ei:
        state_derivative(np.zeros(12), u, lim)
    assert "rotor_speed_sq[2]" in str(ei.value) and str(8001.0 ** 2) in str(ei.value)


@pytest.mark.parametrize("kw,name,shape", [
    ({"state": np.zeros(11)}, "state", "(11,)"),
    ({"state": np.zeros((12, 1))}, "state", "(12, 1)"),
    ({"rotor_speed_sq": np.zeros(7)}, "rotor_speed_sq", "(7,)"),
    ({"wind": np.zeros(3)}, "wind", "(3,)"),
    ({"effectiveness": np.ones(4)}, "effectiveness", "(4,)"),
])
def test_wrong_shapes_raise(storm8, kw, name, shape):
    args = {"state": np.zeros(12), "rotor_speed_sq": np.zeros(8), "wind": None, "effectiveness": None}
    args.update(kw)
    with pytest.raises(ShapeError) as ei:
        state_derivative(args["state"], args["rotor_speed_sq"], storm8, wind=args["wind"],
                         effectiveness=args["effectiveness"])
    assert name in str(ei.value) and shape in str(ei.value)


@pytest.mark.parametrize("bad", [1.2, -0.1])
def test_effectiveness_outside_unit_interval_raises(storm8, bad):
    w = np.ones(8)
    w[3] = bad
    with pytest.raises(ConfigError) as ei:
        state_derivative(np.zeros(12), np.zeros(8), storm8, effectiveness=w)
    assert "effectiveness" in str(ei.value) and str(bad) in str(ei.value)


def test_nonfinite_and_singular_state_raise(storm8):
    x = np.zeros(12)
    x[7] = np.nan
    with pytest.raises(ConfigError) as ei:
        state_derivative(x, np.zeros(8), storm8)
    assert "state" in str(ei.value) and "nan" in str(ei.value)
    x = np.zeros(12)
    x[1] = math.pi / 2
    with pytest.raises(ConfigError) as ei:
        state_derivative(x, np.zeros(8), storm8)
    assert "theta" in str(ei.value) and str(math.pi / 2) in str(ei.value)


def test_unknown_geometry_raises(storm8):
    with pytest.raises(ConfigError) as ei:
        state_derivative(np.zeros(12), np.zeros(8), storm8, geometry="literal")
    assert "literal" in str(ei.value)


def test_printed_geometry_selectable(storm8):
    """The printed (7) is a named alternative; it differs from the ring only through the even columns."""
    u = np.zeros(8)
    u[1] = 5000.0 ** 2  # rotor 2 only: an even column
    a = state_derivative(np.zeros(12), u, storm8, geometry="printed")
    b = state_derivative(np.zeros(12), u, storm8, geometry="ring")
    assert a[5] == b[5] and a[8] == b[8]
    assert abs(a[6] - b[6]) > 1e-3 and abs(a[7] - b[7]) > 1e-3
    u = np.zeros(8)
    u[2] = 5000.0 ** 2  # rotor 3: an odd column, same in both
    np.testing.assert_allclose(state_derivative(np.zeros(12), u, storm8, geometry="printed"),
                               state_derivative(np.zeros(12), u, storm8), rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------- kernels used by the compiled loop
def test_rotor_wrench_matches_B(storm8):
    P = plant_params(storm8)
    _, u, _, w = _reference_inputs()
    out = np.empty(5)
    rotor_forces(u, w, P, out)
    np.testing.assert_allclose(out[:4], effectiveness_matrix(storm8) @ (w * u), rtol=1e-13)


def test_kernel_equals_public_function(storm8):
    x, u, wind, w = _reference_inputs()
    out = np.empty(12)
    state_derivative_kernel(x, u, w, wind, plant_params(storm8), out)
    assert out.tobytes() == state_derivative(x, u, storm8, wind=wind, effectiveness=w).tobytes()


def test_rk4_fourth_order(storm8):
    """Halving dt cuts the RK4 error by about 16 (tumbling, drag, off-hover thrust)."""
    x0, u, wind, w = _reference_inputs()
    T = 0.4
    ref = integrate(x0, u, storm8, T / 3200, 3200, wind=wind, w=w)
    e1 = np.linalg.norm(integrate(x0, u, storm8, T / 20, 20, wind=wind, w=w) - ref)
    e2 = np.linalg.norm(integrate(x0, u, storm8, T / 40, 40, wind=wind, w=w) - ref)
    assert 12.0 < e1 / e2 < 20.0


# --------------------------------------------------------------------------- motor lag D5
def test_motor_lag_exact_exponential():
    tau, dt = 0.05, 1e-3
    cmd = np.array([5000.0, 3000.0, 0.0, 6000.0]) ** 2
    s0 = np.array([0.0, 6000.0, 4000.0, 6000.0])
    speed = s0.copy()
    u_out = np.empty(4)
    target = np.sqrt(cmd)
    for k in range(1, 1001):
        prev = speed.copy()
        motor_lag_step(speed, cmd, tau, dt, u_out)
        np.testing.assert_array_equal(u_out, prev ** 2)  # held over the next plant step: speed at its start
        if k in (1, 10, 50, 200):
            np.testing.assert_allclose(speed, target + (s0 - target) * math.exp(-k * dt / tau), rtol=1e-12,
                                       atol=1e-9)
    # 20 time constants later it has converged (within 6000 e^-20 rpm)
    np.testing.assert_allclose(speed, target, atol=6000.0 * math.exp(-20) * 1.01)
    assert np.all(np.abs(u_out - cmd) <= 2 * target.max() * 6000.0 * math.exp(-19.9) + 1e-6)


def test_motor_lag_off_follows_command():
    cmd = np.array([4368.0, 0.0, 7000.0]) ** 2
    speed = np.array([1000.0, 2000.0, 3000.0])
    u_out = np.empty(3)
    motor_lag_step(speed, cmd, 0.0, 1e-3, u_out)
    np.testing.assert_array_equal(u_out, cmd)
    np.testing.assert_allclose(speed, np.sqrt(cmd), rtol=1e-15)


def test_public_api_example():
    """The example of docs/model.md."""
    veh = octoftc.load_vehicle("storm8")
    B = octoftc.effectiveness_matrix(veh)
    x = np.zeros(12)
    u = np.full(veh.n_rotors, veh.hover_speed_rpm ** 2)
    xdot = octoftc.state_derivative(x, u, veh, wind=np.zeros(6))
    assert B.shape == (4, 8)
    assert np.max(np.abs(xdot)) < 1e-12


def test_docs_model_examples_run():
    """Every python block of docs/model.md runs and prints what the doc says."""
    doc = Path(__file__).resolve().parents[2] / "docs" / "model.md"
    if not doc.is_file():
        pytest.skip("docs/model.md not found (installed without the source tree)")
    blocks = re.findall(r"```python\n(.*?)```", doc.read_text(), re.S)
    assert blocks
    for code in blocks:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        for want in re.findall(r"# (4368\.03 rpm|True \[8736\.1)", code):
            assert want in out.stdout
