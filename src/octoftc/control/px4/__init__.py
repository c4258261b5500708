"""PX4 multicopter cascade (``controller.kind = "px4"``); see :mod:`.controller`."""

from .controller import Config, Params, State, X500, build, init_state, px4_gains, px4_torque_unit, reset, rotor_max_sq, step

__all__ = ["Config", "Params", "State", "X500", "build", "init_state", "px4_gains", "px4_torque_unit", "reset",
           "rotor_max_sq", "step"]
