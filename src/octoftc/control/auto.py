"""Controller kind ``auto``: the SMC while the fault report's mode is ``full``, the primary-axis
(yaw-free) controller otherwise -- the switch is made in flight, on the report (docs/spinning.md).

Both controllers are built before the flight: the SMC as kind ``smc`` builds it, the primary-axis
design (a relaxed-hover search and Riccati equations, 1-3 s of Python) for the set the run's
FDI will report once every fault has developed (:func:`octoftc.sim.engine.expected_effectiveness`;
the oracle's final report). The kernel only chooses which of the two steps to call::

    report.mode == MODE_FULL          -> _smc.step           (yaw held, Table 1)
    otherwise, and a design exists    -> primary_axis.step  (yaw free; spin-up from the state at
                                         the switch: the schedule starts at sigma = r / r_bar)

If the expected set has no primary-axis design (it is flown in full mode, or no relaxed hover
exists for it: :class:`octoftc.errors.DesignError`), ``Params.pa_ready`` is False and the SMC
flies in every mode. The allocator follows the report's mode (``joint``): in no-yaw and
roll-only mode it maps (F_z, L, M) only, which is what the primary-axis controller demands.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._numba import inline_kernel, kernel
from ..allocation.modes import MODE_FULL, control_mode
from ..errors import DesignError
from ..scenarios.stage_config import StageConfig
from . import primary_axis as _pa
from . import smc as _smc

#: The conformance suite hovers this kind on a healthy vehicle (the SMC flies it).
CONFORMANCE_SET = None

#: out.diag is the SMC's while it flies, the primary-axis controller's after the switch.
DIAG_NAMES = tuple((f"{a[0]} / {b[0]}", f"{a[1]} / {b[1] or '-'}") for a, b in zip(_smc.DIAG_NAMES, _pa.DIAG_NAMES))


class Config(StageConfig):
    """``[controller] kind = "auto"``: ``[controller.smc]`` and ``[controller.primary_axis]`` tables."""

    kind: Literal["auto"] = "auto"
    smc: _smc.Config = Field(default_factory=_smc.Config, description="the full-mode controller (kind smc)")
    primary_axis: _pa.Config = Field(default_factory=_pa.Config,
                                    description="the yaw-free controller (kind primary-axis), designed for the "
                                    "set the FDI will report")


class Params(NamedTuple):
    smc: _smc.Params
    pa: _pa.Params
    pa_ready: bool  # a primary-axis design exists for the expected set


class State(NamedTuple):
    smc: _smc.State
    pa: _pa.State


def build_for(config: Config, vehicle, dt: float, B, effectiveness) -> Params:
    """Both controllers; the primary-axis one for ``effectiveness`` (n,) (or its own
    ``primary_axis.effectiveness`` if set)."""
    w = np.asarray(config.primary_axis.effectiveness if config.primary_axis.effectiveness is not None
                   else effectiveness, dtype=float)
    sp = _smc.build(config.smc, vehicle, dt, B)
    ready = False
    pp = None
    if control_mode(np.asarray(B, dtype=float), w) != MODE_FULL or not _level_full(vehicle, B, w):
        try:
            pp = _pa.build_for(config.primary_axis, vehicle, dt, B, w)
            ready = True
        except DesignError:
            pass
    if pp is None:  # a record of the right type that the kernel never reads (pa_ready False)
        pp = _pa.inactive_params(vehicle)
    return Params(sp, pp, ready)


def _level_full(vehicle, B, w) -> bool:
    """Whether a level hover holding yaw exists (then the set is flown in full mode)."""
    from ..plant.geometry import hover_trim

    return bool(hover_trim(np.asarray(B, dtype=float), vehicle.weight_N, w, (0, 1, 2, 3),
                           vehicle.rotor_speed_sq_max)[0])


def build(config: Config, vehicle, dt: float, B) -> Params:
    """Contract entry point without the run's faults: designed for ``primary_axis.effectiveness``
    (the SMC alone if it is not set)."""
    w = config.primary_axis.effectiveness
    return build_for(config, vehicle, dt, B, np.ones(vehicle.n_rotors) if w is None else w)


def init_state(params: Params) -> State:
    return State(_smc.init_state(params.smc), _pa.init_state(params.pa))


@kernel
def reset(params, state):
    _smc.reset(params.smc, state.smc)
    _pa.reset(params.pa, state.pa)


@inline_kernel
def step(params, state, t, dt, meas, ref, report, out):
    """The SMC in full mode, the primary-axis controller in the other modes (if designed)."""
    if report.mode[0] == MODE_FULL or not params.pa_ready:
        _smc.step(params.smc, state.smc, t, dt, meas, ref, report, out)
    else:
        _pa.step(params.pa, state.pa, t, dt, meas, ref, report, out)
