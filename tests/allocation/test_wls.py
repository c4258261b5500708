"""Weighted-least-squares allocation (Paparazzi wls_alloc style)."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from octoftc.allocation import wls
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import new_controller_output, new_report


def _setup(name="storm8", w=None, **vchanges):
    v = load_vehicle(name)
    if vchanges:
        v = v.replace(**vchanges)
    B = effectiveness_matrix(v)
    P = wls.build(wls.Config(), v, 1e-3, B)
    S = wls.init_state(P)
    rep = new_report(v.n_rotors)
    if w is not None:
        rep.w[:] = w
    return v, B, P, S, rep, new_controller_output()


def _step(P, S, rep, co, wrench, u_max):
    co.wrench[:] = wrench
    u = np.zeros(P.B.shape[1])
    cc = np.zeros(P.B.shape[1], np.int64)
    n = wls.step(P, S, rep, co, u_max, u, cc)
    return u, n


def test_feasible_demand_met_exactly():
    v, B, P, S, rep, co = _setup()
    wr = np.array([-v.weight_N, 0.05, -0.03, 0.02])
    u, n = _step(P, S, rep, co, wr, np.inf)
    assert n == 0
    np.testing.assert_allclose(B @ u, wr, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(S.allocated, B @ u)


def test_infeasible_yaw_is_shed_first():
    v, B, P, S, rep, co = _setup()
    wr = np.array([-v.weight_N, 0.05, -0.03, 0.4])
    u, n = _step(P, S, rep, co, wr, np.inf)
    al = B @ u
    assert n > 0 and np.all(u >= 0)
    rel = np.abs(al - wr) / np.abs(wr)
    # priorities: roll/pitch (1000) > thrust (100) > yaw (1): errors ordered the same way
    assert rel[1] < 1e-5 and rel[2] < 1e-5 and rel[0] < 1e-3
    assert rel[3] > 0.1 and 0 < al[3] < wr[3]


def _cost(P, G, nu, x, wv):
    return P.W_u**2 * x @ x + P.sqrt_gamma**2 * np.sum((wv * (G @ x - nu)) ** 2)


def test_active_set_matches_a_bounded_least_squares_solver():
    v, B, P, S, rep, co = _setup(w=[1, 0, 1, 1, 0, 1, 1, 1], rotor_speed_max_rpm=6500.0)
    rng = np.random.default_rng(3)
    for _ in range(5):
        wr = np.array([-v.weight_N * rng.uniform(0.8, 1.5), *rng.normal(0, 0.15, 2), rng.normal(0, 0.2)])
        u, _ = _step(P, S, rep, co, wr, v.rotor_speed_sq_max)
        G = S.G
        nu = P.D * wr
        A = np.vstack([P.sqrt_gamma * P.wv[:, None] * G, P.W_u * np.eye(8)])
        bb = np.r_[P.sqrt_gamma * P.wv * nu, np.zeros(8)]
        hi = np.where(rep.w > 0, v.rotor_speed_sq_max / P.u_ref, 1e-300)
        ref = lsq_linear(A, bb, bounds=(np.zeros(8), hi), method="bvls", tol=1e-14)
        x = u / P.u_ref
        assert _cost(P, G, nu, x, P.wv) <= _cost(P, G, nu, ref.x, P.wv) * (1 + 1e-6) + 1e-12
        assert u[1] == 0.0 and u[4] == 0.0


def test_effectiveness_recomputed_only_on_version_change():
    v, B, P, S, rep, co = _setup()
    for _ in range(10):
        _step(P, S, rep, co, [-v.weight_N, 0, 0, 0], np.inf)
    assert S.n_recompute[0] == 1
    rep.w[3] = 0.0
    rep.version[0] += 1
    u, _ = _step(P, S, rep, co, [-v.weight_N, 0, 0, 0], np.inf)
    assert S.n_recompute[0] == 2 and u[3] == 0.0
    np.testing.assert_allclose((B * rep.w) @ u, [-v.weight_N, 0, 0, 0], atol=1e-6)


def test_config_rejects_unknown_keys():
    with pytest.raises(ValueError):
        wls.Config(gama=1.0)
