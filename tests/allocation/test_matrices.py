"""Allocation: B W u equals the demanded wrench, modes from the rank, redistribution at 0."""

import itertools

import numpy as np
import pytest

import octoftc
from octoftc.allocation import pinv
from octoftc.allocation.matrices import allocation_matrix, weighted_pinv
from octoftc.allocation.modes import MODE_FULL, MODE_NO_YAW, MODE_ROLL_ONLY, MODES, control_mode, moment_axis
from octoftc.sim.contracts import new_controller_output, new_report

VEH = octoftc.load_vehicle("storm8")
B = octoftc.effectiveness_matrix(VEH)
Ixx, Iyy, Izz = VEH.inertia_kgm2
C1, C2 = (Iyy - Izz) / Ixx, (Izz - Ixx) / Iyy


def allocate(w, mode, d, u_max, redistribute=True, axis=(1.0, 0.0), kind="joint", weighting="exact"):
    """Run the allocator stage once on the virtual demand d; returns (u, clips, n_at_bound, state)."""
    cfg = pinv.JointConfig(redistribute=redistribute) if kind == "joint" else \
        pinv.BlocksConfig(weighting=weighting, redistribute=redistribute)
    p = pinv.build(cfg, VEH, 0.001, B)
    st = pinv.init_state(p)
    rep = new_report(8)
    rep.w[:] = w
    rep.mode[0] = mode
    rep.axis[:] = axis
    rep.version[0] = 1
    out = new_controller_output()
    out.wrench[:] = wrench_demand(d)
    out.zeta[:] = d[4:6]
    u = np.zeros(8)
    clips = np.zeros(8, dtype=np.int64)
    n = pinv.step(p, st, rep, out, u_max, u, clips)
    return u, clips, n, st


def wrench_demand(d):
    """(F_z, L, M, N) that the virtual demand d = [F_z, N, v1, v2, zeta1, zeta2] asks for."""
    return np.array([d[0], Ixx * (d[2] - d[4]), Iyy * (d[3] - d[5]), d[1]])


def test_weighted_pinv_exact_form_inverts_for_partial_effectiveness():
    rng = np.random.default_rng(0)
    for _ in range(50):
        w = rng.uniform(0.1, 1.0, 8)
        P = weighted_pinv(B, w, exact=True)
        np.testing.assert_allclose((B * w) @ P, np.eye(4), atol=1e-9)
        # the printed (34)/(99) form is not an inverse once W != I (E6)
        Pp = weighted_pinv(B, w, exact=False)
        assert np.max(np.abs((B * w) @ Pp - np.eye(4))) > 1e-3


def test_joint_allocation_meets_demand_for_random_W():
    rng = np.random.default_rng(1)
    for _ in range(200):
        k = int(rng.integers(5, 9))
        healthy = rng.choice(8, k, replace=False)
        w = np.zeros(8)
        w[healthy] = rng.uniform(0.2, 1.0, k)
        assert control_mode(B, w) == MODE_FULL
        A, _ = allocation_matrix(B, w, MODE_FULL, VEH.inertia_kgm2)
        d = np.array([-rng.uniform(5, 20), rng.normal(0, 0.05), rng.normal(0, 2), rng.normal(0, 2),
                      rng.normal(0, 1), rng.normal(0, 1)])
        u = A @ d
        np.testing.assert_allclose((B * w) @ u, wrench_demand(d), rtol=1e-9, atol=1e-12)
        assert np.all(u[w == 0] == 0.0)  # failed rotors get nothing


