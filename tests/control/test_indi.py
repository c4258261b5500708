"""INDI: the increment law on a known linear plant, gain design, hover and disturbances."""


import numpy as np
import pytest

from baseline_scenarios import fly as _fly
from baseline_scenarios import hover
from baseline_scenarios import position_error as _position_error
from octoftc.control import indi
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report


def test_one_step_achieves_the_commanded_angular_acceleration():
    # linear plant Omega-dot = G u + d with G = I^-1 B_mom W (known to INDI) and an unknown d
    v = load_vehicle("storm8")
    B = effectiveness_matrix(v)
    w = np.array([1, 1, 0.6, 1, 1, 0.0, 1, 1])
    I = np.asarray(v.inertia_kgm2)
    G = (B[1:] * w) / I[:, None]
    d = np.array([3.0, -2.0, 0.7])  # rad/s^2, not known to the controller
    p = indi.build(indi.Config(), v, 1e-3, B)
    s = indi.init_state(p)
    rng = np.random.default_rng(0)
    u0 = 2.0e7 * (1 + 0.1 * rng.standard_normal(8)) * (w > 0)
    om_dot0 = G @ u0 + d
    meas = new_measured(8)
    rep = new_report(8)
    rep.w[:] = w
    meas.x[6:9] = [0.1, -0.05, 0.02]
    meas.x[0] = 0.05
    meas.u_last[:] = u0
    # filters settled on the current actuator state and on a gyro ramping at om_dot0
    s.u_act[:] = u0
    s.u_f[:] = u0
    c = 2 * p.zeta * p.wn
    s.om_f[:] = meas.x[6:9] - c * om_dot0 / p.wn**2
    s.om_fd[:] = om_dot0
    s.started[0] = 1
    out = new_controller_output()
    indi.step(p, s, 0.0, 1e-3, meas, np.zeros(REF_SIZE), rep, out)
    np.testing.assert_allclose(s.om_fd, om_dot0, rtol=1e-12)  # the filter state stayed on the ramp
    # an exact allocator: u1 = (B W)^+ wrench
    u1 = np.linalg.pinv(B * w) @ out.wrench
    om_dot1 = G @ u1 + d
    np.testing.assert_allclose(om_dot1, s.nu, rtol=1e-9, atol=1e-9)
    assert np.linalg.norm(s.nu - om_dot0) > 1.0  # a real change was commanded


def test_gain_design_gives_the_designed_damping():
    g = indi.indi_gains(filter_cutoff_hz=20.0, zeta_att=0.8, rate_ratio=6.0)
    kr, ka = g["K_rate"][0], g["K_att"][0]
    roots = np.roots([1.0, kr, kr * ka])  # attitude loop: s^2 + K_rate s + K_rate K_att
    assert np.all(roots.real < 0)
    wn = abs(roots[0])
    assert -roots[0].real / wn == pytest.approx(0.8, rel=1e-9)
    assert wn == pytest.approx(g["omega_att"], rel=1e-9)
    assert g["omega_filter"] / kr == pytest.approx(6.0)
    rp = np.roots([1.0, g["K_pos_d"][0], g["K_pos_p"][0]])
    assert np.all(rp.real < 0) and abs(rp[0]) == pytest.approx(g["omega_att"] / 5.0)
    with pytest.raises(ValueError, match="rate_ratio"):
        indi.indi_gains(rate_ratio=0.5)


def test_config_rejects_unknown_keys():
    with pytest.raises(ValueError):
        indi.Config(filter_cutof_hz=10.0)


def test_hover_holds_with_sensor_noise():
    """storm8 in hover at the origin, D4 noise, still air: position within 1 cm, roll and pitch within
    0.01 rad, and the allocated wrench B W u is the demand (WLS meets a feasible demand). Measured
    through the real loop (seed 2): 0.21 mm, 0.64 mrad, unallocated wrench <= 6e-11 N."""
    res, _ = _fly(hover("indi", 2.0, seed=2))
    assert res.completed
    assert np.max(_position_error(res)) < 0.01
    assert np.max(np.abs(np.column_stack([res.channel("phi"), res.channel("theta")]))) < 0.01
    demand = np.column_stack([res.channel(c) for c in ("Fz_demand", "L_demand", "M_demand", "N_demand")])
    unalloc = np.column_stack([res.channel(c) for c in ("Fz_unallocated", "L_unallocated", "M_unallocated",
                                                        "N_unallocated")])
    np.testing.assert_allclose(demand - unalloc, demand, rtol=1e-5, atol=1e-6)


def test_rejects_a_wind_step_and_a_gust_moment():
    """A 2 m/s headwind step at t = 1 s ([disturbance], wind off): INDI's incremental thrust vector
    cancels the drag (the error stays millimetric and returns); then a gust rate step of 8 rad/s
    about x: the attitude returns. Measured through the real loop: largest error 12.8 mm at 1.4 s,
    below 0.3 of it from 1.9 s and 0.05 of it from 2.7 s, 0.073 mm at 5 s; roll 4.4 mrad at most,
    0.002 of it at 3 s. The harness's thresholds hold unchanged."""
    res, _ = _fly(hover("indi", 5.0, wind_step=[2.0, 0.0, 0.0], onset_s=1.0))
    e = _position_error(res)
    assert res.completed
    assert 0.002 < e.max() < 0.1
    assert e[-1] < 0.05 * e.max()
    res, _ = _fly(hover("indi", 3.0, gust_step=[8.0, 0.0, 0.0], onset_s=1.0))
    phi = res.channel("phi")
    assert res.completed
    assert np.abs(phi).max() > 1e-3 and abs(phi[-1]) < 0.1 * np.abs(phi).max()


def test_actuator_state_from_esc_telemetry_when_available():
    v = load_vehicle("storm8")
    B = effectiveness_matrix(v)
    p = indi.build(indi.Config(), v, 1e-3, B)
    s = indi.init_state(p)
    meas = new_measured(8)
    meas.u_last[:] = 1.0e7
    meas.rotor_rpm[:] = np.nan
    meas.rotor_rpm[2] = 5000.0
    indi.step(p, s, 0.0, 1e-3, meas, np.zeros(REF_SIZE), new_report(8), new_controller_output())
    assert s.u_act[2] == 5000.0**2
    np.testing.assert_array_equal(np.delete(s.u_act, 2), 1.0e7)

