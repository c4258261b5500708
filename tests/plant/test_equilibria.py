"""Hover equilibria (issue 9): level, level-spinning and relaxed hovers are fixed points of the plant."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from octoftc.plant.dynamics import state_derivative
from octoftc.plant.equilibria import (analyse_hover, level_hover, level_spinning_hover, relaxed_hovers,
                                      steady_body_velocity)
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle


def mask(s: str) -> np.ndarray:
    return np.array([float(c) for c in s])


@pytest.fixture(scope="module")
def storm8():
    return load_vehicle("storm8")


@pytest.fixture(scope="module")
def quad():
    return load_vehicle("quad-x")


def assert_fixed_point(veh, w, x, speeds, tol_rate=1e-6):
    """Rate derivatives, body-velocity derivatives and vertical velocity ~ 0 at state x."""
    xd = state_derivative(x, np.asarray(speeds) ** 2, veh, effectiveness=w)
    assert np.max(np.abs(xd[6:9])) < tol_rate, xd[6:9]
    assert np.max(np.abs(xd[3:6])) < 1e-6, xd[3:6]  # constant body velocity (the orbit)
    assert abs(xd[11]) < 1e-9  # no climb or sink
    # the primary axis stays world-up: gravity in body axes is constant because omega is along it
    return xd


def test_level_hover_is_a_fixed_point(storm8):
    lev = level_hover(storm8)
    assert lev is not None
    assert_fixed_point(storm8, np.ones(8), lev.state(), lev.rotor_speed_rpm, 1e-9)
    assert np.allclose(lev.rotor_speed_rpm, storm8.hover_speed_rpm, rtol=1e-6)


def test_case5_level_spinning_balances_yaw_damping(storm8):
    w = mask("10001000")
    assert level_hover(storm8, w) is None
    s = level_spinning_hover(storm8, w)
    assert s is not None
    N = s.wrench[3]
    assert s.yaw_rate_radps == pytest.approx(N / storm8.drag_rotational_Nmsprad[2], rel=1e-12)
    assert abs(math.degrees(s.yaw_rate_radps)) == pytest.approx(1100.0, rel=1e-3)  # D2's choice
    assert_fixed_point(storm8, w, s.state(), s.rotor_speed_rpm, 1e-9)


def test_relaxed_hovers_are_fixed_points_of_the_plant(storm8):
    w = mask("11110000")  # a half ring: no level hover at all
    a = analyse_hover(storm8, w)
    assert a.level is None and a.spinning is None and a.hover_class == "relaxed"
    assert len(a.relaxed) >= 2
    tilts = [round(h.tilt_rad, 6) for h in a.relaxed]
    assert tilts == sorted(tilts)  # least tilt first (to 1e-6 rad: mirror images tie, then by spin)
    B = effectiveness_matrix(storm8)
    for h in a.relaxed:
        assert_fixed_point(storm8, w, h.state(), h.rotor_speed_rpm)
        assert_fixed_point(storm8, w, h.state(psi=1.3), h.rotor_speed_rpm)  # any heading
        # omega is along n, n is a unit vector, the failed rotors are off, thrust carries the weight
        assert np.allclose(h.body_rate, h.spin_radps * h.axis)
        assert np.linalg.norm(h.axis) == pytest.approx(1.0)
        assert np.all(h.rotor_speed_rpm[w == 0] == 0)
        F_z = (B * w)[0] @ h.rotor_speed_rpm**2
        assert F_z * h.axis[2] == pytest.approx(storm8.weight_N, rel=1e-7)


def test_relaxed_moment_balance_by_hand(storm8):
    """An independent statement of the balance (not the plant's code): rotor moments + J_r terms
    - omega x I omega - D_r omega = 0."""
    w = mask("11000000")
    h = relaxed_hovers(storm8, w)[0]
    B = effectiveness_matrix(storm8)
    tau = (B * w)[1:] @ h.rotor_speed_rpm**2
    I = np.diag(storm8.inertia_kgm2)
    om = h.body_rate
    Om_r = float(np.dot(storm8.spin, h.rotor_speed_rpm)) * 2 * math.pi / 60
    Jr = storm8.rotor_inertia_kgm2
    gyro = Jr * Om_r * np.array([om[1], -om[0], 0.0])
    total = tau + gyro - np.cross(om, I @ om) - np.asarray(storm8.drag_rotational_Nmsprad) * om
    assert np.max(np.abs(total)) < 1e-7
    assert h.orbit_radius_m < 0.01  # the mass centre's circle is millimetres


def test_mueller_dandrea_quadrotor_cases(quad):
    # one propeller lost (rotor 4): the level hover needs the opposite rotor 2 off and spins
    # (their "turn off the opposing propeller"); with all three running there are tilted relaxed hovers
    a1 = analyse_hover(quad, mask("1110"))
    assert a1.hover_class == "level-spinning"
    assert a1.spinning.rotor_speed_rpm[1] == pytest.approx(0.0, abs=1e-3)
    rel = relaxed_hovers(quad, mask("1110"), speed_min_fraction=0.15)
    assert rel and rel[0].rotor_speed_rpm[1] > 1000 and 0.1 < rel[0].tilt_deg < 10
    assert_fixed_point(quad, mask("1110"), rel[0].state(), rel[0].rotor_speed_rpm)
    # two opposing lost: the pair spins level about body z (n = (0, 0, -1)): M&D's two-propeller case
    a2 = analyse_hover(quad, mask("1010"))
    assert a2.hover_class == "level-spinning"
    assert a2.relaxed[0].tilt_deg < 1e-3 and abs(a2.relaxed[0].axis[2] + 1) < 1e-9
    assert np.allclose(a2.spinning.rotor_speed_rpm[[0, 2]],
                       math.sqrt(quad.weight_N / (2 * quad.thrust_coeff_N_per_rpm2)))
    # three lost: a relaxed hover exists on this airframe (single rotor, 45 deg tilt, fast spin)
    a3 = analyse_hover(quad, mask("1000"))
    assert a3.hover_class == "relaxed"
    h = a3.best_relaxed
    assert 40 < h.tilt_deg < 50 and abs(h.spin_dps) > 1000
    b = quad.thrust_coeff_N_per_rpm2
    assert b * h.rotor_speed_rpm[0] ** 2 * math.cos(h.tilt_rad) == pytest.approx(quad.weight_N, rel=1e-7)
    assert_fixed_point(quad, mask("1000"), h.state(), h.rotor_speed_rpm)


def test_none_when_the_set_cannot_lift(storm8):
    slow = storm8.replace(rotor_speed_max_rpm=5000.0)  # 2 b 5000^2 = 3.9 N < m g
    a = analyse_hover(slow, mask("10001000"))
    assert a.hover_class == "none" and a.level is None and a.spinning is None and a.relaxed == ()
    assert analyse_hover(storm8, np.zeros(8)).hover_class == "none"


def test_rotor_limit_is_respected(storm8):
    lim = storm8.replace(rotor_speed_max_rpm=10000.0)
    for h in relaxed_hovers(lim, mask("11110000")):
        assert np.all(h.rotor_speed_rpm <= 10000.0 + 1e-6)
    # the single-rotor hover needs 12 600 rpm: none within 10 000 rpm
    assert relaxed_hovers(storm8, mask("01000000"))
    assert relaxed_hovers(lim, mask("01000000")) == ()


def test_steady_velocity_is_normal_to_axis(storm8):
    n = np.array([0.2, 0.1, -math.sqrt(1 - 0.05)])
    V = steady_body_velocity(storm8, n, 20 * n, -12.0)
    assert abs(V @ n) < 1e-12


def test_trim_cli(tmp_path):
    from typer.testing import CliRunner

    from octoftc.cli import _register, app

    _register()
    r = CliRunner().invoke(app, ["trim", "--healthy", "10001000", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["sets"][0]["hover_class"] == "level-spinning"
    r = CliRunner().invoke(app, ["trim", "--healthy", "1000", "--vehicle", "quad-x"])
    assert r.exit_code == 0 and "class relaxed" in r.output and "tilt" in r.output
    r = CliRunner().invoke(app, ["trim", "--healthy", "10001000", "--effectiveness", "1.5"])
    assert r.exit_code == 2 and "--effectiveness" in r.output
    r = CliRunner().invoke(app, ["trim", "--healthy", "101", "--vehicle", "quad-x"])
    assert r.exit_code == 2


def test_classify_gives_hover_class():
    from octoftc.campaign import classify_mask

    c = classify_mask("11111111")
    assert (c.hover_class, c.relaxed_tilt_deg, c.relaxed_spin_dps) == ("level", 0.0, 0.0)
    c = classify_mask("00010011")
    assert c.hover_class == "level-spinning" and c.predicted == "hover"
    assert c.relaxed_spin_dps == pytest.approx(-1100.3, abs=0.5)
    c = classify_mask("11000000")
    assert c.predicted == "no-hover" and c.hover_class == "relaxed"
    assert 10 < c.relaxed_tilt_deg < 30
    assert classify_mask("01000000", rotor_speed_max_rpm=10000.0).hover_class == "none"


def test_a_level_trim_without_roll_pitch_margin_is_not_class_level():
    """The hexa with two adjacent rotors lost has a level trim (the two rotors next to the gap at 0),
    but it lies on the boundary of the attainable moments: margin 0, so class (a) is refused and
    the set is classed by its spinning tilted hovers; one rotor lost keeps a margin > 1 N m."""
    from octoftc.plant.vehicle import load_vehicle

    hexa = load_vehicle("hexa")
    adj = analyse_hover(hexa, np.array([0.0, 0.0, 1.0, 1.0, 1.0, 1.0]))
    assert adj.level is None and adj.level_without_margin is not None
    assert abs(adj.level_margin_Nm) < 1e-6 and adj.hover_class == "relaxed"
    assert all(h.tilt_deg > 1.0 for h in adj.relaxed)  # the unholdable level trim is not listed as relaxed
    assert_fixed_point(hexa, np.array([0.0, 0.0, 1.0, 1.0, 1.0, 1.0]), adj.level_without_margin.state(),
                       adj.level_without_margin.rotor_speed_rpm)  # still an equilibrium of the plant
    one = analyse_hover(hexa, np.array([0.0, 1.0, 1.0, 1.0, 1.0, 1.0]))
    assert one.hover_class == "level" and one.level_margin_Nm > 1.0


def test_relaxed_hovers_stay_in_place():
    """Hexa with two opposite rotors of opposite spin left: the multistart search meets tilted
    equilibria with almost no spin whose horizontal thrust drives a steady drift (orbit radius
    ~1e40 m); they are refused (ORBIT_MAX_M), so every relaxed hover listed orbits within 1 m and spins."""
    from octoftc.plant.equilibria import ORBIT_MAX_M
    from octoftc.plant.vehicle import load_vehicle

    hexa = load_vehicle("hexa")
    w = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    a = analyse_hover(hexa, w)
    assert a.relaxed, "the 17.4-deg spinning hover of docs/spinning.md"
    for h in a.relaxed:
        assert h.orbit_radius_m <= ORBIT_MAX_M and abs(h.spin_dps) > 100.0
        assert_fixed_point(hexa, w, h.state(), h.rotor_speed_rpm)


def test_spin_up_forces_tilt_exactly_on_the_relaxed_sets(storm8):
    """spin_up_tilt: rho = 0 on every storm8 set with a level hover (with or without spin) and rho > 0
    on every other set (storm8 has no set that cannot hover at all: those are the relaxed ones,
    test_classify_gives_hover_class), where the tilt bound of 60 deg comes before 10 deg of yaw."""
    from octoftc.plant.equilibria import spin_up_tilt

    counts = {"level": 0, "level-spinning": 0, "other": 0}
    for k in range(1, 256):
        m = format(k, "08b")
        cls = analyse_hover(storm8, mask(m), relaxed="never").hover_class  # no relaxed search: a or b, else none
        b = spin_up_tilt(storm8, mask(m))
        if cls in ("level", "level-spinning"):
            counts[cls] += 1
            assert b.ratio == 0.0, m
        else:
            counts["other"] += 1
            assert b.ratio > 5.0, (m, b.ratio)
            assert b.yaw_at_tilt_deg(60.0) < 10.0 and b.neglected_at_tilt(60.0) < 0.2, m
    assert counts == {"level": 97, "level-spinning": 94, "other": 64}  # docs/spinning.md section 2


def test_spin_up_bound_holds_for_any_rotor_command(storm8):
    """The bound is a property of every command u >= 0, not of one: along d, the lateral angular
    acceleration per unit yaw acceleration (of the bound's sign) is never below rho; and rho is the
    value at one of the single-rotor vertices, so it is attained."""
    from octoftc.plant.equilibria import spin_up_tilt

    w = mask("11100000")
    b = spin_up_tilt(storm8, w)
    B = effectiveness_matrix(storm8) * w
    Ixx, Iyy, Izz = storm8.inertia_kgm2
    rng = np.random.default_rng(0)
    U = rng.exponential(1e7, size=(20000, 8)) * (w > 0)
    acc = np.stack([U @ B[1] / Ixx, U @ B[2] / Iyy], axis=1) @ b.direction
    yaw = b.yaw_sign * (U @ B[3]) / Izz
    ok = yaw > 1e-9 * np.abs(U @ B[3] / Izz).max()
    assert ok.sum() > 1000
    assert np.all(acc[ok] >= b.ratio * yaw[ok] * (1 - 1e-9))
    a = np.stack([B[1] / Ixx, B[2] / Iyy]).T @ b.direction
    n = b.yaw_sign * B[3] / Izz
    sel = (w > 0) & (n > 0)
    assert np.min(a[sel] / n[sel]) == pytest.approx(b.ratio, rel=1e-12)


def test_holds_level_counts_a_trim_without_margin_as_not_held():
    """holds_level: class (a) or (b). A hexarotor with two adjacent rotors lost has a level trim (even a
    yaw-holding one: hover_trim on all four rows is feasible) but no roll/pitch margin, so it holds no
    level hover; the trim-aware mode rule then gives up yaw, and initial.state = "auto" starts it in its
    relaxed hover. storm8's level and level-spinning sets hold one, its relaxed sets do not."""
    from octoftc.allocation.modes import MODE_FULL, MODE_NO_YAW
    from octoftc.plant.equilibria import holds_level
    from octoftc.plant.geometry import effectiveness_matrix, hover_trim
    from octoftc.sim.engine import prepare, trim_aware_mode
    from octoftc.scenarios.builtin import builtin_scenario

    storm8 = load_vehicle("storm8")
    assert holds_level(storm8, np.ones(8)) and holds_level(storm8, np.array([1.0, 0, 0, 0, 1, 0, 0, 0]))
    assert not holds_level(storm8, np.array([1.0, 1, 1, 0, 0, 0, 0, 0]))
    hexa = load_vehicle("hexa")
    w = np.array([0.0, 0, 1, 1, 1, 1])
    B = effectiveness_matrix(hexa)
    assert hover_trim(B, hexa.weight_N, w, (0, 1, 2, 3), hexa.rotor_speed_sq_max)[0]
    assert not holds_level(hexa, w) and holds_level(hexa, np.array([0.0, 1, 1, 1, 1, 1]))
    assert trim_aware_mode(B, w, hexa.weight_N, np.inf) == MODE_NO_YAW
    assert trim_aware_mode(B, np.array([0.0, 1, 1, 1, 1, 1]), hexa.weight_N, np.inf) == MODE_FULL
    assert prepare(builtin_scenario("hexa-2adj").with_(**{"initial.state": "auto"})).start == "relaxed-hover"
    assert prepare(builtin_scenario("hexa-2adj").with_(**{"initial.state": "auto", "faults.effectiveness":
                                                          [0.0, 1, 1, 1, 1, 1]})).start == "level"
