"""INDI (``controller.kind = "indi"``); see :mod:`.controller`."""

from .controller import Config, Params, State, build, indi_gains, init_state, reset, step

__all__ = ["Config", "Params", "State", "build", "indi_gains", "init_state", "reset", "step"]
