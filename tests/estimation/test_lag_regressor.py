"""The lag-aware regressor (issue 22; estimation/residual.py ``lag_input``): with a motor lag the
kalman detector regresses on the speeds the plant's own lag model says acted, not on the
commands, and estimates a partial loss without bias."""

import numpy as np
import pytest

import octoftc
from octoftc.estimation.residual import build_front, init_front, lag_input
from octoftc.plant.dynamics import motor_lag_step, plant_params
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import simulate


def test_without_lag_the_regressor_is_the_commands():
    P = plant_params(octoftc.load_vehicle("storm8"))
    fp = build_front(P, 0.001, 0.01)
    fs = init_front(fp)
    u = np.full(8, 4368.0 ** 2)
    assert fp.lag == 0.0 and lag_input(fp, fs, u) is u


def test_lag_model_is_the_plants_motor_lag():
    """Random commands through the plant's motor_lag_step and through lag_input: the input the
    plant applied over step k (its speed at the step's start, squared) is what the detector's
    model gives one step later, when it is told the command of step k."""
    P = plant_params(octoftc.load_vehicle("storm8").replace(motor_time_constant_s=0.03))
    fp = build_front(P, 0.001, 0.01)
    fs = init_front(fp)
    assert fp.lag == pytest.approx(np.exp(-0.001 / 0.03))
    rng = np.random.default_rng(3)
    u0 = np.full(8, 4368.0 ** 2)
    speed = np.sqrt(u0)  # the plant's motors at the start
    lag_input(fp, fs, u0)  # the detector's first call: its model starts at the first command
    fs.started[0] = 1  # (front_step sets this on its first call)
    app = np.zeros(8)
    for _ in range(500):
        c = rng.uniform(3000.0, 7000.0, 8) ** 2
        motor_lag_step(speed, c, P.motor_tau, 0.001, app)
        np.testing.assert_allclose(lag_input(fp, fs, c), app, rtol=1e-12)
    np.testing.assert_allclose(fs.om_hat, speed, rtol=1e-12)


def test_partial_loss_with_a_30ms_lag_is_estimated_without_bias():
    """Rotor 2 to 0.5 at 15 s, storm8 with a 30-ms motor lag, kalman, paper-indoor wind and noise.
    Before the lag-aware regressor: reported as a total loss (effectiveness RMS error 0.50) with a
    false alarm; now: w_hat 0.510, RMS error 0.02, no false alarm (docs/model.md section 7.9).
    The single-rotor tests only (``total_joint = false``): the joint tests over sets of rotors are not
    yet robust to a motor lag (docs/fdi.md, kalman, "Simultaneous total losses")."""
    v = octoftc.load_vehicle("storm8").replace(motor_time_constant_s=0.03)
    sc = builtin_scenario("case1").with_(duration_s=25.0, fdi={"kind": "kalman", "total_joint": False}, vehicle=v,
                                         **{"faults.events": [{"rotor": 2, "onset_s": 15.0, "effectiveness": 0.5}]})
    r = simulate(sc)
    assert r.completed
    m = r.metrics
    assert m["fdi_false_alarms"] == 0
    (ev,) = m["fdi"]["events"]
    assert ev["rotor"] == 2 and ev["isolated_correctly"] and ev["delay_s"] <= 0.05
    assert ev["effectiveness_rms_error"] <= 0.05
    t = r.channel("t")
    assert abs(r.channel("fdi_w_hat2")[t >= 17.0].mean() - 0.5) < 0.05
