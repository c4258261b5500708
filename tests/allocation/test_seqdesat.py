"""PX4 sequential-desaturation allocator (airmode 0) against hand-worked cases."""

import numpy as np
import pytest

from octoftc.allocation import seqdesat as sd
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import new_controller_output, new_report


def _alloc(vehicle, w=None, u_max=np.inf):
    B = effectiveness_matrix(vehicle)
    P = sd.build(sd.Config(), vehicle, 1e-3, B)
    S = sd.init_state(P)
    rep = new_report(vehicle.n_rotors)
    if w is not None:
        rep.w[:] = w
    return B, P, S, rep, new_controller_output()


def _step(P, S, rep, co, wrench, u_max=np.inf):
    co.wrench[:] = wrench
    u = np.zeros(P.B.shape[1])
    cc = np.zeros(P.B.shape[1], np.int64)
    n = sd.step(P, S, rep, co, u_max, u, cc)
    return u, n, cc


def test_feasible_demand_is_met_exactly_and_allocated_is_BWu():
    v = load_vehicle("storm8")
    B, P, S, rep, co = _alloc(v)
    wr = np.array([-v.weight_N, 0.03, -0.02, 0.004])
    u, n, _ = _step(P, S, rep, co, wr)
    assert n == 0
    np.testing.assert_allclose(B @ u, wr, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(S.allocated, B @ u, rtol=1e-12)


def test_upper_saturation_reduces_thrust_first_and_keeps_roll():
    # quad-x, hand-worked: u_i = t + r_i with the normalised thrust column -1 on every rotor.
    # The most loaded rotor exceeds u_max by e; airmode 0 lowers all rotors by e (thrust
    # only decreases), so roll is kept, the top rotor sits at u_max and F_z rises by 4 b e.
    v = load_vehicle("quad-x")
    B, P, S, rep, co = _alloc(v)
    b = v.thrust_coeff_N_per_rpm2
    Bp = np.linalg.pinv(B)
    wr = np.array([-1.6 * v.weight_N, 0.25, 0.0, 0.0])
    u_lin = Bp @ wr
    u_max = float(np.sort(u_lin)[-1] * 0.97)  # only the top rotors exceed it
    e = u_lin.max() - u_max
    u, n, cc = _step(P, S, rep, co, wr, u_max)
    assert n == int(np.sum(u_lin > u_max)) and n > 0
    np.testing.assert_allclose(u.max(), u_max, rtol=1e-12)
    al = B @ u
    np.testing.assert_allclose(al[1], wr[1], rtol=1e-9)  # roll kept
    np.testing.assert_allclose(al[0], wr[0] + 4 * b * e, rtol=1e-9)  # thrust reduced by 4 b e
    np.testing.assert_allclose(u, u_lin - e, rtol=1e-9)


def test_lower_saturation_never_raises_thrust_but_cuts_roll():
    v = load_vehicle("quad-x")
    B, P, S, rep, co = _alloc(v)
    Bp = np.linalg.pinv(B)
    F = -0.3 * v.weight_N
    L0 = np.min(-(Bp[:, 0] * F) / Bp[:, 1], where=Bp[:, 1] < 0, initial=np.inf)  # roll at which a rotor hits 0
    wr = np.array([F, 1.5 * L0, 0.0, 0.0])
    u_lin = Bp @ wr
    assert u_lin.min() < 0
    u, n, _ = _step(P, S, rep, co, wr, np.inf)
    al = B @ u
    np.testing.assert_allclose(al[0], wr[0], rtol=1e-9)  # thrust untouched (airmode 0)
    assert 0 < al[1] < wr[1]  # roll reduced, same sign
    assert u.min() == pytest.approx(0.0, abs=1e-6 * u.max())


def test_yaw_is_desaturated_last():
    # low thrust, large yaw: yaw alone is cut until the lowest rotor reaches 0
    v = load_vehicle("quad-x")
    B, P, S, rep, co = _alloc(v)
    wr = np.array([-0.5 * v.weight_N, 0.02, -0.02, 0.2])
    u_lin = np.linalg.pinv(B) @ wr
    assert u_lin.min() < 0
    u, n, _ = _step(P, S, rep, co, wr)
    al = B @ u
    np.testing.assert_allclose(al[:3], wr[:3], rtol=1e-9)  # thrust, roll, pitch kept
    assert 0 < al[3] < wr[3]  # yaw shed
    assert u.min() == pytest.approx(0.0, abs=1e-6 * u.max())
    # at the top: yaw may use 15 % headroom above u_max, then thrust only decreases
    v = v.replace(rotor_speed_max_rpm=7000.0)
    B, P, S, rep, co = _alloc(v)
    wr = np.array([-1.2 * v.weight_N, 0.02, -0.02, 0.2])
    u_lin = np.linalg.pinv(B) @ wr
    assert u_lin.max() > v.rotor_speed_sq_max
    u, n, _ = _step(P, S, rep, co, wr, v.rotor_speed_sq_max)
    al = B @ u
    np.testing.assert_allclose(al[1:3], wr[1:3], rtol=1e-9)  # roll, pitch kept
    assert wr[0] <= al[0] < 0  # thrust never raised
    assert 0 < al[3] < wr[3]
    assert np.all(u >= 0) and np.all(u <= v.rotor_speed_sq_max)


def test_hexa_one_motor_and_its_opposite_drop_yaw():
    v = load_vehicle("hexa")
    az = np.asarray(v.azimuth_deg)
    opposite = int(np.argmin(np.abs(((az - az[0]) % 360.0) - 180.0)))
    assert opposite == 3
    w = np.ones(6)
    w[[0, opposite]] = 0.0
    B, P, S, rep, co = _alloc(v, w)
    wr = np.array([-v.weight_N, 0.02, -0.01, 0.005])
    u, n, _ = _step(P, S, rep, co, wr)
    np.testing.assert_array_equal(S.kept, [1.0, 1.0, 1.0, 0.0])
    assert u[0] == 0.0 and u[opposite] == 0.0
    np.testing.assert_allclose((B * w) @ u, np.r_[wr[:3], (B * w)[3] @ u], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(((B * w) @ u)[:3], wr[:3], rtol=1e-9)
    # hand check: the yaw row lies in the span of the other three healthy rows
    Bh = (B * w)[:, w > 0]
    Bn = Bh / np.linalg.norm(Bh, axis=1, keepdims=True)
    coef, *_ = np.linalg.lstsq(Bn[:3].T, Bn[3], rcond=None)
    assert np.linalg.norm(Bn[:3].T @ coef - Bn[3]) < 1e-12
    # one motor only: all four axes stay
    w1 = np.ones(6)
    w1[0] = 0.0
    B, P, S, rep, co = _alloc(v, w1)
    _step(P, S, rep, co, wr)
    np.testing.assert_array_equal(S.kept, [1.0, 1.0, 1.0, 1.0])


def test_storm8_two_opposite_rotors_keep_thrust_and_one_tilt_axis():
    v = load_vehicle("storm8")
    w = np.zeros(8)
    w[[0, 4]] = 1.0  # Case 5: rotors 1 and 5
    B, P, S, rep, co = _alloc(v, w)
    _step(P, S, rep, co, [-v.weight_N, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(S.kept, [1.0, 1.0, 0.0, 0.0])


def test_mix_recomputed_only_when_the_report_version_changes():
    v = load_vehicle("storm8")
    B, P, S, rep, co = _alloc(v)
    for _ in range(20):
        _step(P, S, rep, co, [-v.weight_N, 0.01, 0.0, 0.0])
    assert S.n_recompute[0] == 1
    rep.w[2] = 0.0  # a change that FDI would announce ...
    _step(P, S, rep, co, [-v.weight_N, 0.01, 0.0, 0.0])
    assert S.n_recompute[0] == 1  # ... is ignored until the version moves (PX4's _mix_update_needed)
    rep.version[0] += 1
    u, _, _ = _step(P, S, rep, co, [-v.weight_N, 0.01, 0.0, 0.0])
    assert S.n_recompute[0] == 2 and u[2] == 0.0
    for _ in range(5):
        _step(P, S, rep, co, [-v.weight_N, 0.01, 0.0, 0.0])
    assert S.n_recompute[0] == 2


def test_config_rejects_unknown_keys():
    with pytest.raises(ValueError):
        sd.Config(MC_AIRMODE_X=1)
    with pytest.raises(ValueError):
        sd.Config(MC_AIRMODE=1)
