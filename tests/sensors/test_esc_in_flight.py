"""A propeller loss in flight as the motor shows it (docs/model.md section 7.1): with a
closed-loop rpm ESC the speed holds and the current drops; with an open-loop (duty) ESC the
unloaded motor speeds up. The report is withheld (oracle 100 s late), so the allocator keeps
commanding the rotor (the controller raises its command, to 5707 rpm 0.3 s after the loss):
what differs between the two flights is the ESC alone."""

import numpy as np
import pytest

import octoftc
from octoftc.plant.motor import Motor
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import Simulator


def flight(esc):
    v = octoftc.load_vehicle("storm8-real")
    sc = builtin_scenario("storm8-real").with_(**{
        "trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0, "trajectory.z_des_m": 0.0,
        "trajectory.ramp_s": 0.0, "after_s": 0.0, "duration_s": 6.0, "wind.enabled": False,
        "telemetry.noise_rpm": 0.0, "telemetry.current_noise_A": 0.0, "telemetry.delay_s": 0.0,
        "faults.events": [{"rotor": 3, "onset_s": 4.0, "effectiveness": 0.0}],
        "fdi": {"kind": "oracle", "delay_s": 100.0}})
    sim = Simulator(sc.with_(vehicle=v.replace(motor=Motor(**{**v.motor.__dict__, "esc": esc}))))
    sim.advance(3990)
    ls = sim.context.ls
    before = (sim.rotor_speeds_rpm.copy(), ls.meas.current.copy(), ls.meas.rotor_rpm.copy(), np.sqrt(ls.u))
    sim.advance(300)  # 10 motor time constants after the loss
    after = (sim.rotor_speeds_rpm.copy(), ls.meas.current.copy(), ls.meas.rotor_rpm.copy(), np.sqrt(ls.u))
    return before, after


def test_rpm_esc_holds_speed_and_the_current_drops():
    (s0, i0, t0, c0), (s1, i1, t1, c1) = flight("rpm")
    # speed = command (30-ms lag)
    assert s0[2] == pytest.approx(c0[2], rel=0.02) and s1[2] == pytest.approx(c1[2], rel=0.02)
    assert i0[2] == pytest.approx(3.62, abs=0.15)  # hover current (docs/model.md 7.1)
    assert i1[2] == pytest.approx(0.30, abs=1e-9)  # i_0: the propeller is gone
    assert np.delete(i1, 2).mean() > i0.mean()  # the others carry the load (4.55 A against 3.62 A)
    np.testing.assert_allclose(t1, s1, rtol=1e-3)  # telemetry (no noise, no delay): the speed, one step old


def test_duty_esc_speeds_the_unloaded_motor_up():
    (s0, i0, _, c0), (s1, i1, _, c1) = flight("duty")
    assert s0[2] == pytest.approx(c0[2], rel=0.02)  # healthy: the duty gives the commanded speed (30-ms lag)
    M = octoftc.plant.motor.motor_params(octoftc.load_vehicle("storm8-real"))
    from octoftc.plant.motor import duty_voltage, steady_speed_rpm

    nl = steady_speed_rpm(M, duty_voltage(M, c1[2]), 0.0)  # the no-load speed of its voltage
    assert s1[2] == pytest.approx(nl, rel=0.02)
    assert s1[2] > 1.05 * c1[2]  # about +8 % at hover
    assert i1[2] == pytest.approx(0.30, abs=1e-9)
