"""The allocator recomputes its matrices in compiled code from the report (online), for
every set of healthy rotors: the mode kernel equals an independent rank computation, and
the online matrix meets the demanded rows exactly (B W u = the kept wrench rows)."""

import itertools

import numpy as np
import pytest

from octoftc.allocation import pinv
from octoftc.allocation.matrices import allocation_matrix
from octoftc.allocation.modes import MODE_FULL, MODE_NO_YAW, MODE_NONE, MODE_ROLL_ONLY, decide_mode
from octoftc.sim.contracts import new_controller_output, new_report


def rank_mode(B, w):
    """Independent D8 rule with numpy's matrix_rank on row-scaled columns."""
    h = w > 0
    Bs = B / np.abs(B).max(axis=1, keepdims=True)
    X = Bs[:, h]
    if X.shape[1] == 0:
        return MODE_NONE
    tol = lambda A: 1e-9 * np.abs(A).max()  # noqa: E731
    if np.linalg.matrix_rank(X, tol(X) * 1.0) == 4:
        return MODE_FULL
    r3 = np.linalg.matrix_rank(X[:3], tol(X[:3]))
    if r3 == 3:
        return MODE_NO_YAW
    if r3 == 2:
        return MODE_ROLL_ONLY
    return MODE_NONE


SETS = [np.array([1.0 if i in c else 0.0 for i in range(8)]) for k in range(1, 9)
        for c in itertools.combinations(range(8), k)]


@pytest.mark.parametrize("level", [1.0, 0.5])
def test_online_allocation_on_every_report_of_the_255_sets(storm8, B_storm8, level):
    B = B_storm8
    I = storm8.inertia_kgm2
    p = pinv.build(pinv.JointConfig(), storm8, 0.001, B)
    st = pinv.init_state(p)
    rep = new_report(8)
    out = new_controller_output()
    rng = np.random.default_rng(0)
    assert len(SETS) == 255
    for k, w in enumerate(SETS):
        w = w * level
        axis = np.zeros(2)
        mode = decide_mode(B, w, I[0], I[1], True, -1, axis)
        assert mode == rank_mode(B, w)
        rep.w[:] = w
        rep.mode[0] = mode
        rep.axis[:] = axis
        rep.version[0] = k + 1
        A, e = allocation_matrix(B, w, mode, I)
        np.testing.assert_allclose(e, axis, atol=1e-12)
        # the allocator stage's own matrix, recomputed in compiled code on the version change
        out.wrench[:] = [-storm8.weight_N * 0.5, 0.0, 0.0, 0.0]
        pinv.step(p, st, rep, out, np.inf, np.zeros(8), np.zeros(8, dtype=np.int64))
        np.testing.assert_array_equal(st.A, A)
        assert st.version_seen[0] == k + 1
        if mode == MODE_NONE:
            continue
        d = np.array([-storm8.weight_N, rng.normal(0, 0.01), rng.normal(0, 1), rng.normal(0, 1), 0, 0])
        tau = (B * w) @ (A @ d)
        want = np.array([d[0], I[0] * d[2], I[1] * d[3], d[1]])
        if mode == MODE_FULL:
            np.testing.assert_allclose(tau, want, rtol=1e-7, atol=1e-9)
        elif mode == MODE_NO_YAW:
            np.testing.assert_allclose(tau[:3], want[:3], rtol=1e-7, atol=1e-9)
        else:
            acc = tau[1:3] / np.array(I[:2])
            assert tau[0] == pytest.approx(d[0], rel=1e-9)
            # the kept axis is met; across it the pair's thrust may make a moment (unless opposite)
            assert axis @ acc == pytest.approx(axis @ d[2:4], rel=1e-7, abs=1e-9)
    assert st.n_updates[0] == 255


def test_report_change_costs_one_recompute_in_the_loop():
    from octoftc.scenarios.builtin import builtin_scenario
    from octoftc.sim.engine import Simulator

    sc = builtin_scenario("case1").with_(duration_s=3.0, faults={"events": [
        {"rotor": 2, "onset_s": 1.0, "effectiveness": 0.0}, {"rotor": 5, "onset_s": 2.0, "effectiveness": 0.5}]})
    sim = Simulator(sc)
    sim.advance(3000)
    assert sim.context.as_.n_updates[0] == 3  # at t = 0, 1 s and 2 s
    assert sim.report["w"] == [1, 0, 1, 1, 0.5, 1, 1, 1]
