"""Primary-axis (reduced-attitude) controller: linearisation, LQR, contract, short closed loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from octoftc.control.primary_axis import Config, build, build_for, init_state, step
from octoftc.control.primary_axis.design import (controllability_rank, moment_directions,
                                                 primary_axis_lqr)
from octoftc.control.primary_axis.harness import simulate
from octoftc.errors import ConfigError, DesignError
from octoftc.plant.equilibria import analyse_hover
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import REF_SIZE, Measured, new_controller_output, new_report

CASE4 = np.array([0, 0, 0, 1, 0, 0, 1, 1.0])
CASE5 = np.array([1, 0, 0, 0, 1, 0, 0, 0.0])


@pytest.fixture(scope="module")
def storm8():
    return load_vehicle("storm8")


@pytest.mark.parametrize("vehicle,w", [("storm8", CASE4), ("storm8", CASE5), ("quad-x", np.array([1, 1, 1, 0.0])),
                                       ("quad-x", np.array([1, 0, 1, 0.0]))])
def test_linearisation_controllable_and_lqr_hurwitz(vehicle, w):
    veh = load_vehicle(vehicle)
    assert analyse_hover(veh, w, relaxed="never").hover_class == "level-spinning"
    d = primary_axis_lqr(veh, w)
    assert controllability_rank(d.A, d.B) == 4
    assert np.all(d.poles.real < -1.0)
    assert np.allclose(np.sort_complex(d.poles), np.sort_complex(np.linalg.eigvals(d.A - d.B @ d.K)))
    # Riccati residual
    R = 25.0 * np.eye(d.B.shape[1])
    Q = np.diag([1.0, 1, 400, 400])
    res = d.A.T @ d.S + d.S @ d.A - d.S @ d.B @ np.linalg.solve(R, d.B.T) @ d.S + Q
    assert np.max(np.abs(res)) < 1e-6 * np.max(np.abs(d.S))
    # the open loop of the spinning vehicle is not asymptotically stable in the axis: the
    # axis error integrates the rates (no restoring moment without control)
    assert np.max(np.linalg.eigvals(d.A).real) > -1.0


@pytest.mark.parametrize("vehicle,w", [("storm8", [0.0, 1, 0, 0, 0, 0, 0, 0]), ("storm8", [1.0, 0, 0, 0, 0, 0, 0, 0]),
                                       ("quad-x", [1.0, 0, 0, 0])])
def test_single_rotor_thrust_input_design_is_controllable_and_hurwitz(vehicle, w):
    """One rotor makes no moment at constant thrust (no moment direction), but with its thrust as
    the input the reduced attitude, the yaw rate and the height channel are controllable (rank 8,
    the monospinner's result) and the LQR closed loop is Hurwitz; the hover's wrench is its
    thrust times the column; the input's rate rows match a finite difference of the plant."""
    from octoftc.control.primary_axis.design import thrust_input_lqr
    from octoftc.plant.dynamics import state_derivative

    veh = load_vehicle(vehicle)
    w = np.array(w)
    assert moment_directions(effectiveness_matrix(veh), w).shape == (2, 0)
    assert analyse_hover(veh, w).hover_class == "relaxed"
    d = thrust_input_lqr(veh, w)
    assert d.K.shape == (1, 8) and controllability_rank(d.A, d.B) == 8
    assert np.all(d.poles.real < -0.1), d.poles
    Q = np.diag([1.0, 1, 400, 400, 0.01, 4, 4, 1])
    res = d.A.T @ d.S + d.S @ d.A - d.S @ d.B @ d.B.T @ d.S / 0.04 + Q
    assert np.max(np.abs(res)) < 1e-6 * np.max(np.abs(d.S))
    np.testing.assert_allclose(d.hover.wrench[0] * d.col, d.hover.wrench[:3], rtol=1e-9)
    # B's rate rows: the plant's rate derivatives along one more N of the rotor's thrust
    h = d.hover
    b = effectiveness_matrix(veh)[0] * w
    x = h.state()
    u0 = h.rotor_speed_rpm**2
    du = np.where(w > 0, 1.0 / b.sum(), 0.0)  # d(F_z) = 1 N
    f = [state_derivative(x, u0 + s * 1e-2 * du, veh, effectiveness=w)[6:9] for s in (1, -1)]
    np.testing.assert_allclose((f[0] - f[1]) / 2e-2, d.B[[0, 1, 4], 0], rtol=1e-4, atol=1e-6)
    assert d.B[5, 0] == pytest.approx(h.axis[2] / veh.mass_kg)


def test_pair_has_one_moment_direction_and_it_is_the_pair_axis(storm8):
    E = moment_directions(effectiveness_matrix(storm8), CASE5)
    assert E.shape == (2, 1)
    B = effectiveness_matrix(storm8)
    d = B[1:3, 0] - B[1:3, 4]  # rotor 1 up, rotor 5 down
    assert abs(abs(E[:, 0] @ d) / np.linalg.norm(d) - 1) < 1e-12
    assert moment_directions(B, CASE4).shape == (2, 2)


def test_linearisation_matches_the_plant(storm8):
    """A's rate rows against a finite difference of the public state_derivative."""
    from octoftc.plant.dynamics import state_derivative

    d = primary_axis_lqr(storm8, CASE4)
    h = d.hover
    x = h.state()
    u = h.rotor_speed_rpm**2
    for j, col in enumerate((6, 7)):
        xp, xm = x.copy(), x.copy()
        xp[col] += 1e-5
        xm[col] -= 1e-5
        num = (state_derivative(xp, u, storm8, effectiveness=CASE4)[6:8]
               - state_derivative(xm, u, storm8, effectiveness=CASE4)[6:8]) / 2e-5
        assert np.allclose(d.A[0:2, j], num, rtol=1e-5, atol=1e-6)


def test_config_and_build_errors(storm8):
    with pytest.raises(ValidationError):
        Config(q_axis=1.0, unknown=2)
    # without a named set: a table of empty slots, filled in flight from the reported sets
    table = build(Config(), storm8, 1e-3, effectiveness_matrix(storm8))
    assert table.fixed == -1 and table.ready.shape == (256,) and not table.ready.any()
    with pytest.raises(ConfigError):
        build(Config(effectiveness=[1.0, 0.0]), storm8, 1e-3, effectiveness_matrix(storm8))
    with pytest.raises(ConfigError, match="no relaxed hover"):
        build_for(Config(), storm8.replace(rotor_speed_max_rpm=5000.0), 1e-3, effectiveness_matrix(storm8), CASE5)


def test_step_at_the_equilibrium_demands_the_trim_wrench(storm8):
    cfg = Config(effectiveness=CASE4.tolist())
    P = build(cfg, storm8, 1e-3, effectiveness_matrix(storm8))
    st = init_state(P)
    d = primary_axis_lqr(storm8, CASE4)
    h = d.hover
    meas = Measured(h.state(), np.full(8, np.nan), np.zeros(8))
    meas.x[9:12] = (0.0, 0.0, -10.0)
    # the orbit velocity h.body_velocity is removed by the controller itself
    ref = np.zeros(REF_SIZE)
    ref[2] = -10.0
    out = new_controller_output()
    step(P, st, 0.0, 1e-3, meas, ref, new_report(8), out)
    assert out.wrench[0] == pytest.approx(-storm8.weight_N / math.cos(h.tilt_rad), rel=1e-9)
    assert np.allclose(out.wrench[1:3], h.wrench[1:3], atol=1e-9)
    assert out.wrench[3] == 0.0 and tuple(out.priority) == (1.0, 1.0, 1.0, 0.0)
    assert np.allclose(out.diag, 0.0, atol=1e-12)
    # the allocator's pseudo-inverse of (F_z, L, M) gives back the equilibrium's rotor speeds
    from octoftc.allocation.matrices import weighted_pinv

    u = weighted_pinv(effectiveness_matrix(storm8)[:3], CASE4) @ out.wrench[:3]
    assert np.allclose(np.sqrt(np.maximum(u, 0)), h.rotor_speed_rpm, rtol=1e-6, atol=1e-3)


@pytest.mark.parametrize("jr", [1e-4, 2e-4])
def test_case4_case5_hover_at_large_rotor_inertia(storm8, jr):
    veh = storm8.replace(rotor_inertia_kgm2=jr)
    for w in (CASE4, CASE5):
        r = simulate(veh, w, duration_s=6.0, start="rest", hold=(0.0, 0.0, 0.0), decimate=20)
        assert math.isnan(r.failed_at_s)
        pos, tilt = r.rms(3.0)
        assert pos < 0.15 and tilt < 5.0
        assert np.all(np.isfinite(r.x)) and np.max(r.tilt_deg) < 30


def test_quadx_one_rotor_lost_spins_up_and_holds(storm8):
    quad = load_vehicle("quad-x")
    r = simulate(quad, np.array([1, 1, 1, 0.0]), duration_s=6.0, start="rest", hold=(0.0, 0.0, 0.0), decimate=20)
    assert math.isnan(r.failed_at_s)
    pos, tilt = r.rms(4.0)
    assert pos < 0.15 and tilt < 5.0
    # it really spins: the yaw rate reaches the equilibrium's
    assert abs(math.degrees(r.x[-1, 8])) > 900


def test_yaw_state_linearisation_carries_the_allocators_yaw_moment(storm8):
    """5-state design: the r row of B is the yaw moment of the allocated rotor change / Izz."""
    from octoftc.allocation.matrices import weighted_pinv

    w = np.array([1, 1, 1, 0, 0, 0, 0, 0.0])  # three adjacent rotors: relaxed hover only
    d = primary_axis_lqr(storm8, w, yaw=True, Q=np.diag([1.0, 1, 400, 400, 0.01]))
    assert d.A.shape == (5, 5) and d.B.shape[0] == 5
    assert np.all(d.poles.real < 0)
    B = effectiveness_matrix(storm8)
    for j in range(d.B.shape[1]):
        du = weighted_pinv(B[:3], w) @ np.array([0.0, *d.E[:, j]])
        assert d.B[4, j] == pytest.approx((B[3] * w) @ du / storm8.inertia_kgm2[2], rel=1e-5, abs=1e-6)
    assert np.max(np.abs(d.B[4])) > 1.0  # the moment inputs do move yaw here
    assert d.A[4, 4] == pytest.approx(-storm8.drag_rotational_Nmsprad[2] / storm8.inertia_kgm2[2], rel=1e-6)


def test_relaxed_three_adjacent_rotors_hold_a_hover(storm8):
    """{1, 2, 3}: no level hover; the 16-degree relaxed hover is held (from the equilibrium)."""
    w = np.array([1, 1, 1, 0, 0, 0, 0, 0.0])
    r = simulate(storm8, w, duration_s=4.0, start="equilibrium", decimate=20)
    assert math.isnan(r.failed_at_s)
    pos, tilt = r.rms(1.0)
    assert pos < 0.1 and 10 < tilt < 25


def test_rotor_subset_flies_a_set_the_full_allocation_cannot_spin_up(storm8):
    """{1, 2, 3, 5}: over all four rotors the operating point is tilted and the spin-up from rest
    fails; with rotors = "trim" only the rotors of the level yaw-free trim are allocated."""
    from octoftc.control.primary_axis import rotor_subset

    w = np.array([1, 1, 1, 0, 1, 0, 0, 0.0])
    cfg = Config(rotors="trim")
    sub = rotor_subset(cfg, storm8, w)
    assert np.all(sub <= w) and 2 <= int((sub > 0).sum()) < 4
    P = build_for(cfg, storm8, 1e-3, effectiveness_matrix(storm8), w)
    assert np.array_equal(P.w_alloc[0], sub) and np.array_equal(P.w_design[0], w)
    r = simulate(storm8, w, cfg, duration_s=5.0, start="rest", hold=(0.0, 0.0, 0.0), decimate=20)
    assert math.isnan(r.failed_at_s)
    assert r.rms(3.0)[0] < 0.15
    assert np.all(r.u[:, sub == 0] == 0)  # the unused healthy rotors get no command
    bad = simulate(storm8, w, Config(), duration_s=5.0, start="rest", hold=(0.0, 0.0, 0.0), decimate=20)
    assert not math.isnan(bad.failed_at_s)  # the limitation this option works around


def test_schedule_auto_is_the_spin_up_only_where_a_level_trim_exists(storm8):
    """schedule = "auto": Case 4's set (a level yaw-free trim exists) gets the spin-up schedule, whose
    sigma = 0 point is that trim; the relaxed {1, 2, 3} (no level trim) gets one design about its
    relaxed hover on every schedule row, with the margin relaxed_speed_min_fraction, and its kernel
    regulates r to r_bar (sigma stays 1): a spin deficit dr changes (L, M) by exactly E K_r dr."""
    from octoftc.control.primary_axis import operating_point, scheduled_spin_up

    rel = np.array([1.0, 1, 1, 0, 0, 0, 0, 0])
    cfg = Config()
    assert scheduled_spin_up(cfg, storm8, CASE4) and not scheduled_spin_up(cfg, storm8, rel)
    assert scheduled_spin_up(Config(schedule="spin-up"), storm8, rel)
    assert not scheduled_spin_up(Config(schedule="hover"), storm8, CASE4)
    p4 = build_for(cfg, storm8, 1e-3, None, CASE4)
    assert p4.spin_up[0] and np.allclose(p4.s_bar[0, 0, [0, 1, 4]], 0.0) and abs(p4.s_bar[0, -1, 4]) > 10.0
    pr = build_for(cfg, storm8, 1e-3, None, rel)
    assert not pr.spin_up[0]
    for j in range(pr.K.shape[1]):
        np.testing.assert_array_equal(pr.K[0, j], pr.K[0, -1])
        np.testing.assert_array_equal(pr.s_bar[0, j], pr.s_bar[0, -1])
        np.testing.assert_array_equal(pr.LM_bar[0, j], pr.LM_bar[0, -1])
    h = operating_point(cfg, storm8, rel)
    share = math.sqrt(storm8.weight_N / (storm8.thrust_coeff_N_per_rpm2 * 3))
    assert h.rotor_speed_rpm[:3].min() >= cfg.relaxed_speed_min_fraction * share * (1 - 1e-6)
    np.testing.assert_allclose(pr.s_bar[0, -1], [*h.body_rate[:2], *h.axis[:2], h.body_rate[2]])
    ref = np.zeros(REF_SIZE)
    ref[2] = -10.0
    demands = []
    for dr in (0.0, -0.1 * h.body_rate[2]):
        meas = Measured(h.state(), np.full(8, np.nan), np.zeros(8))
        meas.x[9:12] = (0.0, 0.0, -10.0)
        meas.x[8] += dr
        out = new_controller_output()
        step(pr, init_state(pr), 0.0, 1e-3, meas, ref, new_report(8), out)
        demands.append(out.wrench[1:3].copy())
    np.testing.assert_allclose(demands[0], h.wrench[1:3], atol=1e-9)
    dr = -0.1 * h.body_rate[2]
    np.testing.assert_allclose(demands[1] - demands[0], -(pr.E[0, -1] @ pr.K[0, -1][:, 4]) * dr, rtol=1e-9, atol=1e-12)
    assert np.abs(demands[1] - demands[0]).max() > 1e-4


def test_with_thrust_headroom_keeps_the_largest_reserve_the_set_allows():
    """The design's operating point keeps the full headroom where a hover exists there, else the
    largest reserve within the bisection's resolution; no hover within the limit is a DesignError."""
    from octoftc.control.primary_axis import HEADROOM_BISECTIONS, with_thrust_headroom

    u_lim = 1e8
    for feasible_up_to in (0.08, 0.05, 0.031, 0.004, 0.0):  # hovers exist for u_max >= (1 - this) u_lim
        asked = []

        def solve(u_max, f=feasible_up_to, asked=asked):
            asked.append(u_max)
            if u_max < (1 - f) * u_lim * (1 - 1e-12):
                raise DesignError("no relaxed hover", field="faults", value=None)
            return u_max

        got = 1.0 - with_thrust_headroom(solve, u_lim, 0.05) / u_lim
        assert got <= feasible_up_to + 1e-12 and got <= 0.05 + 1e-12
        assert got >= min(feasible_up_to, 0.05) - 0.05 / 2 ** HEADROOM_BISECTIONS - 1e-12, (feasible_up_to, got)
        assert len(asked) == (1 if feasible_up_to >= 0.05 else 2 + HEADROOM_BISECTIONS)

    def never(u_max):
        raise DesignError("no relaxed hover", field="faults", value=None)

    with pytest.raises(DesignError):
        with_thrust_headroom(never, u_lim, 0.05)


def test_desired_attitude_points_the_primary_axis_along_n_des_nearest_the_measured_attitude():
    """R_d (from the logged phi_d, theta_d, psi_d) carries the body axis n_bar onto n_des; it is the
    measured attitude when the axis already points there, and level for a level axis pointing up."""
    from octoftc.control.primary_axis import desired_attitude
    from octoftc.plant.dynamics import dcm_body_from_earth

    rng = np.random.default_rng(3)
    R, Rd, att = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3)
    for _ in range(200):
        eul = rng.uniform([-0.8, -0.8, -np.pi], [0.8, 0.8, np.pi])
        dcm_body_from_earth(*eul, R)
        nb = rng.normal(size=3) * [0.4, 0.4, 0.0] + [0, 0, -1.0]
        nb /= np.linalg.norm(nb)
        nd = rng.normal(size=3) * [0.3, 0.3, 0.0] + [0, 0, -1.0]
        nd /= np.linalg.norm(nd)
        desired_attitude(R, nb[0], nb[1], nd, att)
        dcm_body_from_earth(*att, Rd)
        np.testing.assert_allclose(Rd.T @ nb, nd, atol=1e-12)
        # the least rotation: no closer attitude does it (the angle between R and R_d is that of the axes)
        ang = np.arccos(np.clip((np.trace(Rd @ R.T) - 1) / 2, -1, 1))
        assert ang <= np.arccos(np.clip(nd @ (R.T @ nb), -1, 1)) + 1e-9
        desired_attitude(R, nb[0], nb[1], R.T @ nb, att)  # already there: the measured attitude
        np.testing.assert_allclose(att, eul, atol=1e-9)
        desired_attitude(R, 0.0, 0.0, np.array([0.0, 0.0, -1.0]), att)  # level axis, pointing up
        np.testing.assert_allclose(att[:2], 0.0, atol=1e-12)


@pytest.mark.parametrize("bad", [True, "0.5", 1.5, 0, -0.1, float("nan"), "AUTO"])
def test_position_scale_is_auto_or_a_number_in_0_1(bad):
    from octoftc.scenarios.schema import parse_scenario

    with pytest.raises(ConfigError) as e:
        parse_scenario({"controller": {"kind": "primary-axis", "position_scale": bad}})
    assert "controller.position_scale" in str(e.value) and "(0, 1]" in str(e.value)
    for good in ("auto", 0.25, 1):
        sc = parse_scenario({"controller": {"kind": "primary-axis", "position_scale": good}})
        assert sc.controller.position_scale in ("auto", 0.25, 1.0)
