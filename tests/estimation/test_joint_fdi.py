"""kalman's joint tests over sets of rotors (simultaneous total losses, issue 21): the set fits
on a known residual, the ambiguity of the same-spin opposite pairs, and a simultaneous loss in
the loop."""

from __future__ import annotations

import numpy as np
import pytest

from octoftc.estimation.residual import joint_set_fit, joint_total_loss_fit
from octoftc.plant.dynamics import plant_params
from octoftc.plant.vehicle import load_vehicle
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import simulate

U_HOVER = 4400.0 ** 2
R_INV2_RAW = 1.0 / np.array([0.94, 0.011, 0.011, 0.014]) ** 2
R_INV2 = 1.0 / np.array([0.15, 0.004, 0.004, 0.003]) ** 2


def _B():
    return np.ascontiguousarray(plant_params(load_vehicle("storm8")).B, dtype=float)


def _mask(rotors):
    return sum(1 << (r - 1) for r in rotors)


def _loss(B, u, rotors, share=1.0):
    return -share * sum(B[:, r - 1] * u[r - 1] for r in rotors)


@pytest.mark.parametrize("lost", [(4, 5, 7), (2, 3), (1, 2, 3, 5, 6)])
def test_joint_total_loss_fit_finds_the_lost_set(lost):
    B = _B()
    rng = np.random.default_rng(3)
    u = U_HOVER * (1.0 + 0.05 * rng.standard_normal(8))
    w = np.ones(8)
    e = _loss(B, u, lost)
    E, C, mask, C2, mask2 = joint_total_loss_fit(B, u, w, np.ones(8), e, R_INV2_RAW, np.zeros(8, np.int64), 200.0)
    assert mask == _mask(lost) and C < 1e-9 * E and C2 > C
    # a rotor that is not spun explains nothing: the rest of the set is found
    u2 = u.copy()
    u2[lost[0] - 1] = 0.0
    e2 = _loss(B, u, lost[1:])
    assert joint_total_loss_fit(B, u2, w, np.ones(8), e2, R_INV2_RAW, np.zeros(8, np.int64), 0.0)[2] == _mask(lost[1:])


def test_a_just_reported_rotor_explains_its_own_residual():
    """Rotor 6 reported lost while its estimate still carries its contribution: the residual is
    rotor 6's, not a set of its healthy neighbours' (the candidates include reported rotors)."""
    B = _B()
    u = np.full(8, U_HOVER)
    rep = np.ones(8)
    rep[5] = 0.0
    e = _loss(B, u, (6,))
    cand = np.zeros(8, np.int64)
    assert joint_total_loss_fit(B, u, np.ones(8), rep, e, R_INV2_RAW, cand, 0.0)[2] == _mask((6,))
    assert joint_set_fit(B, u, np.ones(8), rep, 0.4 * e, R_INV2, cand, 0.0)[2] == _mask((6,))


def test_joint_tests_are_silent_below_their_gate():
    B = _B()
    u = np.full(8, U_HOVER)
    e = 1e-3 * np.ones(4)
    assert joint_total_loss_fit(B, u, np.ones(8), np.ones(8), e, R_INV2_RAW, np.zeros(8, np.int64), 200.0)[2] == 0
    assert joint_set_fit(B, u, np.ones(8), np.ones(8), e, R_INV2, np.zeros(8, np.int64), 60.0)[2] == 0


@pytest.mark.parametrize("share", [0.2, 0.6, 1.0])
def test_joint_set_fit_follows_a_common_share(share):
    """On the low-passed residual a set's total loss appears as a share of its contribution
    (the filter's transient): the fit recovers the set whatever the share."""
    B = _B()
    rng = np.random.default_rng(5)
    u = U_HOVER * (1.0 + 0.05 * rng.standard_normal(8))
    e = _loss(B, u, (1, 3, 4, 6), share)
    E, J, mask, J2, mask2 = joint_set_fit(B, u, np.ones(8), np.ones(8), e, R_INV2, np.zeros(8, np.int64), 60.0)
    assert mask == _mask((1, 3, 4, 6)) and J == pytest.approx(E, rel=1e-9) and J2 < J


def test_opposite_same_spin_pairs_are_ambiguous_at_equal_commands():
    """b_1 + b_5 = b_3 + b_7: at equal commands both sets explain the residual alike, so the
    runner-up ties with the best (the detector then isolates only the rotors common to both)."""
    B = _B()
    u = np.full(8, U_HOVER)
    e = _loss(B, u, (1, 5))
    E, C, mask, C2, mask2 = joint_total_loss_fit(B, u, np.ones(8), np.ones(8), e, R_INV2_RAW,
                                                 np.zeros(8, np.int64), 0.0)
    assert {mask, mask2} == {_mask((1, 5)), _mask((3, 7))} and C2 - C < 1e-6


def _sim_flight(events, **fdi):
    sc = builtin_scenario("case1").with_(**{
        "fdi": {"kind": "kalman", **fdi}, "faults": {"events": events}, "wind.preset": "paper-indoor",
        "log_every": 0, "duration_s": 2.5, "seed": 5, "trajectory.climb_s": 1.0, "trajectory.z_des_m": -1.0})
    return simulate(sc)


def test_simultaneous_losses_are_reported_as_a_set_in_the_loop():
    """Rotors 4, 5, 7 lost at the same instant: the joint test reports the three and no other
    (the single-rotor test alone attributes the sum to rotor 5 and then to healthy neighbours)."""
    ev = [{"rotor": r, "onset_s": 1.5, "effectiveness": 0.0} for r in (4, 5, 7)]
    r = _sim_flight(ev)
    m = r.metrics
    assert m["fdi_false_alarms"] == 0, m["fdi"]
    assert [i + 1 for i, v in enumerate(r.report["w"]) if v == 0.0] == [4, 5, 7]
    assert all(e["isolated_correctly"] and e["delay_s"] <= 0.0025 for e in m["fdi"]["events"]), m["fdi"]
