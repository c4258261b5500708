"""PX4 multicopter cascade (``controller.kind = "px4"``); see :mod:`.controller`."""

from .controller import (X500, Config, Params, State, build, init_state, px4_gains, px4_torque_unit,
                         rotor_max_sq, step)

#: out.diag[0:2] = rate set point - rate (p, q), out.diag[2:5] = p_d - p (their maxima: the metrics
#: inner_s_max, outer_s_max).
DIAG_NAMES = (("rate error", "rad/s"), ("per-axis position error", "m"))

__all__ = ["Config", "Params", "State", "X500", "build", "init_state", "px4_gains", "px4_torque_unit",
           "rotor_max_sq", "step"]
