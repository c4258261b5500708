"""The hexa preset with one or two rotors lost (issue 9, "Other airframes"; docs/spinning.md):
the built-ins, the trim analysis (fixed points, the symmetry of the one-lost sets, the moment
margins that separate the sets that fly from those that do not) and short closed loops."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from octoftc.analysis.report import spin_section
from octoftc.plant.dynamics import state_derivative
from octoftc.plant.equilibria import analyse_hover
from octoftc.plant.geometry import effectiveness_matrix, moment_margins
from octoftc.plant.vehicle import load_vehicle
from octoftc.scenarios.builtin import HEXA, RELAXED, builtin_names, builtin_scenario
from octoftc.sim.engine import simulate


@pytest.fixture(scope="module")
def hexa():
    return load_vehicle("hexa")


def lost(n, *rotors):
    return np.array([0.0 if i + 1 in rotors else 1.0 for i in range(n)])


def test_builtins_list_the_hexa_scenarios():
    for name in ("hexa-1lost", "hexa-2opp", "hexa-2meta", "hexa-2adj"):
        assert name in builtin_names() and (name in HEXA) != (name in RELAXED)
        sc = builtin_scenario(name)
        assert sc.vehicle == "hexa" and sc.wind.enabled and sc.noise.enabled and sc.duration_s == 65.0
        # the level sets fly the yaw-holding SMC; the adjacent pair gives up yaw from its relaxed hover
        assert sc.controller.kind == ("primary-axis" if name == "hexa-2adj" else "smc")
        assert sc.initial.state == ("relaxed-hover" if name == "hexa-2adj" else "level")
        assert int(np.sum(np.asarray(sc.faults.effectiveness) == 0.0)) == (1 if name == "hexa-1lost" else 2)


def test_hexa_1lost_trim_is_a_fixed_point_and_the_six_are_equivalent(hexa):
    """The level hover of hexa-1lost is a fixed point of the plant; all six one-lost sets have the
    same level trim (the same rotor speeds, permuted): the ring's symmetry, checked by the analysis."""
    w = np.asarray(builtin_scenario("hexa-1lost").faults.effectiveness)
    an = analyse_hover(hexa, w, relaxed="never")
    assert an.hover_class == "level"
    xd = state_derivative(an.level.state(), an.level.rotor_speed_rpm ** 2, hexa, effectiveness=w)
    assert np.max(np.abs(xd)) < 1e-9, xd
    ref = np.sort(an.level.rotor_speed_rpm)
    for i in range(1, 7):
        other = analyse_hover(hexa, lost(6, i), relaxed="never")
        assert other.hover_class == "level"
        np.testing.assert_allclose(np.sort(other.level.rotor_speed_rpm), ref, rtol=1e-6, atol=1e-3)
        assert other.level.rotor_speed_rpm[i - 1] == 0.0


def test_margins_separate_adjacent_pairs(hexa):
    """Every one- and two-lost set holds a level hover, but only the adjacent pairs have no roll/pitch
    margin (their healthy rotors lie in a half plane); the PNPNPN yaw margin is 0 with any loss."""
    B = effectiveness_matrix(hexa)
    assert moment_margins(B, np.ones(6), hexa.weight_N)[1] > 0.1  # healthy: yaw both ways
    for k in (1, 2):
        for rot in itertools.combinations(range(1, 7), k):
            lm, n = moment_margins(B, lost(6, *rot), hexa.weight_N)
            adjacent = k == 2 and (rot[1] - rot[0]) % 6 in (1, 5)
            assert (abs(lm) < 1e-9) if adjacent else (lm > 1.0), (rot, lm)
            assert abs(n) < 1e-9, (rot, n)


def test_hexa_1lost_short_closed_loop_stays_bounded():
    """Hover hold at the start point, rotor 1 lost at t = 0, gusts and noise."""
    hold = {"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0, "trajectory.z_des_m": 0.0,
            "trajectory.ramp_s": 0.0}
    res = simulate(builtin_scenario("hexa-1lost").with_(duration_s=5.0, after_s=2.0, **hold))
    assert res.completed, res.failure
    tilt = np.degrees(np.arccos(np.cos(res.channel("phi")) * np.cos(res.channel("theta"))))
    assert tilt.max() < 10.0 and np.all(np.isfinite(res.log))
    assert res.metrics["position_max_error_m"] < 0.1
    assert np.max(np.abs(res.channel("r"))) < np.radians(30.0)  # yaw held (level class, smc)


def test_hexa_2adj_needs_its_relaxed_hover_and_the_report_shows_the_hexa_rows():
    """Two adjacent rotors lost: the yaw-holding SMC from a level start leaves the bounds within seconds
    (no pitch margin at the level trim); the built-in, the primary-axis controller from its relaxed hover,
    flies within 0.15 m (in the climb) and 5 deg of its start's tilt. The report's section lists the hexa built-ins with
    class, spin and tilt, and marks the failure."""
    short = {"duration_s": 12.0, "after_s": 2.0}
    sc = builtin_scenario("hexa-2adj")
    bad = simulate(sc.with_(**short, **{"controller": {"kind": "smc"}, "initial.state": "level",
                                        "modes.select": "rank"}))
    assert not bad.completed
    good = simulate(sc.with_(**short))
    assert good.completed, good.failure
    assert good.metrics["start"] == "relaxed-hover" and good.metrics["position_rms_error_m"] < 0.15
    text = "\n".join(spin_section({"hexa-2opp": simulate(builtin_scenario("hexa-2opp").with_(**short)).metrics,
                                   "hexa-2adj": good.metrics}))
    row_opp = next(r for r in text.splitlines() if r.startswith("| hexa-2opp"))
    row_adj = next(r for r in text.splitlines() if r.startswith("| hexa-2adj"))
    assert "| hexa, " in row_opp and "| level | +0 | 0.00 |" in row_opp and row_opp.endswith("| met |")
    assert "| relaxed |" in row_adj and row_adj.endswith("| met |")
    text = "\n".join(spin_section({"hexa-2adj": bad.metrics}))
    row_bad = next(r for r in text.splitlines() if r.startswith("| hexa-2adj"))
    assert row_bad.endswith("**not met** |") and "| no (" in row_bad