def test_no_yaw_and_roll_only_meet_the_rows_they_keep():
    w = np.array([0, 0, 0, 1, 0, 0, 1, 1.0])  # Case 4
    A, _ = allocation_matrix(B, w, MODE_NO_YAW, VEH.inertia_kgm2)
    d = np.array([-11.9, 0.0, 0.5, -0.3, 0.1, 0.2])
    np.testing.assert_allclose(((B * w) @ (A @ d))[:3], wrench_demand(d)[:3], rtol=1e-9)
    w5 = np.array([1, 0, 0, 0, 1, 0, 0, 0.0])  # Case 5
    A5, e = allocation_matrix(B, w5, MODE_ROLL_ONLY, VEH.inertia_kgm2)
    acc = (B[1:3] * w5) @ (A5 @ d) / np.array([Ixx, Iyy])
    np.testing.assert_allclose(((B * w5) @ (A5 @ d))[0], d[0], rtol=1e-12)
    # the achieved angular acceleration is the component of (v - zeta) along the pair's axis
    np.testing.assert_allclose(acc, e * (e @ (d[2:4] - d[4:6])), rtol=1e-9, atol=1e-12)


def test_pair_axis_follows_geometry():
    e15 = moment_axis(B, [1, 0, 0, 0, 1, 0, 0, 0], VEH.inertia_kgm2)
    # D9: per unit roll acceleration about -0.29 pitch, an axis about 16 deg off body x
    assert e15[1] / e15[0] == pytest.approx(-0.288, abs=2e-3)
    assert np.degrees(np.arctan2(-e15[1], e15[0])) == pytest.approx(16.1, abs=0.2)
    e37 = moment_axis(B, [0, 0, 1, 0, 0, 0, 1, 0], VEH.inertia_kgm2)
    assert abs(e37[1]) > abs(e37[0])  # rotors 3 and 7: mostly a pitch pair


@pytest.mark.parametrize("healthy,mode", [
    ((1, 2, 3, 4, 5, 6, 7, 8), "full"), ((1, 3, 4, 5, 6, 8), "full"), ((1, 3, 6, 8), "full"),
    ((4, 7, 8), "no-yaw"), ((1, 5), "roll-only"), ((3, 7), "roll-only"), ((1, 2), "roll-only"), ((1,), "none"),
    ((), "none")])
def test_mode_from_rank(healthy, mode):
    w = np.zeros(8)
    w[[h - 1 for h in healthy]] = 1.0
    assert MODES[control_mode(B, w)] == mode


def test_mode_counts_over_all_subsets():
    counts = {}
    for k in range(1, 9):
        for comb in itertools.combinations(range(8), k):
            w = np.zeros(8)
            w[list(comb)] = 1
            m = MODES[control_mode(B, w)]
            counts[(k, m)] = counts.get((k, m), 0) + 1
    assert counts[(1, "none")] == 8
    assert counts[(2, "roll-only")] == 28  # any two rotors keep thrust and one moment axis
    assert counts[(3, "no-yaw")] == 56  # no three rotors of the ring are collinear with the centre... rank 3
    assert all(m == "full" for (k, m) in counts if k >= 5)


@pytest.mark.parametrize("rotor", range(8))
def test_mode_none_joint_maps_the_single_rotors_thrust_and_blocks_map_nothing(rotor):
    """One healthy rotor (mode none): the joint allocator's u meets the demanded thrust exactly
    (its moments then follow the rotor's column); the paper's separate blocks allocate nothing."""
    w = np.zeros(8)
    w[rotor] = 1.0
    A, _ = allocation_matrix(B, w, MODES.index("none"), VEH.inertia_kgm2)
    d = np.array([-VEH.weight_N, 0.3, 2.0, -1.0, 0.0, 0.0])
    u = A @ d
    assert np.count_nonzero(u) == 1 and u[rotor] > 0
    assert ((B * w) @ u)[0] == pytest.approx(d[0], rel=1e-12)
    Ab, _ = allocation_matrix(B, w, MODES.index("none"), VEH.inertia_kgm2, joint=False)
    assert not Ab.any()


