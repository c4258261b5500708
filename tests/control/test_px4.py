"""PX4 cascade: gain scaling, attitude law, anti-windup, hover and disturbance rejection."""

import math

import numpy as np
import pytest

from baseline_scenarios import fly as _fly
from baseline_scenarios import hover
from baseline_scenarios import position_error as _position_error
from octoftc.control import px4
from octoftc.control.px4.attitude import attitude_rate_setpoint, q_from_euler
from octoftc.plant.geometry import effectiveness_matrix
from octoftc.plant.vehicle import load_vehicle
from octoftc.sim import records as R
from octoftc.sim.contracts import REF_SIZE, new_controller_output, new_measured, new_report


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
    """storm8 in hover at the origin, D4 noise, still air: position within 1 cm, roll and pitch within
    0.01 rad, and (healthy, exact report) the allocated wrench B W u is the demand. Measured through
    the real loop (seed 1): 0.10 mm, 0.13 mrad, unallocated wrench <= 4e-15 N."""
    res, _ = _fly(hover("px4", 2.0, seed=1))
    assert res.completed
    assert np.max(_position_error(res)) < 0.01
    assert np.max(np.abs(np.column_stack([res.channel("phi"), res.channel("theta")]))) < 0.01
    unalloc = np.column_stack([res.channel(c) for c in ("Fz_unallocated", "L_unallocated", "M_unallocated",
                                                        "N_unallocated")])
    np.testing.assert_allclose(unalloc, 0.0, atol=1e-9)  # healthy: allocated = demand


def test_rejects_a_wind_step():
    """A 2 m/s headwind step at t = 1 s ([disturbance], wind off): drag 0.6 N along +x; the velocity
    integrator must take over the drag acceleration D_t u_w / m and bring the vehicle back. Then an
    angular step (gust rate 8 rad/s about x): the attitude returns. Measured through the real loop:
    largest error 0.234 m at 3.3 s, 0.048 m (0.20 of it) at 10 s, below 0.3 of it from 8.1 s;
    -vel_int_x = 0.433 m/s^2 against D_t u_w / m = 0.494 (-12 %); roll 0.039 rad at most, 0.058
    of it at 4 s. The harness's thresholds hold unchanged (storm8 has no motor lag and no speed
    limit, and the envelope is not reached)."""
    v = load_vehicle("storm8")
    res, sim = _fly(hover("px4", 10.0, wind_step=[2.0, 0.0, 0.0], onset_s=1.0))
    e = _position_error(res)
    assert res.completed
    assert 0.05 < e.max() < 0.5
    assert e[-1] < 0.3 * e.max()
    drag_acc = v.drag_translational_Nspm[0] * 2.0 / v.mass_kg
    assert -sim.context.cs.vel_int[0] == pytest.approx(drag_acc, rel=0.2)
    res, _ = _fly(hover("px4", 4.0, gust_step=[8.0, 0.0, 0.0], onset_s=1.0))
    phi = res.channel("phi")
    assert res.completed
    assert np.abs(phi).max() > 0.01 and abs(phi[-1]) < 0.2 * np.abs(phi).max()


def test_same_results_with_the_jit_disabled():
    """Both baselines through the real loop with a [disturbance] step (wind and gust rate at 0.05 s)
    and D4 noise: the compiled and the uncompiled (NUMBA_DISABLE_JIT=1) flights agree."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = ("import json, sys; sys.path.insert(0, %r)\n"
            "from baseline_scenarios import hover\n"
            "from octoftc.sim.engine import simulate\n"
            "out = {}\n"
            "for kind in ('px4', 'indi'):\n"
            "    r = simulate(hover(kind, 0.15, wind_step=[2, 0, 0], gust_step=[1, 0, 0], onset_s=0.05))\n"
            "    out[kind] = r.log[-1].tolist()\n"
            "print(json.dumps(out))\n") % str(Path(__file__).parent)
    env = dict(os.environ)
    res = {}
    for jit in ("0", "1"):
        env["NUMBA_DISABLE_JIT"] = jit
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        res[jit] = json.loads(p.stdout.strip().splitlines()[-1])
    for kind in ("px4", "indi"):
        np.testing.assert_allclose(res["1"][kind], res["0"][kind], rtol=1e-9, atol=1e-12)
        assert res["0"][kind][R.LOG_WIND] == 2.0  # the step was flown
