"""Motor electrical model and ESC modes (octoftc.plant.motor, docs/model.md section 7.1)."""

import math

import numpy as np
import pytest

import octoftc
from octoftc.plant.motor import (current_A, currents, duty_target_sq, duty_voltage, motor_params,
                                 steady_speed_rpm)


@pytest.fixture(scope="module")
def real():
    return octoftc.load_vehicle("storm8-real")


def test_current_is_torque_over_kt_plus_i0(real):
    M = motor_params(real)
    om = real.hover_speed_rpm
    Q = real.torque_coeff_Nm_per_rpm2 * om ** 2  # the plant's drag torque d Omega^2 [N m]
    kt = 60.0 / (2 * math.pi * real.motor.kv_rpm_per_V)
    assert current_A(M, om, 1.0) == pytest.approx(Q / kt + real.motor.no_load_current_A, rel=1e-12)
    assert current_A(M, om, 1.0) == pytest.approx(3.6206, abs=1e-4)  # docs/model.md section 7.1
    assert current_A(M, 0.0, 1.0) == 0.0  # a stopped motor draws nothing


def test_propeller_loss_in_rpm_mode_keeps_speed_and_drops_current(real):
    """Closed-loop rpm ESC: the speed is the command; the current follows the load w d Omega^2."""
    M = motor_params(real)
    om = real.hover_speed_rpm
    i_h = current_A(M, om, 1.0)
    for w, expect in ((0.5, 0.5 * (i_h - 0.3) + 0.3), (0.0, 0.3)):
        assert current_A(M, om, w) == pytest.approx(expect, rel=1e-12)
    assert current_A(M, om, 0.0) < 0.1 * i_h


def test_duty_mode_healthy_rotor_turns_at_command_and_unloaded_speeds_up(real):
    M = motor_params(real.replace(motor=real.motor.__class__(**{**real.motor.__dict__, "esc": "duty"})))
    assert M.open_loop
    for om in (2000.0, 4368.0, 8000.0):
        V = duty_voltage(M, om)
        assert steady_speed_rpm(M, V, 1.0) == pytest.approx(om, rel=1e-12)
        # the unloaded motor goes to the no-load speed (V - R i0) / k_e
        assert steady_speed_rpm(M, V, 0.0) == pytest.approx((V - M.R * M.i0) / M.ke, rel=1e-12)
        assert steady_speed_rpm(M, V, 0.0) > om
        assert om < steady_speed_rpm(M, V, 0.5) < steady_speed_rpm(M, V, 0.0)
    V = duty_voltage(M, real.hover_speed_rpm)
    assert steady_speed_rpm(M, V, 0.0) == pytest.approx(4725.4, abs=0.1)  # +8.2 % at hover
    u = np.full(8, real.hover_speed_rpm ** 2)
    w = np.ones(8)
    w[2] = 0.0
    out = np.zeros(8)
    duty_target_sq(M, u, w, np.zeros(8, np.int64), out)
    assert np.sqrt(out[2]) == pytest.approx(4725.4, abs=0.1)
    np.testing.assert_allclose(np.sqrt(np.delete(out, 2)), real.hover_speed_rpm, rtol=1e-12)
    duty_target_sq(M, u, w, np.ones(8, np.int64), out)  # a motor fault is not a load change
    np.testing.assert_allclose(np.sqrt(out), real.hover_speed_rpm, rtol=1e-12)
    i = np.zeros(8)
    currents(M, np.sqrt(out), w, i)
    assert i[2] == pytest.approx(0.3) and i[0] == pytest.approx(3.6206, abs=1e-4)


def test_bad_motor_field_names_it():
    from octoftc.errors import ConfigError

    v = octoftc.load_vehicle("storm8-real")
    data = {k: getattr(v, k) for k in v.__dataclass_fields__}
    for bad, field in (({"kv_rpm_per_V": -1.0}, "kv_rpm_per_V"), ({"esc": "pwm"}, "esc"),
                       ({"battery_V": True}, "battery_V"), ({"volts": 3.0}, "volts")):
        m = {**v.motor.__dict__, **bad}
        with pytest.raises(ConfigError) as e:
            octoftc.plant.vehicle.make_vehicle({**data, "motor": m})
        assert field in str(e.value)