def test_redistribution_keeps_thrust_when_rotor7_would_go_negative():
    w = np.array([0, 0, 0, 1, 0, 0, 1, 1.0])
    A, e = allocation_matrix(B, w, MODE_NO_YAW, VEH.inertia_kgm2)
    # a demand whose exact solution needs a negative speed on rotor 7
    d = np.array([-VEH.weight_N, 0, 0.0, 0.0, 0.0, 0.0])
    d[2:4] = -0.5 * (B[1:3, 6] / np.array([Ixx, Iyy])) / np.linalg.norm(B[1:3, 6])
    assert (A @ d)[6] < 0
    u, clips, n, st = allocate(w, MODE_NO_YAW, d, np.inf)
    assert n == 1 and clips[6] == 1 and u[6] == 0.0
    assert st.have_minus[6] == 1 and st.have_minus.sum() == 1  # computed on demand, for rotor 7 only
    wr = (B * w) @ u
    assert wr[0] == pytest.approx(-VEH.weight_N, rel=1e-12)  # thrust kept exactly
    # the angular acceleration along the 4-8 axis is met (least squares in the
    # angular-acceleration metric); the rest is the unallocated wrench
    I2 = np.array([Ixx, Iyy])
    ax = (B[1:3, 3] / I2) / np.linalg.norm(B[1:3, 3] / I2)
    assert ax @ (wr[1:3] / I2) == pytest.approx(ax @ (d[2:4] - d[4:6]), rel=1e-9, abs=1e-12)
    # plain clipping (no redistribution) loses thrust
    u2, _, _, _ = allocate(w, MODE_NO_YAW, d, np.inf, redistribute=False)
    assert abs(((B * w) @ u2)[0] + VEH.weight_N) > 1e-3


def test_upper_limit_is_clipped_and_counted():
    d = np.array([-3 * VEH.weight_N, 0, 0, 0, 0, 0])
    umax = 5000.0 ** 2
    u, clips, n, _ = allocate(np.ones(8), MODE_FULL, d, umax)
    assert n == 8
    assert np.all(u == umax) and np.all(clips == 1)


def test_allocator_stage_equals_the_matrix_and_recomputes_only_on_a_new_version():
    rng = np.random.default_rng(5)
    w = np.array([1, 0, 0.7, 0.5, 1, 0.3, 0, 1.0])
    p = pinv.build(pinv.JointConfig(), VEH, 0.001, B)
    st = pinv.init_state(p)
    rep = new_report(8)
    rep.w[:] = w
    rep.version[0] = 3
    out = new_controller_output()
    A, _ = allocation_matrix(B, w, MODE_FULL, VEH.inertia_kgm2)
    for _ in range(20):
        d = np.array([-VEH.weight_N, rng.normal(0, 0.01), rng.normal(0, 0.5), rng.normal(0, 0.5), 0.0, 0.0])
        out.wrench[:] = wrench_demand(d)
        u = np.zeros(8)
        pinv.step(p, st, rep, out, np.inf, u, np.zeros(8, dtype=np.int64))
        np.testing.assert_allclose(u, np.clip(A @ d, 0, None), rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose((B * w) @ u, wrench_demand(d), rtol=1e-8, atol=1e-9)  # B W u = demand
    assert st.n_updates[0] == 1
    rep.version[0] += 1
    pinv.step(p, st, rep, out, np.inf, np.zeros(8), np.zeros(8, dtype=np.int64))
    assert st.n_updates[0] == 2


def test_paper_blocks_lose_thrust_with_printed_weighting():
    w = np.array([1, 0, 0.7, 0.5, 1, 0.3, 0, 1.0])  # Case 2
    A, _ = allocation_matrix(B, w, MODE_FULL, VEH.inertia_kgm2, joint=False, exact_weighting=False, pair_axis=False)
    d = np.array([-VEH.weight_N, 0, 0, 0, 0, 0])
    Fz = ((B * w) @ (A @ d))[0]
    assert Fz / -VEH.weight_N == pytest.approx(np.sum(w**2) / np.sum(w), rel=1e-9)  # 0.85: the E6 deficit
