"""INDI (``controller.kind = "indi"``); see :mod:`.controller`."""

from .controller import Config, Params, State, build, indi_gains, init_state, step

#: out.diag[0:2] = rate set point - rate (p, q), out.diag[2:5] = p_d - p (their maxima: the metrics
#: inner_s_max, outer_s_max).
DIAG_NAMES = (("rate error", "rad/s"), ("per-axis position error", "m"))

__all__ = ["Config", "Params", "State", "build", "indi_gains", "init_state", "step"]
