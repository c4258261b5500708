"""PX4 cascade: gain scaling, attitude law, anti-windup, hover and disturbance rejection."""

import math

import numpy as np
import pytest

from baseline_harness import run
from octoftc.control import px4
from octoftc.control.px4.attitude import attitude_rate_setpoint, q_from_euler
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report

SIGMA = math.sqrt(3e-7)  # D4


def test_config_uses_px4_names_and_rejects_unknown_keys():
    c = px4.Config(MC_YAW_WEIGHT=0.5, MPC_XY_P=1.2)
    assert c.MC_ROLLRATE_P == 0.15 and c.MPC_XY_VEL_P_ACC == 1.8
    with pytest.raises(ValueError):
        px4.Config(MC_ROLLRATE_PP=0.1)


def test_torque_unit_matches_hand_formula_for_a_ring():
    # octo ring, arm l, full-scale rotor thrust T: the roll column of E^+ is -y_i / (T sum y^2),
    # so PX4's scale gives kappa = T sqrt(sum y^2 * n / 2) = T sqrt(4 l^2 * 4) = 4 T l
    v = load_vehicle("storm8")
    T = v.thrust_coeff_N_per_rpm2 * px4.rotor_max_sq(v, 2.0)
    g = px4.px4_gains(v, rule="normalised", thrust_to_weight=2.0)
    np.testing.assert_allclose(g["kappa"][:2], 4 * T * v.arm_m, rtol=1e-12)
    # yaw: entries of the yaw column are 1/(n d'), d' = T d / b, so kappa_N = n T d / b
    np.testing.assert_allclose(g["kappa"][2], 8 * T * v.torque_coeff_Nm_per_rpm2 / v.thrust_coeff_N_per_rpm2,
                               rtol=1e-12)
    np.testing.assert_allclose(g["k_rate_p"], np.array([0.15, 0.15, 0.2]) * g["kappa"], rtol=1e-12)


def test_inertia_rule_keeps_the_reference_rate_loop_poles():
    ws = [px4.px4_gains(load_vehicle(n))["omega_rate"] for n in ("storm8", "hexa", "quad-x")]
    for w in ws[1:]:
        np.testing.assert_allclose(w, ws[0], rtol=1e-12)
    ref = px4.X500
    kref = px4.px4_gains(load_vehicle("storm8"))["kappa_ref"]
    np.testing.assert_allclose(ws[0], np.array([0.15, 0.15, 0.2]) * kref / np.array(ref["inertia_kgm2"]), rtol=1e-12)


def test_attitude_law_tilt_first_and_yaw_weight():
    K = np.array([6.5, 6.5, 2.8])
    lim = np.full(3, 10.0)
    out = np.zeros(3)
    q = np.array(q_from_euler(0.0, 0.0, 0.0))
    # small pure yaw error: the yaw weight is compensated in the gain, rate = K_psi * e
    qd = np.array(q_from_euler(0.0, 0.0, 0.01))
    attitude_rate_setpoint(q, qd, K, 0.4, 0.0, lim, out)
    np.testing.assert_allclose(out, [0, 0, 2.8 * 0.01], rtol=2e-3, atol=1e-12)
    # large yaw and tilt error: with weight 0 only the tilt is corrected, along the shortest
    # path from e_z to e_z,d (a 0.2 rad roll about the demanded heading's x axis, 2.5 rad away)
    qd = np.array(q_from_euler(0.2, 0.0, 2.5))
    attitude_rate_setpoint(q, qd, K, 0.0, 0.0, lim, out)
    mag = 6.5 * 2 * math.sin(0.1)
    np.testing.assert_allclose(out, [mag * math.cos(2.5), mag * math.sin(2.5), 0.0], rtol=1e-9, atol=1e-12)
    # with the default weight the same tilt error comes with a yaw rate as well
    attitude_rate_setpoint(q, qd, K, 0.4, 0.0, lim, out)
    assert out[2] > 1.0


def test_rate_integrator_frozen_while_allocation_short_of_demand():
    v = load_vehicle("storm8")
    B = effectiveness_matrix(v)
    Bp = np.linalg.pinv(B)
    p = px4.build(px4.Config(), v, 1e-3, B)
    meas = new_measured(8)
    rep = new_report(8)
    ref = np.zeros(REF_SIZE)
    meas.x[0] = -0.2  # rolled left: the law asks for a positive roll rate, torque and integral
    integral = {}
    for short in (False, True):
        s = px4.init_state(p)
        out = new_controller_output()
        for _ in range(50):
            px4.step(p, s, 0.0, 1e-3, meas, ref, rep, out)
            # the allocator delivered the whole demand, or (short) all but the roll torque
            delivered = out.wrench * (np.array([1.0, 0.0, 1.0, 1.0]) if short else 1.0)
            meas.u_last[:] = Bp @ delivered
        integral[short] = s.rate_int[0]
    assert integral[False] > 0.0
    assert integral[True] < 0.05 * integral[False]


def test_hover_holds_with_sensor_noise():
    traj, k, s = run("px4", T=2.0, sigma=SIGMA, seed=1)
    assert k == traj.shape[0]
    assert np.max(np.linalg.norm(traj[:, 9:12], axis=1)) < 0.01
    assert np.max(np.abs(traj[:, 0:2])) < 0.01
    np.testing.assert_allclose(traj[:, 16:20], traj[:, 12:16], atol=1e-9)  # healthy: allocated = demand


def test_rejects_a_wind_step():
    # 2 m/s headwind step at t = 1 s: drag 0.6 N along +x; the velocity integrator must take
    # over the drag acceleration D_t u_w / m and bring the vehicle back
    v = load_vehicle("storm8")
    traj, k, s = run("px4", T=10.0, wind_step=[2.0, 0, 0, 0, 0, 0], t_step=1.0, sigma=SIGMA)
    e = np.linalg.norm(traj[:, 9:12], axis=1)
    assert k == traj.shape[0]
    assert 0.05 < e.max() < 0.5
    assert e[-1] < 0.3 * e.max()
    drag_acc = v.drag_translational_Nspm[0] * 2.0 / v.mass_kg
    assert -s["cs"].vel_int[0] == pytest.approx(drag_acc, rel=0.2)
    # angular step (gust rate 8 rad/s about x): the attitude returns
    traj, k, s = run("px4", T=4.0, wind_step=[0, 0, 0, 8.0, 0, 0], t_step=1.0, sigma=SIGMA)
    assert np.abs(traj[:, 0]).max() > 0.01 and abs(traj[-1, 0]) < 0.2 * np.abs(traj[:, 0]).max()


def test_same_results_with_the_jit_disabled():
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = ("import json, sys; sys.path.insert(0, %r); import baseline_harness as h\n"
            "out = {}\n"
            "for kind in ('px4', 'indi'):\n"
            "    tr, k, s = h.run(kind, T=0.15, wind_step=[2, 0, 0, 1, 0, 0], t_step=0.05, sigma=3e-7**0.5)\n"
            "    out[kind] = tr[-1, :20].tolist()\n"
            "print(json.dumps(out))\n") % str(Path(__file__).parent)
    env = dict(os.environ)
    res = {}
    for jit in ("0", "1"):
        env["NUMBA_DISABLE_JIT"] = jit
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        res[jit] = json.loads(p.stdout.strip().splitlines()[-1])
    for kind in ("px4", "indi"):
        np.testing.assert_allclose(res["1"][kind], res["0"][kind], rtol=1e-9, atol=1e-12)
