"""INDI: the increment law on a known linear plant, gain design, hover and disturbances."""

import math

import numpy as np
import pytest

from baseline_harness import run
from octoftc.allocation import seqdesat, wls
from octoftc.control import indi, px4
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report

SIGMA = math.sqrt(3e-7)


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
    traj, k, s = run("indi", T=2.0, sigma=SIGMA, seed=2)
    assert k == traj.shape[0]
    assert np.max(np.linalg.norm(traj[:, 9:12], axis=1)) < 0.01
    assert np.max(np.abs(traj[:, 0:2])) < 0.01
    np.testing.assert_allclose(traj[:, 16:20], traj[:, 12:16], rtol=1e-5, atol=1e-6)


def test_rejects_a_wind_step_and_a_gust_moment():
    traj, k, s = run("indi", T=5.0, wind_step=[2.0, 0, 0, 0, 0, 0], t_step=1.0, sigma=SIGMA)
    e = np.linalg.norm(traj[:, 9:12], axis=1)
    assert k == traj.shape[0]
    assert 0.002 < e.max() < 0.1
    assert e[-1] < 0.05 * e.max()
    traj, k, s = run("indi", T=3.0, wind_step=[0, 0, 0, 8.0, 0, 0], t_step=1.0, sigma=SIGMA)
    assert np.abs(traj[:, 0]).max() > 1e-3 and abs(traj[-1, 0]) < 0.1 * np.abs(traj[:, 0]).max()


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


def test_reset_kernels_restore_the_initial_state():
    for kind, ctrl, alloc in (("px4", px4, seqdesat), ("indi", indi, wls)):
        _, _, s = run(kind, T=0.2, wind_step=[1, 0, 0, 1, 0, 0], t_step=0.05)
        ctrl.reset(s["cp"], s["cs"])
        alloc.reset(s["ap"], s["ast"])
        fresh_c = ctrl.init_state(s["cp"])
        for a, b in zip(s["cs"], fresh_c):
            np.testing.assert_array_equal(a, b)
        assert s["ast"].n_recompute[0] == 0 and np.all(s["ast"].allocated == 0)
